"""Task-aware design: the repeatable inverse of least excess effort on the user's own cycles.

The box objective (:mod:`repik.design.engine`) is nearest to ``G_d`` on average over a
joint-space box, most of which a task never visits. :func:`design_for_task` minimises
instead the excess effort ``X = ∮‖(G_r(q) − G_d(q)) ẋ‖² dt`` along the closed trajectory
that ``G_r`` itself drives around each task, in two stages:

1. **The floor.** :func:`~repik.design.lift.optimal_lift` finds, for each task, the
   closed joint path ``c(t)`` of least excess among the controls that track the task
   and close the cycle with a null-space speed of a few harmonics, ``X*`` (a local
   optimum: the best closing motion found, not a proven lower bound).
2. **Making it the inverse's own.** ``G_r`` drives ``c`` exactly when ``G_r ẋ = ċ``
   along it, i.e. when ``(G_r J − I) ċ = 0`` (``J ċ = ẋ``). The span's cost
   (:class:`~repik.design.span.GradientSpan` with ``targets``) is therefore

       C(A) = Σ_tasks w Σ_p ω_p ‖(G_r J − I) ċ_p‖²  +  μ Σ_tube ‖G_r − G_d‖²_F / M,

   the first sum over the lift's Gauss–Legendre nodes in time, the second a small
   (``regularisation`` ``μ``) pull towards ``G_d`` at ``M`` points of the tube around
   the lifts, which fixes the coefficients the path alone leaves free. It is minimised
   by the engine's optimiser (:func:`~repik.design.engine.optimise_span`) with the
   algorithmic margin ``≥ ε`` imposed at the nodes and at a sample of the tube.

``G_r`` is repeatable whatever the coefficients, so its own trajectory closes; stage 2
makes that trajectory ``c`` and its excess ``X*``. The result is checked, not assumed:
each task is simulated with the designed inverse (:class:`TaskCheck`: drift, cycle
change, excess per cycle against the floor, where it leaves the tube), and the margin
is observed on a dense sample of the tube and proven on boxes covering it
(:class:`TubeCertificate`, :meth:`~repik.design.tube.Tube.cover`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_vector, count, positive
from repik.design.bases import GradientBasis, build_basis
from repik.design.certificate import CERTIFY_POINTS, CONSTRAINT_POINTS, principal_margin
from repik.design.designed import DesignedInverse
from repik.design.engine import PROOF_ROOM, OptimiserReport, optimise_span
from repik.design.lift import MAX_HARMONICS, Lift, optimal_lift
from repik.design.progress import Watch
from repik.design.proof import NOT_PROVEN, PROOF_SECONDS, REFUTED, MarginProof, prove_margin
from repik.design.span import GradientSpan
from repik.design.tube import Tube, tube_radius
from repik.errors import InputError, RepikError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.limits import MAX_CYCLES, MAX_OPTIMISER_STARTS
from repik.manipulators.base import Manipulator
from repik.region import Quadrature
from repik.simulation.fixed import simulate_fixed
from repik.simulation.measures import cycle_measures
from repik.simulation.paths import Path

REGULARISATION_POINTS = 2048
TUBE_SEED, CONSTRAINT_SEED, CERTIFY_SEED = 11, 13, 17
VERIFY_STEPS = 2000  # rk8 steps per cycle of the verification runs
RECUT_ROUNDS = 2
RECUT_POINTS = 256


@dataclass(frozen=True, eq=False)
class Task:
    """One cyclic task: ``path`` driven from ``q0 (n,)`` at ``speed`` (m/s), weighted."""

    path: Path
    q0: FloatArray
    speed: float
    weight: float = 1.0
    name: str = "task"


@dataclass(frozen=True)
class TaskCheck:
    """The designed inverse simulated on one task (rk8, fixed steps) and measured by
    :func:`~repik.simulation.measures.cycle_measures`: per cycle ``drift``
    ``‖q_k − q₀‖``, ``cycle_change`` ``‖q_k − q_{k−1}‖`` and ``excess``
    ``∮‖q̇ − G_d ẋ‖² dt``; ``floor`` the lift's ``X*``; ``left_tube_at_s`` the first
    arclength where the joints leave the tube (``None``: never); ``failure`` why the run
    stopped (a singularity on the task; the lists are then NaN), else ``None``."""

    name: str
    drift: FloatArray
    cycle_change: FloatArray
    excess: FloatArray
    floor: float
    left_tube_at_s: float | None
    failure: str | None = None


@dataclass(frozen=True)
class TubeCertificate:
    """The algorithmic margin on the tube: ``observed_min`` (at ``observed_at``) over the
    nodes and ``sample_size`` tube points; ``proofs`` one per box of the tube's cover;
    ``certified`` the smallest proven bound when every box is proven, else ``None``."""

    epsilon: float
    observed_min: float
    observed_at: FloatArray
    sample_size: int
    proofs: tuple[MarginProof, ...]

    @property
    def certified(self) -> float | None:
        if not self.proofs or not all(p.proven for p in self.proofs):
            return None
        return min(float(p.bound) for p in self.proofs if p.bound is not None)

    @property
    def meets_epsilon(self) -> bool:
        return self.observed_min >= self.epsilon * (1 - 1e-6)


@dataclass(frozen=True)
class TaskDesignResult:
    """A task-aware design (module docstring); ``coefficients`` is ``(N, r)``."""

    inverse: AugmentedInverse
    basis: GradientBasis
    coefficients: FloatArray
    cost: float
    desired: GeneralizedInverse
    tube: Tube
    lifts: tuple[Lift, ...]
    margin: TubeCertificate
    optimiser: OptimiserReport
    checks: tuple[TaskCheck, ...]


def design_for_task(
    manipulator: Manipulator,
    basis: Sequence[dict[str, object]] | GradientBasis,
    tasks: Sequence[Task],
    *,
    desired: GeneralizedInverse | None = None,
    radius: float | ArrayLike = 0.05,
    epsilon: float = 0.05,
    regularisation: float = 1e-2,
    harmonics: int = 3,
    starts: int = 2,
    cycles: int = 3,
    proof_seconds: float = PROOF_SECONDS,
    progress: Callable[[str], None] | None = None,
) -> TaskDesignResult:
    """The repeatable inverse of least excess effort over ``desired`` (default ``J⁺``) on
    ``tasks``; see the module docstring. ``basis``: family tables (scaled on the tube's
    bounding box) or a :class:`GradientBasis`; ``radius``: the tube's (rad, one or one per
    joint); ``cycles``: of each verification run; ``proof_seconds``: the whole proof's
    budget, shared by the cover's boxes."""
    starts = count(starts, "starts", 1, MAX_OPTIMISER_STARTS)  # the sizes before any work
    cycles = count(cycles, "cycles", 1, MAX_CYCLES)
    count(harmonics, "harmonics", 1, MAX_HARMONICS)
    say = progress or (lambda message: None)
    G_d = Pseudoinverse(manipulator) if desired is None else desired
    _check(manipulator, tasks, epsilon, regularisation)
    tube_radius(radius, manipulator.n)
    lifts = []
    for task in tasks:
        say(f"{task.name}: the optimal closed lift (the least excess found that closes)")
        lifts.append(optimal_lift(G_d, task.path, task.q0, task.speed, harmonics=harmonics))
    tube = Tube.around([lift.q for lift in lifts], radius)
    box = tube.bounding_box()
    functions = (
        basis
        if isinstance(basis, GradientBasis)
        else build_basis(list(basis), manipulator.n, region=box, manipulator=manipulator)
    )
    nodes, weights, targets = _objective(manipulator, G_d, tasks, lifts, tube, regularisation)
    quadrature = Quadrature(nodes, weights, "task", int(nodes.shape[0]))
    extra = tube.sample(CONSTRAINT_POINTS, CONSTRAINT_SEED)
    sample = tube.sample(CERTIFY_POINTS, CERTIFY_SEED)  # the margin's independent check
    for _ in range(1 + RECUT_ROUNDS):
        span = GradientSpan.build(
            manipulator,
            functions,
            box,
            G_d,
            quadrature=quadrature,
            extra_constraint_points=extra,
            targets=targets,
        )
        say(f"optimising {functions.size} coefficients on {nodes.shape[0]} nodes")
        A, report = optimise_span(span, epsilon * (1 + PROOF_ROOM), starts, Watch(say))
        values = principal_margin(span, A, sample)
        if values.min() >= epsilon:
            break
        extra = np.concatenate([extra, sample[np.argsort(values)[:RECUT_POINTS]]])
    inverse = DesignedInverse(manipulator, functions, A, region=tube)
    certificate = _certify(span, A, tube, sample, values, epsilon, proof_seconds, say)
    say("verifying: each task simulated with the design")
    checks = tuple(
        _verify(inverse, G_d, task, lift, tube, cycles)
        for task, lift in zip(tasks, lifts, strict=True)
    )
    return TaskDesignResult(
        inverse, functions, A, span.cost(A), G_d, tube, tuple(lifts), certificate, report, checks
    )


