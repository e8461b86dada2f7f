# mypy: ignore-errors
# (Numba kernels: the arguments are untyped arrays and njit's stubs reject option dicts.)
"""Gradient fields ``V(q) = V₀ + Σ_t ∇h_t(q) C_t`` of product terms, lane-parallel.

``h_t(q) = Π_j φ_tj(q_j)`` (:class:`repik.design.terms.ProductTerms`). Per joint ``j`` a
table holds the factor values and derivatives used by any term, at slots
``toff[j] …``: ``P_0 … P_K(u_j)`` (``K = lmax[j]``, ``u_j = (q_j − c_j)/s_j``) by
``(k+1)P_{k+1} = (2k+1)uP_k − kP_{k−1}``, ``P'_{k+1} = P'_{k−1} + (2k+1)P_k`` (then
``∂/∂q_j = P'/s_j``); then ``cos kq_j`` and ``sin kq_j``, ``k = 1 … kmax[j]``, by angle
addition from the kinematics' ``sin q_j, cos q_j`` (no trigonometric calls). A term is
the list of its non-constant factors (``tptr``, ``fslot``, ``fjoint``); its gradient
component ``j_i`` is ``φ'_i Π_{k≠i} φ_k`` (prefix and suffix products, no division).
``V`` is column-major: column ``c`` at slots ``c n … c n + n − 1``.
"""

from __future__ import annotations

import numba

from repik.fast._lanes import JIT, L, at, fill


@numba.njit(**JIT)
def gradient_field(Y, SC, n, r, V0, coef, center, scale, lmax, kmax, toff, tptr, fslot, fjoint,
                   FT, FD, PRE, V):  # fmt: skip
    """``V (r n slots)`` at the configurations ``Y``; ``SC`` from :func:`._kinematics.forward`."""
    for c in range(r):
        for j in range(n):
            fill(V, c * n + j, V0[j, c])
    if tptr.shape[0] <= 1:
        return
    for j in range(n):
        _tables(Y, SC, j, center[j], scale[j], lmax[j], kmax[j], toff[j], FT, FD)
    for t in range(tptr.shape[0] - 1):  # the term bodies inline: calls stop LLVM's SIMD
        a, p = tptr[t], tptr[t + 1] - tptr[t]
        if p == 0:
            continue
        if r == 1 and p <= 3:  # one gradient column, up to three factors, fused
            w = coef[t, 0]
            s1, v1 = at(fslot[a]), at(fjoint[a])
            if p == 1:
                for lane in range(L):
                    V[v1 + lane] += w * FD[s1 + lane]
                continue
            s2, v2 = at(fslot[a + 1]), at(fjoint[a + 1])
            if p == 2:
                for lane in range(L):
                    f1, f2 = FT[s1 + lane], FT[s2 + lane]
                    V[v1 + lane] += w * FD[s1 + lane] * f2
                    V[v2 + lane] += w * f1 * FD[s2 + lane]
                continue
            s3, v3 = at(fslot[a + 2]), at(fjoint[a + 2])
            for lane in range(L):
                f1, f2, f3 = FT[s1 + lane], FT[s2 + lane], FT[s3 + lane]
                V[v1 + lane] += w * FD[s1 + lane] * (f2 * f3)
                V[v2 + lane] += w * (f1 * FD[s2 + lane]) * f3
                V[v3 + lane] += w * (f1 * f2) * FD[s3 + lane]
            continue
        # any term: prefix products in PRE, the suffix carried along from the end
        fill(PRE, 0, 1.0)
        for i in range(p):
            src, o, sl = at(i), at(i + 1), at(fslot[a + i])
            for lane in range(L):
                PRE[o + lane] = PRE[src + lane] * FT[sl + lane]
        suffix = at(p + 1)
        fill(PRE, p + 1, 1.0)
        for i in range(p - 1, -1, -1):
            sl, pre = at(fslot[a + i]), at(i)
            for lane in range(L):
                g = FD[sl + lane] * PRE[pre + lane] * PRE[suffix + lane]
                PRE[suffix + lane] *= FT[sl + lane]
                PRE[pre + lane] = g
            for c in range(r):
                v, wc = at(c * n + fjoint[a + i]), coef[t, c]
                for lane in range(L):
                    V[v + lane] += wc * PRE[pre + lane]


@numba.njit(**JIT)
def _tables(Y, SC, j, center, scale, lmax, kmax, toff, FT, FD):
    y, s1, c1 = at(j), at(2 * j), at(2 * j + 1)
    if lmax >= 0:
        fill(FT, toff, 1.0)
        fill(FD, toff, 0.0)
    inv = 1.0 / scale  # reciprocals outside the lane loops: a SIMD divide costs ~8 FMAs
    if lmax >= 1:
        f1 = at(toff + 1)
        for lane in range(L):
            FT[f1 + lane] = (Y[y + lane] - center) * inv
            FD[f1 + lane] = 1.0
    for k in range(1, lmax):
        f0, f1, f2 = at(toff + k - 1), at(toff + k), at(toff + k + 1)
        fu = at(toff + 1)
        a, b = (2 * k + 1) / (k + 1), k / (k + 1)
        for lane in range(L):
            u = FT[fu + lane]
            FT[f2 + lane] = a * u * FT[f1 + lane] - b * FT[f0 + lane]
            FD[f2 + lane] = FD[f0 + lane] + (2 * k + 1) * FT[f1 + lane]
    for k in range(1, lmax + 1):
        f = at(toff + k)
        for lane in range(L):
            FD[f + lane] = FD[f + lane] * inv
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
    for k in range(1, kmax + 1):
        kc, ks = at(cs + k - 1), at(cs + kmax + k - 1)
        for lane in range(L):
            FD[kc + lane] = -k * FT[ks + lane]
            FD[ks + lane] = k * FT[kc + lane]
