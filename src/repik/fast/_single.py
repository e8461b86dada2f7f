# mypy: ignore-errors
# (Numba kernels: the arguments are untyped arrays and njit's stubs reject option dicts.)
"""``q̇ = G(q) ẋ`` for one configuration in scalar code: the control-rate fast path.

The same arithmetic as the lane kernels (:mod:`._kinematics`, :mod:`._linalg`,
:mod:`._terms`) on a single configuration, without the ``LANES``-wide chunk: forward
kinematics and Jacobian, Cholesky of ``A = J B`` with ``L⁻¹``, and for gradients the
projected correction ``q̇ = q₀ + P V̂ c``, ``(V̂ᵀ P V̂) c = −V̂ᵀ q₀``. It decides only the
clearly regular configurations (the cheap bounds of :mod:`._engine` pass and ``q̇`` is
finite) and returns 1 for any other, which the caller sends through the chunk kernel
(exact margins and solves). Workspace: :func:`size` floats.
"""

from __future__ import annotations

import numba
import numpy as np

from repik.fast._engine import CANDIDATE, EPS, SLACK, unpack
from repik.fast._sincos import sincos

JIT = {"cache": True, "fastmath": {"contract"}, "error_model": "numpy", "boundscheck": False}


@numba.njit(cache=True)
def size(F, I):
    P = unpack(F, I)
    n, m, r = P.n, P.m, P.r
    fixed = 7 * n + 2 * m * m + 3 * m + 2 * r * n + 2 * r * r + 2 * r
    return fixed + 2 * P.ntab + P.pmax + 2 + 3 * (m + r)


