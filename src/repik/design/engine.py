"""The design engine: the repeatable inverse nearest to a desired one, verified.

:func:`design_inverse` minimises ``C = ∫_Ω ‖G_r − G_d‖²_F dq`` (eq. (16); its ``r > 1`` form in
:mod:`repik.design.span`) over ``V = B(q) A`` for any arm, any registered desired
inverse and any :class:`~repik.design.bases.GradientBasis`, on a
:class:`~repik.region.Quadrature` (tensor Gauss–Legendre for few free joints, scrambled
Sobol points for many), subject to the algorithmic-singularity margin
``|n_J·v|/‖v‖ ≥ ε(1 + PROOF_ROOM)`` at the nodes and a constraint sample (``r > 1``:
``det(VᵀN_J)/√det(VᵀV)``, the product of the cosines of the principal angles between
``span V`` and the null space, a smooth lower bound on the smallest): where that
constraint is active the margin would touch ε and no finite proof could show
``margin ≥ ε``, so the optimiser keeps a 1 % room above it.
Then, independently of the optimiser (:mod:`repik.design.certificate`,
:mod:`repik.design.verification`):

1. the integration error is estimated by re-evaluating the optimum's cost on a rule
   of half the resolution (an independent Sobol scramble, or half the Gauss–Legendre
   points per joint);
2. the margin (``|n_J·v|/‖v‖``; for ``r > 1`` the smallest principal cosine between
   ``span V`` and the null space) is *observed* on a dense sample of the region
   independent of the nodes, with the region's vertices and face centres, refined by
   local minimisation (and sampled on an optional larger safety region), with no sign
   change of ``det(VᵀN_J)``; where it falls below ε between the constraint points,
   those worst points join the constraints and the design is optimised again (up to
   ``RECUT_ROUNDS`` times); then it is *certified* by a branch-and-bound proof of
   ``margin ≥ ε`` on the whole region (:mod:`repik.design.proof`), or the certificate
   says why not;
3. :class:`Verification`: the costs of simple baselines (the best constant gradient,
   locking joints ``h = q_i``), the numeric Lie bracket residual (analytic
   derivatives: round-off for a repeatable inverse), and the drift over a few cycles
   of a small circle through the region's centre, with the largest joint-space
   distance to the desired inverse's own motion over the first cycle.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from repik._validation import FloatArray, count
from repik.design.bases import GradientBasis, build_basis
from repik.design.certificate import (
    MarginCertificate,
    certify_margin,
    constraint_sample,
    with_proof,
    worst_points,
)
from repik.design.optimise import FEASIBILITY_TOL, Run, best_run, solve_slsqp, starting_points
from repik.design.progress import Watch, silent
from repik.design.proof import PROOF_SECONDS
from repik.design.span import BasisLike, GradientSpan, SpanConstraints
from repik.design.subspace import minimise_unconstrained, solve_subspace
from repik.design.verification import (
    Verification,
    VerifyOptions,
    verify_design,
)
from repik.errors import InputError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_OPTIMISER_STARTS, require_memory
from repik.manipulators.base import Manipulator
from repik.region import Box, Quadrature

DEFAULT_VERIFY = VerifyOptions()
RECUT_ROUNDS = 2  # re-optimisations with the certificate's worst points as constraints
PROOF_ROOM = 0.01  # the optimiser imposes ε(1 + PROOF_ROOM): room for the proof of ε
RECUT_POINTS = 256
START_SPREAD = 0.05  # relative size of the perturbed starts around the least-squares fit


def imposed_margin(epsilon: float) -> float:
    """The margin the optimiser imposes for a required ``ε``: ``ε(1 + PROOF_ROOM)``, room
    for the proof of ``ε``, but never more than halfway from ``ε`` to 1 (no inverse has
    a margin of 1 or more, so near 1 the room shrinks instead)."""
    return min(epsilon * (1 + PROOF_ROOM), 0.5 * (1.0 + epsilon))


@dataclass(frozen=True)
class OptimiserReport:
    """How SLSQP went: best run's message and iterations, starts tried and converged."""

    message: str
    iterations: int
    starts_tried: int
    starts_converged: int
    sign: int
    seconds: float


