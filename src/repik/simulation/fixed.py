"""One start at fixed steps, sampled like the adaptive simulator: :func:`simulate_fixed`.

The counterpart of :func:`~repik.simulation.simulate.simulate` for the fixed-step
methods (:mod:`repik.simulation.tableaus`): the same ODE on the same corner-aligned
grid as :func:`~repik.simulation.batch.integrate_batch` (a batch of one), returned
as a :class:`~repik.simulation.result.SimulationResult` whose samples are the step
boundaries, both ends of every piece included, so everything that reads simulations
(``repik run``'s results and figures) reads it too.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import as_vector, count, positive
from repik.inverses.base import GeneralizedInverse
from repik.simulation.batch import integrate_batch, step_grid
from repik.simulation.checks import Setup, check_pair, check_start
from repik.simulation.paths import Path
from repik.simulation.result import Piece, SimulationResult, assemble
from repik.simulation.tableaus import TABLEAUS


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
) -> SimulationResult:
    """Drive ``inverse`` from ``q0: (n,)`` around ``path`` at fixed steps.

    Arguments and errors as for :func:`~repik.simulation.simulate.simulate` (a
    :class:`~repik.errors.SingularityError` where the control breaks down), with the
    fixed-step ``method`` (``"rk4"`` or ``"rk8"``), ``steps_per_cycle`` and ``backend``
    of :func:`~repik.simulation.batch.integrate_batch`. ``rtol`` and ``atol`` of the
    result are NaN (no tolerance applies); ``nfev`` counts the stage evaluations.
    """
    arm = check_pair(inverse, path)
    q_start = as_vector(q0, "q0", arm.n)
    n_cycles = count(cycles, "cycles", 1)
    grid = step_grid(path, steps_per_cycle)
    setup = Setup(
        inverse,
        path,
        positive(speed, "speed"),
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
    )
    error = batch.errors[0]
    if error is not None:
        raise error
    assert batch.q_steps is not None
    q, per_cycle = batch.q_steps[0], len(grid.s)
    pieces = []
    for cycle in range(n_cycles):
        for index in range(path.n_pieces):
            first, last = grid.offsets[index], grid.offsets[index + 1]
            s_local = np.append(grid.s[first:last], path.breakpoints[index + 1])
            rows = cycle * per_cycle + np.arange(first, last + 1)
            pieces.append(Piece(cycle, index, s_local, np.array(q[rows])))
    return assemble(setup, q_start, n_cycles, pieces, batch.steps * TABLEAUS[method].stages)
