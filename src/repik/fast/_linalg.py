"""Lane-parallel solves of ``q̇ = G(q) ẋ`` and lower bounds on the margin.

Pseudoinverse (weighted: ``B = W⁻¹Jᵀ``; plain: ``B = Jᵀ``). ``A = J B = U diag(d) Uᵀ``
(``LDLᵀ``, ``U⁻¹`` formed explicitly; ``L = U diag(d)^½`` is the Cholesky factor),
``q̇ = B U⁻ᵀ diag(d)⁻¹ U⁻¹ ẋ``. Bound: ``λ_min(A) ≥ 1/‖L⁻¹‖_F²``,
``σ_min(J)² ≥ λ_min(A) λ_min(W)`` and ``σ_max(J)² ≤ ‖J‖_F²`` give
``(σ_min/σ_max)² ≥ λ_min(W) / (‖J‖_F² ‖L⁻¹‖_F²)``. Damped least squares factors
``A = J Jᵀ + λ²I = J_λ J_λᵀ`` (``J_λ = [J  λI]``), and the same bound with
``tr A = ‖J_λ‖_F²`` in place of ``‖J‖_F²`` bounds its margin ``σ_min(J_λ)/σ_max(J_λ)``.

Augmented (``[J; V̂ᵀ] q̇ = [ẋ; 0]``, ``V̂`` the unit gradients: scaling the zero rows does
not change ``q̇``). With ``q₀ = J⁺ẋ`` and the null-space projector ``P = I − J⁺J``,
``q̇ = q₀ + P V̂ c`` with ``Γ c = −V̂ᵀ q₀``, ``Γ = (P V̂)ᵀ(P V̂)`` (r×r): then ``J q̇ = ẋ``
and ``V̂ᵀ q̇ = 0``, the unique solution. This is algebraically the LU solve of repik's
:class:`~repik.inverses.AugmentedInverse`, needs no per-lane pivoting, and gives the
algorithmic margin: ``σ_min(N_Jᵀ V̂)² = λ_min(Γ) ≥ 1/‖L_Γ⁻¹‖_F²``.

Scratch slots (``(slots × LANES)`` flat arrays): ``JF[6j + i]`` (:mod:`._kinematics`),
``B[j m + i]``, ``A[i m + k]`` (lower, overwritten by ``U`` and ``d``), ``D[k] = 1/d_k``,
``LI[i m + k] = (U⁻¹)_ik``, ``LB[0]`` the kinematic bound ``(σ_min/σ_max)²`` from below,
``LB[1]`` the algorithmic one (``+∞`` without gradients).
"""

from __future__ import annotations

import numba
import numpy as np

from repik.fast._lanes import JIT, UNWEIGHTED, Array, Ints, L, U, at, fill
from repik.fast._unrolled import ldlt6, solve6

FIXED = 6  # the pose task: its LDLᵀ is straight-line code (:mod:`._unrolled`)
GRAM_JOINTS = 8  # JF holds at least this many joints, zero-padded: see factor_pinv


@numba.njit(inline="always", **JIT)
def _gram_entry(JF: Array, ri: int, rk: int, A: Array, a: np.uint64, joints: int) -> None:
    """``A[a + lane] = Σ_{j < joints} J_{ri j} J_{rk j}`` (``joints`` a constant where it is
    inlined; joints past ``n`` are JF's zero padding)."""
    for lane in range(L):
        acc = 0.0
        for j in range(joints):
            acc += JF[at(6 * j + ri) + lane] * JF[at(6 * j + rk) + lane]
        A[a + lane] = acc


@numba.njit(**JIT)
def factor_pinv(
    JF: Array,
    rows: Ints,
    n: int,
    winv: Array,
    weighted: bool,
    lam_w: float,
    damping2: float,
    B: Array,
    A: Array,
    D: Array,
    LI: Array,
    LB: Array,
) -> None:
    """``B``, the LDLᵀ factors of ``A = J B + λ² I`` (``damping2 = λ²``, zero but for damped
    least squares), ``U⁻¹`` and the kinematic bound ``LB[0]``."""
    m = rows.shape[0]
    if weighted:
        for j in range(n):
            for i in range(m):
                b = at(j * m + i)
                fill(B, j * m + i, 0.0)
                for k in range(n):
                    w = winv[j, k]
                    if w != 0.0:
                        c = at(6 * k + rows[i])
                        for lane in range(L):
                            B[b + lane] += w * JF[c + lane]
    for i in range(m):
        for k in range(i + 1):
            a = at(i * m + k)
            if not weighted and n <= GRAM_JOINTS:
                # a constant trip count: the joint sum is unrolled, held in registers
                if n <= GRAM_JOINTS - 1:  # seven joints: the commonest redundant arm
                    _gram_entry(JF, rows[i], rows[k], A, a, GRAM_JOINTS - 1)
                else:
                    _gram_entry(JF, rows[i], rows[k], A, a, GRAM_JOINTS)
                continue
            fill(A, i * m + k, 0.0)
            for j in range(n):
                ji = at(6 * j + rows[i])
                if weighted:
                    jk = at(j * m + k)
                    for lane in range(L):
                        A[a + lane] += JF[ji + lane] * B[jk + lane]
                else:
                    jk = at(6 * j + rows[k])
                    for lane in range(L):
                        A[a + lane] += JF[ji + lane] * JF[jk + lane]
    if damping2 > 0.0:
        for i in range(m):
            a = at(i * m + i)
            for lane in range(L):
                A[a + lane] += damping2
    fill(LB, 1, 0.0)  # ‖J‖_F² (the trace of A = J Jᵀ + λ²I when unweighted), then the bound
    for i in range(m):
        if weighted:
            for j in range(n):
                ji = at(6 * j + rows[i])
                for lane in range(L):
                    LB[L + lane] += JF[ji + lane] * JF[ji + lane]
        else:
            ii = at(i * m + i)
            for lane in range(L):
                LB[L + lane] += A[ii + lane]
    _ldlt(A, D, LI, m, LB, int(U(0)))  # a run-time slot: one specialisation of _ldlt
    for lane in range(L):
        LB[lane] = lam_w / (LB[L + lane] * LB[lane])
        LB[L + lane] = np.inf


