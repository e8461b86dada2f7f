"""The head-to-head of issue 14 §4: practitioners' controls against repik's, on three tasks.

Tasks (:data:`TASKS`), each at its own file's speed, from its file's start: the Panda
0.1 m circle at one cycle a second (``examples/panda_peers.toml``), the waypoint seam
(``examples/panda_seam.toml``, 0.1 m/s, 4.32 s a cycle) and the figure-8 with
orientation changes (``examples/panda_figure8.toml``, 4 s a cycle).

Controls (:data:`CONTROLS`): the pseudoinverse; damped least squares λ = 0.01, 0.1;
the null-space posture task k = 1, 10, 100, 1000 /s (rest: the start); the extended
Jacobian with joint centering φ = −½‖q − q₀‖²; the box design of
``examples/panda_design.toml`` and the task-aware design for the task from its start
(:mod:`benchmarks.peer_designs`); pink with a PostureTask of cost 1e-3 on the circle,
where the ``bench`` extra is installed (:mod:`benchmarks.peer_pink`, its own 1 ms loop).

Per pair, from the start (:func:`repik.simulation.simulate_fixed`, rk8 at
:attr:`Settings.steps` steps a cycle, :func:`repik.simulation.measures.cycle_measures`):
drift after cycle 1 and K, cycle change at K, excess effort ``∮‖q̇ − J⁺ẋ‖² dt`` at 1 and
K, the largest ``|q̇ᵢ|``, the largest tracking error, the first cycle in which a joint is
beyond a position limit and a speed limit (the run does not stop there), the
step-doubling estimate
``‖q_K(h) − q_K(h/2)‖`` and the time of one control step
(``repik.fast.compiled(inverse).velocity``, or NumPy ``inverse.apply`` where the
inverse has no compiled form; pink's median step, its QP solve and integration).

From :attr:`Settings.starts` drift-map starts (:func:`repik.experiment.drift.drift_map`:
uniform in start ± :attr:`Settings.box` rad, clipped to the joint limits, projected onto
the start pose, as ``repik drift`` draws them; rk8 at :attr:`Settings.map_steps` a
cycle, with drift_map's step-doubling estimate on 32 starts): median and 95th
percentile of the drift, the cycle change and the excess at cycle K, and how many
starts cross a position limit within the K cycles. The extended Jacobian is compiled
(``repik.fast``, r = 1) and runs like the others; where ``repik.fast`` gives no
compiled form it runs in NumPy: the start and :attr:`Settings.ext_starts` of the same
starts in one batch at :attr:`Settings.ext_steps` (its "from the start" row is that
batch's first row, without a step-doubling estimate).

Posture gains make the ODE stiff: a control with gain ``k`` takes at least ``k·T``
steps a cycle from the start (``k h ≤ 1``) and ``k·T / 3`` in the maps (``k h ≤ 3``,
inside rk8's real stability interval of −6.4). The integration floor is the drift of the
task-aware design (exactly repeatable) from the start at the steps used and at half.

``python -m benchmarks.peers [--quick] [--tasks …] [--controls …] [--starts N]
[--cycles K] [--box HALF_WIDTH]``; pink needs the ``bench`` extra.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._common import machine, timed
from benchmarks.peer_designs import box_design, task_design
from benchmarks.peer_report import Row, design_note, map_table, ratios, start_table, targets
from repik.errors import SingularityError
from repik.experiment.controls import ControlSpec
from repik.experiment.drift import drift_map
from repik.experiment.robots import joint_limits
from repik.experiment.sections import Integrator
from repik.experiment.spec import Experiment, load_experiment
from repik.inverses.base import GeneralizedInverse
from repik.inverses.registry import make_inverse
from repik.simulation.batch import integrate_batch, step_grid
from repik.simulation.fixed import simulate_fixed
from repik.simulation.measures import CycleMeasures, batch_measures, cycle_measures
from repik.simulation.result import SimulationResult
from repik.simulation.starts import project_starts, sample_box

EXAMPLES = Path(__file__).parents[1] / "examples"
TASKS = {
    "circle": EXAMPLES / "panda_peers.toml",
    "seam": EXAMPLES / "panda_seam.toml",
    "figure8": EXAMPLES / "panda_figure8.toml",
}
CONTROLS = (
    "pinv",
    "dls-0.01",
    "dls-0.1",
    "posture-1",
    "posture-10",
    "posture-100",
    "posture-1000",
    "extended",
    "box-design",
    "task-design",
    "pink",
)
STIFF = 3.0  # k h at most in the drift maps: inside rk8's real stability interval (−6.4)
STIFF_START = 1.0  # k h at most from the start (one start: accuracy is cheap there)
PINK_COST = 1e-3


@dataclass(frozen=True)
class Settings:
    """The run: starts, cycles, box half-width (rad) and steps per cycle."""

    starts: int = 1000
    ext_starts: int = 16
    cycles: int = 10
    box: float = 0.1
    steps: int = 2000
    map_steps: int = 200
    ext_steps: int = 100


QUICK = Settings(starts=64, ext_starts=3, cycles=3, steps=1000)


def steps_for(inverse: GeneralizedInverse, base: int, period: float, stiff: float) -> int:
    """``base`` steps a cycle, more where a posture gain ``k`` needs ``k h ≤ stiff``."""
    gain = float(getattr(inverse, "gain", 0.0))
    return max(base, math.ceil(gain * period / stiff))


def centering(q0: np.ndarray) -> str:
    """φ = −½‖q − q₀‖² as an objective expression."""
    terms = " + ".join(f"(q{i + 1} - ({a!r}))**2" for i, a in enumerate(q0.tolist()))
    return f"-0.5*({terms})"


def build(
    name: str, experiment: Experiment, file: Path, say: Callable[[str], None]
) -> tuple[GeneralizedInverse, dict[str, Any]]:
    """The inverse called ``name`` for ``experiment`` (the designs from their caches) and
    what its design reported (empty for the others)."""
    arm, q0 = experiment.manipulator, np.array(experiment.q0)
    if name == "box-design":
        return box_design(experiment, say)
    if name == "task-design":
        return task_design(experiment, file, say)
    if name == "pinv":
        return make_inverse("pseudoinverse", arm), {}
    if name.startswith("dls-"):
        return make_inverse("damped_pseudoinverse", arm, damping=float(name[4:])), {}
    if name.startswith("posture-"):
        return make_inverse("posture", arm, gain=float(name[8:]), rest=q0), {}
    return make_inverse("extended_jacobian", arm, objective=centering(q0)), {}


def step_time(inverse: GeneralizedInverse, experiment: Experiment) -> tuple[float, str]:
    """Median seconds of one ``q̇ = G(q) ẋ`` at the start: compiled where it can be."""
    from repik.fast import compiled

    q = np.array(experiment.q0)
    xdot = experiment.path.task_velocity(np.zeros(1), experiment.speed, inverse.m)[0]
    fast = compiled(inverse)
    calls = 2000 if fast is not None else 50
    run = (lambda: fast.velocity(q, xdot)) if fast is not None else lambda: inverse.apply(q, xdot)
    times = timed(lambda: [run() for _ in range(calls)], 5) / calls
    return float(np.median(times)), "compiled" if fast is not None else "numpy"


def limit_label(
    inverse: GeneralizedInverse, q: np.ndarray, qdot: np.ndarray, cycle: np.ndarray
) -> str:
    """The first cycle (from 1) of a sample ``q, q̇: (K, n)`` beyond a position limit and
    beyond a speed limit, with the joint; ``—`` for none."""
    arm = inverse.manipulator
    found = []
    beyond = {
        "position": -arm.limits.position_margin(q),
        "speed": arm.limits.velocity_ratio(qdot) - 1.0,
    }
    for kind, excess in beyond.items():
        rows = np.flatnonzero(np.max(excess, axis=-1) > 0)
        if rows.size:
            joint = arm.joint_names[int(np.argmax(excess[rows[0]]))]
            found.append(f"{kind} c{int(cycle[rows[0]]) + 1} ({joint})")
    return ", ".join(found) or "—"


def map_limits(cycles: np.ndarray | None) -> str:
    """How many starts cross a position limit, and the median cycle they do it in."""
    if cycles is None:
        return "—"
    crossed = cycles[np.isfinite(cycles) & (cycles > 0)]
    return f"{crossed.size} (median c{np.median(crossed):.0f})" if crossed.size else "0"


def rk8_from_start(
    inverse: GeneralizedInverse, experiment: Experiment, steps: int
) -> SimulationResult:
    """``experiment``'s cycles from its start, rk8 at ``steps`` a cycle, past any limit."""
    return simulate_fixed(
        inverse,
        experiment.path,
        experiment.q0,
        cycles=experiment.cycles,
        speed=experiment.speed,
        method="rk8",
        steps_per_cycle=steps,
        stop_at_limit=False,
    )


