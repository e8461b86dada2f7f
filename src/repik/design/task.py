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
   algorithmic margin ``≥ ε`` imposed at the nodes and at a sample of the tube
   (:func:`~repik.design.tube_check.optimise_on_tube`).

``G_r`` is repeatable whatever the coefficients, so its own trajectory closes; stage 2
makes that trajectory ``c`` and its excess ``X*``. The result is checked, not assumed:
each task is simulated with the designed inverse
(:class:`~repik.design.tube_check.TaskCheck`: drift, cycle change, excess per cycle
against the floor, where it leaves the tube), and the margin is observed on a dense
sample of the tube and proven on boxes covering it
(:class:`~repik.design.tube_check.TubeCertificate`,
:meth:`~repik.design.tube.Tube.cover`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_vector, count, positive
from repik.design.bases import GradientBasis, build_basis
from repik.design.certificate import CERTIFY_POINTS, CONSTRAINT_POINTS
from repik.design.designed import DesignedInverse
from repik.design.engine import OptimiserReport
from repik.design.lift import MAX_HARMONICS, Lift, optimal_lift
from repik.design.progress import prefixed
from repik.design.proof import PROOF_SECONDS
from repik.design.tube import Tube, tube_radius
from repik.design.tube_check import (
    TaskCheck,
    TubeCertificate,
    certify_on_tube,
    check_on_tube,
    optimise_on_tube,
)
from repik.errors import InputError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.limits import MAX_CYCLES, MAX_OPTIMISER_STARTS
from repik.manipulators.base import Manipulator
from repik.region import Quadrature
from repik.simulation.paths import Path

REGULARISATION_POINTS = 2048
TUBE_SEED, CONSTRAINT_SEED, CERTIFY_SEED = 11, 13, 17


@dataclass(frozen=True, eq=False)
class Task:
    """One cyclic task: ``path`` driven from ``q0 (n,)`` at ``speed`` (m/s), weighted."""

    path: Path
    q0: FloatArray
    speed: float
    weight: float = 1.0
    name: str = "task"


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
        heard = prefixed(say, f"{task.name}: ")
        lifts.append(
            optimal_lift(G_d, task.path, task.q0, task.speed, harmonics=harmonics, progress=heard)
        )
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
    span, A, report, values = optimise_on_tube(
        manipulator, functions, tube, G_d, quadrature, targets, extra, sample, epsilon, starts, say
    )
    inverse = DesignedInverse(manipulator, functions, A, region=tube)
    certificate = certify_on_tube(span, A, tube, sample, values, epsilon, proof_seconds, say)
    say("verifying: each task simulated with the design")
    checks = tuple(
        check_on_tube(
            inverse, G_d, task.name, task.path, task.q0, task.speed, tube, cycles, lift.excess
        )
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