@numba.njit(**JIT)
def _ldlt(A: Array, D: Array, LI: Array, m: int, LB: Array, out: int) -> None:
    """``A = U diag(d) Uᵀ`` in place, ``U`` unit lower: ``A[i m + k] = U_ik`` (``i > k``) and
    ``A[k m + k] = d_k``; ``D = 1/d`` (NaN for a pivot that is not positive, as the square
    root of a Cholesky factorisation would give), ``LI = U⁻¹`` (unit lower) and
    ``LB[out] = Σ_i (1/d_i) Σ_k (U⁻¹)_ik² = ‖L⁻¹‖_F²`` for the Cholesky factor
    ``L = U diag(d)^½``, with no square roots. For ``m = 6`` (:data:`FIXED`) the
    straight-line :func:`._unrolled.ldlt6`, which leaves ``A`` as it is."""
    if m == FIXED:
        ldlt6(A, D, LI, LB, out)
        return
    for k in range(m):
        kk = at(k * m + k)
        for p in range(k):
            kp, pp = at(k * m + p), at(p * m + p)
            for lane in range(L):
                u = A[kp + lane]
                A[kk + lane] -= (u * A[pp + lane]) * u
        dk = at(k)
        for lane in range(L):
            d = A[kk + lane]
            D[dk + lane] = 1.0 / d if d > 0.0 else np.nan
        for i in range(k + 1, m):
            ik = at(i * m + k)
            for p in range(k):
                ip, kp, pp = at(i * m + p), at(k * m + p), at(p * m + p)
                for lane in range(L):
                    A[ik + lane] -= (A[ip + lane] * A[pp + lane]) * A[kp + lane]
            for lane in range(L):
                A[ik + lane] *= D[dk + lane]
    o = at(out)
    fill(LB, out, 0.0)
    for k in range(m):
        kk, dk = at(k * m + k), at(k)
        for lane in range(L):
            LI[kk + lane] = 1.0
            LB[o + lane] += D[dk + lane]
        for i in range(k + 1, m):
            ik, di = at(i * m + k), at(i)
            fill(LI, i * m + k, 0.0)
            for p in range(k, i):
                ip, pk = at(i * m + p), at(p * m + k)
                for lane in range(L):
                    LI[ik + lane] -= A[ip + lane] * LI[pk + lane]
            for lane in range(L):
                v = LI[ik + lane]
                LB[o + lane] += D[di + lane] * (v * v)


@numba.njit(**JIT)
def solve_spd(LI: Array, D: Array, m: int, X: Array, Z: Array, W: Array) -> None:
    """``Z = U⁻ᵀ diag(D) U⁻¹ X = A⁻¹ X`` for ``m`` slots of ``X`` (:func:`_ldlt`; ``W``:
    ``m`` slots of workspace; for ``m = 6`` the straight-line :func:`._unrolled.solve6`)."""
    if m == FIXED:
        solve6(LI, D, X, Z)
        return
    for i in range(m):
        fill(W, i, 0.0)
        wi, di = at(i), at(i)
        for k in range(i + 1):
            ik, xk = at(i * m + k), at(k)
            for lane in range(L):
                W[wi + lane] += LI[ik + lane] * X[xk + lane]
        for lane in range(L):
            W[wi + lane] *= D[di + lane]
    for k in range(m):
        fill(Z, k, 0.0)
        zk = at(k)
        for i in range(k, m):
            ik, wi = at(i * m + k), at(i)
            for lane in range(L):
                Z[zk + lane] += LI[ik + lane] * W[wi + lane]


