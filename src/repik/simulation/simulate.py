"""Cyclic simulation: integrate ``q̇ = G(q) ẋ`` (eq. (3)) around a closed path.

The end effector moves along ``path`` at constant ``speed``: ``s = speed·t`` and
``ẋ = speed·(p'(s), 0)``, the leading ``position_dim`` task coordinates following the
path's unit tangent ``p'(s)`` and the others (a planar pose's ``φ``) held. The joint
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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from repik._validation import FloatArray, as_vector, count, freeze_arrays, positive
from repik.errors import (
    AlgorithmicSingularityError,
    InputError,
    KinematicSingularityError,
    PathError,
    RepikError,
    SingularityError,
    UnknownNameError,
)
from repik.inverses.base import GeneralizedInverse, kinematic_margin
from repik.manipulators.base import Manipulator
from repik.simulation.paths import Path

METHODS = ("BDF", "DOP853", "LSODA", "RK23", "RK45", "Radau")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Samples of a cyclic simulation, batch-first float64 (``K`` samples, read-only).

    Each piece of each cycle contributes ``samples_per_segment`` samples including
    both of its ends, so ``s`` is non-decreasing and repeats at every breakpoint
    (where ``joint_speed`` may jump).
    """

    inverse: GeneralizedInverse
    path: Path
    q0: FloatArray  # (n,)
    speed: float
    cycles: int
    method: str
    rtol: float
    atol: float
    s: FloatArray  # (K,) cumulative arclength, m
    t: FloatArray  # (K,) time, s
    cycle_index: NDArray[np.intp]  # (K,)
    piece_index: NDArray[np.intp]  # (K,) index of the path piece
    q: FloatArray  # (K, n)
    joint_velocity: FloatArray  # (K, n) q̇ = G(q) ẋ
    x: FloatArray  # (K, m) f(q)
    x_desired: FloatArray  # (K, m)
    h: FloatArray | None  # (K, r) stable-surface functions, where known and finite at q0
    corners: FloatArray  # (breakpoints, n) q at the breakpoints of the first cycle
    end_of_cycle: FloatArray  # (cycles, n)
    nfev: int

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def tracking_error(self) -> FloatArray:
        """The manipulator's ``task_error(q, x_desired)`` (``‖f(q) − x_desired‖`` unless the
        model measures orientations by angle, as spatial chains do): ``(K,)``."""
        return self.inverse.manipulator.task_error(self.q, self.x_desired)

    @property
    def joint_speed(self) -> FloatArray:
        """``‖q̇‖``: ``(K,)``."""
        return np.asarray(np.linalg.norm(self.joint_velocity, axis=-1))

    @property
    def drift(self) -> FloatArray:
        """``‖q_end(k) − q0‖`` after each cycle ``k``: ``(cycles,)``."""
        return np.asarray(np.linalg.norm(self.end_of_cycle - self.q0, axis=-1))

    @property
    def s_in_cycle(self) -> FloatArray:
        """Arclength within the sample's cycle, ``[0, L]``: ``(K,)``."""
        return self.s - self.cycle_index * self.path.length

    @property
    def first_cycle(self) -> NDArray[np.bool_]:
        """Mask of the samples of the first cycle: ``(K,)``."""
        return np.asarray(self.cycle_index == 0)

    @property
    def max_tracking_error(self) -> float:
        """Largest tracking error over all samples (m, or mixed units for poses)."""
        return float(self.tracking_error.max())

    @property
    def max_joint_speed(self) -> float:
        """Largest ``‖q̇‖`` over the first cycle."""
        return float(self.joint_speed[self.first_cycle].max())

    @property
    def h_variation(self) -> FloatArray | None:
        """``max_K |h(q) − h(q0)|`` per function: ``(r,)``, or ``None`` without ``h``."""
        return None if self.h is None else np.asarray(np.abs(self.h - self.h[0]).max(axis=0))


@dataclass(frozen=True)
class _Setup:
    inverse: GeneralizedInverse
    path: Path
    speed: float
    method: str
    rtol: float
    atol: float
    samples: int
    hold: FloatArray  # the held task coordinates, (m − d,)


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
    samples_per_segment: int = 200,
    start_tol: float = 1e-9,
) -> SimulationResult:
    """Drive ``inverse`` from ``q0: (n,)`` around ``path`` ``cycles`` times; see the module.

    ``f(q0)``'s position part must be ``path.start`` within ``start_tol`` (m), else a
    :class:`~repik.errors.PathError`. ``method``, ``rtol`` and ``atol`` go to
    ``solve_ivp``. Raises a :class:`~repik.errors.SingularityError` subclass with
    ``q`` and ``s`` attached where the control breaks down.
    """
    arm = _check_pair(inverse, path)
    if method not in METHODS:
        raise UnknownNameError("integration method", method, METHODS)
    q_start = as_vector(q0, "q0", arm.n)
    setup = _Setup(
        inverse, path, positive(speed, "speed"), method, positive(rtol, "rtol"),
        positive(atol, "atol"), count(samples_per_segment, "samples_per_segment", 2),
        hold=arm._fk(q_start)[arm.position_dim :],
    )  # fmt: skip
    n_cycles = count(cycles, "cycles", 1)
    _check_start(setup, q_start, positive(start_tol, "start_tol"))
    pieces: list[_Piece] = []
    q, nfev = q_start, 0
    for cycle in range(n_cycles):
        for index in range(path.n_pieces):
            piece, used = _run_piece(setup, q, cycle, index)
            pieces.append(piece)
            q, nfev = piece.q[-1], nfev + used
    return _result(setup, q_start, n_cycles, pieces, nfev)