def from_start(
    task: str, name: str, inverse: GeneralizedInverse, experiment: Experiment, steps: int
) -> Row:
    """The pair run from the start with rk8 at ``steps`` a cycle."""
    result = rk8_from_start(inverse, experiment, steps)
    m = cycle_measures(result)
    step, timing = step_time(inverse, experiment)
    fine = integrate_batch(
        inverse,
        experiment.path,
        np.array(experiment.q0)[None],
        cycles=experiment.cycles,
        speed=experiment.speed,
        steps_per_cycle=2 * steps,
        method="rk8",
    )
    error = float(np.linalg.norm(fine.end_of_cycle[0, -1] - result.end_of_cycle[-1]))
    return Row(
        task,
        name,
        m.drift,
        m.cycle_change,
        m.excess_effort,
        float(np.abs(result.joint_velocity).max()),
        float(m.max_tracking_error.max()),
        limit_label(inverse, result.q, result.joint_velocity, result.cycle_index),
        step,
        timing,
        steps,
        error,
    )


def quantiles(values: np.ndarray) -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    if not finite.size:
        return (math.nan, math.nan)
    return (float(np.median(finite)), float(np.percentile(finite, 95)))


def with_map(
    row: Row, measures: CycleMeasures, kinds: Sequence[str | None], error: float | None
) -> Row:
    """``row`` with the map's quantiles at the last cycle; ``kinds`` of singular stops."""
    done = int(np.sum(np.isfinite(measures.drift[:, -1])))
    stops = {kind: kinds.count(kind) for kind in sorted({k for k in kinds if k is not None})}
    why = ", ".join(f"{count} {kind}" for kind, count in stops.items())
    return replace(
        row,
        map_drift=quantiles(measures.drift[:, -1]),
        map_change=quantiles(measures.cycle_change[:, -1]),
        map_excess=quantiles(measures.excess_effort[:, -1]),
        map_done=f"{done}/{len(kinds)}" + (f" ({why})" if why else ""),
        map_error=error,
    )


