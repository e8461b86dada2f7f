"""Exact margins and solves for single configurations, in plain loops (fast to compile).

One-sided (Hestenes) Jacobi on ``Jᵀ (n×m)``: plane rotations of column pairs until all
pairs are orthogonal to ``ε``, giving ``Jᵀ = U Σ Vᵀ`` with singular values to high
relative accuracy. Then, as in :mod:`repik.inverses.base`, the kinematic margin is
``σ_min/σ_max``; the algorithmic margin is ``σ_min(N_Jᵀ V̂) = σ_min(P V̂)`` with
``P V̂ = V̂ − U(UᵀV̂)`` (no cancellation for small margins); and ``J⁺ = U Σ⁻¹ Vᵀ``.
"""

from __future__ import annotations

import numba
import numpy as np

from repik.fast._lanes import Array, JitOptions

EPS = 2.220446049250313e-16
JIT: JitOptions = {"cache": True, "error_model": "numpy"}


@numba.njit(**JIT)
def jacobi_svd(A: Array) -> tuple[Array, Array, Array]:
    """``A (p, k)`` → ``(U (p, k), σ (k,), V (k, k))`` with ``A = U diag(σ) Vᵀ``.

    ``A`` is overwritten."""
    p, k = A.shape
    V = np.zeros((k, k))
    for i in range(k):
        V[i, i] = 1.0
    for _ in range(80):
        rotated = False
        for i in range(k - 1):
            for j in range(i + 1, k):
                alpha = beta = gamma = 0.0
                for row in range(p):
                    alpha += A[row, i] * A[row, i]
                    beta += A[row, j] * A[row, j]
                    gamma += A[row, i] * A[row, j]
                if gamma == 0.0 or abs(gamma) <= EPS * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = 1.0 / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                t = -t if zeta < 0.0 else t
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                _rotate(A, i, j, c, s)
                _rotate(V, i, j, c, s)
        if not rotated:
            break
    sigma = np.zeros(k)
    U = np.empty((p, k))
    for j in range(k):
        for row in range(p):
            sigma[j] += A[row, j] * A[row, j]
        sigma[j] = np.sqrt(sigma[j])
        for row in range(p):
            U[row, j] = A[row, j] / sigma[j] if sigma[j] > 0.0 else 0.0
    return U, sigma, V


@numba.njit(**JIT)
def _rotate(A: Array, i: int, j: int, c: float, s: float) -> None:
    for row in range(A.shape[0]):
        a, b = A[row, i], A[row, j]
        A[row, i] = c * a - s * b
        A[row, j] = s * a + c * b


@numba.njit(**JIT)
def _matmul(A: Array, B: Array, transpose_a: bool) -> Array:
    """``A B`` or ``Aᵀ B`` for small matrices."""
    rows = A.shape[1] if transpose_a else A.shape[0]
    inner = A.shape[0] if transpose_a else A.shape[1]
    out = np.zeros((rows, B.shape[1]))
    for i in range(rows):
        for k in range(inner):
            a = A[k, i] if transpose_a else A[i, k]
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]
    return out


@numba.njit(**JIT)
def _project(U: Array, Vhat: Array) -> Array:
    """``P V̂ = V̂ − U(UᵀV̂)``, ``U`` an orthonormal basis of the row space of ``J``."""
    return Vhat - _matmul(U, _matmul(U, Vhat, True), False)


@numba.njit(**JIT)
def margin(J: Array, Vhat: Array) -> float:
    """repik's margin for ``J (m, n)`` and unit gradients ``Vhat (n, r)`` (``r = 0``: none)."""
    U, sigma, _ = jacobi_svd(np.ascontiguousarray(J.T))
    top = sigma.max()
    kin = sigma.min() / top if top > 0.0 else 0.0
    if Vhat.shape[1] == 0:
        return kin
    alg: float = jacobi_svd(_project(U, Vhat))[1].min()
    return min(kin, alg)


@numba.njit(**JIT)
def solve(J: Array, LinvT: Array, Vhat: Array, x: Array) -> Array:
    """``q̇``: ``LinvT (J LinvT)⁺ x``, plus for gradients the augmented correction ``PV̂ c``
    with ``(PV̂)ᵀ(PV̂) c = −V̂ᵀ q₀`` (:mod:`._linalg`)."""
    U, sigma, V = jacobi_svd(np.ascontiguousarray(_matmul(J, LinvT, False).T))
    y = _matmul(V, x.reshape((-1, 1)), True)[:, 0] / sigma
    q = _matmul(LinvT, _matmul(U, y.reshape((-1, 1)), False), False)
    if Vhat.shape[1] == 0:
        return q[:, 0]
    PV = _project(U, Vhat)
    c = _spd_solve(_matmul(Vhat, PV, True), -_matmul(Vhat, q, True)[:, 0])
    return q[:, 0] + _matmul(PV, c.reshape((-1, 1)), False)[:, 0]


@numba.njit(**JIT)
def _spd_solve(A: Array, b: Array) -> Array:
    """``A⁻¹ b`` for a small symmetric positive definite ``A`` (Cholesky)."""
    k = A.shape[0]
    F = np.zeros((k, k))
    for i in range(k):
        for j in range(i + 1):
            s = A[i, j]
            for p in range(j):
                s -= F[i, p] * F[j, p]
            F[i, j] = np.sqrt(s) if i == j else s / F[j, j]
    y = b.copy()
    for i in range(k):
        for p in range(i):
            y[i] -= F[i, p] * y[p]
        y[i] /= F[i, i]
    for i in range(k - 1, -1, -1):
        for p in range(i + 1, k):
            y[i] -= F[p, i] * y[p]
        y[i] /= F[i, i]
    return y