class _Piece(NamedTuple):
    """The samples of one piece of one cycle."""

    cycle: int
    piece: int
    s_local: FloatArray  # (N,) arclength within the cycle
    q: FloatArray  # (N, n)


def _check_pair(inverse: GeneralizedInverse, path: Path) -> Manipulator:
    if not isinstance(inverse, GeneralizedInverse):
        raise InputError(f"inverse must be a GeneralizedInverse, got {type(inverse).__name__}")
    if not isinstance(path, Path):
        raise InputError(f"path must be a Path, got {type(path).__name__}")
    arm = inverse.manipulator
    if path.dim != arm.position_dim:
        raise PathError(
            f"path is {path.dim}-D but {arm.name}'s task has {arm.position_dim} "
            "position coordinates"
        )
    return arm


def _check_start(setup: _Setup, q0: FloatArray, start_tol: float) -> None:
    arm = setup.inverse.manipulator
    p = arm._fk(q0)[: arm.position_dim]
    gap = float(np.linalg.norm(p - setup.path.start))
    if gap > start_tol:
        raise PathError(
            f"q0 puts the end effector at {np.array2string(p, precision=9)} but the path starts "
            f"at {np.array2string(setup.path.start, precision=9)} (distance {gap:.3g} m > "
            f"start_tol = {start_tol:g})"
        )
    if float(setup.inverse.margin(q0)) < setup.inverse.singularity_tol:
        raise _singularity(setup, q0, 0.0, "at the start configuration")


def _run_piece(setup: _Setup, q_start: FloatArray, cycle: int, index: int) -> tuple[_Piece, int]:
    """Integrate one piece of one cycle; its samples and the number of RHS evaluations."""
    path, speed = setup.path, setup.speed
    a, b = float(path.breakpoints[index]), float(path.breakpoints[index + 1])
    s0 = cycle * path.length + a  # cumulative arclength at the start of the piece
    piece = np.asarray(index, dtype=np.intp)
    xdot = np.zeros(setup.inverse.m)
    last: list[Any] = [0.0, q_start]  # the last (t, q) the solver asked about

    nonfinite = [False]  # whether G(q)ẋ was NaN or infinite somewhere (the solver then fails)

    def rhs(t: float, q: FloatArray) -> FloatArray:
        last[:] = [t, q]
        if not np.all(np.isfinite(q)):  # a stage after a NaN: the inverse is not asked
            nonfinite[0] = True
            return np.full_like(q, np.nan)
        xdot[: path.dim] = speed * path._tangent(piece, np.asarray(a + speed * t))
        with np.errstate(all="ignore"):
            qdot = np.asarray(setup.inverse._evaluate(q) @ xdot)
        nonfinite[0] |= not np.all(np.isfinite(qdot))
        return qdot

    try:
        sol = solve_ivp(
            rhs, (0.0, (b - a) / speed), q_start, method=setup.method, rtol=setup.rtol,
            atol=setup.atol, events=_MarginEvent(setup.inverse), dense_output=True,
        )  # fmt: skip
    except np.linalg.LinAlgError as exc:
        s_stop = s0 + speed * float(last[0])
        raise _singularity(setup, last[1], s_stop, f"linear algebra failed: {exc}") from None
    if sol.status == 1:
        s_stop = s0 + speed * float(sol.t_events[0][0])
        raise _singularity(setup, sol.y_events[0][0], s_stop, "margin below singularity_tol")
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        good = np.flatnonzero(np.all(np.isfinite(sol.y), axis=0))[-1]
        s_stop = s0 + speed * float(sol.t[good])
        raise _singularity(
            setup, sol.y[:, good], s_stop, f"integration stopped: {sol.message}", nonfinite[0]
        )
    s_local = np.linspace(a, b, setup.samples)
    q = np.asarray(sol.sol((s_local - a) / speed).T)
    q[0], q[-1] = q_start, sol.y[:, -1]
    if not np.all(np.isfinite(q)):
        raise _singularity(setup, sol.y[:, -1], s0 + b - a, "non-finite dense output")
    return _Piece(cycle, index, s_local, q), int(sol.nfev)


