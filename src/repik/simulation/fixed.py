"""One start at fixed steps, sampled like the adaptive simulator: :func:`simulate_fixed`.

The counterpart of :func:`~repik.simulation.simulate.simulate` for the fixed-step
methods (:mod:`repik.simulation.tableaus`): the same ODE on the same corner-aligned
grid as :func:`~repik.simulation.batch.integrate_batch` (a batch of one), returned
as a :class:`~repik.simulation.result.SimulationResult` whose samples are the step
boundaries, both ends of every piece included, so everything that reads simulations
(``repik run``'s results and figures) reads it too.

Joint limits are checked at the step boundaries: the first step after which a joint
lies beyond a position limit (:attr:`~repik.simulation.batch.BatchResult.limit_step`)
and the first sample whose joint speed exceeds a speed limit; with ``stop_at_limit``
the run ends at that step's end, as the adaptive simulator's does at its event.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_vector, count, positive
from repik.errors import UnknownNameError
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_CYCLES, path_speed, require_memory
from repik.simulation.batch import integrate_batch, step_grid
from repik.simulation.budget import fixed_bytes
from repik.simulation.checks import Setup, check_pair, check_start
from repik.simulation.paths import Path
from repik.simulation.result import Piece, SimulationResult, assemble
from repik.simulation.tableaus import TABLEAUS
from repik.simulation.watch import LimitReport, Violation, position_crossing, velocity_crossing


def simulate_fixed(
    inverse: GeneralizedInverse,
    path: Path,
    q0: ArrayLike,
    *,
    cycles: int = 1,
    speed: float = 1.0,
    method: str = "rk4",
    steps_per_cycle: int = 1000,
    backend: str = "auto",
    start_tol: float = 1e-9,
    stop_at_limit: bool = True,
    force_large: bool = False,
) -> SimulationResult:
    """Drive ``inverse`` from ``q0: (n,)`` around ``path`` at fixed steps.

    Arguments and errors as for :func:`~repik.simulation.simulate.simulate` (a
    :class:`~repik.errors.SingularityError` where the control breaks down), with the
    fixed-step ``method`` (``"rk4"`` or ``"rk8"``), ``steps_per_cycle`` and ``backend``
    of :func:`~repik.simulation.batch.integrate_batch`. ``rtol`` and ``atol`` of the
    result are NaN (no tolerance applies); ``nfev`` counts the stage evaluations.
    With ``stop_at_limit`` the run ends at the first step beyond a position limit.
    A run whose recorded steps (:func:`~repik.simulation.budget.fixed_bytes`) would not
    fit in the free memory is refused before it starts unless ``force_large``.
    """
    arm = check_pair(inverse, path)
    q_start = as_vector(q0, "q0", arm.n)
    n_cycles = count(cycles, "cycles", 1, MAX_CYCLES)
    grid = step_grid(path, steps_per_cycle)
    if method not in TABLEAUS:
        raise UnknownNameError("fixed-step method", method, TABLEAUS)
    per = len(grid.s)
    need = fixed_bytes(n_cycles, per, path.n_pieces, arm.n, arm.m, arm.r, TABLEAUS[method].stages)
    what = f"simulate_fixed: {n_cycles} cycle(s) × {per} steps_per_cycle"
    require_memory(need, what, force=force_large)
    setup = Setup(
        inverse,
        path,
        path_speed(speed),
        method,
        float("nan"),
        float("nan"),
        2,
        hold=arm._fk(q_start)[arm.position_dim :],
    )
    check_start(setup, q_start, positive(start_tol, "start_tol"))
    batch = integrate_batch(
        inverse,
        path,
        q_start[None],
        cycles=n_cycles,
        speed=speed,
        steps_per_cycle=steps_per_cycle,
        method=method,
        backend=backend,
        start_tol=start_tol,
        record_steps=True,
        force_large=force_large,
    )
    error = batch.errors[0]
    if error is not None:
        raise error
    assert batch.q_steps is not None
    q, per_cycle = batch.q_steps[0], len(grid.s)
    step = -1 if batch.limit_step is None else int(batch.limit_step[0])
    stop_row = step + 1 if stop_at_limit and step >= 0 else None  # the state after it
    pieces, completed, crossing = [], 0, None
    for cycle in range(n_cycles):
        for index in range(path.n_pieces):
            first, last = grid.offsets[index], grid.offsets[index + 1]
            s_local = np.append(grid.s[first:last], path.breakpoints[index + 1])
            rows = cycle * per_cycle + np.arange(first, last + 1)
            keep = rows <= (rows[-1] if stop_row is None else stop_row)
            pieces.append(Piece(cycle, index, s_local[keep], np.array(q[rows[keep]])))
            if not keep[-1] or rows[-1] == stop_row:  # the crossing ends this cycle too
                crossing = cycle * path.length + float(s_local[keep][-1])
                break
        if crossing is not None:
            break
        completed += 1
    result = assemble(setup, q_start, completed, pieces, batch.steps * TABLEAUS[method].stages)
    return replace(result, limits=_report(result, step, per_cycle, grid.s, stop_row is not None))


def _report(
    result: SimulationResult, step: int, per_cycle: int, s_grid: FloatArray, stopped: bool
) -> LimitReport:
    """The limits of a fixed-step run whose first step beyond a position limit is ``step``
    (``−1`` if none); speed limits are read at the samples."""
    arm = result.inverse.manipulator
    limits, path, speed = arm.limits, result.path, result.speed
    found: list[Violation] = []
    if step >= 0:
        cycle, (whole, local) = step // per_cycle, divmod(step + 1, per_cycle)
        s_end = whole * path.length + float(s_grid[local])  # where the step ends
        q_after = result.q[-1] if stopped else arm.check_q(_state_at(result, s_end))
        j, bound = position_crossing(limits, q_after)
        found.append(
            Violation(cycle + 1, s_end / speed, s_end, arm.joint_names[j], bound, "position")
        )
    ratio = None
    if limits.velocity is not None:
        ratios = limits.velocity_ratio(result.joint_velocity)
        ratio = float(ratios.max())
        over = np.flatnonzero(ratios.max(axis=-1) > 1)
        if over.size:
            k = int(over[0])
            j, bound = velocity_crossing(limits, result.joint_velocity[k])
            s_k = float(result.s[k])
            cycle = int(result.cycle_index[k])
            found.append(
                Violation(cycle + 1, s_k / speed, s_k, arm.joint_names[j], bound, "velocity")
            )
    margin = float(limits.position_margin(result.q).min()) if limits.has_position else None
    first = min(found, key=lambda v: v.time_s) if found else None
    return LimitReport(first, margin, ratio, found[0] if stopped else None)


def _state_at(result: SimulationResult, s: float) -> FloatArray:
    """The sample at cumulative arclength ``s`` (a step boundary)."""
    return np.asarray(result.q[int(np.argmin(np.abs(result.s - s)))])
