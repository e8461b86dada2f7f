"""``q̇ = G(q) ẋ`` for one configuration in scalar code: the control-rate fast path.

The same arithmetic as the lane kernels (:mod:`._kinematics`, :mod:`._linalg`,
:mod:`._terms`) on a single configuration, without the ``LANES``-wide chunk: forward
kinematics and Jacobian, LDLᵀ of ``A = J B`` with ``U⁻¹``, and for gradients the
projected correction ``q̇ = q₀ + P V̂ c``, ``(V̂ᵀ P V̂) c = −V̂ᵀ q₀`` (``V`` from the
gradient field, or the extended Jacobian's row of :mod:`._extended`); damped least squares
adds ``λ²`` to the diagonal of ``A``, and the posture task solves with
``ẋ − k J (q_rest − q)`` and adds ``k (q_rest − q)``. It decides only the
clearly regular configurations (the cheap bounds of :mod:`._engine` pass and ``q̇`` is
finite) and returns 1 for any other, which the caller sends through the chunk kernel
(exact margins and solves), or 2 when ``q`` or ``ẋ`` has the wrong length.

This kernel makes no array views at all (each costs a reference count): it reads the
packed arrays ``F, I`` (:mod:`._pack`) at their section offsets and keeps its scratch at
fixed offsets of one workspace of :func:`size` floats. Every index is cast to unsigned
(``U``) where it is used: numba wraps a signed index that may be negative (a compare and
a select per access, and a stall in the address chain), and these offsets come out of
``I``, so LLVM cannot prove them non-negative.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numba
import numpy as np

from repik.fast._engine import CANDIDATE, EPS, SLACK
from repik.fast._extended import run_tape, stationarity_gradient
from repik.fast._lanes import Array, Ints, JitOptions
from repik.fast._sincos import sincos

U = numba.uint64
JIT: JitOptions = {
    "cache": True,
    "fastmath": {"contract"},
    "error_model": "numpy",
    "boundscheck": False,
}

# sections of :func:`repik.fast._pack.pack`: INT_SECTIONS and FLOAT_SECTIONS, in order
PRISMATIC, ROWS, LMAX, KMAX, TOFF, MPTR, MSLOT, OPTR, OIDX, TAPE, TOUT = range(11)
GEO, WINV, SCALARS, V0, COEF, CENTER, SCALE, LINVT, REST, TCONST = range(10)


@numba.njit(cache=True, inline="always")
def _ints(I: Ints, k: int) -> int:
    """First index of int section ``k`` in ``I``."""
    start: int = I[U(8 + 2 * k)]
    return start


@numba.njit(cache=True, inline="always")
def _floats(I: Ints, k: int) -> int:
    """First index of float section ``k`` in ``F``."""
    start: int = I[U(32 + 2 * k)]
    return start


@numba.njit(cache=True)
def size(F: Array, I: Ints) -> int:
    n, m, r, nft = I[0], I[1], I[2], I[4]
    fixed = 7 * n + 2 * m * m + 3 * m + 2 * r * n + 2 * r * r + 2 * r
    total: int = fixed + nft + 3 * (m + r) + m  # the last m: the posture's ẋ − k J e
    return total


VECTOR = numba.types.Array(numba.types.float64, 1, "A", readonly=True)  # any 1-D float64
WORK = numba.types.Array(numba.types.float64, 1, "C")
# the one signature :func:`velocity` has: ``q`` and ``x`` any aligned 1-D float64 arrays
# (strided, read-only or not), the others the C-contiguous arrays ``CompiledInverse`` owns
SIGNATURE = numba.types.int64(
    VECTOR, VECTOR, WORK, WORK, numba.types.Array(numba.types.int64, 1, "C"), WORK
)


@functools.cache
def velocity() -> Callable[[Array, Array, Array, Array, Ints, Array], int]:
    """:func:`_velocity` compiled for :data:`SIGNATURE` alone (on first use; the disk cache
    keeps it): numba's dispatch raises ``TypeError`` for arguments of any other type
    instead of compiling a variant."""
    return numba.njit(SIGNATURE, **JIT)(_velocity)


def _velocity(q: Array, x: Array, out: Array, F: Array, I: Ints, buf: Array) -> int:
    """``out = G(q) x``; returns 0 (regular, ``out`` set), 1 (not decided here) or 2
    (``q`` or ``x`` has the wrong length: nothing done)."""
    n, m, mode = I[0], I[1], I[3]
    if q.shape[0] != n or x.shape[0] != m:
        return 2
    rows, prismatic, geo = _ints(I, ROWS), _ints(I, PRISMATIC), _floats(I, GEO)
    oJ = 0  # JF[6j + i]: axis/origin of joint j, then its twist column
    oS = oJ + 6 * n  # n: W⁻¹ q₀
    oA = oS + n  # m × m: A, then U (strictly lower) and d (diagonal)
    oL = oA + m * m  # m × m: U⁻¹
    oD = oL + m * m  # m: 1 / d
    ow = oD + m  # m
    oz = ow + m  # m: A⁻¹ x
    # forward kinematics: T (3×4) in scalars, axis/origin of joint j into JF[6j…] for now
    t00, t01, t02, t03, t10, t11, t12, t13, t20, t21, t22, t23 = (
        1.0,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
    )
    for j in range(n + 1):
        g = geo + 12 * j
        f0 = t00 * F[U(g)] + t01 * F[U(g + 4)] + t02 * F[U(g + 8)]
        f1 = t00 * F[U(g + 1)] + t01 * F[U(g + 5)] + t02 * F[U(g + 9)]
        f2 = t00 * F[U(g + 2)] + t01 * F[U(g + 6)] + t02 * F[U(g + 10)]
        f3 = t00 * F[U(g + 3)] + t01 * F[U(g + 7)] + t02 * F[U(g + 11)] + t03
        f4 = t10 * F[U(g)] + t11 * F[U(g + 4)] + t12 * F[U(g + 8)]
        f5 = t10 * F[U(g + 1)] + t11 * F[U(g + 5)] + t12 * F[U(g + 9)]
        f6 = t10 * F[U(g + 2)] + t11 * F[U(g + 6)] + t12 * F[U(g + 10)]
        f7 = t10 * F[U(g + 3)] + t11 * F[U(g + 7)] + t12 * F[U(g + 11)] + t13
        f8 = t20 * F[U(g)] + t21 * F[U(g + 4)] + t22 * F[U(g + 8)]
        f9 = t20 * F[U(g + 1)] + t21 * F[U(g + 5)] + t22 * F[U(g + 9)]
        f10 = t20 * F[U(g + 2)] + t21 * F[U(g + 6)] + t22 * F[U(g + 10)]
        f11 = t20 * F[U(g + 3)] + t21 * F[U(g + 7)] + t22 * F[U(g + 11)] + t23
        if j == n:
            t03, t13, t23 = f3, f7, f11
            break
        c6 = oJ + 6 * j
        buf[U(c6)], buf[U(c6 + 1)], buf[U(c6 + 2)] = f2, f6, f10
        buf[U(c6 + 3)], buf[U(c6 + 4)], buf[U(c6 + 5)] = f3, f7, f11
        t02, t03, t12, t13, t22, t23 = f2, f3, f6, f7, f10, f11
        if I[U(prismatic + j)] == 1:
            qj = q[U(j)]
            t00, t01, t10, t11, t20, t21 = f0, f1, f4, f5, f8, f9
            t03, t13, t23 = f3 + qj * f2, f7 + qj * f6, f11 + qj * f10
        else:
            s, c = sincos(q[U(j)])
            t00, t01 = c * f0 + s * f1, c * f1 - s * f0
            t10, t11 = c * f4 + s * f5, c * f5 - s * f4
            t20, t21 = c * f8 + s * f9, c * f9 - s * f8
    for j in range(n):  # the geometric Jacobian, six twist rows per joint
        c6 = oJ + 6 * j
        ax, ay, az = buf[U(c6)], buf[U(c6 + 1)], buf[U(c6 + 2)]
        if I[U(prismatic + j)] == 1:
            buf[U(c6 + 3)], buf[U(c6 + 4)], buf[U(c6 + 5)] = 0.0, 0.0, 0.0
            continue
        dx, dy, dz = t03 - buf[U(c6 + 3)], t13 - buf[U(c6 + 4)], t23 - buf[U(c6 + 5)]
        buf[U(c6)], buf[U(c6 + 1)], buf[U(c6 + 2)] = (
            ay * dz - az * dy,
            az * dx - ax * dz,
            ax * dy - ay * dx,
        )
        buf[U(c6 + 3)], buf[U(c6 + 4)], buf[U(c6 + 5)] = ax, ay, az
    weighted = mode == 1
    winv = _floats(I, WINV)
    damping2 = F[U(_floats(I, SCALARS) + 2)]  # λ² of damped least squares, else 0
    frob = 0.0
    for i in range(m):
        ri = oJ + I[U(rows + i)]
        for k in range(i + 1):
            rk = oJ + I[U(rows + k)]
            acc = 0.0
            for j in range(n):
                if weighted:
                    b = 0.0
                    for p in range(n):
                        b += F[U(winv + j * n + p)] * buf[U(rk + 6 * p)]
                else:
                    b = buf[U(rk + 6 * j)]
                acc += buf[U(ri + 6 * j)] * b
            buf[U(oA + i * m + k)] = acc + damping2 if k == i else acc
        for j in range(n):
            v = buf[U(ri + 6 * j)]
            frob += v * v
    linv2 = _ldlt(buf, oA, oD, oL, m)
    tol = F[U(_floats(I, SCALARS))]
    floor = max(CANDIDATE, tol * tol)  # as in :func:`._engine.evaluate`
    kin2 = F[U(_floats(I, SCALARS) + 1)] / ((frob + m * damping2) * linv2)  # tr A = ‖J_λ‖²
    if not kin2 >= floor:
        return 1
    gain = F[U(_floats(I, SCALARS) + 3)]  # k of the posture task, else 0
    if gain > 0.0:
        ox = size(F, I) - m  # ẋ − k J (q_rest − q)
        _shifted_task(q, x, F, I, buf, ox, gain)
        _solve(buf, oL, oD, m, buf, ox, buf, ow, oz)
    else:
        _solve(buf, oL, oD, m, x, 0, buf, ow, oz)  # z = A⁻¹ x
    for j in range(n):  # q₀ = B z
        acc = 0.0
        for i in range(m):
            acc += buf[U(oJ + 6 * j + I[U(rows + i)])] * buf[U(oz + i)]
        out[U(j)] = acc
    if weighted:
        for j in range(n):
            w_ = 0.0
            for p in range(n):
                w_ += F[U(winv + j * n + p)] * out[U(p)]
            buf[U(oS + j)] = w_
        for j in range(n):
            out[U(j)] = buf[U(oS + j)]
    if mode >= 2 and not _augment(q, F, I, buf, oD + 3 * m, oL, out, kin2, floor):
        return 1
    if gain > 0.0:  # + k (q_rest − q)
        rest = _floats(I, REST)
        for j in range(n):
            out[U(j)] += gain * (F[U(rest + j)] - q[U(j)])
    for j in range(n):
        if not np.isfinite(out[U(j)]):
            return 1
    return 0


@numba.njit(**JIT)
def _shifted_task(q: Array, x: Array, F: Array, I: Ints, buf: Array, ox: int, gain: float) -> None:
    """``buf[ox …] = x − k J (q_rest − q)`` (``J`` at ``buf[6j + row]``, :func:`_velocity`)."""
    n, m = I[0], I[1]
    rows, rest = _ints(I, ROWS), _floats(I, REST)
    for i in range(m):
        acc = 0.0
        ri = I[U(rows + i)]
        for j in range(n):
            acc += buf[U(6 * j + ri)] * (F[U(rest + j)] - q[U(j)])
        buf[U(ox + i)] = x[U(i)] - gain * acc


@numba.njit(**JIT)
def _ldlt(buf: Array, oA: int, oD: int, oL: int, m: int) -> float:
    """As :func:`._linalg._ldlt` for one configuration, in place at ``buf[oA …]``
    (``1/d`` at ``oD``, ``U⁻¹`` at ``oL``); returns ``‖L⁻¹‖_F²``."""
    for k in range(m):
        akk = buf[U(oA + k * m + k)]
        for p in range(k):
            u = buf[U(oA + k * m + p)]
            akk -= (u * buf[U(oA + p * m + p)]) * u
        buf[U(oA + k * m + k)] = akk
        dk = 1.0 / akk if akk > 0.0 else np.nan
        buf[U(oD + k)] = dk
        for i in range(k + 1, m):
            aik = buf[U(oA + i * m + k)]
            for p in range(k):
                aik -= (buf[U(oA + i * m + p)] * buf[U(oA + p * m + p)]) * buf[U(oA + k * m + p)]
            buf[U(oA + i * m + k)] = aik * dk
    total = 0.0
    for k in range(m):
        buf[U(oL + k * m + k)] = 1.0
        total += buf[U(oD + k)]
        for i in range(k + 1, m):
            acc = 0.0
            for p in range(k, i):
                acc -= buf[U(oA + i * m + p)] * buf[U(oL + p * m + k)]
            buf[U(oL + i * m + k)] = acc
            total += buf[U(oD + i)] * (acc * acc)
    return total


@numba.njit(**JIT)
def _solve(
    buf: Array, oL: int, oD: int, m: int, src: Array, so: int, dst: Array, ow: int, oz: int
) -> None:
    """``dst[oz …] = U⁻ᵀ diag(D) U⁻¹ src[so …]`` (``U⁻¹`` at ``buf[oL …]``, ``D`` at
    ``buf[oD …]``, ``m`` scratch at ``ow``)."""
    for i in range(m):
        acc = 0.0
        for k in range(i + 1):
            acc += buf[U(oL + i * m + k)] * src[U(so + k)]
        buf[U(ow + i)] = acc * buf[U(oD + i)]
    for k in range(m):
        acc = 0.0
        for i in range(k, m):
            acc += buf[U(oL + i * m + k)] * buf[U(ow + i)]
        dst[U(oz + k)] = acc


@numba.njit(**JIT)
def _augment(
    q: Array, F: Array, I: Ints, buf: Array, o: int, oL: int, out: Array, kin2: float, floor: float
) -> bool:
    """``out += P V̂ c`` (see the module docstring); ``False`` when not clearly regular.

    Scratch from ``buf[o …]``; ``L⁻¹`` of ``J B`` at ``buf[oL …]``."""
    n, m, r, nft = I[0], I[1], I[2], I[4]
    rows = _ints(I, ROWS)
    oV = o  # r n, column-major
    oP = oV + r * n  # r n: P V̂
    oG = oP + r * n  # r r: Γ, then its factor
    oLG = oG + r * r  # r r: L_Γ⁻¹
    oDG = oLG + r * r  # r
    os_ = oDG + r  # r
    oFT = os_ + r  # nft: the value tables and monomials
    oX = oFT + nft
    k = m + r  # x, y, W: m slots each, or r for the solve with Γ
    ox, oy, oW = oX, oX + k, oX + 2 * k
    if I[3] == 3:  # the extended Jacobian's row (:mod:`._extended`)
        _extended_field(q, F, I, buf, oV, oFT, oL)
    else:
        _field(q, F, I, buf, oV, oFT)
    for c in range(r):
        v, p = oV + c * n, oP + c * n
        nrm = 0.0
        for j in range(n):
            nrm += buf[U(v + j)] * buf[U(v + j)]
        nrm = np.sqrt(nrm)
        inv = 1.0 / nrm if nrm > 0.0 else np.nan
        for j in range(n):
            buf[U(v + j)] *= inv
        for i in range(m):
            acc = 0.0
            ri = I[U(rows + i)]
            for j in range(n):
                acc += buf[U(6 * j + ri)] * buf[U(v + j)]
            buf[U(ox + i)] = acc
        _solve(buf, oL, oL + m * m, m, buf, ox, buf, oW, oy)  # 1/d of A after U⁻¹
        for j in range(n):
            acc = 0.0
            for i in range(m):
                acc += buf[U(6 * j + I[U(rows + i)])] * buf[U(oy + i)]
            buf[U(p + j)] = buf[U(v + j)] - acc
    for c in range(r):
        for d in range(c + 1):
            acc = 0.0
            for j in range(n):
                acc += buf[U(oV + c * n + j)] * buf[U(oP + d * n + j)]
            buf[U(oG + c * r + d)] = acc
    alg2 = 1.0 / _ldlt(buf, oG, oDG, oLG, r)
    if not alg2 >= floor + SLACK * EPS / kin2:
        return False
    for c in range(r):
        acc = 0.0
        for j in range(n):
            acc -= buf[U(oV + c * n + j)] * out[U(j)]
        buf[U(os_ + c)] = acc
    _solve(buf, oLG, oDG, r, buf, os_, buf, ox, oy)  # c at oy
    for j in range(n):
        for c in range(r):
            out[U(j)] += buf[U(oP + c * n + j)] * buf[U(oy + c)]
    return True


@numba.njit(**JIT)
def _extended_field(q: Array, F: Array, I: Ints, buf: Array, oV: int, oFT: int, oL: int) -> None:
    """``∇h`` of the extended Jacobian at one configuration into ``buf[oV …]``: the tape's
    registers and scratch at ``buf[oFT …]``, ``U⁻¹`` of ``J Jᵀ`` at ``buf[oL …]``, ``1/d``
    after it."""
    n, m, nreg = I[0], I[1], I[7]
    for j in range(n):
        buf[U(oFT + j)] = q[U(j)]
    tape, tconst = _ints(I, TAPE), _floats(I, TCONST)
    K, C = (I[U(9 + 2 * TAPE)] - tape) // 3, I[U(33 + 2 * TCONST)] - tconst
    run_tape(I, tape, K, F, tconst, C, buf, oFT, 1, 1, n)
    rows, prismatic, tout = _ints(I, ROWS), _ints(I, PRISMATIC), _ints(I, TOUT)
    stationarity_gradient(
        buf, 0, buf, oL, buf, oL + m * m, buf, oFT, 1, I, rows, I, prismatic, I, tout, n, m,
        buf, oFT + nreg, buf, oV,
    )  # fmt: skip


@numba.njit(**JIT)
def _field(q: Array, F: Array, I: Ints, buf: Array, oV: int, oFT: int) -> None:
    """``V = V₀ + Σ_t ∇h_t(q) C_t`` at one configuration into ``buf[oV …]`` (:mod:`._terms`);
    value tables and monomials at ``buf[oFT …]``."""
    n, r, ntab, nent = I[0], I[2], I[5], I[6]
    v0 = _floats(I, V0)
    for c in range(r):
        for j in range(n):
            buf[U(oV + c * n + j)] = F[U(v0 + j * r + c)]
    if nent == 0:
        return
    lmaxs, kmaxs, toffs = _ints(I, LMAX), _ints(I, KMAX), _ints(I, TOFF)
    center, scale = _floats(I, CENTER), _floats(I, SCALE)
    for j in range(n):
        lmax, kmax, ft = I[U(lmaxs + j)], I[U(kmaxs + j)], oFT + I[U(toffs + j)]
        if lmax >= 0:
            buf[U(ft)] = 1.0
        if lmax >= 1:
            buf[U(ft + 1)] = (q[U(j)] - F[U(center + j)]) * (1.0 / F[U(scale + j)])
        for k in range(1, lmax):
            a, b = (2 * k + 1) / (k + 1), k / (k + 1)
            buf[U(ft + k + 1)] = a * buf[U(ft + 1)] * buf[U(ft + k)] - b * buf[U(ft + k - 1)]
        if kmax == 0:
            continue
        cs = ft + lmax + 1  # cos k q at cs + k − 1, sin k q at cs + kmax + k − 1
        sj, cj = sincos(q[U(j)])
        buf[U(cs)], buf[U(cs + kmax)] = cj, sj
        for k in range(1, kmax):
            ck, sk = buf[U(cs + k - 1)], buf[U(cs + kmax + k - 1)]
            buf[U(cs + k)] = ck * cj - sk * sj
            buf[U(cs + kmax + k)] = sk * cj + ck * sj
    mptr, mslot = _ints(I, MPTR), _ints(I, MSLOT)
    for k in range(I[4] - ntab):  # the monomials: nft − ntab of them
        a, b = I[U(mptr + k)], I[U(mptr + k + 1)]
        value = buf[U(oFT + I[U(mslot + a)])]
        for f in range(a + 1, b):
            value *= buf[U(oFT + I[U(mslot + f)])]
        buf[U(oFT + ntab + k)] = value
    optr, oidx, coef = _ints(I, OPTR), _ints(I, OIDX), _floats(I, COEF)
    for o in range(r * n):  # four partial sums, as the lane kernel: independent FMA chains
        e, end = I[U(optr + o)], I[U(optr + o + 1)]
        acc = buf[U(oV + o)]
        while e + 4 <= end:
            a0 = F[U(coef + e)] * buf[U(oFT + I[U(oidx + e)])]
            a1 = F[U(coef + e + 1)] * buf[U(oFT + I[U(oidx + e + 1)])]
            a2 = F[U(coef + e + 2)] * buf[U(oFT + I[U(oidx + e + 2)])]
            a3 = F[U(coef + e + 3)] * buf[U(oFT + I[U(oidx + e + 3)])]
            acc += (a0 + a1) + (a2 + a3)
            e += 4
        while e < end:
            acc += F[U(coef + e)] * buf[U(oFT + I[U(oidx + e)])]
            e += 1
        buf[U(oV + o)] = acc