def _result(
    setup: _Setup, q0: FloatArray, cycles: int, pieces: list[_Piece], nfev: int
) -> SimulationResult:
    inverse, path, m, d = setup.inverse, setup.path, setup.inverse.m, setup.path.dim
    q = np.concatenate([p.q for p in pieces])
    s_local = np.concatenate([p.s_local for p in pieces])
    cycle = np.concatenate([np.full(len(p.q), p.cycle, dtype=np.intp) for p in pieces])
    piece = np.concatenate([np.full(len(p.q), p.piece, dtype=np.intp) for p in pieces])
    s = cycle * path.length + s_local
    xdot = np.zeros((len(s), m))
    xdot[:, :d] = setup.speed * path._tangent(piece, s_local)
    hold = np.broadcast_to(setup.hold, (len(s), m - d))
    k = path.n_pieces
    return SimulationResult(
        inverse=inverse, path=path, q0=q0.copy(), speed=setup.speed, cycles=cycles,
        method=setup.method, rtol=setup.rtol, atol=setup.atol,
        s=s, t=s / setup.speed, cycle_index=cycle, piece_index=piece, q=q,
        joint_velocity=np.einsum("kam,km->ka", inverse._evaluate(q), xdot),
        x=inverse.manipulator._fk(q),
        x_desired=np.concatenate([path._position(piece, s_local), hold], axis=-1),
        h=_stable_surface_values(inverse, q),
        corners=np.stack([q0] + [p.q[-1] for p in pieces[:k]]),
        end_of_cycle=np.stack([p.q[-1] for p in pieces[k - 1 :: k]]),
        nfev=nfev,
    )  # fmt: skip


def _stable_surface_values(inverse: GeneralizedInverse, q: FloatArray) -> FloatArray | None:
    """``h(q)`` along the trajectory, or ``None`` where no ``h`` is known or ``h`` is
    undefined at the start (the start on a singular leaf, e.g. method 1's ``k* = ±∞``
    design started at ``θ₃ = 0``, where ``h`` has a logarithmic pole)."""
    functions = inverse.stable_surface_functions()
    if functions is None:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.stack([f.value(q) for f in functions], axis=-1)
    return values if np.all(np.isfinite(values[0])) else None


def _margins(inverse: GeneralizedInverse, q: FloatArray) -> tuple[float, ...]:
    """The kinematic margin and, where the inverse has one, the algorithmic margin."""
    kin = float(kinematic_margin(inverse.manipulator._jacobian(q)))
    alg = inverse.algorithmic_margin(q)
    return (kin,) if alg is None else (kin, float(alg))


HEALTHY_MARGIN = 1e-6  # a NaN stage after a state this far from any singularity: G undefined


def _not_finite(setup: _Setup, q: FloatArray, s: float) -> SingularityError:
    """The error for ``G(q) ẋ`` turning NaN or infinite after the last good ``q`` at ``s``:
    it names the inverse as its user wrote it (``h = …``), cut short."""
    inverse = repr(setup.inverse)
    inverse = inverse if len(inverse) <= 120 else inverse[:117] + "…"
    where = np.array2string(np.asarray(q), precision=9, separator=", ")
    return SingularityError(
        f"G(q)ẋ is not finite at or just after s = {s:.9g} m, q = {where}: the inverse {inverse} "
        "is undefined there (e.g. sqrt or log of a negative number)",
        q=np.array(q, dtype=np.float64), s=s,
    )  # fmt: skip


def _singularity(
    setup: _Setup, q: FloatArray, s: float, reason: str, nan_after: bool = False
) -> SingularityError:
    """The error for a stop at ``q`` and cumulative arclength ``s``, by the smaller margin;
    :func:`_not_finite` where ``G(q)`` itself is NaN or infinite, or where ``G`` turned
    NaN just after (``nan_after``) while ``q`` is far from any singularity."""
    q = np.array(q, dtype=np.float64)
    with np.errstate(all="ignore"):
        try:
            undefined = not np.all(np.isfinite(setup.inverse._evaluate(q[None])))
        except (np.linalg.LinAlgError, RepikError):
            undefined = False
    margins = _margins(setup.inverse, q)
    if undefined or (nan_after and min(margins) > HEALTHY_MARGIN):
        return _not_finite(setup, q, s)
    cycle, s_in = divmod(s, setup.path.length)
    where = (
        f"at s = {s:.9g} m (cycle {int(cycle) + 1}, s = {s_in:.9g} m into it), "
        f"q = {np.array2string(q, precision=9, separator=', ')}"
    )
    if len(margins) == 2 and margins[1] < margins[0]:
        return AlgorithmicSingularityError(
            f"algorithmic singularity {where}: |n_J·v|/‖v‖ = {margins[1]:.2e}, the augmented "
            f"Jacobian is singular ({reason})", q=q, s=s,
        )  # fmt: skip
    return KinematicSingularityError(
        f"kinematic singularity {where}: σ_min/σ_max = {margins[0]:.2e}, J loses rank "
        f"({reason})", q=q, s=s,
    )  # fmt: skip
