"""Forward kinematics and the geometric Jacobian of any serial chain, batch-innermost.

One generic kernel for every chain (:mod:`repik.fast.model` gives its arrays). The
configurations of ``LANES`` starts are held structure-of-arrays, the lane (start)
index innermost, so every loop over lanes is a SIMD loop. Each joint ``j`` is
z-aligned (``M_j(q) = Rz(q)`` or ``Tz(q)``, its fixed origin ``O_j`` a 3×4 transform):

- ``F_j = T_{j−1} O_j`` (``T_{−1} = I``; the base is folded into ``O_0``),
  world axis ``a_j`` = third column of ``F_j``, joint origin ``o_j`` = its translation;
- ``T_j = F_j Rz(q_j)`` (revolute: columns 0, 1 turned by ``cos q_j, sin q_j``) or
  ``T_j = F_j Tz(q_j)`` (prismatic: ``p += q_j a_j``);
- tip position ``p`` of ``T_{n−1} O_n``; Jacobian column ``j``: ``[a_j × (p − o_j); a_j]`` (R) or
  ``[a_j; 0]`` (P), the world-aligned twist of :mod:`repik.manipulators.spatial`.

Scratch layout. Every per-lane quantity lives in a flat float64 array at
``slot * LANES + lane`` (``LANES`` a compile-time constant), so that within one lane
loop all slots of an array differ by constants: LLVM then proves the accesses
independent with a handful of runtime checks and vectorises the loop.
"""

from __future__ import annotations

import numba

from repik.fast._lanes import FASTMATH, Array, Ints, L, at
from repik.fast._sincos import sincos

SHIFT_MAX = 0.0625  # |δ| up to which shifted_angles uses its series (2⁻⁴ rad)
SIN3, SIN5, SIN7, SIN9 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
COS2, COS4, COS6, COS8 = -0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0
# a 3×4 row-major transform as twelve scalars
Twelve = tuple[float, float, float, float, float, float, float, float, float, float, float, float]


@numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def forward(geo: Array, prismatic: Ints, Y: Array, SC: Array, AO: Array, T: Array) -> None:
    """Tip position in ``T (12 L)``, axes and origins ``AO (6n L)`` of configurations ``Y (n L)``.

    ``geo (n+1, 12)``: the z-aligned origins ``O_0 … O_{n−1}`` and the tip ``O_n`` as 3×4
    row-major transforms; ``prismatic (n,)``: 1 for a prismatic joint. Slots: ``Y[j]``
    is ``q_j``; ``SC[2j]``, ``SC[2j+1]`` hold ``sin q_j``, ``cos q_j`` (:func:`angles`);
    ``AO[6j+i]`` and ``AO[6j+3+i]`` receive the world axis ``a_j`` and origin ``o_j``;
    ``T`` the running 3×4 transform (row-major), whose translation ``T[3], T[7], T[11]``
    is at the end the tip position ``p`` (the tip's rotation is not formed: nothing reads
    it).

    One lane loop per joint (:func:`_joint`), its body straight-line (compose, turn), ``T``
    held at constant offsets of one array: LLVM vectorises it over the lanes.
    """
    n = prismatic.shape[0]
    for e in range(12):
        for lane in range(L):
            T[at(e) + lane] = 1.0 if e % 5 == 0 else 0.0  # entries 0, 5, 10: the identity
    for j in range(n + 1):
        g = _row12(geo, j)
        if j == n:  # the tip: only its position is read (by the Jacobian)
            for lane in range(L):
                _store_position(T, lane, T, g)
            continue
        y = Y[at(j) : at(j + 1)]
        sc = SC[at(2 * j) : at(2 * j + 2)]
        ao = AO[at(6 * j) : at(6 * j + 6)]
        # an origin rotated about x alone (every DH chain, most URDF arms) composes in 21
        # flops instead of 36, with the same result: the skipped products are exact zeros
        rx = (g[0] == 1.0) & (g[1] == 0.0) & (g[2] == 0.0) & (g[4] == 0.0) & (g[8] == 0.0)
        if prismatic[j] == 1:
            if rx:
                _joint(T, g, y, sc, ao, True, True)
            else:
                _joint(T, g, y, sc, ao, False, True)
        elif rx:
            _joint(T, g, y, sc, ao, True, False)
        else:
            _joint(T, g, y, sc, ao, False, False)


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _joint(T: Array, g: Twelve, y: Array, sc: Array, ao: Array, rx: bool, prismatic: bool) -> None:
    """One joint over the lanes: ``F = T O_j``, ``a_j, o_j``, ``T = F M_j(q)``.
    ``rx`` and ``prismatic`` are constants where it is inlined: the lane loop is
    branch-free."""
    for lane in range(L):
        f = _compose_rx(T, g, lane) if rx else _compose(T, g, lane)
        _store_joint(ao, lane, f)
        s, c = sc[lane], sc[L + lane]
        _store(T, lane, _slide(f, y[lane]) if prismatic else _turn(f, s, c))


@numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def angles(Y: Array, SC: Array, n: int) -> None:
    """``SC[2j], SC[2j+1] = sin q_j, cos q_j`` for the ``n`` slots of ``Y`` (prismatic joints
    too: the gradient field's tables read them)."""
    for j in range(n):
        y, s, c = at(j), at(2 * j), at(2 * j + 1)
        for lane in range(L):
            SC[s + lane], SC[c + lane] = sincos(Y[y + lane])


@numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def shifted_angles(Y: Array, q: Array, SCq: Array, SC: Array, n: int) -> None:
    """:func:`angles` of ``Y`` near ``q`` whose angles ``SCq`` are known (the stages of a
    Runge–Kutta step): ``sin(q + δ) = sin q + (sin q (cos δ − 1) + cos q sin δ)`` and the
    like for ``cos``, with ``δ = Y − q`` (exact for ``Y`` near ``q``) and Taylor series of
    ``sin δ``, ``cos δ − 1`` (truncation below 10⁻¹⁸ for ``|δ| ≤`` :data:`SHIFT_MAX`):
    less than half the work of :func:`._sincos.sincos`, about as accurate (1–2 ulp). A
    lane whose ``|δ|`` is larger gets :func:`._sincos.sincos` (computed only when some
    lane needs it), so each lane's result depends on its own values only."""
    far = 0  # an integer count: LLVM vectorises integer reductions, not in-order float ones
    for j in range(n):
        y, s, c = at(j), at(2 * j), at(2 * j + 1)
        for lane in range(L):
            d = Y[y + lane] - q[y + lane]
            z = d * d
            sin_d = d + d * z * (SIN3 + z * (SIN5 + z * (SIN7 + z * SIN9)))
            cos_m1 = z * (COS2 + z * (COS4 + z * (COS6 + z * COS8)))
            sq, cq = SCq[s + lane], SCq[c + lane]
            SC[s + lane] = sq + (sq * cos_m1 + cq * sin_d)
            SC[c + lane] = cq + (cq * cos_m1 - sq * sin_d)
            far += 1 if abs(d) > SHIFT_MAX else 0
    if far == 0:
        return
    for j in range(n):
        y, s, c = at(j), at(2 * j), at(2 * j + 1)
        for lane in range(L):
            if abs(Y[y + lane] - q[y + lane]) > SHIFT_MAX:
                SC[s + lane], SC[c + lane] = sincos(Y[y + lane])


@numba.njit(cache=True, fastmath=FASTMATH)
def jacobian(prismatic: Ints, AO: Array, T: Array, JF: Array) -> None:
    """All six twist rows from :func:`forward`: ``JF[6j + i]`` is ``J_ij``, ``i`` in ``[v; ω]``."""
    n = prismatic.shape[0]
    for j in range(n):
        a = c = at(6 * j)
        if prismatic[j] == 1:
            for lane in range(L):
                for i in range(3):
                    JF[c + at(i) + lane] = AO[a + at(i) + lane]
                    JF[c + at(3 + i) + lane] = 0.0
            continue
        for lane in range(L):
            ax, ay, az = AO[a + lane], AO[a + L + lane], AO[a + at(2) + lane]
            dx = T[at(3) + lane] - AO[a + at(3) + lane]
            dy = T[at(7) + lane] - AO[a + at(4) + lane]
            dz = T[at(11) + lane] - AO[a + at(5) + lane]
            JF[c + lane] = ay * dz - az * dy
            JF[c + L + lane] = az * dx - ax * dz
            JF[c + at(2) + lane] = ax * dy - ay * dx
            JF[c + at(3) + lane] = ax
            JF[c + at(4) + lane] = ay
            JF[c + at(5) + lane] = az


@numba.njit(cache=True, inline="always")
def _row12(geo: Array, j: int) -> Twelve:
    """Row ``j`` of ``geo`` as twelve scalars, loaded once outside the lane loops."""
    return (
        geo[j, 0],
        geo[j, 1],
        geo[j, 2],
        geo[j, 3],
        geo[j, 4],
        geo[j, 5],
        geo[j, 6],
        geo[j, 7],
        geo[j, 8],
        geo[j, 9],
        geo[j, 10],
        geo[j, 11],
    )


