"""Running an experiment: :func:`run_experiment` and its :class:`ExperimentResult`.

Every control is simulated around the path (:func:`repik.simulation.simulate`, or
:func:`repik.simulation.fixed.simulate_fixed` for a fixed-step ``[integrator]``) and
scored by the numeric Lie bracket test (:func:`repik.repeatability.check_lie_bracket`)
over the neighbourhood of the start :func:`lbc_region`: the box ``q0 ± 0.1`` in every
joint (rad for R joints, m for P joints), at :data:`LBC_SAMPLES` uniform random points
drawn with seed :data:`LBC_SEED`. ``lbc_residual`` is the largest bracket residual
there (:mod:`repik.repeatability.lie_bracket`): round-off (``≲ 1e-12``) for a repeatable
inverse, of order one when the bracket's terms do not cancel; ``None`` for an affine
control (the posture task), whose repeatability the brackets of ``G`` do not tell.
Every simulation is also measured cycle by cycle
(:func:`repik.simulation.measures.cycle_measures`: effort, excess effort against the
``[compare] desired`` inverse or the pseudoinverse, cycle change, tracking error).
Every result is kept until the end, so :func:`run_bytes` sums the controls' estimates
(:mod:`repik.simulation.budget`), and a run beyond the free memory is refused before
the first control unless ``force_large``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from repik._version import __version__
from repik.errors import InputError, RepikError, SingularityError
from repik.experiment.controls import ControlSpec
from repik.experiment.fields import plain
from repik.experiment.spec import Experiment
from repik.limits import require_memory
from repik.region import Box
from repik.repeatability.lie_bracket import check_lie_bracket
from repik.simulation.budget import adaptive_bytes, fixed_bytes
from repik.simulation.fixed import simulate_fixed
from repik.simulation.measures import RESULT_KEYS, CycleMeasures, cycle_measures
from repik.simulation.simulate import SAMPLES_PER_SEGMENT, SimulationResult, simulate
from repik.simulation.tableaus import TABLEAUS
from repik.simulation.watch import LimitReport

LBC_HALF_WIDTH = 0.1
LBC_SAMPLES = 64
LBC_SEED = 0


@dataclass(frozen=True, eq=False)
class ControlResult:
    """One control's simulation and its Lie bracket residual near the start, or, for a
    control that failed, ``simulation = None`` with its one-line ``error`` and the
    arclength ``stopped_at_s`` (m) where it stopped (``None`` if not on the path)."""

    name: str
    simulation: SimulationResult | None
    lbc_residual: float | None
    left_design_region_at_s: float | None = None  # a designed inverse outside its region
    error: str | None = None
    stopped_at_s: float | None = None
    feedback: float = 0.0  # the control's task-space gain K (1/s)
    measures: CycleMeasures | None = None  # per completed cycle; None where it failed

    @property
    def failed(self) -> bool:
        return self.simulation is None

    @property
    def limits(self) -> LimitReport | None:
        """The joint limits the simulation met (``None`` for a failed control)."""
        return None if self.simulation is None else self.simulation.limits

    def summary(self) -> dict[str, Any]:
        """The control's entry of the results file, in plain JSON types (``null`` where a
        failed control has no value)."""
        sim = self.simulation
        return {
            "end_of_cycle": None if sim is None else sim.end_of_cycle.tolist(),
            "drift": None if sim is None else sim.drift.tolist(),
            "max_joint_speed": None if sim is None else float(sim.max_joint_speed),
            **self._measures(),
            "feedback": self.feedback,
            "lbc_residual": None if self.lbc_residual is None else float(self.lbc_residual),
            "left_design_region_at_s": self.left_design_region_at_s,
            "limits": None if self.limits is None else self.limits.summary(),
            "error": self.error,
            "stopped_at_s": self.stopped_at_s,
        }

    def _measures(self) -> dict[str, Any]:
        """The per-cycle lists of :data:`~repik.simulation.measures.RESULT_KEYS`, each
        ``null`` for a failed control."""
        if self.measures is None:
            return dict.fromkeys(RESULT_KEYS)
        return self.measures.summary()


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """Every control's :class:`ControlResult`, in the order of the file."""

    experiment: Experiment
    controls: tuple[ControlResult, ...]

    @property
    def simulations(self) -> dict[str, SimulationResult]:
        """Each control's simulation by name, in the order of the file (failed ones left
        out)."""
        return {r.name: r.simulation for r in self.controls if r.simulation is not None}

    @property
    def failures(self) -> tuple[ControlResult, ...]:
        """The controls that failed, in the order of the file."""
        return tuple(r for r in self.controls if r.failed)

    def control(self, name: str) -> ControlResult:
        """The result of the control called ``name``."""
        for result in self.controls:
            if result.name == name:
                return result
        names = ", ".join(r.name for r in self.controls)
        raise InputError(f"no control named {name!r}; valid choices: {names}")

    def results_dict(self) -> dict[str, Any]:
        """The results file: version, the experiment as read, and each control's summary."""
        return {
            "repik_version": __version__,
            "experiment": plain(self.experiment.raw),
            "controls": {result.name: result.summary() for result in self.controls},
        }


def lbc_region(experiment: Experiment) -> Box:
    """The box ``q0 ± LBC_HALF_WIDTH`` in which ``lbc_residual`` is measured."""
    return Box(experiment.q0 - LBC_HALF_WIDTH, experiment.q0 + LBC_HALF_WIDTH)


