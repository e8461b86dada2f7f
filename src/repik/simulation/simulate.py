"""Cyclic simulation: integrate ``q̇ = G(q) ẋ + b(q)`` (eq. (3)) around a closed path.

``b`` is the affine bias of the inverse (contract item 6 of :mod:`repik.inverses.base`;
zero except for the posture task).

The end effector moves along ``path`` at constant ``speed``: ``s = speed·t`` and
``ẋ = ẋ_d(s)``, the path's task velocity (:mod:`repik.simulation.paths`, kernel
interface, task trajectory): for circles and polygons ``speed·(p'(s), 0)``, the leading
``position_dim`` task coordinates following the unit tangent ``p'(s)`` and the others
(a planar pose's ``φ``) held. With ``feedback = K > 0`` the task velocity is the
closed-loop ``ẋ = ẋ_d + K e(f(q), x_d(s))`` of :mod:`repik.simulation.feedback`. The joint
ODE is integrated with :func:`scipy.integrate.solve_ivp` piece by piece between the
path's breakpoints (restarting at polygon corners, where ``ẋ`` jumps), cycle after
cycle, each piece starting from the state where the previous one ended.

Singularities stop the run: a terminal event watches ``margin(q) − singularity_tol``
(see :mod:`repik.inverses.base`, item 3) at every step, and an event, a failed step
(near a singularity ``q̇`` blows up and the step size collapses long before the margin
reaches ``1e-9``), or a non-finite state raises a
:class:`~repik.errors.KinematicSingularityError` or
:class:`~repik.errors.AlgorithmicSingularityError` (whichever margin is smaller at
the stop) naming the arclength and the configuration.

Joint limits are watched by the events of a
:class:`~repik.simulation.watch.LimitWatch`: the first position- or speed-limit crossing
is located to round-off, and with ``stop_at_limit`` (the default) the run ends at the
first position-limit crossing, as a controller faults; the result's ``limits`` reports
them, and its ``end_of_cycle`` holds the completed cycles only.

The checks of the arguments and of the start, and these errors, come from
:mod:`repik.simulation.checks`; the samples are assembled into a
:class:`~repik.simulation.result.SimulationResult` (importable from here too) by
:func:`repik.simulation.result.assemble`, both shared with the fixed-step simulators.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from repik._validation import FloatArray, as_vector, count, non_negative, positive
from repik.errors import UnknownNameError
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_CYCLES, MAX_SAMPLES_PER_SEGMENT, path_speed, require_memory
from repik.simulation.budget import adaptive_bytes
from repik.simulation.checks import Setup, check_pair, check_start, stop_error
from repik.simulation.feedback import closed_loop_velocity
from repik.simulation.paths import Path
from repik.simulation.result import Piece, SimulationResult, assemble
from repik.simulation.watch import LimitWatch

__all__ = ["METHODS", "SAMPLES_PER_SEGMENT", "SimulationResult", "simulate"]

SAMPLES_PER_SEGMENT = 200  # the default samples per path piece, both ends included

METHODS = ("BDF", "DOP853", "LSODA", "RK23", "RK45", "Radau")


class _MarginEvent:
    """Terminal event ``margin(q) − singularity_tol`` (solve_ivp reads the attributes)."""

    terminal = True
    direction = -1.0

    def __init__(self, inverse: GeneralizedInverse) -> None:
        self.inverse = inverse

    def __call__(self, t: float, q: FloatArray) -> float:
        if not np.all(np.isfinite(q)):
            return float("nan")
        return float(self.inverse.margin(q)) - self.inverse.singularity_tol


def simulate(
    inverse: GeneralizedInverse,
    path: Path,
    q0: ArrayLike,
    *,
    cycles: int = 1,
    speed: float = 1.0,
    method: str = "DOP853",
    rtol: float = 1e-12,
    atol: float = 1e-12,
    samples_per_segment: int = SAMPLES_PER_SEGMENT,
    start_tol: float = 1e-9,
    feedback: float = 0.0,
    stop_at_limit: bool = True,
    force_large: bool = False,
) -> SimulationResult:
    """Drive ``inverse`` from ``q0: (n,)`` around ``path`` ``cycles`` times; see the module.

    With ``stop_at_limit`` the run ends at the first position-limit crossing of the
    arm's joints (``arm.limits``); without, it runs on and only records it.
    ``cycles`` ≤ :data:`~repik.limits.MAX_CYCLES` and ``samples_per_segment`` ≤
    :data:`~repik.limits.MAX_SAMPLES_PER_SEGMENT`; a run whose samples
    (:func:`~repik.simulation.budget.adaptive_bytes`) would not fit in the free memory
    is refused before it starts unless ``force_large``.

    ``f(q0)``'s position part must be ``path.start`` within ``start_tol`` (m) (and the
    whole task the path's start pose, for a path with ``task_names``), else a
    :class:`~repik.errors.PathError`. ``method``, ``rtol`` and ``atol`` go to
    ``solve_ivp``; ``feedback`` is the task-space gain ``K`` (1/s, ``≥ 0``). Raises a
    :class:`~repik.errors.SingularityError` subclass with ``q`` and ``s`` attached where
    the control breaks down.
    """
    arm = check_pair(inverse, path)
    if method not in METHODS:
        raise UnknownNameError("integration method", method, METHODS)
    q_start = as_vector(q0, "q0", arm.n)
    setup = Setup(
        inverse,
        path,
        path_speed(speed),
        method,
        positive(rtol, "rtol"),
        positive(atol, "atol"),
        count(samples_per_segment, "samples_per_segment", 2, MAX_SAMPLES_PER_SEGMENT),
        hold=arm._fk(q_start)[arm.position_dim :],
        feedback=non_negative(feedback, "feedback"),
    )
    n_cycles = count(cycles, "cycles", 1, MAX_CYCLES)
    need = adaptive_bytes(n_cycles, path.n_pieces, setup.samples, arm.n, arm.m, arm.r)
    require_memory(
        need,
        f"simulate: {n_cycles} cycle(s) × {path.n_pieces} piece(s) × {setup.samples} "
        "samples_per_segment",
        force=force_large,
    )
    check_start(setup, q_start, positive(start_tol, "start_tol"))
    pieces: list[Piece] = []
    q, nfev = q_start, 0
    watch = LimitWatch(arm, bool(stop_at_limit))
    completed = 0
    for cycle in range(n_cycles):
        for index in range(path.n_pieces):
            piece, used = _run_piece(setup, q, cycle, index, watch)
            pieces.append(piece)
            q, nfev = piece.q[-1], nfev + used
            if watch.stopped:
                break
        if watch.stopped:
            break
        completed += 1
    result = assemble(setup, q_start, completed, pieces, nfev)
    return replace(result, limits=watch.report(result.q, result.joint_velocity))


def _run_piece(
    setup: Setup, q_start: FloatArray, cycle: int, index: int, watch: LimitWatch
) -> tuple[Piece, int]:
    """Integrate one piece of one cycle, up to a stop at a joint limit that ``watch``
    finds; its samples and the number of RHS evaluations."""
    path, speed = setup.path, setup.speed
    a, b = float(path.breakpoints[index]), float(path.breakpoints[index + 1])
    s0 = cycle * path.length + a  # cumulative arclength at the start of the piece
    piece = np.asarray(index, dtype=np.intp)
    arm, m, gain = setup.inverse.manipulator, setup.inverse.m, setup.feedback
    last: list[Any] = [0.0, q_start]  # the last (t, q) the solver asked about

    nonfinite = [False]  # whether G(q)ẋ was NaN or infinite somewhere (the solver then fails)

    def rhs(t: float, q: FloatArray) -> FloatArray:
        last[:] = [t, q]
        if not np.all(np.isfinite(q)):  # a stage after a NaN: the inverse is not asked
            nonfinite[0] = True
            return np.full_like(q, np.nan)
        s = np.asarray(a + speed * t)
        xdot = path._task_velocity(piece, s, speed, m)
        with np.errstate(all="ignore"):
            if gain:
                x_d = path._task_value(piece, s, setup.hold)
                xdot = closed_loop_velocity(arm.task_names, xdot, arm._fk(q), x_d, gain)
            qdot = setup.inverse._velocity(q, xdot)  # G ẋ + b (inverses.base, item 6)
        nonfinite[0] |= not np.all(np.isfinite(qdot))
        return qdot

    if watch.piece_start(q_start, rhs, cycle, s0, speed):
        return Piece(cycle, index, np.array([a, a]), np.stack([q_start, q_start])), 0
    try:
        sol = solve_ivp(
            rhs,
            (0.0, (b - a) / speed),
            q_start,
            method=setup.method,
            rtol=setup.rtol,
            atol=setup.atol,
            events=[_MarginEvent(setup.inverse), *watch.events(rhs)],
            dense_output=True,
        )
    except np.linalg.LinAlgError as exc:
        s_stop = s0 + speed * float(last[0])
        raise stop_error(setup, last[1], s_stop, f"linear algebra failed: {exc}") from None
    if sol.status == 1 and sol.t_events[0].size:
        s_stop = s0 + speed * float(sol.t_events[0][0])
        raise stop_error(setup, sol.y_events[0][0], s_stop, "margin below singularity_tol")
    if sol.status < 0 or not np.all(np.isfinite(sol.y)):  # status 1: a limit's stop
        good = np.flatnonzero(np.all(np.isfinite(sol.y), axis=0))[-1]
        s_stop = s0 + speed * float(sol.t[good])
        raise stop_error(
            setup, sol.y[:, good], s_stop, f"integration stopped: {sol.message}", nonfinite[0]
        )
    t_stop = watch.observe(sol, 1, rhs, cycle, s0, speed)
    if t_stop is not None:
        b = a + speed * t_stop
    s_local = np.linspace(a, b, setup.samples)
    q = np.asarray(sol.sol((s_local - a) / speed).T)
    q[0], q[-1] = q_start, sol.y[:, -1]
    if not np.all(np.isfinite(q)):
        raise stop_error(setup, sol.y[:, -1], s0 + b - a, "non-finite dense output")
    return Piece(cycle, index, s_local, q), int(sol.nfev)
