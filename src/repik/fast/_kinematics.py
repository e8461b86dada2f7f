# mypy: ignore-errors
# (Numba kernels: the arguments are untyped arrays and njit's stubs reject option dicts.)
"""Forward kinematics and the geometric Jacobian of any serial chain, batch-innermost.

One generic kernel for every chain (:mod:`repik.fast.model` gives its arrays). The
configurations of ``LANES`` starts are held structure-of-arrays, the lane (start)
index innermost, so every loop over lanes is a SIMD loop. Each joint ``j`` is
z-aligned (``M_j(q) = Rz(q)`` or ``Tz(q)``, its fixed origin ``O_j`` a 3×4 transform):

- ``F_j = T_{j−1} O_j`` (``T_{−1} = I``; the base is folded into ``O_0``),
  world axis ``a_j`` = third column of ``F_j``, joint origin ``o_j`` = its translation;
- ``T_j = F_j Rz(q_j)`` (revolute: columns 0, 1 turned by ``cos q_j, sin q_j``) or
  ``T_j = F_j Tz(q_j)`` (prismatic: ``p += q_j a_j``);
- tip ``T = T_{n−1} O_n``; Jacobian column ``j``: ``[a_j × (p − o_j); a_j]`` (R) or
  ``[a_j; 0]`` (P), the world-aligned twist of :mod:`repik.manipulators.spatial`.

Scratch layout. Every per-lane quantity lives in a flat float64 array at
``slot * LANES + lane`` (``LANES`` a compile-time constant), so that within one lane
loop all slots of an array differ by constants: LLVM then proves the accesses
independent with a handful of runtime checks and vectorises the loop.
"""

from __future__ import annotations

import numba

from repik.fast._sincos import sincos

LANES = 128  # starts per chunk: long lane loops amortise their setup (measured: 64 and 256 slower)
FASTMATH = {"contract"}  # FMA contraction only: no reassociation, results stay per-lane exact
L = LANES


@numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def forward(geo, prismatic, Y, SC, AO, T):
    """Tip transform ``T (12 L)``, axes and origins ``AO (6n L)`` of configurations ``Y (n L)``.

    ``geo (n+1, 12)``: the z-aligned origins ``O_0 … O_{n−1}`` and the tip ``O_n`` as 3×4
    row-major transforms; ``prismatic (n,)``: 1 for a prismatic joint. Slots: ``Y[j]``
    is ``q_j``; ``SC[2j]``, ``SC[2j+1]`` receive ``sin q_j``, ``cos q_j``; ``AO[6j+i]``
    and ``AO[6j+3+i]`` the world axis ``a_j`` and origin ``o_j``; ``T[e]`` the tip entry
    ``e`` (row-major 3×4).

    One lane loop per joint, its body straight-line (compose, sin/cos, turn), ``T`` held
    at constant offsets of one array: LLVM vectorises it over the lanes.
    """
    n = prismatic.shape[0]
    for e in range(12):
        for lane in range(L):
            T[e * L + lane] = 1.0 if e % 5 == 0 else 0.0  # entries 0, 5, 10: the identity
    for j in range(n + 1):
        g = _row12(geo, j)
        if j == n:
            for lane in range(L):
                _store(T, lane, _compose(T, g, lane))
            continue
        y = Y[j * L : (j + 1) * L]
        sc = SC[2 * j * L : (2 * j + 2) * L]
        ao = AO[6 * j * L : (6 * j + 6) * L]
        if prismatic[j] == 1:
            for lane in range(L):
                f = _compose(T, g, lane)
                _store_joint(ao, lane, f)
                sc[lane], sc[L + lane] = sincos(y[lane])  # for the gradient field's tables
                _store(T, lane, _slide(f, y[lane]))
        else:
            for lane in range(L):
                f = _compose(T, g, lane)
                _store_joint(ao, lane, f)
                s, c = sincos(y[lane])
                sc[lane], sc[L + lane] = s, c
                _store(T, lane, _turn(f, s, c))


@numba.njit(cache=True, fastmath=FASTMATH)
def jacobian(prismatic, AO, T, JF):
    """All six twist rows from :func:`forward`: ``JF[6j + i]`` is ``J_ij``, ``i`` in ``[v; ω]``."""
    n = prismatic.shape[0]
    for j in range(n):
        a, c = 6 * j * L, 6 * j * L
        if prismatic[j] == 1:
            for lane in range(L):
                for i in range(3):
                    JF[c + i * L + lane] = AO[a + i * L + lane]
                    JF[c + (3 + i) * L + lane] = 0.0
            continue
        for lane in range(L):
            ax, ay, az = AO[a + lane], AO[a + L + lane], AO[a + 2 * L + lane]
            dx = T[3 * L + lane] - AO[a + 3 * L + lane]
            dy = T[7 * L + lane] - AO[a + 4 * L + lane]
            dz = T[11 * L + lane] - AO[a + 5 * L + lane]
            JF[c + lane] = ay * dz - az * dy
            JF[c + L + lane] = az * dx - ax * dz
            JF[c + 2 * L + lane] = ax * dy - ay * dx
            JF[c + 3 * L + lane] = ax
            JF[c + 4 * L + lane] = ay
            JF[c + 5 * L + lane] = az


@numba.njit(cache=True, inline="always")
def _row12(geo, j):
    """Row ``j`` of ``geo`` as twelve scalars, loaded once outside the lane loops."""
    return (geo[j, 0], geo[j, 1], geo[j, 2], geo[j, 3], geo[j, 4], geo[j, 5],
            geo[j, 6], geo[j, 7], geo[j, 8], geo[j, 9], geo[j, 10], geo[j, 11])  # fmt: skip


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _compose(T, g, lane):
    """``T[:, lane] · g`` for 3×4 row-major transforms, as a 12-tuple."""
    t00, t01, t02, t03 = T[lane], T[L + lane], T[2 * L + lane], T[3 * L + lane]
    t10, t11, t12, t13 = T[4 * L + lane], T[5 * L + lane], T[6 * L + lane], T[7 * L + lane]
    t20, t21, t22, t23 = T[8 * L + lane], T[9 * L + lane], T[10 * L + lane], T[11 * L + lane]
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
def _turn(f, s, c):
    """``F Rz(q)``: columns 0 and 1 turned by ``(c, s) = (cos q, sin q)``."""
    return (c * f[0] + s * f[1], c * f[1] - s * f[0], f[2], f[3],
            c * f[4] + s * f[5], c * f[5] - s * f[4], f[6], f[7],
            c * f[8] + s * f[9], c * f[9] - s * f[8], f[10], f[11])  # fmt: skip


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _slide(f, q):
    """``F Tz(q)``: the translation moved by ``q`` times the third column."""
    return (f[0], f[1], f[2], f[3] + q * f[2], f[4], f[5], f[6], f[7] + q * f[6],
            f[8], f[9], f[10], f[11] + q * f[10])  # fmt: skip


@numba.njit(cache=True, inline="always")
def _store_joint(ao, lane, f):
    """Axis ``a_j`` (third column of ``F_j``) and origin ``o_j`` (its translation)."""
    ao[lane], ao[L + lane], ao[2 * L + lane] = f[2], f[6], f[10]
    ao[3 * L + lane], ao[4 * L + lane], ao[5 * L + lane] = f[3], f[7], f[11]


@numba.njit(cache=True, inline="always")
def _store(T, lane, f):
    for e in range(12):
        T[e * L + lane] = f[e]