def run_bytes(experiment: Experiment) -> int:
    """Peak bytes of the simulations of :func:`run_experiment`: every control's samples
    (:func:`~repik.simulation.budget.adaptive_bytes` or
    :func:`~repik.simulation.budget.fixed_bytes`), all kept at once."""
    arm, pieces, cycles = experiment.manipulator, experiment.path.n_pieces, experiment.cycles
    settings = experiment.integrator
    if settings.fixed_step:
        stages = TABLEAUS[settings.method].stages
        one = fixed_bytes(cycles, settings.steps_per_cycle, pieces, arm.n, arm.m, arm.r, stages)
    else:
        one = adaptive_bytes(cycles, pieces, SAMPLES_PER_SEGMENT, arm.n, arm.m, arm.r)
    return one * len(experiment.controls)


def run_experiment(
    experiment: Experiment,
    *,
    progress: Callable[[str], None] | None = None,
    force_large: bool = False,
) -> ExperimentResult:
    """Simulate and test every control of ``experiment``; ``progress`` receives status lines.
    A run whose :func:`run_bytes` exceeds the free memory is refused before the first
    control (an :class:`~repik.errors.InputError`) unless ``force_large``.

    A control that meets a singularity does not stop the others: its
    :class:`ControlResult` records the error (the control's name in front) and where it
    stopped, and :attr:`ExperimentResult.failures` lists it.
    """
    say = progress or _silent
    require_memory(
        run_bytes(experiment),
        f"{len(experiment.controls)} control(s) × {experiment.cycles} cycle(s) of "
        f"{experiment.path.n_pieces} piece(s)",
        force=force_large,
    )
    for note in experiment.notes:
        say(f"note: {note}")
    tip = ", ".join(f"{x:.6g}" for x in experiment.manipulator.fk(experiment.q0))
    say(f"f(q0) = [{tip}]; the path is {experiment.path.length:.6g} m long, closed")
    results = tuple(
        _run_control(experiment, control, say, force_large) for control in experiment.controls
    )
    return ExperimentResult(experiment, results)


def _run_control(
    experiment: Experiment, control: ControlSpec, say: Callable[[str], None], force_large: bool
) -> ControlResult:
    say(f"{control.name}: simulating {experiment.cycles} cycle(s) of {experiment.path!r}")
    try:
        simulation = simulate_control(experiment, control, force_large)
    except RepikError as exc:  # a singularity on the way, or an inverse undefined there
        message = f"control {control.name!r}: {exc}"
        say(f"{control.name}: FAILED: {exc}")
        stop = exc.s if isinstance(exc, SingularityError) else None
        return ControlResult(
            control.name,
            None,
            None,
            error=message,
            stopped_at_s=stop,
            feedback=control.feedback,
        )
    residual: float | None = None
    if control.inverse.affine:
        say(f"{control.name}: no Lie bracket residual: an affine control, q̇ = G ẋ + b(q)")
    else:
        try:
            residual = check_lie_bracket(
                control.inverse, lbc_region(experiment), samples=LBC_SAMPLES, seed=LBC_SEED
            ).max_residual
        except SingularityError as exc:  # the box about q0 holds a singular point
            say(f"{control.name}: no Lie bracket residual: {exc}")
    shown = "undefined" if residual is None else f"{residual:.3e}"
    drift = simulation.drift
    last = f"{drift[-1]:.3e}" if drift.size else "none (no cycle completed)"
    say(
        f"{control.name}: drift after cycle {simulation.cycles} = {last}, "
        f"Lie bracket residual near q0 = {shown}"
    )
    report = simulation.limits
    if report is not None and report.stopped_by is not None:
        hit = report.stopped_by
        say(
            f"{control.name}: stopped at the {hit.bound} position limit of {hit.joint} in "
            f"cycle {hit.cycle} (t = {hit.time_s:.6g} s), after {simulation.cycles} "
            "complete cycle(s)"
        )
    measures = cycle_measures(simulation, experiment.desired)
    left = _left_region(control, simulation)
    if left is not None:
        say(
            f"{control.name}: WARNING: the joints leave the design's region at s = {left:.4g} m; "
            "its margin is certified only inside"
        )
    return ControlResult(
        control.name, simulation, residual, left, feedback=control.feedback, measures=measures
    )


def _left_region(control: ControlSpec, simulation: SimulationResult) -> float | None:
    """The first arclength where a designed inverse's joints leave its design region."""
    region = getattr(control.inverse, "region", None)
    if region is None:
        return None
    leaving = region.first_exit(simulation.q)
    return None if leaving is None else float(simulation.s[leaving[0]])


def simulate_control(
    experiment: Experiment, control: ControlSpec, force: bool = False
) -> SimulationResult:
    """The control's simulation by the experiment's adaptive or fixed-step integrator."""
    settings = experiment.integrator
    if settings.fixed_step:
        return simulate_fixed(
            control.inverse,
            experiment.path,
            experiment.q0,
            cycles=experiment.cycles,
            speed=experiment.speed,
            method=settings.method,
            steps_per_cycle=settings.steps_per_cycle,
            stop_at_limit=experiment.stop_at_limit,
            force_large=force,
        )
    return simulate(
        control.inverse,
        experiment.path,
        experiment.q0,
        cycles=experiment.cycles,
        speed=experiment.speed,
        method=settings.method,
        rtol=settings.rtol,
        atol=settings.atol,
        feedback=control.feedback,
        stop_at_limit=experiment.stop_at_limit,
        force_large=force,
    )


def _silent(message: str) -> None:
    """The default progress callback: say nothing."""