@numba.njit(cache=True, inline="always")
def _entries(T: Array, lane: int) -> Twelve:
    """The twelve entries of ``T[:, lane]`` (row-major 3×4)."""
    return (
        T[lane],
        T[L + lane],
        T[at(2) + lane],
        T[at(3) + lane],
        T[at(4) + lane],
        T[at(5) + lane],
        T[at(6) + lane],
        T[at(7) + lane],
        T[at(8) + lane],
        T[at(9) + lane],
        T[at(10) + lane],
        T[at(11) + lane],
    )


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _compose(T: Array, g: Twelve, lane: int) -> Twelve:
    """``T[:, lane] · g`` for 3×4 row-major transforms, as a 12-tuple."""
    t00, t01, t02, t03, t10, t11, t12, t13, t20, t21, t22, t23 = _entries(T, lane)
    return (
        t00 * g[0] + t01 * g[4] + t02 * g[8],
        t00 * g[1] + t01 * g[5] + t02 * g[9],
        t00 * g[2] + t01 * g[6] + t02 * g[10],
        t00 * g[3] + t01 * g[7] + t02 * g[11] + t03,
        t10 * g[0] + t11 * g[4] + t12 * g[8],
        t10 * g[1] + t11 * g[5] + t12 * g[9],
        t10 * g[2] + t11 * g[6] + t12 * g[10],
        t10 * g[3] + t11 * g[7] + t12 * g[11] + t13,
        t20 * g[0] + t21 * g[4] + t22 * g[8],
        t20 * g[1] + t21 * g[5] + t22 * g[9],
        t20 * g[2] + t21 * g[6] + t22 * g[10],
        t20 * g[3] + t21 * g[7] + t22 * g[11] + t23,
    )


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _compose_rx(T: Array, g: Twelve, lane: int) -> Twelve:
    """:func:`_compose` for ``g`` whose first row and column are ``(1, 0, 0)``: column 0 of
    ``T`` is kept, the others are formed without the products by zero."""
    t00, t01, t02, t03, t10, t11, t12, t13, t20, t21, t22, t23 = _entries(T, lane)
    return (
        t00,
        t01 * g[5] + t02 * g[9],
        t01 * g[6] + t02 * g[10],
        t00 * g[3] + t01 * g[7] + t02 * g[11] + t03,
        t10,
        t11 * g[5] + t12 * g[9],
        t11 * g[6] + t12 * g[10],
        t10 * g[3] + t11 * g[7] + t12 * g[11] + t13,
        t20,
        t21 * g[5] + t22 * g[9],
        t21 * g[6] + t22 * g[10],
        t20 * g[3] + t21 * g[7] + t22 * g[11] + t23,
    )


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _turn(f: Twelve, s: float, c: float) -> Twelve:
    """``F Rz(q)``: columns 0 and 1 turned by ``(c, s) = (cos q, sin q)``."""
    return (
        c * f[0] + s * f[1],
        c * f[1] - s * f[0],
        f[2],
        f[3],
        c * f[4] + s * f[5],
        c * f[5] - s * f[4],
        f[6],
        f[7],
        c * f[8] + s * f[9],
        c * f[9] - s * f[8],
        f[10],
        f[11],
    )


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _slide(f: Twelve, q: float) -> Twelve:
    """``F Tz(q)``: the translation moved by ``q`` times the third column."""
    return (
        f[0],
        f[1],
        f[2],
        f[3] + q * f[2],
        f[4],
        f[5],
        f[6],
        f[7] + q * f[6],
        f[8],
        f[9],
        f[10],
        f[11] + q * f[10],
    )


@numba.njit(cache=True, inline="always")
def _store_joint(ao: Array, lane: int, f: Twelve) -> None:
    """Axis ``a_j`` (third column of ``F_j``) and origin ``o_j`` (its translation)."""
    ao[lane], ao[L + lane], ao[at(2) + lane] = f[2], f[6], f[10]
    ao[at(3) + lane], ao[at(4) + lane], ao[at(5) + lane] = f[3], f[7], f[11]


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _store_position(out: Array, lane: int, T: Array, g: Twelve) -> None:
    """The translation of ``T[:, lane] · g`` into entries 3, 7, 11 of ``out``."""
    for r in range(3):
        t0, t1 = T[at(4 * r) + lane], T[at(4 * r + 1) + lane]
        t2, t3 = T[at(4 * r + 2) + lane], T[at(4 * r + 3) + lane]
        out[at(4 * r + 3) + lane] = t0 * g[3] + t1 * g[7] + t2 * g[11] + t3


@numba.njit(cache=True, inline="always")
def _store(T: Array, lane: int, f: Twelve) -> None:
    for e in range(12):
        T[at(e) + lane] = f[e]
