"""The extended Jacobian's row ``∇h`` (``r = 1``) in compiled code, for lanes or one configuration.

:class:`~repik.inverses.extended.ExtendedJacobianInverse` augments ``J`` with
``∇h``, ``h = n_J·∇φ``. Differentiating ``J n_J = 0`` with ``‖n_J‖ = 1`` gives
``∂_k n_J = −J⁺ (∂_k J) n_J``, so

    ``∂h/∂q_k = (∇²φ n_J)_k − yᵀ (∂_k J) n_J``,  ``y = J⁺ᵀ∇φ = (J Jᵀ)⁻¹ J ∇φ``  (m,).

``(∂_k J) n_J = Σ_j (n_J)_j ∂_k J_j`` follows from the twist columns alone
(``J_j = [v_j; ω_j]``, ``a_j`` the joint axis, ``ω_j = a_j`` for a revolute joint and
``0`` for a prismatic one), as :mod:`repik.manipulators.spatial` differentiates them:
joint ``k`` (revolute) turns the columns after it, and every column sees the tip move
by ``v_k``. Summed over the columns,

    ``(∂_k J) n_J = [a_k × S_v(k) + R(k) × v_k;  a_k × S_w(k)]`` (the ``a_k`` terms for a
    revolute ``k`` only), ``S_v(k) = Σ_{j>k} n_j v_j``, ``S_w(k) = Σ_{j>k} n_j ω_j``,
    ``R(k) = Σ_{j≤k} n_j ω_j``,

so the whole row costs ``O(n)`` after ``y``. ``n_J`` is the last column of a
Householder QR of ``Jᵀ`` (unit, any sign: ``G`` does not depend on it, since ``∇h`` only
scales with it); ``y`` reuses the LDLᵀ factors of ``J Jᵀ`` the pseudoinverse step
made. ``∇φ`` and ``∇²φ`` come from the expression tape (:mod:`._tape`), which
:func:`run_tape` evaluates.

Addressing: every array entry ``k`` is read at ``offset + stride · k`` (the lane kernels:
offset the lane, stride ``LANES``; the scalar kernel: stride 1), so one routine
serves both.
"""

from __future__ import annotations

import numba
import numpy as np

from repik.fast._lanes import Array, Ints, JitOptions
from repik.fast._tape import (
    ABS,
    ACOS,
    ADD,
    ASIN,
    ATAN,
    COS,
    COSH,
    DIV,
    EXP,
    INV,
    LOG,
    MUL,
    NEG,
    POW,
    SIGN,
    SIN,
    SINH,
    SQRT,
    SUB,
    TAN,
    TANH,
)

U = numba.uint64
JIT: JitOptions = {
    "cache": True,
    "fastmath": {"contract"},
    "error_model": "numpy",
    "boundscheck": False,
}


def scratch(n: int, m: int) -> int:
    """Slots of scratch :func:`stationarity_gradient` uses."""
    return n * m + n + 3 * m + 6


@numba.njit(**JIT)
def run_tape(
    code: Ints, co: int, K: int, consts: Array, cc: int, C: int, R: Array, o: int, s: int,
    count: int, n: int,
) -> None:  # fmt: skip
    """Registers ``n …`` of ``R`` (``q`` already in ``0 … n−1``) for ``count`` lanes: the
    constants ``consts[cc …]``, then the ``K`` instructions ``code[co …]`` (:mod:`._tape`)."""
    for c in range(C):
        d, v = o + s * (n + c), consts[U(cc + c)]
        for lane in range(count):
            R[U(d + lane)] = v
    base = n + C
    for i in range(K):
        op, a, b = code[U(co + 3 * i)], code[U(co + 3 * i + 1)], code[U(co + 3 * i + 2)]
        d, x, y = o + s * (base + i), o + s * a, o + s * b
        if op == ADD:
            for lane in range(count):
                R[U(d + lane)] = R[U(x + lane)] + R[U(y + lane)]
        elif op == MUL:
            for lane in range(count):
                R[U(d + lane)] = R[U(x + lane)] * R[U(y + lane)]
        elif op == SUB:
            for lane in range(count):
                R[U(d + lane)] = R[U(x + lane)] - R[U(y + lane)]
        elif op == DIV:
            for lane in range(count):
                R[U(d + lane)] = R[U(x + lane)] / R[U(y + lane)]
        elif op == POW:
            for lane in range(count):
                R[U(d + lane)] = R[U(x + lane)] ** R[U(y + lane)]
        elif op == NEG:
            for lane in range(count):
                R[U(d + lane)] = -R[U(x + lane)]
        elif op == INV:
            for lane in range(count):
                R[U(d + lane)] = 1.0 / R[U(x + lane)]
        else:
            for lane in range(count):
                R[U(d + lane)] = _unary(op, R[U(x + lane)])