@dataclass(frozen=True)
class DesignResult:
    """A designed repeatable inverse and its certificate; ``coefficients`` is ``(N, r)``."""

    inverse: AugmentedInverse
    basis: GradientBasis
    coefficients: FloatArray
    cost: float
    coarse_cost: float
    desired: GeneralizedInverse
    region: Box
    quadrature: Quadrature
    margin: MarginCertificate
    optimiser: OptimiserReport
    verification: Verification | None
    span: GradientSpan = field(repr=False)

    @property
    def cost_error(self) -> float:
        """The integration-error estimate ``|C − C_coarse|`` (half the resolution)."""
        return abs(self.cost - self.coarse_cost)

    @property
    def manipulator(self) -> Manipulator:
        return self.inverse.manipulator


def design_inverse(
    manipulator: Manipulator,
    basis: BasisLike | list[dict[str, object]],
    region: Box,
    *,
    desired: GeneralizedInverse | None = None,
    epsilon: float = 0.0,
    safety_region: Box | None = None,
    rule: str = "auto",
    points: int | None = None,
    seed: int = 0,
    starts: int = 2,
    verify: VerifyOptions | None = DEFAULT_VERIFY,
    progress: Callable[[str], None] | None = None,
    proof_seconds: float = PROOF_SECONDS,
    force_large: bool = False,
) -> DesignResult:
    """Design the repeatable inverse nearest to ``desired`` (default the pseudoinverse).

    ``basis``: a :class:`GradientBasis`, family tables (``[{"kind": "linear"}, …]``, see
    :func:`~repik.design.bases.build_basis`) or scalar functions; ``epsilon``: required
    margin; ``rule``/``points``/``seed``: the quadrature (:meth:`Box.quadrature`);
    ``starts``: optimiser starts; ``verify=None`` skips the verification;
    ``proof_seconds``: the budget of the margin proof. Raises
    :class:`~repik.errors.InputError` before any work when the span's estimated memory
    (:func:`span_bytes`) exceeds the free memory, unless ``force_large``, and
    :class:`~repik.errors.DesignError` when no feasible design is found or the design
    is singular in the region.
    """
    say = progress or (lambda message: None)
    if not (isinstance(epsilon, int | float) and 0.0 <= epsilon < 1.0):
        raise InputError(f"epsilon must be in [0, 1), got {epsilon!r}")
    starts = count(starts, "starts", maximum=MAX_OPTIMISER_STARTS)
    functions = _as_gradient_basis(basis, manipulator, region)
    quad = region.quadrature(rule, points, seed)
    require_memory(
        span_bytes(quad.size, manipulator.n, manipulator.m, functions.size),
        f"the span of {functions.size} basis functions at {quad.size} nodes",
        force=force_large,
    )
    say(f"building the problem: {functions.size} basis functions, {quad.size} nodes ({quad.rule})")
    extra = constraint_sample(region)
    began = time.perf_counter()
    for round_ in range(1 + RECUT_ROUNDS):
        if round_:
            say(
                f"the margin falls below ε between the constraint points: optimising again "
                f"with it imposed at {RECUT_POINTS} more points (round {round_ + 1} of "
                f"at most {1 + RECUT_ROUNDS})"
            )
        span = GradientSpan.build(
            manipulator,
            functions,
            region,
            desired,
            quadrature=quad,
            extra_constraint_points=extra,
            progress=say,
        )
        A, report = optimise_span(span, imposed_margin(epsilon), starts, Watch(say))
        inverse = span.inverse(A)
        say("certifying the margin: its least value over samples, vertices and faces")
        certificate = certify_margin(span, A, report.sign, epsilon, safety_region, inverse)
        if certificate.meets_epsilon:
            break
        # ε fails between the constraint points: impose it where the certificate found
        # the margin smallest too, and optimise again.
        extra = np.concatenate([extra, worst_points(span, A, region, RECUT_POINTS)])
    report = OptimiserReport(**{**vars(report), "seconds": time.perf_counter() - began})
    say("proving the margin")
    certificate = with_proof(certificate, span, A, proof_seconds, say)
    cost = span.cost(A)
    coarse = _coarse_cost(span, A, seed)
    verification = None
    if verify is not None:
        verification = verify_design(inverse, span, verify, say, optimise_span)
    return DesignResult(
        inverse=inverse,
        basis=span.basis,
        coefficients=A,
        cost=cost,
        coarse_cost=coarse,
        desired=span.desired,
        region=region,
        quadrature=quad,
        margin=certificate,
        optimiser=report,
        verification=verification,
        span=span,
    )


