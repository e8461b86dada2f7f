"""The region objective on a tube: the repeatable inverse nearest to ``G_d`` around a
trajectory rather than over a box.

:func:`design_on_tube` minimises the box design's cost (eq. (16), :mod:`repik.design.engine`)
with the tube's quadrature (:meth:`~repik.design.tube.Tube.quadrature`) in place of the
box's:

    C(A) = Σ_p w_p ‖G_r(q_p) − G_d(q_p)‖²_F,   Σ_p w_p = 1,

the mean of ``‖G_r − G_d‖²_F`` over the tube (centre point uniform in arclength, offset
uniform in ``[−ρ, ρ]``). The nodes are in the tube, so the inverse is nearest where the
trajectory goes. The rest is what a task-aware design does on its tube
(:mod:`repik.design.tube_check`): the margin ``≥ ε`` imposed at the nodes and a tube
sample (recut at the worst points of an independent sample), observed there and proven
on the boxes covering the tube; then the design is driven around the task whose
trajectory the tube surrounds (:class:`~repik.design.task.Task`) and checked: drift,
cycle change, excess effort per cycle, and where its joints first leave the tube.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from repik._validation import FloatArray, count
from repik.design.bases import GradientBasis, build_basis
from repik.design.certificate import CERTIFY_POINTS, CONSTRAINT_POINTS
from repik.design.designed import DesignedInverse
from repik.design.engine import OptimiserReport, span_bytes
from repik.design.proof import PROOF_SECONDS
from repik.design.task import Task
from repik.design.tube import Tube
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
from repik.limits import MAX_CYCLES, MAX_OPTIMISER_STARTS, require_memory
from repik.manipulators.base import Manipulator
from repik.region import Quadrature

CONSTRAINT_SEED, CERTIFY_SEED = 23, 29  # tube samples independent of the nodes and each other


@dataclass(frozen=True, eq=False)
class TubeDesignResult:
    """A region-objective design on ``tube`` (module docstring): ``coefficients (N, r)``,
    ``cost`` ``C`` on ``quadrature``, the margin on the tube, and ``check`` the
    verification run on the task (``None`` where none was given)."""

    inverse: AugmentedInverse
    basis: GradientBasis
    coefficients: FloatArray
    cost: float
    desired: GeneralizedInverse
    tube: Tube
    quadrature: Quadrature
    margin: TubeCertificate
    optimiser: OptimiserReport
    check: TaskCheck | None


def design_on_tube(
    manipulator: Manipulator,
    basis: Sequence[dict[str, object]] | GradientBasis,
    tube: Tube,
    *,
    desired: GeneralizedInverse | None = None,
    epsilon: float = 0.0,
    along: int = 64,
    points: int = 16,
    seed: int = 0,
    starts: int = 2,
    task: Task | None = None,
    cycles: int = 3,
    proof_seconds: float = PROOF_SECONDS,
    progress: Callable[[str], None] | None = None,
    force_large: bool = False,
) -> TubeDesignResult:
    """The repeatable inverse nearest to ``desired`` (default ``J⁺``) on ``tube``.

    ``basis``: family tables (scaled on the tube's bounding box) or a
    :class:`GradientBasis`; ``along``, ``points``, ``seed``: the tube's quadrature
    (:meth:`~repik.design.tube.Tube.quadrature`); ``epsilon``: the required margin;
    ``task``: the cyclic task driven ``cycles`` times to verify the design;
    ``proof_seconds``: the whole proof's budget, shared by the cover's boxes;
    ``force_large`` as for :func:`~repik.design.engine.design_inverse`."""
    say = progress or (lambda message: None)
    if tube.n != manipulator.n:
        raise InputError(f"tube: {tube.n} joints, the arm {manipulator.name} has {manipulator.n}")
    if not (isinstance(epsilon, int | float) and 0.0 <= epsilon < 1.0):
        raise InputError(f"epsilon must be in [0, 1), got {epsilon!r}")
    starts = count(starts, "starts", maximum=MAX_OPTIMISER_STARTS)
    cycles = count(cycles, "cycles", 1, MAX_CYCLES)
    G_d = Pseudoinverse(manipulator) if desired is None else desired
    functions = (
        basis
        if isinstance(basis, GradientBasis)
        else build_basis(
            list(basis), manipulator.n, region=tube.bounding_box(), manipulator=manipulator
        )
    )
    quadrature = tube.quadrature(along, points, seed)
    require_memory(
        span_bytes(quadrature.size, manipulator.n, manipulator.m, functions.size),
        f"the span of {functions.size} basis functions at {quadrature.size} nodes",
        force=force_large,
    )
    say(f"building the problem: {functions.size} basis functions, {quadrature.size} tube nodes")
    extra = tube.sample(CONSTRAINT_POINTS, CONSTRAINT_SEED)
    sample = tube.sample(CERTIFY_POINTS, CERTIFY_SEED)  # the margin's independent check
    span, A, report, values = optimise_on_tube(
        manipulator, functions, tube, G_d, quadrature, None, extra, sample, epsilon, starts, say
    )
    inverse = DesignedInverse(manipulator, functions, A, region=tube)
    margin = certify_on_tube(span, A, tube, sample, values, epsilon, proof_seconds, say)
    check = None
    if task is not None:
        say(f"verifying: {task.name} simulated with the design")
        check = check_on_tube(
            inverse, G_d, task.name, task.path, task.q0, task.speed, tube, cycles
        )
    return TubeDesignResult(
        inverse, functions, A, span.cost(A), G_d, tube, quadrature, margin, report, check
    )
