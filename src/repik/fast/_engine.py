"""One evaluation of ``q̇ = G(q) ẋ`` on a chunk of ``LANES`` configurations, and its status.

:func:`evaluate` runs the fused pipeline (kinematics, Jacobian, LDLᵀ of ``J B``,
gradient field, or the extended Jacobian's row of :mod:`._extended`, and projected
correction for augmented inverses) and decides, per lane,
whether ``G`` exists, with repik's criterion ``margin(q) ≥ singularity_tol``:

1. cheap lower bounds on the squared margins come out of the factorisations
   (:mod:`._linalg`); with ``floor = max(CANDIDATE, singularity_tol²)``
   (``CANDIDATE = 1e-12``: margin ≥ 1e-6), a lane whose kinematic bound is at least
   ``floor`` and whose algorithmic bound is at least ``floor + SLACK ε / kinematic
   bound`` (which covers the round-off of the projection, ``O(ε κ(J)²)``) is regular;
2. any other lane (or one with a non-finite value) is a *candidate*: its exact margin
   is computed as repik does (singular values of ``J``, and of ``N_Jᵀ V̂`` for the
   algorithmic margin) and compared with ``singularity_tol``.

For damped least squares (``λ² > 0``, :mod:`repik.inverses.damped`) the matrix
factored is ``J Jᵀ + λ²I = J_λ J_λᵀ`` and the margins are those of ``J_λ = [J  λI]``.

Status per lane (``ST``): 0 regular, 1 singular (or dead/padding), 2 a candidate that
passed. :func:`apply` turns an ``ẋ`` per lane into ``q̇`` (NaN where singular; a
candidate whose fast solve is not finite is solved again by SVD or LU).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from repik.fast._exact import margin as jacobi_margin
from repik.fast._exact import solve as jacobi_solve
from repik.fast._extended import run_tape, stationarity_gradient
from repik.fast._kinematics import angles, forward, jacobian
from repik.fast._lanes import JIT, LANES, Array, Ints, L, at, inner
from repik.fast._linalg import (
    GRAM_JOINTS,
    apply_augmented,
    factor_augmented,
    factor_pinv,
    solve_spd,
    times_B,
    times_J,
)
from repik.fast._terms import gradient_field

CANDIDATE = 1e-12
SLACK = 1e3
EPS = 2.220446049250313e-16
UNSURE = 3.0  # status of a lane the screen leaves to the exact margin


Params = namedtuple(
    "Params",
    "n m r mode nft ntab nent tol lam_w prismatic rows lmax kmax toff mptr mslot optr oidx "
    "geo winv v0 coef center scale linvt damping2 gain rest nreg tape tout tconst",
)
Workspace = namedtuple(
    "Workspace", "Y SC AO T JF B A D LI LB X Z W1 QD V PV G DG LG WA WB FT ST AL"
)


@inner(cache=True)
def unpack(F: Array, I: Ints) -> Params:
    """The :class:`Params` views of the arrays from :func:`repik.fast._pack.pack`."""
    n, m, r = I[0], I[1], I[2]

    def ints(k: int) -> Ints:
        return I[I[8 + 2 * k] : I[9 + 2 * k]]

    def floats(k: int) -> Array:
        return F[I[32 + 2 * k] : I[33 + 2 * k]]

    scalars = floats(2)
    return Params(
        n,
        m,
        r,
        I[3],
        I[4],
        I[5],
        I[6],
        scalars[0],
        scalars[1],
        ints(0),
        ints(1),
        ints(2),
        ints(3),
        ints(4),
        ints(5),
        ints(6),
        ints(7),
        ints(8),
        floats(0).reshape((n + 1, 12)),
        floats(1).reshape((n, n)),
        floats(3).reshape((n, r)),
        floats(4),
        floats(5),
        floats(6),
        floats(7).reshape((n, n)),
        scalars[2],
        scalars[3],
        floats(8),
        I[7],
        ints(9),
        ints(10),
        floats(9),
    )


@inner(cache=True)
def workspace_slots(P: Params) -> tuple[int, ...]:
    """Slots of each :class:`Workspace` array, in order."""
    n, m, r = P.n, P.m, P.r
    return (
        n,
        2 * n,
        6 * n,
        12,
        6 * max(n, GRAM_JOINTS),
        n * m,
        m * m,
        m,
        m * m,
        2,
        m,
        m,
        m,
        n,
        r * n,
        r * n,
        r * r,
        r,
        r * r,
        2 * m + 1,
        3 * r,
        P.nft,
        1,
        1,
    )


@inner(cache=True)
def workspace_size(P: Params) -> np.uint64:
    total = 0
    for s in workspace_slots(P):
        total += s
    return total * L


@inner(cache=True)
def carve(P: Params, buf: Array) -> Workspace:
    """The :class:`Workspace` as consecutive views of the flat ``buf``."""
    s = workspace_slots(P)
    o = np.zeros(len(s) + 1, dtype=np.uint64)
    for k in range(len(s)):
        o[k + 1] = o[k] + np.uint64(s[k]) * L
    return Workspace(
        buf[o[0] : o[1]],
        buf[o[1] : o[2]],
        buf[o[2] : o[3]],
        buf[o[3] : o[4]],
        buf[o[4] : o[5]],
        buf[o[5] : o[6]],
        buf[o[6] : o[7]],
        buf[o[7] : o[8]],
        buf[o[8] : o[9]],
        buf[o[9] : o[10]],
        buf[o[10] : o[11]],
        buf[o[11] : o[12]],
        buf[o[12] : o[13]],
        buf[o[13] : o[14]],
        buf[o[14] : o[15]],
        buf[o[15] : o[16]],
        buf[o[16] : o[17]],
        buf[o[17] : o[18]],
        buf[o[18] : o[19]],
        buf[o[19] : o[20]],
        buf[o[20] : o[21]],
        buf[o[21] : o[22]],
        buf[o[22] : o[23]],
        buf[o[23] : o[24]],
    )


@inner(inline="always", **JIT)
def evaluate(P: Params, ws: Workspace, given: bool) -> None:
    """Factor ``G`` at the configurations ``ws.Y`` of the lanes alive in ``ws.AL``;
    set the status ``ws.ST``. ``given``: ``ws.SC`` already holds the sines and cosines
    of ``ws.Y`` (:func:`._kinematics.shifted_angles`)."""
    if not given:
        angles(ws.Y, ws.SC, P.n)
    forward(P.geo, P.prismatic, ws.Y, ws.SC, ws.AO, ws.T)
    jacobian(P.prismatic, ws.AO, ws.T, ws.JF)
    weighted = P.mode == 1
    factor_pinv(
        ws.JF, P.rows, P.n, P.winv, weighted, P.lam_w, P.damping2, ws.B, ws.A, ws.D, ws.LI, ws.LB
    )
    if P.mode == 3:
        _extended_field(P, ws)
    if P.mode == 2:
        gradient_field(
            ws.Y,
            ws.SC,
            P.n,
            P.r,
            P.v0,
            P.center,
            P.scale,
            P.lmax,
            P.kmax,
            P.toff,
            P.ntab,
            P.nent,
            P.mptr,
            P.mslot,
            P.optr,
            P.oidx,
            P.coef,
            ws.FT,
            ws.V,
        )
    if P.mode >= 2:
        factor_augmented(
            ws.JF, P.rows, P.n, P.r, ws.LI, ws.D, ws.V, ws.PV, ws.G, ws.DG, ws.LG, ws.WA, ws.LB
        )
    unsure = 0  # integer counts: LLVM vectorises integer reductions, not in-order float ones
    floor = max(CANDIDATE, P.tol * P.tol)  # both margins must also clear singularity_tol
    for lane in range(L):  # branch-free screen (a SIMD loop); kin2 > 0 makes it division-free
        kin2, alg2 = ws.LB[lane], ws.LB[L + lane]
        clear = (kin2 >= floor) & (alg2 * kin2 >= floor * kin2 + SLACK * EPS)
        status = 0.0 if clear else UNSURE
        status = 1.0 if ws.AL[lane] == 0.0 else status
        ws.ST[lane] = status
        unsure += 1 if status == UNSURE else 0
    if unsure == 0:
        return
    for lane in range(L):
        if ws.ST[lane] == UNSURE:
            ws.ST[lane] = 2.0 if exact_margin(P, ws, lane) >= P.tol else 1.0


@inner(inline="always", **JIT)
def apply(P: Params, ws: Workspace, bias: bool) -> None:
    """``ws.QD = G ws.X`` per lane after :func:`evaluate` (NaN where singular), plus with
    ``bias`` the posture task's ``k (I − G_d J)(q_rest − q)``: ``q̇ = G_d (ẋ − k J e) + k e``
    with ``e = q_rest − q``, which reuses the factorisation of ``G_d`` (``ws.X`` is
    overwritten by ``ẋ − k J e``)."""
    posture = bias and P.gain > 0.0
    if posture:
        _rest_offset(P, ws, ws.QD)  # e, in QD until the solve overwrites it
        times_J(ws.JF, P.rows, P.n, ws.QD, ws.Z)
        for i in range(P.m):
            o = at(i)
            for lane in range(L):
                ws.X[o + lane] -= P.gain * ws.Z[o + lane]
    solve_spd(ws.LI, ws.D, P.m, ws.X, ws.Z, ws.W1)
    times_B(ws.JF, P.rows, P.n, ws.B, P.mode == 1, ws.Z, ws.QD)
    if P.mode >= 2:
        apply_augmented(P.n, P.r, ws.V, ws.PV, ws.LG, ws.DG, ws.QD, ws.WB)
    probe = ws.W1[: at(1)]  # Σ_j 0·q̇_j: NaN exactly where a component is not finite
    for lane in range(L):
        probe[lane] = 0.0 * ws.QD[lane]
    for j in range(1, P.n):
        o = at(j)
        for lane in range(L):
            probe[lane] += 0.0 * ws.QD[o + lane]
    odd = 0
    for lane in range(L):
        odd += 1 if (ws.ST[lane] == 1.0) | (probe[lane] != 0.0) else 0
    if odd != 0:
        for lane in range(L):
            if ws.ST[lane] == 1.0:
                for j in range(P.n):
                    ws.QD[at(j) + lane] = np.nan
            elif probe[lane] != 0.0:
                _exact_solve(P, ws, lane)
    if posture:
        for j in range(P.n):
            o, rest = at(j), P.gain * P.rest[j]
            for lane in range(L):
                ws.QD[o + lane] += rest - P.gain * ws.Y[o + lane]


@inner(**JIT)
def _extended_field(P: Params, ws: Workspace) -> None:
    """``ws.V = ∇h`` of the extended Jacobian (:mod:`._extended`) in the live lanes (0 in
    the dead ones, which are never solved): the tape over the lanes in ``ws.FT``, then the
    row lane by lane (scalar code: a batch of one start costs one lane, not ``LANES``)."""
    for j in range(P.n):
        o = at(j)
        for lane in range(L):
            ws.FT[o + lane] = ws.Y[o + lane]
    K, C = P.tape.shape[0] // 3, P.tconst.shape[0]
    run_tape(P.tape, 0, K, P.tconst, 0, C, ws.FT, 0, LANES, LANES, P.n)
    W = np.empty(ws.FT.shape[0] // LANES - P.nreg)  # the row's scratch, one lane at a time
    for lane in range(LANES):
        if ws.AL[lane] == 0.0:
            for j in range(P.n):
                ws.V[at(j) + lane] = 0.0
            continue
        stationarity_gradient(
            ws.JF, lane, ws.LI, lane, ws.D, lane, ws.FT, lane, LANES, P.rows, 0, P.prismatic, 0,
            P.tout, 0, P.n, P.m, W, 0, ws.V, lane,
        )  # fmt: skip


@inner(**JIT)
def _rest_offset(P: Params, ws: Workspace, out: Array) -> None:
    """``out (n slots) = q_rest − q`` for the lanes' ``q = ws.Y``."""
    for j in range(P.n):
        o, rest = at(j), P.rest[j]
        for lane in range(L):
            out[o + lane] = rest - ws.Y[o + lane]