def span_bytes(nodes: int, n: int, m: int, functions: int) -> float:
    """Estimated peak bytes of a span's build: ``B_p`` (n×N), ``K_p`` (m×N) and
    ``b_p`` (N) at every node, float64, three times over for the temporaries (the
    tests hold it within a factor of two of the measured peak)."""
    return 3.0 * 8 * nodes * functions * (n + m + 1)


def _as_gradient_basis(
    basis: BasisLike | list[dict[str, object]], manipulator: Manipulator, region: Box
) -> GradientBasis:
    if isinstance(basis, list) and basis and all(isinstance(b, dict) for b in basis):
        return build_basis(basis, manipulator.n, region=region, manipulator=manipulator)
    if isinstance(basis, GradientBasis):
        return basis
    from repik.design.span import as_basis

    return as_basis(basis, manipulator.n)


def optimise_span(
    span: GradientSpan, epsilon: float, starts: int, watch: Watch | None = None
) -> tuple[FloatArray, OptimiserReport]:
    """The best feasible coefficients ``A (N, r)`` from several starts; progress goes to
    ``watch``."""
    watch = watch or silent()
    if span.r > 1:
        found = solve_subspace(span, epsilon, starts, watch)
        report = OptimiserReport(
            found.message,
            found.iterations,
            found.starts_tried,
            found.starts_converged,
            found.sign,
            0.0,
        )
        return found.coefficients, report
    cons = SpanConstraints.build(span, None, (), epsilon)
    runs = []
    points = starting_points(cons, starts, START_SPREAD)
    for k, (x0, sign) in enumerate(points, 1):
        watch.stage(f"optimising from start {k} of {len(points)}")
        # The margin is usually inactive at the optimum: minimise C alone first (BFGS; C is
        # invariant to scaling a, so no normalisation is needed) and keep the result if it
        # is feasible; otherwise SLSQP with the constraints by cutting planes.
        free = minimise_unconstrained(span, x0[:, None], watch)
        a = free.x / np.linalg.norm(free.x)
        sign = 1 if np.sum(np.sign(span.C_Nb[:, 0, :] @ a)) >= 0 else -1
        if cons.violation(a, sign) <= FEASIBILITY_TOL:
            free.success = bool(free.success or free.status == 2)  # 2: round-off level
            runs.append(Run(a, sign, span.cost(a), True, free))
        else:
            runs.append(solve_slsqp(cons, sign, cons.start(a), watch))
    best = best_run(runs, cons)
    converged = sum(bool(run.result.success) for run in runs)
    a = best.a / np.linalg.norm(best.a)
    report = OptimiserReport(
        str(best.result.message), int(best.result.nit), len(runs), converged, best.sign, 0.0
    )
    return a[:, None], report


def _coarse_cost(span: GradientSpan, A: FloatArray, seed: int) -> float:
    """The optimum's cost on a rule of half the resolution (an error estimate)."""
    quad, region = span.quadrature, span.region
    if quad.rule == "sobol":
        half = region.quadrature("sobol", max(quad.size // 2, 1), seed + 1)
    else:
        half = region.quadrature("gauss-legendre", max(quad.points // 2, 1))
    coarse = GradientSpan.build(
        span.manipulator, span.basis, region, span.desired, quadrature=half, check=False
    )
    return coarse.cost(A)
