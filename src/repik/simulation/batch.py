"""Batched fixed-step cyclic simulation: ``B`` starts driven around a closed path at once.

The ODE is that of :mod:`repik.simulation.simulate`, ``q̇ = G(q) ẋ + b(q)`` (eq. (3),
``b`` the affine bias of contract item 6 of :mod:`repik.inverses.base`) with
the path's task velocity ``ẋ = ẋ_d(s)`` (``speed·(p'(s), 0)`` for circles and polygons;
no task-space feedback), integrated by an explicit Runge–Kutta method with a
:class:`~repik.simulation.tableaus.Tableau` (``"rk4"``, ``"rk8"``) at fixed steps.

Grid. Every cycle takes ``steps_per_cycle`` steps, split over the path's pieces in
proportion to their lengths (at least one each, rounded by largest remainders) and
equal within a piece, so every breakpoint is a step boundary: no step straddles a
polygon corner where ``ẋ`` jumps, and the stages of a step evaluate its own piece's
tangent at ``s + c_i Δs``.

Singularities. Each start is checked at ``q0`` and after every step (``margin(q)``
below ``singularity_tol``, or a non-finite state, as the adaptive simulator's event),
and a stage whose ``G`` raises :class:`numpy.linalg.LinAlgError` or gives a non-finite
``q̇`` fails its step. A failing start is *flagged* and frozen at the last regular
state, its error (a :class:`~repik.errors.KinematicSingularityError` or
:class:`~repik.errors.AlgorithmicSingularityError`, by the smaller margin there)
recorded; it is evaluated no further, so the other starts run exactly as they would
alone (the batch of one gives the same numbers, to the bit).

Joint limits. Where the arm has position limits, ``limit_step`` flags, per start, the
first step after which a joint lies beyond one (the start runs on): both kernels check
after every step.

Backends. ``"numpy"`` evaluates ``inverse._evaluate`` on the whole batch, so it
serves every :class:`~repik.inverses.base.GeneralizedInverse`; ``"compiled"`` calls the
kernel of :func:`repik.fast.compiled` (Numba) with the same contract as
:func:`explicit_rk_numpy`; ``"auto"`` takes the compiled kernel where one exists.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from repik._validation import FloatArray, as_batch, count, freeze_arrays, positive
from repik.errors import (
    AlgorithmicSingularityError,
    InputError,
    KinematicSingularityError,
    PathError,
    SingularityError,
    UnknownNameError,
)
from repik.inverses.base import GeneralizedInverse
from repik.limits import (
    MAX_CYCLES,
    MAX_STARTS,
    MAX_STEPS_PER_CYCLE,
    path_speed,
    require_memory,
)
from repik.simulation.budget import batch_bytes
from repik.simulation.checks import check_pair, margins
from repik.simulation.explicit_rk import explicit_rk_numpy, regular
from repik.simulation.paths import IntArray, Path
from repik.simulation.tableaus import TABLEAUS, Tableau

if TYPE_CHECKING:
    from repik.fast import CompiledInverse

BACKENDS = ("auto", "numpy", "compiled")
TRACK_TOL = 1e-4  # m (and rad): the tracking error at a cycle's end that means lost
Kernel = Callable[..., tuple[FloatArray, NDArray[np.int64]]]


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Ends of cycles of ``B`` starts, batch-first float64 (read-only).

    A flagged start's entries from the cycle of its stop on are NaN; ``q_final`` is
    where it stopped (the end of the last cycle for the others).
    """

    inverse: GeneralizedInverse
    path: Path
    q0: FloatArray  # (B, n)
    speed: float
    cycles: int
    method: str
    steps_per_cycle: int
    backend: str  # the one that ran: "numpy" or "compiled"
    end_of_cycle: FloatArray  # (B, cycles, n)
    q_final: FloatArray  # (B, n)
    singular: NDArray[np.bool_]  # (B,)
    s_stop: FloatArray  # (B,) cumulative arclength of the last regular state, NaN if none
    errors: tuple[SingularityError | None, ...]  # (B,)
    q_steps: FloatArray | None  # (B, cycles·steps_per_cycle + 1, n) with record_steps
    limit_step: NDArray[np.int64] | None = None  # (B,) first step beyond a position limit,
    # counted from 0 over all cycles, −1 if none; None for an arm without position limits
    qdot_steps: FloatArray | None = None  # (B, S, n) with record_steps on the compiled
    # backend (S = cycles·steps_per_cycle): the kernel's first stage of step k,
    # G(q_steps[:, k]) xdot_steps[k] + b, the bits of CompiledInverse.velocities at every
    # row before a start's stop (evaluated again for a start the NumPy kernel reran, a
    # singular one), NaN from its stop on. None otherwise.
    xdot_steps: FloatArray | None = None  # (S, m) the ẋ of qdot_steps' first stages

    @property
    def limit_cycle(self) -> NDArray[np.int64] | None:
        """The cycle (from 1) in which each start first crosses a position limit, ``0``
        if it does not: ``(B,)``; ``None`` for an arm without position limits."""
        if self.limit_step is None:
            return None
        per = self.steps_per_cycle
        return np.where(self.limit_step >= 0, self.limit_step // per + 1, 0).astype(np.int64)

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def drift(self) -> FloatArray:
        """``‖q_end(k) − q0‖`` after each cycle ``k``: ``(B, cycles)``, NaN after a stop."""
        return np.asarray(np.linalg.norm(self.end_of_cycle - self.q0[:, None], axis=-1))

    @property
    def steps(self) -> int:
        """Number of steps over all cycles."""
        return self.cycles * self.steps_per_cycle

    @property
    def kinds(self) -> tuple[str | None, ...]:
        """``"kinematic"``, ``"algorithmic"`` or ``"lost"`` (the path, see
        :func:`integrate_batch`) per flagged start, ``None`` for the others."""
        return tuple(_kind(e) for e in self.errors)


def _kind(error: SingularityError | None) -> str | None:
    if error is None:
        return None
    if isinstance(error, AlgorithmicSingularityError):
        return "algorithmic"
    return "kinematic" if isinstance(error, KinematicSingularityError) else "lost"


class Grid(NamedTuple):
    """The corner-aligned steps of one cycle (``S₁ = steps_per_cycle``)."""

    piece: IntArray  # (S₁,) the piece of each step
    s: FloatArray  # (S₁,) arclength within the cycle at the start of each step
    ds: FloatArray  # (S₁,) arclength of each step
    offsets: IntArray  # (pieces + 1,) the index of the first step of each piece


def step_grid(path: Path, steps_per_cycle: int) -> Grid:
    """Split ``steps_per_cycle`` steps over ``path``'s pieces (see the module docstring)."""
    lengths = np.diff(path.breakpoints)
    counts = _allocate(
        lengths, count(steps_per_cycle, "steps_per_cycle", path.n_pieces, MAX_STEPS_PER_CYCLE)
    )
    pieces, starts, widths = [], [], []
    for index, steps in enumerate(counts):
        a, b = path.breakpoints[index], path.breakpoints[index + 1]
        nodes = a + (b - a) * np.arange(steps + 1) / steps
        nodes[-1] = b
        pieces.append(np.full(steps, index, dtype=np.intp))
        starts.append(nodes[:-1])
        widths.append(np.diff(nodes))
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.intp)
    return Grid(np.concatenate(pieces), np.concatenate(starts), np.concatenate(widths), offsets)


