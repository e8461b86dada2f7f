"""An affine enclosure of a null vector of ``J`` over boxes (``r = 1``), preconditioned.

For each box take, from the floating-point ``J₀`` at its centre, a unit vector ``n₀``
near the null space, a matrix ``N₀`` (``n × m``) near its orthogonal complement and
``C ≈ (J₀N₀)⁻¹``; none of them needs to be exact, they only make the enclosure tight.
Then, for every ``q`` of the box,

    n(q) = n₀ + N₀ y,   y = −(J N₀)⁻¹ J n₀

is a null vector of ``J(q)``, and ``y = −M⁻¹ b`` with ``M = C J N₀ = I + E`` and
``b = C J n₀`` (both affine forms, ``E`` and ``b`` first order in the box's size). In
the weighted norm ``‖x‖_w = max_i |x_i|/w_i`` (any ``w > 0``; here near the Perron
vector of the bound of ``|E|``, so that ``‖E‖_w`` is near its spectral radius), where
``‖E‖_w < 1`` (so ``M``, ``J N₀`` and ``C`` are invertible and ``J`` has full rank)
the Neumann series gives ``‖y + b‖_w ≤ ‖E‖_w ‖b‖_w / (1 − ‖E‖_w)``, so ``y = −b`` with
``w_i`` times that added to each remainder: second order, with the small constants of
a well-conditioned system, where expanding ``det`` of the minors of ``J`` (the
cofactor vector) piles up the remainders of hundreds of products. Where
``‖E‖_w ≥ 1`` the remainder is ``∞``.
``n ≠ 0`` is not assumed: the margin divides by ``‖n‖``, whose enclosure must exclude 0.
"""

from __future__ import annotations

import numpy as np

from repik._validation import FloatArray
from repik.design.affine import EPS, AffineForm, combine, stack, up

Rows = list[list[AffineForm]]  # m rows of n forms, each of the boxes' shape (B,)


def null_vector(J: Rows) -> list[AffineForm]:
    """``n(q) = n₀ + N₀ y`` (module docstring): ``n`` forms ``(B,)``, a null vector of
    ``J(q)`` for every ``q`` of each box where its remainder is finite."""
    m = len(J)
    J0 = np.stack([np.stack([x.x0 for x in row], axis=-1) for row in J], axis=-2)  # (B, m, n)
    n0, N0, C = preconditioner(J0)
    rows = [stack(row) for row in J]  # (B, n) each
    JN = [stack([combine(rows[a], N0[..., j]) for a in range(m)]) for j in range(m)]
    b_all = stack([combine(rows[a], n0) for a in range(m)])  # J n₀, (B, m)
    b = [combine(b_all, C[..., i, :]) for i in range(m)]
    E = [[combine(JN[j], C[..., i, :]) - float(i == j) for j in range(m)] for i in range(m)]
    bound_E = np.stack([np.stack([_magnitude(e) for e in row], axis=-1) for row in E], axis=-2)
    w = _perron(bound_E)
    norm_E = np.max(up(_sum_up_last(up(bound_E * w[..., None, :])) / w), axis=-1)
    norm_b = np.max(up(np.stack([_magnitude(x) for x in b], axis=-1) / w), axis=-1)
    rho = up(_neumann_remainder(norm_E, norm_b)[..., None] * w)  # (B, m)
    y = stack([AffineForm(-x.x0, -x.g, up(x.r + rho[..., i])) for i, x in enumerate(b)])
    return [combine(y, N0[..., k, :]) + n0[..., k] for k in range(N0.shape[-2])]


def preconditioner(J0: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``n₀ (B, n)``, ``N₀ (B, n, m)``, ``C (B, m, m)`` from the SVD of the centres'
    ``J₀ (B, m, n)``, as :func:`null_vector` takes them (non-finite centres give an
    identity-like guess; their enclosure is then ∞)."""
    finite = np.all(np.isfinite(J0), axis=(-2, -1))
    safe = np.where(finite[..., None, None], J0, np.eye(*J0.shape[-2:]))
    _, _, Vt = np.linalg.svd(safe)
    n0 = Vt[..., -1, :]
    N0 = np.swapaxes(Vt[..., :-1, :], -1, -2)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        C = np.linalg.pinv(safe @ N0)
    C = np.where(np.isfinite(C), C, 0.0)
    return n0, N0, C


def _magnitude(x: AffineForm) -> FloatArray:
    """An upper bound of ``|x|`` on the box (NaN as ``∞``)."""
    out = up(np.abs(x.x0) + x.radius)
    return np.asarray(np.where(np.isnan(out), np.inf, out))


def _sum_up_last(x: FloatArray) -> FloatArray:
    """``Σ`` over the last axis of non-negative numbers, rounded up."""
    return up(np.sum(x, axis=-1) * (1 + x.shape[-1] * EPS))


def _perron(A: FloatArray, steps: int = 12) -> FloatArray:
    """Positive weights ``w (B, m)`` near the Perron vector of ``A ≥ 0 (B, m, m)``, so that
    ``max_i (Σ_j A_ij w_j)/w_i`` is near the spectral radius (any ``w > 0`` is valid)."""
    finite = np.where(np.isfinite(A), A, 0.0)
    w = np.ones(A.shape[:-1])
    for _ in range(steps):
        w = np.einsum("...ij,...j->...i", finite, w)
        w = w / np.maximum(np.max(w, axis=-1, keepdims=True), 1e-300)
        w = np.maximum(w, 1e-3)
    return w


def _neumann_remainder(norm_E: FloatArray, norm_b: FloatArray) -> FloatArray:
    """``‖E‖ ‖b‖ / (1 − ‖E‖)`` rounded up; ``∞`` where ``‖E‖ ≥ 1`` (or is not finite)."""
    gap = (1.0 - norm_E) * (1 - 4 * EPS)
    ok = np.isfinite(norm_E) & np.isfinite(norm_b) & (gap > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        value = up(up(norm_E * norm_b) / np.where(ok, gap, 1.0))
    return np.asarray(np.where(ok, value, np.inf))