@inner(cache=True)
def _lane_jacobian(P: Params, ws: Workspace, lane: int) -> Array:
    """``J`` of one lane, or for damped least squares ``J_λ = [J  λI]`` (m × (n + m))."""
    damped = P.damping2 > 0.0
    J = np.zeros((P.m, P.n + P.m if damped else P.n))
    for i in range(P.m):
        for j in range(P.n):
            J[i, j] = ws.JF[at(6 * j + P.rows[i]) + lane]
        if damped:
            J[i, P.n + i] = np.sqrt(P.damping2)
    return J


@inner(cache=True)
def _lane_gradients(P: Params, ws: Workspace, lane: int) -> Array:
    Vh = np.empty((P.n, P.r))
    for c in range(P.r):
        for j in range(P.n):
            Vh[j, c] = ws.V[at(c * P.n + j) + lane]
    return Vh


@inner(cache=True)
def exact_margin(P: Params, ws: Workspace, lane: int) -> float:
    """repik's margin at one lane (:func:`._exact.margin`); −1 when a value is not finite."""
    J = _lane_jacobian(P, ws, lane)
    if not np.all(np.isfinite(J)):
        return -1.0
    if P.damping2 > 0.0:  # the margin of J_λ (repik.inverses.damped)
        return jacobi_margin(J, np.empty((J.shape[1], 0)))
    Vh = _lane_gradients(P, ws, lane)
    if not np.all(np.isfinite(Vh)):
        return 0.0  # a vanishing gradient: J_v is singular
    return jacobi_margin(J, Vh)


@inner(cache=True)
def _exact_solve(P: Params, ws: Workspace, lane: int) -> None:
    """``q̇`` at one lane by :func:`._exact.solve`."""
    x = np.empty(P.m)
    for i in range(P.m):
        x[i] = ws.X[at(i) + lane]
    J = _lane_jacobian(P, ws, lane)
    if P.damping2 > 0.0:  # the top block of J_λ⁺ (unweighted: W = I)
        q = jacobi_solve(J, np.eye(J.shape[1]), np.empty((J.shape[1], 0)), x)
    else:
        q = jacobi_solve(J, P.linvt, _lane_gradients(P, ws, lane), x)
    for j in range(P.n):
        ws.QD[at(j) + lane] = q[j]