def _allocate(lengths: FloatArray, total: int) -> IntArray:
    """``total`` steps in proportion to ``lengths``, at least one each (largest remainders)."""
    share = total * lengths / lengths.sum()
    counts: IntArray = np.maximum(1, np.floor(share)).astype(np.intp)
    while counts.sum() < total:
        counts[int(np.argmax(share - counts))] += 1
    while counts.sum() > total:
        spare = np.where(counts > 1, share - counts, np.inf)
        counts[int(np.argmin(spare))] -= 1
    return counts


def integrate_batch(
    inverse: GeneralizedInverse,
    path: Path,
    q0s: ArrayLike,
    *,
    cycles: int = 1,
    speed: float = 1.0,
    steps_per_cycle: int = 1000,
    method: str = "rk4",
    backend: str = "auto",
    relative: bool = False,
    start_tol: float = 1e-9,
    record_steps: bool = False,
    track_tol: float = TRACK_TOL,
    force_large: bool = False,
) -> BatchResult:
    """Drive ``inverse`` from every start of ``q0s: (B, n)`` around ``path``; see the module.

    Each start's position ``f(q0)`` must be ``path.start`` within ``start_tol`` (m),
    else a :class:`~repik.errors.PathError` naming it; with ``relative`` each start
    follows the path translated to its own tip instead (``ẋ`` is the same, so only
    the check differs). ``record_steps`` keeps the state after every step in
    ``q_steps`` and, on the compiled backend, the first stage of every step in
    ``qdot_steps`` (see :class:`BatchResult`). Singular starts are flagged, not raised
    (see :class:`BatchResult`); so is a start whose state at the end of a cycle is more
    than ``track_tol`` off its task value ``f(q0)``, where the path closes (its fixed
    steps have lost the path: they jumped a singularity between two margin checks, or
    are far too coarse). An inexact inverse (``exact = False``, damped least squares)
    lags the path by design and has no singularity to jump, so it is never flagged for
    that.

    ``B`` ≤ :data:`~repik.limits.MAX_STARTS`, ``cycles`` ≤ :data:`~repik.limits.MAX_CYCLES`,
    ``steps_per_cycle`` ≤ :data:`~repik.limits.MAX_STEPS_PER_CYCLE`; a batch whose arrays
    (:func:`~repik.simulation.budget.batch_bytes`, ``q_steps`` above all) would not fit
    in the free memory is refused before it starts unless ``force_large``.
    """
    arm = check_pair(inverse, path)
    tableau = _tableau(method)
    q0 = _starts(q0s, arm.n)
    speed = path_speed(speed)
    n_cycles = count(cycles, "cycles", 1, MAX_CYCLES)
    grid = step_grid(path, steps_per_cycle)
    per = len(grid.s)
    need = batch_bytes(len(q0), n_cycles, per, arm.n, arm.m, tableau.stages, bool(record_steps))
    require_memory(
        need,
        f"integrate_batch: {len(q0)} start(s) × {n_cycles} cycle(s) × {per} steps_per_cycle"
        + (" with record_steps" if record_steps else ""),
        force=force_large,
    )
    if not relative:
        _check_starts(inverse, path, q0, positive(start_tol, "start_tol"))
    limits = arm.limits
    bounds = limits.position if limits.has_position else None
    crossed = np.full(len(q0), -1, dtype=np.int64)
    xdot, h = _task_velocities(inverse, path, grid, tableau, speed, n_cycles)
    name, kernel = _kernel(inverse, backend, bounds, crossed)
    record_rates = record_steps and name == "compiled"
    rates = np.empty((len(q0), len(h), arm.n)) if record_rates else None
    ends = np.arange(1, n_cycles + 1) * per - 1  # the last step of each cycle
    save = np.arange(len(h)) if record_steps else ends
    states, stop = kernel(q0, xdot, h, tableau.a, tableau.b, save.astype(np.int64), rates=rates)
    states = np.array(states, dtype=np.float64)
    stop = np.array(stop, dtype=np.int64)
    redo = np.flatnonzero(stop >= 0) if name == "compiled" else np.empty(0, dtype=np.intp)
    if redo.size:
        # The compiled kernel only flags; rerun the flagged starts in NumPy for the last
        # regular state and the kind of singularity (rows are independent: the others
        # are unchanged).
        again = explicit_rk_numpy(
            inverse, q0[redo], xdot, h, tableau.a, tableau.b, save.astype(np.int64)
        )
        states[redo], stop[redo] = again[0], again[1]
    q_final = states[:, -1].copy()
    at_ends = np.flatnonzero(np.isin(save, ends))  # the saved entries at the cycle ends
    lost, gap = _lost_track(
        inverse, q0, states[:, at_ends], ends, stop, positive(track_tol, "track_tol")
    )
    for i in np.flatnonzero(lost >= 0):
        stop[i] = lost[i] * per
        q_final[i] = q0[i] if lost[i] == 0 else states[i, at_ends[lost[i] - 1]]
    states[(stop[:, None] >= 0) & (save[None, :] >= stop[:, None])] = np.nan
    s_steps = (np.arange(n_cycles)[:, None] * path.length + grid.s[None, :]).ravel()
    s_stop = np.where(stop >= 0, s_steps[np.maximum(stop, 0)], np.nan)
    errors = tuple(
        None
        if j < 0
        else _lost_error(q_final[i], float(s_stop[i]), int(lost[i]), gap[i], track_tol)
        if lost[i] >= 0
        else _error(inverse, path, q_final[i], float(s_stop[i]), int(j), h)
        for i, j in enumerate(stop)
    )
    q_steps = np.concatenate([q0[:, None], states], axis=1) if record_steps else None
    if rates is not None and q_steps is not None and (redo.size or np.any(stop >= 0)):
        _first_stages_again(inverse, q_steps, xdot[:, 0], rates, stop, redo)
    return BatchResult(
        inverse,
        path,
        q0.copy(),
        speed,
        n_cycles,
        tableau.name,
        per,
        name,
        states[:, at_ends],
        q_final,
        stop >= 0,
        s_stop,
        errors,
        q_steps,
        None if bounds is None else crossed,
        rates,
        None if rates is None else np.ascontiguousarray(xdot[:, 0]),
    )