def map_starts(experiment: Experiment, settings: Settings) -> np.ndarray:
    """The drift map's starts as ``repik drift`` draws them, projected: ``(N, n)``."""
    arm = experiment.manipulator
    limits = joint_limits(arm)
    lower = [low for _, low, _ in limits] if limits else None
    upper = [high for _, _, high in limits] if limits else None
    q = sample_box(experiment.q0, settings.box, settings.starts, lower=lower, upper=upper)
    projection = project_starts(arm, q, experiment.q0)
    return np.asarray(projection.q[projection.converged])


def compiled_pair(
    task: str,
    name: str,
    inverse: GeneralizedInverse,
    experiment: Experiment,
    starts: np.ndarray,
    settings: Settings,
    say: Callable[[str], None],
) -> Row:
    """A compiled control: rk8 from the start, then the drift map from ``starts``."""
    period = experiment.path.length / experiment.speed
    steps = steps_for(inverse, settings.steps, period, STIFF_START)
    row = from_start(task, name, inverse, experiment, steps)
    steps = steps_for(inverse, settings.map_steps, period, STIFF)
    spec = replace(experiment, integrator=Integrator("rk8", steps_per_cycle=steps))
    spec = replace(spec, controls=(ControlSpec(name, inverse),))
    chunks = lambda message: say(message) if "start(s), " in message else None  # noqa: E731
    result = drift_map(spec, starts, mode="project", progress=chunks).controls[0]
    error = result.integration_error
    worst = float(np.nanmax(error[:, -1])) if error.size else None
    assert result.measures is not None
    row = replace(row, map_limit=map_limits(result.cycles_to_limit))
    return with_map(row, result.measures, result.kinds, worst)


