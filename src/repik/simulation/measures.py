"""The same measures for every control, cycle by cycle: :func:`cycle_measures`.

For each completed cycle ``k`` of a :class:`~repik.simulation.result.SimulationResult`
(``T`` its duration, ``q̇`` the result's ``joint_velocity``, i.e. whatever the control
commanded, ``ẋ`` the result's ``task_velocity``):

- ``effort`` ``E_k = ∮ ‖q̇‖² dt`` (rad²/s for R joints);
- ``excess_effort`` ``X_k = ∮ ‖q̇ − G_d(q) ẋ‖² dt``: how much the control moves the
  joints beyond the desired inverse ``G_d`` (the pseudoinverse unless given) at the same
  configurations and the same task velocity. For an exact inverse (``J q̇ = ẋ``) and
  ``G_d = J⁺``, ``q̇ − J⁺ẋ`` lies in the null space of ``J``, so ``E = ∮‖J⁺ẋ‖² dt + X``
  and ``X = 0`` exactly for the pseudoinverse itself. With task feedback ``ẋ`` is the
  closed-loop ``ẋ_d + K e`` the control was given, so ``G_d`` is compared on the same
  command;
- ``cycle_change`` ``‖q_k − q_{k−1}‖`` (``q₀`` the start): a control that settles onto a
  limit cycle has a vanishing cycle change but a constant ``drift`` ``‖q_k − q₀‖``;
- ``max_tracking_error`` and ``max_joint_speed``: the largest ``task_error`` and
  ``‖q̇‖`` over the cycle's samples.

Where ``G_d`` is singular (``margin`` below its ``singularity_tol``) at a sample of a
cycle, that cycle's excess effort is NaN (``null`` in :meth:`CycleMeasures.summary`).

Quadrature: each piece of each cycle is integrated on its own uniform time grid by
Gregory's rule of order 8 (:mod:`repik.simulation.quadrature`), so the jumps of ``ẋ`` at
polygon corners never enter a rule: the error is ``O(h⁸)`` in the sample spacing ``h``
of a piece, below ``1e-12`` relative at the adaptive simulator's 200 samples per piece
on the examples (``tests/simulation/test_measures.py``). The samples themselves are as
accurate as the integration.

:func:`batch_measures` gives the same measures for every start of a fixed-step
:class:`~repik.simulation.batch.BatchResult` recorded with ``record_steps``, from its
step boundaries: for each start they equal those of
:func:`~repik.simulation.fixed.simulate_fixed` from that start (the same samples), with
the compiled kernels evaluating ``G`` and ``G_d``, and the tracking error
(:mod:`repik.fast.task_error`, serial chains), where the batch ran compiled.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray, freeze_arrays
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.simulation.batch import BatchResult, step_grid
from repik.simulation.paths import Path
from repik.simulation.quadrature import uniform_weights
from repik.simulation.result import SimulationResult

if TYPE_CHECKING:
    from repik.fast import CompiledInverse

__all__ = ["RESULT_KEYS", "CycleMeasures", "batch_measures", "cycle_measures", "run_weights"]

RESULT_KEYS = ("effort", "excess_effort", "cycle_change", "max_tracking_error")


@dataclass(frozen=True, eq=False)
class CycleMeasures:
    """The measures of each completed cycle (see the module): ``(cycles,)`` each for one
    run, ``(B, cycles)`` for a batch (NaN from a start's stop on)."""

    desired: str  # the name of G_d
    effort: FloatArray  # ∮‖q̇‖² dt
    excess_effort: FloatArray  # ∮‖q̇ − G_d(q)ẋ‖² dt
    cycle_change: FloatArray  # ‖q_k − q_{k−1}‖
    drift: FloatArray  # ‖q_k − q_0‖
    max_tracking_error: FloatArray
    max_joint_speed: FloatArray

    def __post_init__(self) -> None:
        freeze_arrays(self)

    def summary(self) -> dict[str, Any]:
        """The keys of :data:`RESULT_KEYS` as lists of floats, one per cycle (``None``
        for NaN)."""
        return {
            key: [float(v) if np.isfinite(v) else None for v in getattr(self, key)]
            for key in RESULT_KEYS
        }


def cycle_measures(
    result: SimulationResult, desired: GeneralizedInverse | None = None
) -> CycleMeasures:
    """The measures of every completed cycle of ``result`` against ``desired`` (the
    pseudoinverse of the result's arm when ``None``); see the module.

    ``desired`` must be an inverse of an arm with the same ``n`` and ``m`` (an
    :class:`~repik.errors.InputError` otherwise).
    """
    G_d = _desired(result.inverse, desired)
    cycles = result.cycles
    done = result.cycle_index < cycles
    q, qdot = result.q[done], result.joint_velocity[done]
    index = result.cycle_index[done]
    with np.errstate(all="ignore"):
        wanted = np.einsum("kam,km->ka", G_d._evaluate(q), result.task_velocity[done])
        singular = ~(np.asarray(G_d.margin(q)) >= G_d.singularity_tol)
    excess = np.where(singular, 0.0, np.sum((qdot - wanted) ** 2, axis=-1))
    w = run_weights(
        result.t[done], result.cycle_index[done] * result.path.n_pieces + result.piece_index[done]
    )
    ends = np.vstack([result.q0, result.end_of_cycle])
    return CycleMeasures(
        desired=G_d.name,
        effort=_per_cycle(w * np.sum(qdot**2, axis=-1), index, cycles),
        excess_effort=np.where(
            np.bincount(index, singular, cycles) > 0, np.nan, _per_cycle(w * excess, index, cycles)
        ),
        cycle_change=np.linalg.norm(np.diff(ends, axis=0), axis=-1),
        drift=result.drift,
        max_tracking_error=_cycle_max(result.tracking_error[done], index, cycles),
        max_joint_speed=_cycle_max(result.joint_speed[done], index, cycles),
    )


def batch_measures(
    batch: BatchResult, desired: GeneralizedInverse | None = None, *, track_stride: int = 1
) -> CycleMeasures:
    """The measures of every start and cycle of ``batch`` (``record_steps``) against
    ``desired`` (the pseudoinverse when ``None``): ``(B, cycles)`` each, NaN for the
    cycles from a start's stop on; see the module.

    Each start's desired task ``x_d`` (for the tracking error) is the path's, with the
    start's own held orientation and translated to its own tip (as ``relative`` batches
    run; for starts on the path's start this is the path itself). ``ẋ`` is the path's:
    batches run open loop.
    """
    if batch.q_steps is None:
        raise InputError("batch_measures needs a batch run with record_steps=True")
    arm, path, speed = batch.inverse.manipulator, batch.path, batch.speed
    G_d = _desired(batch.inverse, desired)
    rows, s_local, piece = _cycle_samples(path, batch.steps_per_cycle)
    w = run_weights(s_local / speed, piece)
    xdot = path.task_velocity(s_local, speed, arm.m, piece)
    tracked = np.flatnonzero(
        (np.arange(len(rows)) % max(1, track_stride) == 0) | _piece_ends(piece)
    )
    x_d = _start_tasks(batch, s_local[tracked], piece[tracked])  # (B, N', m)
    B, cycles, N = len(batch.q0), batch.cycles, len(rows)
    out = {key: np.full((B, cycles), np.nan) for key in ("E", "X", "track", "speed")}
    fast = _fast(batch, batch.inverse), _fast(batch, G_d)
    same = fast[0] is not None and fast[1] is not None and fast[0].same_kernel(fast[1])
    span = N > 0 and bool(np.array_equal(rows, np.arange(rows[0], rows[0] + N)))
    recorded = _recorded(batch, fast[0], rows, xdot)
    for k in range(cycles):
        first = k * batch.steps_per_cycle
        if span:  # one run of rows (a single piece): a view, not a copy
            q = batch.q_steps[:, first + rows[0] : first + rows[0] + N]  # (B, N, n)
        else:
            q = batch.q_steps[:, first + rows]
        live = np.flatnonzero(np.all(np.isfinite(q), axis=(1, 2)))
        if not live.size:
            break
        every = live.size == B
        q_live, x_live = (q, x_d) if every else (q[live], x_d[live])
        if recorded is None or not same:
            Q, X = q_live.reshape(-1, arm.n), np.tile(xdot, (live.size, 1))
        if recorded is None:
            qdot = _velocities(batch.inverse, fast[0], Q, X).reshape(live.size, N, arm.n)
        else:
            qdot = _reuse(batch.inverse, fast[0], q_live, xdot, recorded, first, live, every)
        # Where G_d is the control's own kernel (the pseudoinverse's map), the same bits.
        wanted = qdot if same else _velocities(G_d, fast[1], Q, X).reshape(live.size, N, arm.n)
        # Row by row, not ``@ w``: BLAS blocks a matrix product by the batch size, and
        # a start's numbers must not depend on the batch around it.
        squared = np.sum(qdot**2, axis=-1)  # ‖q̇‖², whose root is np.linalg.norm's
        out["E"][live, k] = np.sum(squared * w, axis=-1)
        out["X"][live, k] = np.sum(np.sum((qdot - wanted) ** 2, axis=-1) * w, axis=-1)
        out["speed"][live, k] = np.sqrt(squared).max(axis=-1)
        out["track"][live, k] = _max_tracking(batch, x_live, first + rows[tracked], live)
    ends = np.concatenate([batch.q0[:, None], batch.end_of_cycle], axis=1)
    return CycleMeasures(
        desired=G_d.name,
        effort=out["E"],
        excess_effort=out["X"],
        cycle_change=np.linalg.norm(np.diff(ends, axis=1), axis=-1),
        drift=batch.drift,
        max_tracking_error=out["track"],
        max_joint_speed=out["speed"],
    )


def _cycle_samples(
    path: Path, steps_per_cycle: int
) -> tuple[NDArray[np.intp], FloatArray, NDArray[np.intp]]:
    """The samples of one cycle of a fixed-step run, as :func:`simulate_fixed` takes
    them: the step boundaries of each piece, both ends included, as rows of a cycle's
    states, arclengths within the cycle, and pieces: ``(N,)`` each."""
    grid = step_grid(path, steps_per_cycle)
    rows, s, piece = [], [], []
    for index in range(path.n_pieces):
        first, last = grid.offsets[index], grid.offsets[index + 1]
        rows.append(np.arange(first, last + 1))
        s.append(np.append(grid.s[first:last], path.breakpoints[index + 1]))
        piece.append(np.full(last + 1 - first, index, dtype=np.intp))
    return np.concatenate(rows), np.concatenate(s), np.concatenate(piece)


def _piece_ends(piece: NDArray[np.intp]) -> NDArray[np.bool_]:
    """The first and last sample of each run of equal ``piece``: ``(N,)``."""
    change = np.diff(piece) != 0
    return np.asarray(np.concatenate([[True], change]) | np.concatenate([change, [True]]))


def _start_tasks(batch: BatchResult, s: FloatArray, piece: NDArray[np.intp]) -> FloatArray:
    """Each start's desired task at the samples ``s: (N,)``: the path with the start's
    held orientation, translated to its tip: ``(B, N, m)``."""
    arm, path = batch.inverse.manipulator, batch.path
    x0 = arm._fk(batch.q0)
    if path.dim == arm.m or np.ptp(x0[:, path.dim :], axis=0).max() == 0.0:
        x_d = np.repeat(path.task_value(s, x0[0, path.dim :], piece)[None], len(x0), axis=0)
    else:
        x_d = path.task_values(s, x0[:, path.dim :], piece)
    x_d[..., : path.dim] += (x0[:, : path.dim] - path.start)[:, None]
    return np.asarray(x_d)


def _desired(
    inverse: GeneralizedInverse, desired: GeneralizedInverse | None
) -> GeneralizedInverse:
    """``desired``, or the pseudoinverse of ``inverse``'s arm, checked against its sizes."""
    arm = inverse.manipulator
    G_d = Pseudoinverse(arm) if desired is None else desired
    if (G_d.n, G_d.m) != (arm.n, arm.m):
        raise InputError(
            f"desired inverse {G_d!r} is for n = {G_d.n}, m = {G_d.m}; the simulation's arm "
            f"has n = {arm.n}, m = {arm.m}"
        )
    if G_d.affine:
        raise InputError(
            f"desired inverse {G_d.name!r} is an affine control q̇ = G ẋ + b(q); the excess "
            "effort is measured against an inverse q̇ = G_d ẋ"
        )
    return G_d


def _fast(batch: BatchResult, inverse: GeneralizedInverse) -> CompiledInverse | None:
    """The compiled form of ``inverse`` where ``batch`` ran compiled and one exists."""
    if batch.backend != "compiled":
        return None
    from repik.fast import compiled  # here, not at the top: importing repik.fast loads numba

    return compiled(inverse)


def _max_tracking(
    batch: BatchResult, x_d: FloatArray, samples: NDArray[np.intp], live: NDArray[np.intp]
) -> FloatArray:
    """The largest task error of each start ``live`` over the recorded steps ``samples``
    (``x_d: (len(live), len(samples), m)``): compiled where the batch ran compiled and
    the arm is a serial chain (:mod:`repik.fast.task_error`), else the arm's own."""
    arm = batch.inverse.manipulator
    assert batch.q_steps is not None
    if batch.backend == "compiled":
        from repik.fast.task_error import max_task_errors  # here: repik.fast loads numba

        worst = max_task_errors(arm, batch.q_steps, x_d, samples, live)
        if worst is not None:
            return worst
    q = batch.q_steps[live[:, None], samples]
    return np.asarray(arm._task_error(q, x_d).max(axis=-1))


class _Recorded(NamedTuple):
    """The kernel's first stages that :func:`batch_measures` may take for its samples."""

    rates: FloatArray  # (B, S, n) the batch's qdot_steps
    rows: NDArray[np.intp]  # (N,) the samples' rows of a cycle
    usable: NDArray[np.bool_]  # (N,) the samples whose ẋ bits are the first stage's


def _recorded(
    batch: BatchResult, fast: CompiledInverse | None, rows: NDArray[np.intp], xdot: FloatArray
) -> _Recorded | None:
    """The recorded first stages where they are the measures' ``G(q) ẋ + b``, ``None``
    where none is: the batch must have run the same compiled kernel (``fast``) and
    recorded them, and a sample is usable only where its ``ẋ`` is the first stage's bit
    for bit (not at a piece's end, whose ``ẋ`` is its own piece's tangent at the
    breakpoint while the step there starts the next piece) and its row is a step's start
    (not a cycle's last state), in every cycle. The state bits are the same
    (``q_steps`` is the kernel's), and so is the arithmetic
    (:meth:`CompiledInverse.explicit_rk`'s ``first_stage``)."""
    rates, xs = batch.qdot_steps, batch.xdot_steps
    if fast is None or rates is None or xs is None or not rows.size:
        return None
    per, m = batch.steps_per_cycle, xs.shape[-1]
    cycle_bits = np.ascontiguousarray(xs).view(np.uint64).reshape(batch.cycles, per, m)
    if not np.array_equal(cycle_bits, np.broadcast_to(cycle_bits[0], cycle_bits.shape)):
        return None  # (each cycle's schedule is the first's: the measures take one)
    inside = rows < per  # a step of the cycle starts there
    bits = np.ascontiguousarray(xdot).view(np.uint64) == cycle_bits[0][np.where(inside, rows, 0)]
    usable = inside & np.all(bits, axis=-1)
    return _Recorded(rates, rows, usable) if usable.any() else None


def _reuse(
    inverse: GeneralizedInverse,
    fast: CompiledInverse | None,
    q: FloatArray,
    xdot: FloatArray,
    recorded: _Recorded,
    first: int,
    live: NDArray[np.intp],
    every: bool,
) -> FloatArray:
    """``_velocities`` of the states ``q: (live, N, n)`` at the samples' ``ẋ``
    (``xdot: (N, m)``), ``(live, N, n)``, for the cycle whose first step is ``first``:
    the recorded first stages at the usable samples (a live start's cycle lies before
    its stop, where they are :meth:`CompiledInverse.velocities`' bits at its
    ``q_steps``), the other samples evaluated."""
    N, n = len(recorded.rows), q.shape[-1]
    rows = first + np.where(recorded.usable, recorded.rows, 0)
    rates = recorded.rates[:, rows] if every else recorded.rates[live[:, None], rows]
    qdot = np.ascontiguousarray(rates)  # (live, N, n), a copy
    redo = np.flatnonzero(~recorded.usable)
    if redo.size:  # (the rows of each start in turn, as the flat order of q)
        Q, X = q[:, redo].reshape(-1, n), np.tile(xdot[redo], (len(live), 1))
        qdot[:, redo] = _velocities(inverse, fast, Q, X).reshape(len(live), redo.size, n)
    return np.asarray(qdot.reshape(len(live), N, n))


def _velocities(
    inverse: GeneralizedInverse, fast: CompiledInverse | None, q: FloatArray, xdot: FloatArray
) -> FloatArray:
    """The control's ``G(q) ẋ + b(q)`` row by row, ``(K, n), (K, m) → (K, n)``; NaN where
    ``G`` is singular."""
    if fast is not None:
        return fast.velocities(q, xdot)
    with np.errstate(all="ignore"):
        qdot = inverse._velocity(q, xdot)
        singular = ~(np.asarray(inverse.margin(q)) >= inverse.singularity_tol)
    qdot[singular] = np.nan
    return np.asarray(qdot)


def run_weights(t: FloatArray, label: NDArray[np.intp]) -> FloatArray:
    """Quadrature weights ``(K,)`` for samples at times ``t: (K,)`` in contiguous runs of
    equal ``label: (K,)`` (one run per piece and cycle), each run integrated on its own
    by :func:`~repik.simulation.quadrature.uniform_weights` (a run of zero duration, or of
    one sample, weighs nothing)."""
    w = np.zeros(len(t))
    cuts = np.flatnonzero(np.diff(label)) + 1
    for run in np.split(np.arange(len(t)), cuts):
        if run.size > 1 and t[run[-1]] > t[run[0]]:
            w[run] = uniform_weights(t[run])
    return w


def _per_cycle(values: FloatArray, index: NDArray[np.intp], cycles: int) -> FloatArray:
    return np.asarray(np.bincount(index, weights=values, minlength=cycles)[:cycles])


def _cycle_max(values: FloatArray, index: NDArray[np.intp], cycles: int) -> FloatArray:
    out = np.full(cycles, -np.inf)
    np.maximum.at(out, index, values)
    return out
