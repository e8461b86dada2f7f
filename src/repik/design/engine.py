"""The design engine: the repeatable inverse nearest to a desired one, verified.

:func:`design` minimises ``C = ∫_Ω ‖G_r − G_d‖²_F dq`` (eq. (16); its ``r > 1`` form in
:mod:`repik.design.basis`) over ``V = B(q) A`` for any arm, any registered desired
inverse and any :class:`~repik.design.bases.GradientBasis`, on a
:class:`~repik.region.Quadrature` (tensor Gauss–Legendre for few free joints, scrambled
Sobol points for many), subject to the algorithmic-singularity margin
``|n_J·v|/‖v‖ ≥ ε`` at the nodes and a constraint sample (``r > 1``:
``det(VᵀN_J)/√det(VᵀV) ≥ ε``, the product of the cosines of the principal angles
between ``span V`` and the null space, a smooth lower bound on the smallest).
Then, independently of the optimiser:

1. the integration error is estimated by re-evaluating the optimum's cost on a rule
   of half the resolution (an independent Sobol scramble, or half the Gauss–Legendre
   points per joint);
2. the margin is *certified* on a dense sample of the region disjoint from the nodes
   (and optionally of a larger safety region): the smallest algorithmic margin of
   the designed inverse (its ``algorithmic_margin``: ``σ_min(N_Jᵀ V̂)``, ``V̂`` the
   column-normalised ``V``, which is ``|n_J·v|/‖v‖`` for ``r = 1``) and where it
   occurs, and no sign change of ``det(VᵀN_J)``;
3. :class:`Verification`: the costs of simple baselines (the best constant gradient,
   locking joints ``h = q_i``), the numeric Lie bracket residual (analytic
   derivatives: round-off for a repeatable inverse), and the drift over a few cycles
   of a small circle through the region's centre, with the largest joint-space
   distance to the desired inverse's own motion over the first cycle.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_vector, count
from repik.design.bases import GradientBasis, build_basis
from repik.design.basis import BasisLike, GradientSpan, SpanConstraints
from repik.design.direct import FEASIBILITY_TOL, Run, best_run, solve_slsqp, starting_points
from repik.design.subspace import minimise_unconstrained, solve_subspace
from repik.errors import DesignError, InputError, RepikError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.manipulators.base import Manipulator
from repik.region import Box, Quadrature
from repik.repeatability.lie_bracket import check_lie_bracket
from repik.simulation.paths import Circle, Path
from repik.simulation.simulate import simulate

CERTIFY_POINTS = 2**14  # dense independent sample for the margin (Sobol, other seed)
CERTIFY_SEED = 7919
CONSTRAINT_POINTS = 2**12  # where the margin is imposed besides the nodes (another seed)
CONSTRAINT_SEED = 104729
START_SPREAD = 0.05  # relative size of the perturbed starts around the least-squares fit


@dataclass(frozen=True)
class VerifyOptions:
    """What :func:`design` checks after optimising (see the module docstring, item 3).

    ``start``: the circle's start configuration (default: the region's centre);
    ``radius`` (m) and ``cycles`` of the circle, in the plane of the first two position
    coordinates (normal ``+z`` for 3-D positions); ``lbc_samples`` random points of the
    region for the Lie bracket test; ``baselines`` and ``simulate`` switch those parts.
    """

    start: FloatArray | None = None
    radius: float = 0.05
    cycles: int = 3
    lbc_samples: int = 128
    baselines: bool = True
    simulate: bool = True


@dataclass(frozen=True)
class MarginCertificate:
    """The algorithmic margin of the design, ``σ_min(N_Jᵀ V̂)`` (``|n_J·v|/‖v‖`` for r = 1).

    ``margin`` and ``at``: the smallest value on ``sample_size`` points of the region
    disjoint from the nodes and where it occurs; ``node_margin`` the smallest at the
    nodes; ``safety_*`` the same on the larger ``safety_region`` when one was given.
    """

    epsilon: float
    margin: float
    at: FloatArray
    sample_size: int
    node_margin: float
    safety_region: Box | None = None
    safety_margin: float | None = None
    safety_at: FloatArray | None = None


@dataclass(frozen=True)
class Verification:
    """Independent checks of a design; see the module docstring (item 3).

    ``baselines``: name → cost (``None`` where that inverse is singular in the region);
    ``drift``: ``‖q_end,k − q_0‖`` per cycle of ``path`` from ``q0``;
    ``desired_drift`` the same for the desired inverse; ``max_distance_to_desired``:
    ``max_s ‖q_design(s) − q_desired(s)‖`` over the first cycle.
    """

    baselines: Mapping[str, float | None]
    lbc_residual: float
    lbc_worst_at: FloatArray
    lbc_samples: int
    path: Path | None = None
    q0: FloatArray | None = None
    drift: FloatArray | None = None
    desired_drift: FloatArray | None = None
    max_distance_to_desired: float | None = None
    note: str = ""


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
    cost_error: float
    coarse_cost: float
    desired: GeneralizedInverse
    region: Box
    quadrature: Quadrature
    margin: MarginCertificate
    optimiser: OptimiserReport
    verification: Verification | None
    span: GradientSpan = field(repr=False)

    @property
    def manipulator(self) -> Manipulator:
        return self.inverse.manipulator


def design(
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
    verify: VerifyOptions | None = VerifyOptions(),
    progress: Callable[[str], None] | None = None,
) -> DesignResult:
    """Design the repeatable inverse nearest to ``desired`` (default the pseudoinverse).

    ``basis``: a :class:`GradientBasis`, family tables (``[{"kind": "linear"}, …]``, see
    :func:`~repik.design.bases.build_basis`) or scalar functions; ``epsilon``: required
    margin; ``rule``/``points``/``seed``: the quadrature (:meth:`Box.quadrature`);
    ``starts``: optimiser starts; ``verify=None`` skips the verification. Raises
    :class:`~repik.errors.DesignError` when no feasible design is found or the design
    is singular in the region.
    """
    say = progress or (lambda message: None)
    if not (isinstance(epsilon, int | float) and 0.0 <= epsilon < 1.0):
        raise InputError(f"epsilon must be in [0, 1), got {epsilon!r}")
    starts = count(starts, "starts")
    functions = _as_gradient_basis(basis, manipulator, region)
    quad = region.quadrature(rule, points, seed)
    say(f"building the problem: {functions.size} basis functions, {quad.size} nodes ({quad.rule})")
    span = GradientSpan.build(
        manipulator, functions, region, desired, quadrature=quad,
        extra_constraint_points=constraint_sample(region),
    )  # fmt: skip
    began = time.perf_counter()
    say("optimising")
    A, report = _optimise(span, epsilon, starts)
    report = OptimiserReport(**{**vars(report), "seconds": time.perf_counter() - began})
    inverse = span.inverse(A if manipulator.r > 1 else A[:, 0])
    say("certifying the margin")
    certificate = certify_margin(span, A, report.sign, epsilon, safety_region, inverse)
    cost = span.cost(A if manipulator.r > 1 else A[:, 0])
    coarse = _coarse_cost(span, A, seed)
    verification = None
    if verify is not None:
        say("verifying: baselines, Lie bracket, drift")
        verification = verify_design(inverse, span, verify, say)
    return DesignResult(
        inverse=inverse,
        basis=span.basis,
        coefficients=A,
        cost=cost,
        cost_error=abs(cost - coarse),
        coarse_cost=coarse,
        desired=span.desired,
        region=region,
        quadrature=quad,
        margin=certificate,
        optimiser=report,
        verification=verification,
        span=span,
    )


def _as_gradient_basis(
    basis: BasisLike | list[dict[str, object]], manipulator: Manipulator, region: Box
) -> GradientBasis:
    if isinstance(basis, list) and basis and all(isinstance(b, dict) for b in basis):
        return build_basis(basis, manipulator.n, region=region, manipulator=manipulator)
    if isinstance(basis, GradientBasis):
        return basis
    from repik.design.basis import as_basis

    return as_basis(basis, manipulator.n)


def _optimise(
    span: GradientSpan, epsilon: float, starts: int
) -> tuple[FloatArray, OptimiserReport]:
    """The best feasible coefficients ``A (N, r)`` from several starts."""
    if span.r > 1:
        A, sign, message, iterations, tried, converged = solve_subspace(span, epsilon, starts)
        return A, OptimiserReport(message, iterations, tried, converged, sign, 0.0)
    cons = SpanConstraints.build(span, None, (), epsilon)
    runs = []
    for x0, sign in starting_points(cons, starts, START_SPREAD):
        # The margin is usually inactive at the optimum: minimise C alone first (BFGS; C is
        # invariant to scaling a, so no normalisation is needed) and keep the result if it
        # is feasible; otherwise SLSQP with the constraints by cutting planes.
        free = minimise_unconstrained(span, x0[:, None])
        a = free.x / np.linalg.norm(free.x)
        sign = 1 if np.sum(np.sign(span.C_Nb[:, 0, :] @ a)) >= 0 else -1
        if cons.violation(a, sign) <= FEASIBILITY_TOL:
            free.success = bool(free.success or free.status == 2)  # 2: round-off level
            runs.append(Run(a, sign, span.cost(a), True, free))
        else:
            runs.append(solve_slsqp(cons, sign, x0))
    best = best_run(runs, cons)
    converged = sum(bool(run.result.success) for run in runs)
    a = best.a / np.linalg.norm(best.a)
    report = OptimiserReport(
        str(best.result.message), int(best.result.nit), len(runs), converged, best.sign, 0.0
    )
    return a[:, None], report


def certify_margin(
    span: GradientSpan,
    A: FloatArray,
    sign: int,
    epsilon: float,
    safety_region: Box | None,
    inverse: AugmentedInverse,
) -> MarginCertificate:
    """Check the margin on a dense sample disjoint from the nodes; see :class:`MarginCertificate`.

    Raises :class:`DesignError` if ``det(VᵀN_J)`` changes sign (an algorithmic
    singularity between the nodes).
    """
    coefficients = A if span.r > 1 else A[:, 0]
    node = float(np.min(inverse.algorithmic_margin(span.nodes)))
    margin, at, size = _sample_margin(span, coefficients, sign, span.region, inverse)
    safety_margin = safety_at = None
    if safety_region is not None:
        if safety_region.n != span.region.n:
            raise InputError(f"safety region bounds {safety_region.n} joints, not {span.region.n}")
        safety_margin, safety_at, _ = _sample_margin(
            span, coefficients, sign, safety_region, inverse
        )
    return MarginCertificate(
        epsilon, margin, at, size, node, safety_region, safety_margin, safety_at
    )


def _sample_margin(
    span: GradientSpan,
    coefficients: FloatArray,
    sign: int,
    region: Box,
    inverse: AugmentedInverse,
) -> tuple[float, FloatArray, int]:
    sample = dense_sample(region)
    signed = sign * span.margins_at(coefficients, sample)
    worst = int(np.argmin(signed))
    if signed[worst] <= 0:
        where = np.array2string(sample[worst], precision=4)
        raise DesignError(
            f"the design has an algorithmic singularity near q = {where} (det(VᵀN_J) changes "
            "sign between the quadrature nodes); raise epsilon or the quadrature points"
        )
    # r = 1: |n_J·v|/‖v‖ is the signed margin's magnitude, already computed.
    true = signed if span.r == 1 else inverse.algorithmic_margin(sample)
    worst = int(np.argmin(true))
    return float(true[worst]), sample[worst], int(sample.shape[0])


def dense_sample(region: Box) -> FloatArray:
    """``CERTIFY_POINTS`` points of ``region`` independent of the design nodes: a grid over
    up to 3 free joints (including the faces) plus scrambled Sobol points of another seed."""
    d = len(region.free)
    if d == 0:
        return region.lower[None].copy()
    parts = [region.sobol(CERTIFY_POINTS, seed=CERTIFY_SEED)[0]]
    if d <= 3:
        parts.append(region.grid(max(2, round((CERTIFY_POINTS / 2) ** (1 / d)))))
    return np.concatenate(parts)


def constraint_sample(region: Box) -> FloatArray:
    """Points besides the nodes where the optimiser imposes the margin: Sobol points of
    their own seed, plus (up to 3 free joints) a grid including the faces of the box."""
    d = len(region.free)
    if d == 0:
        return region.lower[None].copy()
    parts = [region.sobol(CONSTRAINT_POINTS, seed=CONSTRAINT_SEED)[0]]
    if d <= 3:
        parts.append(region.grid(max(2, round((CONSTRAINT_POINTS / 4) ** (1 / d)))))
    return np.concatenate(parts)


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
    return coarse.cost(A if span.r > 1 else A[:, 0])


def verify_design(
    inverse: AugmentedInverse,
    span: GradientSpan,
    options: VerifyOptions,
    say: Callable[[str], None],
) -> Verification:
    """Baselines, Lie bracket residual and drift; see :class:`Verification`."""
    region = span.region
    baselines = baseline_costs(span) if options.baselines else {}
    report = check_lie_bracket(inverse, region, samples=options.lbc_samples, seed=1)
    base = Verification(
        baselines, report.max_residual, report.worst_point, int(report.points.shape[0])
    )
    if not options.simulate:
        return base
    q0 = region.center if options.start is None else as_vector(options.start, "start", region.n)
    arm = inverse.manipulator
    if arm.position_dim < 2:
        return _replace(base, note="no drift check: the task has fewer than 2 positions")
    path = verification_circle(arm, q0, options.radius)
    say(f"simulating {options.cycles} cycles of a {options.radius:g} m circle")
    try:
        mine = simulate(inverse, path, q0, cycles=options.cycles, speed=options.radius)
        theirs = simulate(span.desired, path, q0, cycles=1, speed=options.radius)
    except RepikError as exc:
        return _replace(base, path=path, q0=q0, note=f"drift check failed: {exc}")
    first, other = mine.first_cycle, theirs.first_cycle
    distance = float(np.linalg.norm(mine.q[first] - theirs.q[other], axis=-1).max())
    return _replace(
        base,
        path=path,
        q0=q0,
        drift=np.asarray(mine.drift),
        desired_drift=np.asarray(theirs.drift),
        max_distance_to_desired=distance,
    )


def _replace(v: Verification, **changes: object) -> Verification:
    from dataclasses import replace

    return replace(v, **changes)  # type: ignore[arg-type]


def verification_circle(arm: Manipulator, q0: ArrayLike, radius: float) -> Circle:
    """A circle of ``radius`` through the tip position at ``q0``, centred ``radius`` back
    along the first position axis, in the plane of the first two (normal ``+z`` in 3-D)."""
    p0 = arm.fk(q0)[: arm.position_dim]
    center = p0.copy()
    center[0] -= radius
    normal = np.array([0.0, 0.0, 1.0]) if arm.position_dim == 3 else None
    return Circle(center, p0, normal=normal)


def baseline_costs(span: GradientSpan) -> dict[str, float | None]:
    """The cost of simple repeatable inverses on the same quadrature: the best constant
    gradient (``None`` if it has a singularity in the region), and locking each set of
    ``r`` joints, ``h = (q_i, …)`` (``None`` where ``N_Jᵀ e_i`` vanishes on the region)."""
    arm, region = span.manipulator, span.region
    linear = build_basis([{"kind": "linear"}], arm.n, manipulator=arm)
    lin = GradientSpan.build(
        arm, linear, region, span.desired, quadrature=span.quadrature, check=False
    )
    out: dict[str, float | None] = {}
    try:
        A, _ = _optimise(lin, 0.0, 2)
        margins = lin.margins_at(A if arm.r > 1 else A[:, 0], dense_sample(region))
        ok = np.all(margins > 0) or np.all(margins < 0)
        out["best constant gradient"] = lin.cost(A if arm.r > 1 else A[:, 0]) if ok else None
    except (DesignError, np.linalg.LinAlgError):
        out["best constant gradient"] = None
    for joints in itertools.combinations(range(arm.n), arm.r):
        A = np.zeros((arm.n, arm.r))
        A[list(joints), range(arm.r)] = 1.0
        name = "lock " + ", ".join(arm.joint_names[j] for j in joints)
        coefficients = A if arm.r > 1 else A[:, 0]
        margins = lin.margins(coefficients)
        if not (np.all(margins > 1e-9) or np.all(margins < -1e-9)):
            out[name] = None
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            value = lin.cost(coefficients)
        out[name] = value if np.isfinite(value) else None
    return out