def _first_stages_again(
    inverse: GeneralizedInverse,
    q_steps: FloatArray,
    xdot: FloatArray,
    rates: FloatArray,
    stop: NDArray[np.int64],
    redo: NDArray[np.intp],
) -> None:
    """The recorded first stages ``rates`` after the stops: NaN from each stopped start's
    stop on; and for the starts ``redo`` whose states the NumPy kernel reran (the ones
    the compiled kernel flagged), evaluated again before their stop, or at every step
    where the rerun found none (:meth:`CompiledInverse.velocities`, the kernel's
    arithmetic, at ``q_steps``). A start stopped for losing track keeps the kernel's
    states, so its values before the stop stand."""
    steps = rates.shape[1]
    after = np.arange(steps)[None, :] >= stop[:, None]
    rates[(stop[:, None] >= 0) & after] = np.nan
    limit = np.where(stop[redo] >= 0, stop[redo], steps)
    before = np.arange(steps)[None, :] < limit[:, None]
    before &= np.all(np.isfinite(q_steps[redo, :steps]), axis=-1)
    starts, rows = np.nonzero(before)
    if rows.size:
        compiled = _compiled(inverse)
        assert compiled is not None  # it ran the batch
        again = compiled.velocities(q_steps[redo[starts], rows], xdot[rows])
        rates[redo[starts], rows] = again