@numba.njit(cache=True, error_model="numpy")
def _unary(op: int, x: float) -> float:
    if op == SQRT:
        return float(np.sqrt(x))
    if op == SIN:
        return float(np.sin(x))
    if op == COS:
        return float(np.cos(x))
    if op == TAN:
        return float(np.tan(x))
    if op == ASIN:
        return float(np.arcsin(x))
    if op == ACOS:
        return float(np.arccos(x))
    if op == ATAN:
        return float(np.arctan(x))
    if op == SINH:
        return float(np.sinh(x))
    if op == COSH:
        return float(np.cosh(x))
    if op == TANH:
        return float(np.tanh(x))
    if op == EXP:
        return float(np.exp(x))
    if op == LOG:
        return float(np.log(x))
    if op == ABS:
        return abs(x)
    if op == SIGN:
        return float(np.sign(x))
    return np.nan


@numba.njit(**JIT)
def stationarity_gradient(
    JF: Array, jo: int, LI: Array, lo: int, D: Array, do: int, R: Array, ro: int, s: int,
    rows: Ints, rw: int, prismatic: Ints, pw: int, tout: Ints, tw: int, n: int, m: int,
    W: Array, wo: int, V: Array, vo: int,
) -> None:  # fmt: skip
    """``V[vo + s k] = ∂h/∂q_k`` (module docstring) from ``J`` (``JF[jo + s (6j + i)]``),
    the LDLᵀ factors of ``J Jᵀ`` (``U⁻¹`` at ``LI[lo + s (i m + k)]``, ``1/d`` at
    ``D[do + s k]``) and the tape's registers ``R[ro + s ·]`` (``∇φ`` and row-major ``∇²φ``
    at ``tout[tw …]``); scratch: :func:`scratch` consecutive slots ``W[wo …]`` (stride 1
    even for the lanes: the Householder sweeps stay in one cache-resident block)."""
    oM = 0  # Jᵀ, column-major (n × m), then the Householder vectors
    oB = oM + n * m  # m: 2/‖v_c‖²
    oZ = oB + m  # n: n_J
    oX = oZ + n  # m: J ∇φ, then m: the half-solve
    oY6 = oX + 2 * m  # 6: y in the twist rows
    for c in range(m):
        rc = rows[U(rw + c)]
        for i in range(n):
            W[U(wo + (oM + c * n + i))] = JF[U(jo + s * (6 * i + rc))]
    for c in range(m):  # Householder QR of Jᵀ
        col = oM + c * n
        nrm = 0.0
        for i in range(c, n):
            x = W[U(wo + (col + i))]
            nrm += x * x
        x0 = W[U(wo + (col + c))]
        alpha = -np.sqrt(nrm) if x0 >= 0.0 else np.sqrt(nrm)
        W[U(wo + (col + c))] = x0 - alpha
        vv = 0.0
        for i in range(c, n):
            x = W[U(wo + (col + i))]
            vv += x * x
        beta = 2.0 / vv if vv > 0.0 else 0.0
        W[U(wo + (oB + c))] = beta
        for d in range(c + 1, m):
            other = oM + d * n
            t = 0.0
            for i in range(c, n):
                t += W[U(wo + (col + i))] * W[U(wo + (other + i))]
            t *= beta
            for i in range(c, n):
                W[U(wo + (other + i))] -= t * W[U(wo + (col + i))]
    for i in range(n):  # n_J = Q e_n = H_0 … H_{m−1} e_n
        W[U(wo + (oZ + i))] = 1.0 if i == n - 1 else 0.0
    for c in range(m - 1, -1, -1):
        col = oM + c * n
        t = 0.0
        for i in range(c, n):
            t += W[U(wo + (col + i))] * W[U(wo + (oZ + i))]
        t *= W[U(wo + (oB + c))]
        for i in range(c, n):
            W[U(wo + (oZ + i))] -= t * W[U(wo + (col + i))]
    nrm = 0.0
    for i in range(n):
        x = W[U(wo + (oZ + i))]
        nrm += x * x
    inv = 1.0 / np.sqrt(nrm)
    for i in range(n):
        W[U(wo + (oZ + i))] *= inv
    for i in range(m):  # y = (J Jᵀ)⁻¹ J ∇φ
        rc = rows[U(rw + i)]
        acc = 0.0
        for j in range(n):
            acc += JF[U(jo + s * (6 * j + rc))] * R[U(ro + s * tout[U(tw + j)])]
        W[U(wo + (oX + i))] = acc
    for i in range(m):
        acc = 0.0
        for k in range(i + 1):
            acc += LI[U(lo + s * (i * m + k))] * W[U(wo + (oX + k))]
        W[U(wo + (oX + m + i))] = acc * D[U(do + s * i)]
    for e in range(6):
        W[U(wo + (oY6 + e))] = 0.0
    for k in range(m):
        acc = 0.0
        for i in range(k, m):
            acc += LI[U(lo + s * (i * m + k))] * W[U(wo + (oX + m + i))]
        W[U(wo + (oY6 + rows[U(rw + k)]))] = acc
    y0, y1, y2 = W[U(wo + oY6)], W[U(wo + (oY6 + 1))], W[U(wo + (oY6 + 2))]
    y3, y4, y5 = W[U(wo + (oY6 + 3))], W[U(wo + (oY6 + 4))], W[U(wo + (oY6 + 5))]
    for k in range(n):  # ∇²φ n_J
        acc = 0.0
        for a in range(n):
            acc += W[U(wo + (oZ + a))] * R[U(ro + s * tout[U(tw + n + a * n + k)])]
        V[U(vo + s * k)] = acc
    sv0 = sv1 = sv2 = sw0 = sw1 = sw2 = 0.0  # S_v(k), S_w(k): columns after k
    for k in range(n - 1, -1, -1):
        c6 = jo + s * 6 * k
        if prismatic[U(pw + k)] == 0:
            a0, a1, a2 = JF[U(c6 + s * 3)], JF[U(c6 + s * 4)], JF[U(c6 + s * 5)]
            t = y0 * (a1 * sv2 - a2 * sv1) + y1 * (a2 * sv0 - a0 * sv2)
            t += y2 * (a0 * sv1 - a1 * sv0)
            t += y3 * (a1 * sw2 - a2 * sw1) + y4 * (a2 * sw0 - a0 * sw2)
            t += y5 * (a0 * sw1 - a1 * sw0)
            V[U(vo + s * k)] -= t
        nk = W[U(wo + (oZ + k))]
        sv0 += nk * JF[U(c6)]
        sv1 += nk * JF[U(c6 + s)]
        sv2 += nk * JF[U(c6 + s * 2)]
        sw0 += nk * JF[U(c6 + s * 3)]
        sw1 += nk * JF[U(c6 + s * 4)]
        sw2 += nk * JF[U(c6 + s * 5)]
    r0 = r1 = r2 = 0.0  # R(k): ω columns up to and including k
    for k in range(n):
        c6 = jo + s * 6 * k
        nk = W[U(wo + (oZ + k))]
        r0 += nk * JF[U(c6 + s * 3)]
        r1 += nk * JF[U(c6 + s * 4)]
        r2 += nk * JF[U(c6 + s * 5)]
        v0, v1, v2 = JF[U(c6)], JF[U(c6 + s)], JF[U(c6 + s * 2)]
        t = y0 * (r1 * v2 - r2 * v1) + y1 * (r2 * v0 - r0 * v2) + y2 * (r0 * v1 - r1 * v0)
        V[U(vo + s * k)] -= t