@numba.njit(**JIT)
def times_B(JF: Array, rows: Ints, n: int, B: Array, weighted: bool, z: Array, out: Array) -> None:
    """``out (n slots) = B z`` for ``z (m slots)``: ``B = W⁻¹Jᵀ`` or ``Jᵀ``."""
    m = rows.shape[0]
    for j in range(n):
        o = at(j)
        if not weighted and m == FIXED:  # one lane loop, the sum in registers
            b0, b1, b2 = at(6 * j + rows[0]), at(6 * j + rows[1]), at(6 * j + rows[2])
            b3, b4, b5 = at(6 * j + rows[3]), at(6 * j + rows[4]), at(6 * j + rows[5])
            for lane in range(L):
                out[o + lane] = (
                    0.0
                    + JF[b0 + lane] * z[lane]
                    + JF[b1 + lane] * z[at(1) + lane]
                    + JF[b2 + lane] * z[at(2) + lane]
                    + JF[b3 + lane] * z[at(3) + lane]
                    + JF[b4 + lane] * z[at(4) + lane]
                    + JF[b5 + lane] * z[at(5) + lane]
                )
            continue
        fill(out, j, 0.0)
        for i in range(m):
            zi = at(i)
            if weighted:
                b = at(j * m + i)
                for lane in range(L):
                    out[o + lane] += B[b + lane] * z[zi + lane]
            else:
                b = at(6 * j + rows[i])
                for lane in range(L):
                    out[o + lane] += JF[b + lane] * z[zi + lane]


@numba.njit(**JIT)
def times_J(JF: Array, rows: Ints, n: int, x: Array, out: Array) -> None:
    """``out (m slots) = J x`` for ``x (n slots)``."""
    m = rows.shape[0]
    for i in range(m):
        o = at(i)
        fill(out, i, 0.0)
        for j in range(n):
            b, xj = at(6 * j + rows[i]), at(j)
            for lane in range(L):
                out[o + lane] += JF[b + lane] * x[xj + lane]


@numba.njit(**JIT)
def factor_augmented(
    JF: Array,
    rows: Ints,
    n: int,
    r: int,
    LI: Array,
    D: Array,
    V: Array,
    PV: Array,
    G: Array,
    DG: Array,
    LG: Array,
    W: Array,
    LB: Array,
) -> None:
    """Normalise the gradients ``V`` in place (column ``c`` at slots ``c n … c n + n − 1``),
    form ``PV = P V̂`` (same layout), factor ``Γ = V̂ᵀ PV`` (``G``, ``DG``, ``LG`` as ``A``,
    ``D``, ``LI``; its lower triangle) and set ``LB[1] = 1/‖L_Γ⁻¹‖_F²``. ``V̂ᵀPV̂`` equals
    ``(PV̂)ᵀ(PV̂)`` but is the matrix of the constraint ``V̂ᵀq̇ = 0`` itself, so for ``r = 1``
    the constraint holds to round-off even at small algorithmic margins. A zero or
    non-finite gradient gives NaN.
    ``W``: ``2m + 1`` slots of workspace."""
    m = rows.shape[0]
    for c in range(r):
        v = V[at(c * n) : at((c + 1) * n)]
        p = PV[at(c * n) : at((c + 1) * n)]
        fill(W, 0, 0.0)
        for j in range(n):
            vj = at(j)
            for lane in range(L):
                W[lane] += v[vj + lane] * v[vj + lane]
        for lane in range(L):
            norm = np.sqrt(W[lane])
            W[lane] = 1.0 / norm if norm > 0.0 else np.nan
        for j in range(n):
            vj = at(j)
            for lane in range(L):
                v[vj + lane] *= W[lane]
        x = W[at(1) : at(1 + m)]
        y = W[at(1 + m) : at(1 + 2 * m)]
        times_J(JF, rows, n, v, x)
        solve_spd(LI, D, m, x, y, p)  # p as workspace, overwritten next
        times_B(JF, rows, n, JF, UNWEIGHTED, y, p)
        for j in range(n):
            vj = at(j)
            for lane in range(L):
                p[vj + lane] = v[vj + lane] - p[vj + lane]
    for c in range(r):
        for d in range(c + 1):
            g = at(c * r + d)
            fill(G, c * r + d, 0.0)
            for j in range(n):
                a, b = at(c * n + j), at(d * n + j)
                for lane in range(L):
                    G[g + lane] += V[a + lane] * PV[b + lane]  # V̂ᵀ P V̂, see below
    _ldlt(G, DG, LG, r, LB, int(U(1)))
    o = at(1)
    for lane in range(L):
        LB[o + lane] = 1.0 / LB[o + lane]


@numba.njit(**JIT)
def apply_augmented(
    n: int, r: int, V: Array, PV: Array, LG: Array, DG: Array, q: Array, W: Array
) -> None:
    """``q += PV c`` with ``Γ c = −V̂ᵀ q`` (``q``: ``n`` slots; ``W``: ``3r`` slots)."""
    s = W[: at(r)]
    c = W[at(r) : at(2 * r)]
    for k in range(r):
        fill(s, k, 0.0)
        sk = at(k)
        for j in range(n):
            vj, qj = at(k * n + j), at(j)
            for lane in range(L):
                s[sk + lane] -= V[vj + lane] * q[qj + lane]
    solve_spd(LG, DG, r, s, c, W[at(2 * r) : at(3 * r)])
    for j in range(n):
        qj = at(j)
        for k in range(r):
            pj, ck = at(k * n + j), at(k)
            for lane in range(L):
                q[qj + lane] += PV[pj + lane] * c[ck + lane]