def _lost_track(
    inverse: GeneralizedInverse,
    q0: FloatArray,
    cycle_ends: FloatArray,
    ends: IntArray,
    stop: NDArray[np.int64],
    tol: float,
) -> tuple[NDArray[np.intp], FloatArray]:
    """The first cycle whose end is more than ``tol`` off the start's task value ``f(q0)``
    (the path closes there) among those finished before any stop, ``−1`` if none, and
    that distance (NaN if none): ``(B,)`` each."""
    arm = inverse.manipulator
    if not inverse.exact:  # it lags the path by design (see integrate_batch)
        return np.full(len(q0), -1, dtype=np.intp), np.full(len(q0), np.nan)
    finished = (stop[:, None] < 0) | (ends[None, :] < stop[:, None])
    with np.errstate(all="ignore"):
        gap = arm._task_error(cycle_ends, arm._fk(q0)[:, None])
    off = finished & ~(gap <= tol)
    first = np.where(off.any(axis=1), np.argmax(off, axis=1), -1).astype(np.intp)
    return first, np.where(first >= 0, gap[np.arange(len(first)), np.maximum(first, 0)], np.nan)


def _tableau(method: str) -> Tableau:
    if method not in TABLEAUS:
        raise UnknownNameError("fixed-step method", method, TABLEAUS)
    return TABLEAUS[method]


def _starts(q0s: ArrayLike, n: int) -> FloatArray:
    wrong = f"q0s must have shape (B, {n}) with 1 ≤ B ≤ {MAX_STARTS}, got"
    if isinstance(q0s, np.ndarray) and q0s.ndim == 2 and q0s.shape[0] > MAX_STARTS:
        raise InputError(f"{wrong} {q0s.shape}")  # before its values are read
    q0 = as_batch(q0s, "q0s", (n,))
    if q0.ndim != 2 or not 1 <= q0.shape[0] <= MAX_STARTS:
        raise InputError(f"{wrong} {q0.shape}")
    return np.ascontiguousarray(q0, dtype=np.float64)


def _check_starts(inverse: GeneralizedInverse, path: Path, q0: FloatArray, tol: float) -> None:
    arm = inverse.manipulator
    p = arm._fk(q0)[:, : arm.position_dim]
    gaps = np.linalg.norm(p - path.start, axis=-1)
    if np.any(gaps > tol):
        i = int(np.argmax(gaps))
        raise PathError(
            f"q0s[{i}] puts the end effector at {np.array2string(p[i], precision=9)} but the "
            f"path starts at {np.array2string(path.start, precision=9)} (distance "
            f"{gaps[i]:.3g} m > start_tol = {tol:g}); pass relative=True to follow the path "
            "from each start's own tip"
        )