@numba.njit(**JIT)
def velocity(q, x, out, F, I, buf):
    """``out = G(q) x``; returns 0 (regular, ``out`` set) or 1 (not decided here)."""
    P = unpack(F, I)
    n, m = P.n, P.m
    rows, geo = P.rows, P.geo
    o = 0
    JF = buf[o : o + 6 * n]
    o += 6 * n
    SN = buf[o : o + n]
    o += n
    A = buf[o : o + m * m]
    o += m * m
    LI = buf[o : o + m * m]
    o += m * m
    D = buf[o : o + m]
    o += m
    w = buf[o : o + m]
    o += m
    z = buf[o : o + m]
    o += m
    # forward kinematics: T (3×4) in scalars, axis/origin of joint j into JF[6j…] for now
    t00, t01, t02, t03, t10, t11, t12, t13, t20, t21, t22, t23 = (
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # fmt: skip
    for j in range(n + 1):
        g = geo[j]
        f0 = t00 * g[0] + t01 * g[4] + t02 * g[8]
        f1 = t00 * g[1] + t01 * g[5] + t02 * g[9]
        f2 = t00 * g[2] + t01 * g[6] + t02 * g[10]
        f3 = t00 * g[3] + t01 * g[7] + t02 * g[11] + t03
        f4 = t10 * g[0] + t11 * g[4] + t12 * g[8]
        f5 = t10 * g[1] + t11 * g[5] + t12 * g[9]
        f6 = t10 * g[2] + t11 * g[6] + t12 * g[10]
        f7 = t10 * g[3] + t11 * g[7] + t12 * g[11] + t13
        f8 = t20 * g[0] + t21 * g[4] + t22 * g[8]
        f9 = t20 * g[1] + t21 * g[5] + t22 * g[9]
        f10 = t20 * g[2] + t21 * g[6] + t22 * g[10]
        f11 = t20 * g[3] + t21 * g[7] + t22 * g[11] + t23
        if j == n:
            t03, t13, t23 = f3, f7, f11
            break
        c6 = 6 * j
        JF[c6], JF[c6 + 1], JF[c6 + 2] = f2, f6, f10
        JF[c6 + 3], JF[c6 + 4], JF[c6 + 5] = f3, f7, f11
        t02, t03, t12, t13, t22, t23 = f2, f3, f6, f7, f10, f11
        if P.prismatic[j] == 1:
            qj = q[j]
            t00, t01, t10, t11, t20, t21 = f0, f1, f4, f5, f8, f9
            t03, t13, t23 = f3 + qj * f2, f7 + qj * f6, f11 + qj * f10
        else:
            s, c = sincos(q[j])
            t00, t01 = c * f0 + s * f1, c * f1 - s * f0
            t10, t11 = c * f4 + s * f5, c * f5 - s * f4
            t20, t21 = c * f8 + s * f9, c * f9 - s * f8
    for j in range(n):  # the geometric Jacobian, six twist rows per joint
        c6 = 6 * j
        ax, ay, az = JF[c6], JF[c6 + 1], JF[c6 + 2]
        if P.prismatic[j] == 1:
            JF[c6 + 3], JF[c6 + 4], JF[c6 + 5] = 0.0, 0.0, 0.0
            continue
        dx, dy, dz = t03 - JF[c6 + 3], t13 - JF[c6 + 4], t23 - JF[c6 + 5]
        JF[c6], JF[c6 + 1], JF[c6 + 2] = ay * dz - az * dy, az * dx - ax * dz, ax * dy - ay * dx
        JF[c6 + 3], JF[c6 + 4], JF[c6 + 5] = ax, ay, az
    weighted = P.mode == 1
    winv = P.winv
    frob = 0.0
    for i in range(m):
        for k in range(i + 1):
            acc = 0.0
            for j in range(n):
                if weighted:
                    b = 0.0
                    for p in range(n):
                        b += winv[j, p] * JF[6 * p + rows[k]]
                else:
                    b = JF[6 * j + rows[k]]
                acc += JF[6 * j + rows[i]] * b
            A[i * m + k] = acc
        for j in range(n):
            v = JF[6 * j + rows[i]]
            frob += v * v
    linv2 = _cholesky(A, D, LI, m)
    kin2 = P.lam_w / (frob * linv2)
    if not kin2 >= CANDIDATE:
        return 1
    _solve(LI, m, x, w, z)  # z = A⁻¹ x
    for j in range(n):  # q₀ = B z
        acc = 0.0
        for i in range(m):
            acc += JF[6 * j + rows[i]] * z[i]
        out[j] = acc
    if weighted:
        for j in range(n):
            w_ = 0.0
            for p in range(n):
                w_ += winv[j, p] * out[p]
            SN[j] = w_
        for j in range(n):
            out[j] = SN[j]
    if P.mode == 2 and not _augment(P, q, JF, LI, out, buf[o:], kin2):
        return 1
    for j in range(n):
        if not np.isfinite(out[j]):
            return 1
    return 0


@numba.njit(**JIT)
def _cholesky(A, D, LI, m):
    """As :func:`._linalg._cholesky` for one configuration; returns ``‖L⁻¹‖_F²``."""
    for k in range(m):
        akk = A[k * m + k]
        for p in range(k):
            akk -= A[k * m + p] * A[k * m + p]
        d = np.sqrt(akk)
        A[k * m + k] = d
        D[k] = 1.0 / d
        for i in range(k + 1, m):
            aik = A[i * m + k]
            for p in range(k):
                aik -= A[i * m + p] * A[k * m + p]
            A[i * m + k] = aik * D[k]
    total = 0.0
    for k in range(m):
        LI[k * m + k] = D[k]
        total += D[k] * D[k]
        for i in range(k + 1, m):
            acc = 0.0
            for p in range(k, i):
                acc += A[i * m + p] * LI[p * m + k]
            v = -acc * D[i]
            LI[i * m + k] = v
            total += v * v
    return total


@numba.njit(**JIT)
def _solve(LI, m, x, w, z):
    """``z = L⁻ᵀ L⁻¹ x``."""
    for i in range(m):
        acc = 0.0
        for k in range(i + 1):
            acc += LI[i * m + k] * x[k]
        w[i] = acc
    for k in range(m):
        acc = 0.0
        for i in range(k, m):
            acc += LI[i * m + k] * w[i]
        z[k] = acc


@numba.njit(**JIT)
def _augment(P, q, JF, LI, out, buf, kin2):
    """``out += P V̂ c`` (see the module docstring); ``False`` when not clearly regular."""
    n, m, r, rows = P.n, P.m, P.r, P.rows
    o = 0
    V = buf[o : o + r * n]
    o += r * n
    PV = buf[o : o + r * n]
    o += r * n
    G = buf[o : o + r * r]
    o += r * r
    LG = buf[o : o + r * r]
    o += r * r
    DG = buf[o : o + r]
    o += r
    s = buf[o : o + r]
    o += r
    FT = buf[o : o + P.ntab]
    o += P.ntab
    FD = buf[o : o + P.ntab]
    o += P.ntab
    PRE = buf[o : o + P.pmax + 2]
    o += P.pmax + 2
    k = m + r  # x, y, W: m slots each, or r for the solve with Γ
    x = buf[o : o + k]
    y = buf[o + k : o + 2 * k]
    W = buf[o + 2 * k : o + 3 * k]
    _field(P, q, FT, FD, PRE, V)
    for c in range(r):
        v = V[c * n : (c + 1) * n]
        p = PV[c * n : (c + 1) * n]
        nrm = 0.0
        for j in range(n):
            nrm += v[j] * v[j]
        nrm = np.sqrt(nrm)
        inv = 1.0 / nrm if nrm > 0.0 else np.nan
        for j in range(n):
            v[j] *= inv
        for i in range(m):
            acc = 0.0
            for j in range(n):
                acc += JF[6 * j + rows[i]] * v[j]
            x[i] = acc
        _solve(LI, m, x, W, y)
        for j in range(n):
            acc = 0.0
            for i in range(m):
                acc += JF[6 * j + rows[i]] * y[i]
            p[j] = v[j] - acc
    for c in range(r):
        for d in range(c + 1):
            acc = 0.0
            for j in range(n):
                acc += V[c * n + j] * PV[d * n + j]
            G[c * r + d] = acc
    alg2 = 1.0 / _cholesky(G, DG, LG, r)
    if not alg2 >= CANDIDATE + SLACK * EPS / kin2:
        return False
    for k in range(r):
        acc = 0.0
        for j in range(n):
            acc -= V[k * n + j] * out[j]
        s[k] = acc
    c_ = y
    _solve(LG, r, s, x, c_)
    for j in range(n):
        for k in range(r):
            out[j] += PV[k * n + j] * c_[k]
    return True


@numba.njit(**JIT)
def _field(P, q, FT, FD, PRE, V):
    """``V = V₀ + Σ_t ∇h_t(q) C_t`` at one configuration (:mod:`._terms`)."""
    n, r = P.n, P.r
    for c in range(r):
        for j in range(n):
            V[c * n + j] = P.v0[j, c]
    tptr, fslot, fjoint, coef = P.tptr, P.fslot, P.fjoint, P.coef
    if tptr.shape[0] <= 1:
        return
    for j in range(n):
        lmax, kmax, toff = P.lmax[j], P.kmax[j], P.toff[j]
        if lmax >= 0:
            FT[toff], FD[toff] = 1.0, 0.0
        if lmax >= 1:
            FT[toff + 1] = (q[j] - P.center[j]) / P.scale[j]
            FD[toff + 1] = 1.0
        u = FT[toff + 1] if lmax >= 1 else 0.0
        for k in range(1, lmax):
            FT[toff + k + 1] = ((2 * k + 1) * u * FT[toff + k] - k * FT[toff + k - 1]) / (k + 1)
            FD[toff + k + 1] = FD[toff + k - 1] + (2 * k + 1) * FT[toff + k]
        for k in range(1, lmax + 1):
            FD[toff + k] = FD[toff + k] / P.scale[j]
        if kmax == 0:
            continue
        cs = toff + lmax + 1
        sj, cj = sincos(q[j])
        FT[cs], FT[cs + kmax] = cj, sj
        for k in range(1, kmax):
            ck, sk = FT[cs + k - 1], FT[cs + kmax + k - 1]
            FT[cs + k] = ck * cj - sk * sj
            FT[cs + kmax + k] = sk * cj + ck * sj
        for k in range(1, kmax + 1):
            FD[cs + k - 1] = -k * FT[cs + kmax + k - 1]
            FD[cs + kmax + k - 1] = k * FT[cs + k - 1]
    for t in range(tptr.shape[0] - 1):
        a, p = tptr[t], tptr[t + 1] - tptr[t]
        if p == 0:
            continue
        if r == 1 and p <= 3:
            w = coef[t, 0]
            s1, v1 = fslot[a], fjoint[a]
            if p == 1:
                V[v1] += w * FD[s1]
                continue
            s2, v2 = fslot[a + 1], fjoint[a + 1]
            f1, f2 = FT[s1], FT[s2]
            if p == 2:
                V[v1] += w * FD[s1] * f2
                V[v2] += w * f1 * FD[s2]
                continue
            s3, v3 = fslot[a + 2], fjoint[a + 2]
            f3 = FT[s3]
            V[v1] += w * FD[s1] * (f2 * f3)
            V[v2] += w * (f1 * FD[s2]) * f3
            V[v3] += w * (f1 * f2) * FD[s3]
            continue
        PRE[0] = 1.0
        for i in range(p):
            PRE[i + 1] = PRE[i] * FT[fslot[a + i]]
        suffix = 1.0
        for i in range(p - 1, -1, -1):
            sl = fslot[a + i]
            g = FD[sl] * PRE[i] * suffix
            suffix *= FT[sl]
            for c in range(r):
                V[c * n + fjoint[a + i]] += coef[t, c] * g