def numpy_pair(
    task: str,
    inverse: GeneralizedInverse,
    experiment: Experiment,
    starts: np.ndarray,
    settings: Settings,
) -> Row:
    """The extended Jacobian without a compiled form: the start and ``ext_starts``
    starts in one NumPy batch."""
    q = np.vstack([experiment.q0, starts[: settings.ext_starts]])
    batch = integrate_batch(
        inverse,
        experiment.path,
        q,
        cycles=experiment.cycles,
        speed=experiment.speed,
        steps_per_cycle=settings.ext_steps,
        method="rk8",
        backend="numpy",
        record_steps=True,
    )
    m = batch_measures(batch, track_stride=1)
    assert batch.q_steps is not None
    cycle = np.arange(batch.q_steps.shape[1]) // settings.ext_steps
    grid = step_grid(experiment.path, settings.ext_steps)
    xdot = experiment.path.task_velocity(grid.s, experiment.speed, inverse.m, grid.piece)
    qdot = inverse.apply(batch.q_steps[0, :-1], np.tile(xdot, (experiment.cycles, 1)))
    step, timing = step_time(inverse, experiment)
    row = Row(
        task,
        "extended",
        m.drift[0],
        m.cycle_change[0],
        m.excess_effort[0],
        float(np.abs(qdot).max()),
        float(m.max_tracking_error[0].max()),
        limit_label(inverse, batch.q_steps[0, :-1], qdot, cycle[:-1]),
        step,
        timing,
        settings.ext_steps,
        None,
    )
    keys = ("effort", "excess_effort", "cycle_change", "drift")
    keys += ("max_tracking_error", "max_joint_speed")
    rest = replace(m, **{key: getattr(m, key)[1:] for key in keys})
    crossed = None if batch.limit_cycle is None else batch.limit_cycle[1:].astype(float)
    row = replace(row, map_limit=map_limits(crossed))
    return with_map(row, rest, batch.kinds[1:], None)


def pink_pair(cycles: int, say: Callable[[str], None]) -> Row | None:
    """pink on the circle (its own 1 ms loop), or ``None`` with a line where it is absent."""
    from benchmarks import peer_pink

    reason = peer_pink.missing()
    if reason is not None:
        say(reason)
        return None
    say(f"pink, posture cost {PINK_COST:g}: {cycles} cycles at 1 ms")
    run = peer_pink.run_pink(PINK_COST, cycles)
    track = np.hypot(run.max_tracking_error.max(), run.max_orientation_error.max())
    return Row(
        "circle",
        "pink",
        run.drift,
        run.cycle_change,
        run.excess_effort,
        float(run.max_joint_speed.max()),
        float(track),
        "— (its QP's limits)",
        run.step_time_median,
        "pink",
        round(run.period / run.dt),
        None,
    )


