"""pink on the Panda circle: a FrameTask plus a PostureTask in a QP, a peer of issue 14.

pink (``pin-pink``, differential IK on Pinocchio) solves at every control step the QP

    min_Δq  ½‖J_f Δq + α e_f‖²_W + ½ c_p² ‖Δq + (q − q_rest)‖² + ½ 10⁻¹² ‖Δq‖²

subject to its default configuration and velocity limits, with the frame task on
``panda_link8`` (position and orientation costs 1, gain α = 1: dead-beat towards the
target of the next step), a posture cost ``c_p`` towards the start, and ``v = Δq / dt``.
The loop is pink's own: ``solve_ik(configuration, tasks, dt, solver)`` then
``configuration.integrate_inplace(v, dt)``, at ``dt = 1 ms`` (a 1 kHz loop, Franka's
control rate) around the circle of :mod:`benchmarks.peer_circle` at one cycle a second.
The measures are those of :class:`benchmarks.peer_circle.CycleMeter`.

``python -m benchmarks.peer_pink`` prints them for posture costs 10⁻³ and 10⁻¹ over 10
cycles. Needs the ``bench`` extra (``pin-pink``, ``daqp``); without it
:func:`missing` says so in one line and :func:`run_pink` raises ``ImportError``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from benchmarks._common import START
from benchmarks.peer_circle import DT, PERIOD, Circle, CycleMeter, PeerRun, peer_main
from benchmarks.peer_circle import missing as missing_modules

FRAME = "panda_link8"
REQUIRED = ("pin-pink", "daqp", "pin", "example-robot-data")
DISTRIBUTIONS = ("pin-pink", "daqp", "qpsolvers", "pin")  # the versions printed


def missing() -> str | None:
    """One line naming what pink's run lacks, or ``None`` when it can run."""
    return missing_modules("pink", REQUIRED)


def run_pink(
    posture_cost: float = 1e-3,
    cycles: int = 10,
    dt: float = DT,
    period: float = PERIOD,
    q0: np.ndarray = START,
    solver: str = "daqp",
    progress: Callable[[int], None] | None = None,
) -> PeerRun:
    """Run pink's IK loop for ``cycles`` cycles from ``q0`` (7,) and measure every cycle.

    ``progress(k)`` is called after cycle ``k`` (1-based). The step time covers setting
    the target, ``solve_ik`` and ``integrate_inplace``; the measures are taken outside it.
    """
    import pink
    from pink.tasks import FrameTask, PostureTask

    circle = Circle(period)
    meter = CycleMeter(circle, dt, q0)
    configuration = pink.Configuration(meter.model, meter.model.createData(), np.array(q0))
    frame_task = FrameTask(FRAME, position_cost=1.0, orientation_cost=1.0)
    posture_task = PostureTask(cost=posture_cost)
    posture_task.set_target(np.array(q0, dtype=float))
    tasks = [frame_task, posture_task]
    target = configuration.get_transform_frame_to_world(FRAME).copy()
    steps = cycles * meter.steps_per_cycle
    spent = np.empty(steps)
    for k in range(steps):
        q = configuration.q.copy()
        begin = time.perf_counter()
        target.translation = circle.position((k + 1) * dt)
        frame_task.set_target(target)
        v = pink.solve_ik(configuration, tasks, dt, solver=solver)
        configuration.integrate_inplace(v, dt)
        spent[k] = time.perf_counter() - begin
        meter.step(k, q, v, configuration.q)
        if progress is not None and (k + 1) % meter.steps_per_cycle == 0:
            progress((k + 1) // meter.steps_per_cycle)
    return meter.result(f"pink {solver}", posture_cost, spent)


def main(argv: list[str] | None = None) -> None:
    peer_main("pink", run_pink, REQUIRED, DISTRIBUTIONS, argv, __doc__)


if __name__ == "__main__":
    main()