def _check(
    manipulator: Manipulator, tasks: Sequence[Task], epsilon: float, regularisation: float
) -> None:
    if not tasks or not all(isinstance(t, Task) for t in tasks):
        raise InputError("tasks: give at least one Task")
    for task in tasks:
        as_vector(task.q0, f"{task.name}: q0", manipulator.n)
        positive(task.speed, f"{task.name}: speed")
        positive(task.weight, f"{task.name}: weight")
    if not (isinstance(epsilon, int | float) and 0.0 <= epsilon < 1.0):
        raise InputError(f"epsilon must be in [0, 1), got {epsilon!r}")
    positive(regularisation, "regularisation")


def _objective(
    manipulator: Manipulator,
    G_d: GeneralizedInverse,
    tasks: Sequence[Task],
    lifts: Sequence[Lift],
    tube: Tube,
    mu: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Nodes, weights and targets ``T_p (P, n, m)``: the lifts' ``ċ`` (first column) with
    their time weights, then the tube's regularisation points with ``G_d``."""
    n, m = manipulator.n, manipulator.m
    nodes, weights, targets = [], [], []
    for task, lift in zip(tasks, lifts, strict=True):
        T = np.zeros((lift.q.shape[0], n, m))
        T[:, :, 0] = lift.qdot
        nodes.append(lift.q)
        weights.append(task.weight * lift.weights)
        targets.append(T)
    points = tube.sample(REGULARISATION_POINTS, TUBE_SEED)
    scale = sum(task.weight * lift.period for task, lift in zip(tasks, lifts, strict=True))
    nodes.append(points)
    weights.append(np.full(points.shape[0], mu * scale / points.shape[0]))
    targets.append(G_d(points))
    return np.concatenate(nodes), np.concatenate(weights), np.concatenate(targets)


def _certify(
    span: GradientSpan,
    A: FloatArray,
    tube: Tube,
    sample: FloatArray,
    values: FloatArray,
    epsilon: float,
    seconds: float,
    say: Callable[[str], None],
) -> TubeCertificate:
    """Observed margin on the nodes and the sample; proofs on the tube's cover (r = 1)."""
    nodes = principal_margin(span, A, span.nodes)
    every = np.concatenate([nodes, values])
    points = np.concatenate([span.nodes, sample])
    worst = int(np.argmin(every))
    proofs: list[MarginProof] = []
    if span.r == 1:
        boxes = tube.cover()
        for k, box in enumerate(boxes, 1):
            say(f"proving the margin on box {k} of {len(boxes)} covering the tube")
            proofs.append(
                read_for_tube(
                    tube,
                    prove_margin(
                        span.manipulator,
                        span.basis,
                        A[:, 0],
                        box,
                        epsilon,
                        seconds=seconds / len(boxes),
                    ),
                )
            )
    return TubeCertificate(
        epsilon, float(every[worst]), points[worst], int(sample.shape[0]), tuple(proofs)
    )


def read_for_tube(tube: Tube, proof: MarginProof) -> MarginProof:
    """A cover box's proof, read for the tube: a box is larger than its part of the tube,
    so a refuting configuration outside the tube refutes nothing there (the box is then
    "not proven")."""
    q = proof.counterexample
    if proof.status != REFUTED or q is None or float(tube.distance(q)) <= 1.0:
        return proof
    return replace(
        proof,
        status=NOT_PROVEN,
        reason=f"{proof.reason}, outside the tube (distance {float(tube.distance(q)):.3g})",
        counterexample=None,
        counterexample_margin=None,
    )


def _verify(
    inverse: AugmentedInverse,
    G_d: GeneralizedInverse,
    task: Task,
    lift: Lift,
    tube: Tube,
    cycles: int,
) -> TaskCheck:
    """Simulate ``task`` with ``inverse`` (rk8) and measure it per cycle; a run the
    design cannot finish (a singularity on the task) is recorded, not raised, so the
    design is kept."""
    try:
        result = simulate_fixed(
            inverse,
            task.path,
            task.q0,
            cycles=cycles,
            speed=task.speed,
            method="rk8",
            steps_per_cycle=VERIFY_STEPS,
            stop_at_limit=False,
        )
    except RepikError as exc:
        nan = np.full(cycles, np.nan)
        return TaskCheck(task.name, nan, nan, nan, lift.excess, None, str(exc))
    measures = cycle_measures(result, G_d)
    leaving = tube.first_exit(result.q)
    return TaskCheck(
        task.name,
        measures.drift,
        measures.cycle_change,
        measures.excess_effort,
        lift.excess,
        None if leaving is None else float(result.s[leaving[0]]),
    )