def _task_velocities(
    inverse: GeneralizedInverse,
    path: Path,
    grid: Grid,
    tableau: Tableau,
    speed: float,
    cycles: int,
) -> tuple[FloatArray, FloatArray]:
    """``ẋ`` at every stage of every step ``(S, s, m)`` and the step times ``h: (S,)``."""
    s_stage = grid.s[:, None] + tableau.c[None, :] * grid.ds[:, None]
    piece = np.broadcast_to(grid.piece[:, None], s_stage.shape)
    xdot = path._task_velocity(piece, s_stage, speed, inverse.m)
    return np.tile(xdot, (cycles, 1, 1)), np.tile(grid.ds / speed, cycles)


def _kernel(
    inverse: GeneralizedInverse,
    backend: str,
    bounds: FloatArray | None = None,
    crossed: NDArray[np.int64] | None = None,
) -> tuple[str, Kernel]:
    """The backend that will run and its ``explicit_rk(q0, xdot, h, a, b, save, rates)``;
    both kernels flag position-limit crossings in ``crossed`` where ``bounds`` are
    given; the compiled one records each step's first stage into ``rates`` where it is
    not ``None`` (the NumPy one takes only ``None``)."""
    if backend not in BACKENDS:
        raise UnknownNameError("backend", backend, BACKENDS)
    if backend != "numpy":
        compiled = _compiled(inverse)
        if compiled is not None:

            def compiled_kernel(
                *args: Any, rates: FloatArray | None
            ) -> tuple[FloatArray, NDArray[np.int64]]:
                return compiled.explicit_rk(
                    *args, bounds=bounds, crossed=crossed, first_stage=rates
                )

            return "compiled", compiled_kernel
        if backend == "compiled":
            from repik.fast.compiled import unsupported  # loads numba, as _compiled did

            raise InputError(
                f"backend 'compiled': no compiled kernel for {inverse!r} "
                f"({unsupported(inverse)}); use backend 'auto' or 'numpy'"
            )

    def numpy_kernel(*args: Any, rates: None) -> tuple[FloatArray, NDArray[np.int64]]:
        return explicit_rk_numpy(inverse, *args, bounds=bounds, crossed=crossed)

    return "numpy", numpy_kernel


def _compiled(inverse: GeneralizedInverse) -> CompiledInverse | None:
    """``repik.fast.compiled(inverse)``: ``None`` where it does not support ``inverse``."""
    # Imported here, not at the top, so that ``import repik`` does not import numba.
    from repik.fast import compiled

    return compiled(inverse)


def _lost_error(q: FloatArray, s: float, cycle: int, gap: float, tol: float) -> SingularityError:
    return SingularityError(
        f"lost the path in cycle {cycle + 1}: at its end the task is {gap:.3g} off f(q0) "
        f"(> track_tol = {tol:g}) although the path closes there; the fixed steps crossed a "
        "singularity between two checks or are too coarse (more steps_per_cycle). "
        f"Last good state at s = {s:.9g} m, q = {np.array2string(q, precision=9, separator=', ')}",
        q=q.copy(),
        s=s,
    )


def _error(
    inverse: GeneralizedInverse, path: Path, q: FloatArray, s: float, step: int, h: FloatArray
) -> SingularityError:
    """The error of a start frozen at ``q`` (cumulative arclength ``s``) by step ``step``."""
    cycle, s_in = divmod(s, path.length)
    where = (
        f"at s = {s:.9g} m (cycle {int(cycle) + 1}, s = {s_in:.9g} m into it), "
        f"q = {np.array2string(q, precision=9, separator=', ')}"
    )
    if not np.all(np.isfinite(q)):  # a kernel that did not keep the last regular state
        return KinematicSingularityError(
            f"singularity in fixed step {step}, {where} (the kernel kept no regular state)",
            q=q.copy(),
            s=s,
        )
    reason = (
        f"fixed step {step} of {float(h[step]):.3g} s fails: the next state's margin is below "
        "singularity_tol or q̇ is not finite"
        if regular(inverse, q[None])[0]
        else "at the start configuration"
    )
    values = margins(inverse, q)
    if len(values) == 2 and values[1] < values[0]:
        return AlgorithmicSingularityError(
            f"algorithmic singularity {where}: |n_J·v|/‖v‖ = {values[1]:.2e}, the augmented "
            f"Jacobian is singular ({reason})",
            q=q.copy(),
            s=s,
        )
    return KinematicSingularityError(
        f"kinematic singularity {where}: σ_min/σ_max = {values[0]:.2e}, J loses rank ({reason})",
        q=q.copy(),
        s=s,
    )