def floor(experiment: Experiment, inverse: GeneralizedInverse, steps: int) -> str:
    """The drift after the last cycle of an exactly repeatable control at ``steps`` and
    ``steps // 2`` steps a cycle (rk8, from the start): the integration floor."""
    drifts = []
    for count in (steps, steps // 2):
        result = rk8_from_start(inverse, experiment, count)
        drifts.append(f"{result.drift[-1]:.1e} rad at {count}")
    return ", ".join(drifts) + " steps a cycle"


def run_task(
    task: str, names: Sequence[str], settings: Settings, say: Callable[[str], None]
) -> tuple[list[Row], list[str]]:
    """Every chosen control on one task; the rows and notes (the floor, failures)."""
    from repik.fast import compiled  # here, not at the top: importing repik.fast loads numba

    file = TASKS[task]
    experiment = load_experiment(file).with_cycles(settings.cycles)
    period = experiment.path.length / experiment.speed
    say(f"{task}: {file.name}, {experiment.speed:.4g} m/s, {period:.3f} s a cycle")
    starts = map_starts(experiment, settings)
    rows, notes = [], [f"{len(starts)} of {settings.starts} starts projected onto the start pose"]
    for name in names:
        if name == "pink":
            row = pink_pair(settings.cycles, say) if task == "circle" else None
            rows += [row] if row is not None else []
            notes += [] if task == "circle" else ["pink: run on the circle only"]
            continue
        clock = time.perf_counter()
        inverse, info = build(name, experiment, file, say)
        if "floor" in info:
            notes.append(design_note(info))
        try:
            if name == "extended" and compiled(inverse) is None:
                say(f"{task}/{name}: NumPy, the start and {settings.ext_starts} starts")
                rows.append(numpy_pair(task, inverse, experiment, starts, settings))
            else:
                say(f"{task}/{name}: from the start, then {len(starts)} starts")
                rows.append(compiled_pair(task, name, inverse, experiment, starts, settings, say))
        except SingularityError as exc:
            notes.append(f"{name}: singular from the start: {exc}")
        say(f"{task}/{name}: done in {time.perf_counter() - clock:.1f} s")
        if name == "task-design":
            notes.append(
                f"integration floor (task-design drift c{settings.cycles}): "
                + floor(experiment, inverse, settings.steps)
            )
    return rows, notes


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer starts, cycles and steps")
    parser.add_argument("--tasks", nargs="+", choices=tuple(TASKS), default=list(TASKS))
    parser.add_argument("--controls", nargs="+", choices=CONTROLS, default=list(CONTROLS))
    parser.add_argument("--starts", type=int, help="drift-map starts")
    parser.add_argument("--cycles", type=int)
    parser.add_argument("--box", type=float, help="half-width of the box of starts, rad")
    args = parser.parse_args(argv)
    settings = QUICK if args.quick else Settings()
    if args.starts is not None:
        settings = replace(settings, starts=args.starts)
    if args.cycles is not None:
        settings = replace(settings, cycles=args.cycles)
    if args.box is not None:
        settings = replace(settings, box=args.box)
    print(machine())
    print(f"settings: {settings}")
    began = time.perf_counter()
    say = lambda message: print(f"  [{time.perf_counter() - began:6.0f} s] {message}", flush=True)  # noqa: E731
    results = []
    for task in args.tasks:
        results.append((task, *run_task(task, args.controls, settings, say)))
    for task, rows, notes in results:
        print(f"\n### {task}: from the start (rk8)\n\n{start_table(rows, settings.cycles)}")
        print(f"\n### {task}: from the drift-map starts\n\n{map_table(rows, settings.cycles)}\n")
        for line in notes + ratios(rows):
            print(f"- {line}")
        if task == "circle" and targets(rows):
            print("\n### targets of issue 14 (circle)\n")
            print("\n".join(f"- {line}" for line in targets(rows)))
    print(f"\ntotal {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
