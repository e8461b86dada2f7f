"""Gradient fields ``V(q) = V₀ + Σ_t ∇h_t(q) C_t`` of product terms, lane-parallel.

The field comes as value tables, monomials and weighted sums (:mod:`repik.fast._tables`):

1. per joint ``j``, ``P_0 … P_K(u_j)`` by ``(k+1)P_{k+1} = (2k+1)uP_k − kP_{k−1}`` and
   ``cos kq_j``, ``sin kq_j`` by angle addition from the kinematics' ``sin q_j, cos q_j``
   (no trigonometric calls);
2. each monomial of two or more factors, one product per lane;
3. each component ``V_ci = v0 + Σ_e w_e value_e``, four entries per lane loop.

``V`` is column-major: column ``c`` at slots ``c n … c n + n − 1``.
"""

from __future__ import annotations

import numba

from repik.fast._lanes import JIT, Array, Ints, L, at, fill


@numba.njit(**JIT)
def gradient_field(
    Y: Array,
    SC: Array,
    n: int,
    r: int,
    V0: Array,
    center: Array,
    scale: Array,
    lmax: Ints,
    kmax: Ints,
    toff: Ints,
    ntab: int,
    nent: int,
    mptr: Ints,
    mslot: Ints,
    optr: Ints,
    oidx: Ints,
    coef: Array,
    FT: Array,
    V: Array,
) -> None:
    """``V (r n slots)`` at the configurations ``Y``; ``SC`` from :func:`._kinematics.forward`;
    ``FT`` the value slots (``ntab`` table slots, then the monomials)."""
    for c in range(r):
        for j in range(n):
            fill(V, c * n + j, V0[j, c])
    if nent == 0:
        return
    for j in range(n):
        _tables(Y, SC, j, center[j], scale[j], lmax[j], kmax[j], toff[j], FT)
    for k in range(mptr.shape[0] - 1):
        a, b = mptr[k], mptr[k + 1]
        dst, s0, s1 = at(ntab + k), at(mslot[a]), at(mslot[a + 1])
        for lane in range(L):
            FT[dst + lane] = FT[s0 + lane] * FT[s1 + lane]
        for f in range(a + 2, b):
            s = at(mslot[f])
            for lane in range(L):
                FT[dst + lane] *= FT[s + lane]
    for o in range(r * n):
        v, e, end = at(o), optr[o], optr[o + 1]
        while e + 4 <= end:
            w0, w1, w2, w3 = coef[e], coef[e + 1], coef[e + 2], coef[e + 3]
            s0, s1, s2, s3 = at(oidx[e]), at(oidx[e + 1]), at(oidx[e + 2]), at(oidx[e + 3])
            for lane in range(L):
                V[v + lane] += (w0 * FT[s0 + lane] + w1 * FT[s1 + lane]) + (
                    w2 * FT[s2 + lane] + w3 * FT[s3 + lane]
                )
            e += 4
        while e < end:
            w, s = coef[e], at(oidx[e])
            for lane in range(L):
                V[v + lane] += w * FT[s + lane]
            e += 1


@numba.njit(**JIT)
def _tables(
    Y: Array,
    SC: Array,
    j: int,
    center: float,
    scale: float,
    lmax: int,
    kmax: int,
    toff: int,
    FT: Array,
) -> None:
    y, s1, c1 = at(j), at(2 * j), at(2 * j + 1)
    if lmax >= 0:
        fill(FT, toff, 1.0)
    if lmax >= 1:
        f1 = at(toff + 1)
        inv = 1.0 / scale  # a reciprocal outside the lane loop: a SIMD divide costs ~8 FMAs
        for lane in range(L):
            FT[f1 + lane] = (Y[y + lane] - center) * inv
    for k in range(1, lmax):
        f0, f1, f2 = at(toff + k - 1), at(toff + k), at(toff + k + 1)
        fu = at(toff + 1)
        a, b = (2 * k + 1) / (k + 1), k / (k + 1)
        for lane in range(L):
            FT[f2 + lane] = a * FT[fu + lane] * FT[f1 + lane] - b * FT[f0 + lane]
    if kmax == 0:
        return
    cs = toff + lmax + 1  # cos k q at cs + k − 1, sin k q at cs + kmax + k − 1
    fc, fs = at(cs), at(cs + kmax)
    for lane in range(L):
        FT[fc + lane], FT[fs + lane] = SC[c1 + lane], SC[s1 + lane]
    for k in range(1, kmax):
        pc, ps, nc, ns = at(cs + k - 1), at(cs + kmax + k - 1), at(cs + k), at(cs + kmax + k)
        for lane in range(L):
            c, s = SC[c1 + lane], SC[s1 + lane]
            ck, sk = FT[pc + lane], FT[ps + lane]
            FT[nc + lane] = ck * c - sk * s
            FT[ns + lane] = sk * c + ck * s
