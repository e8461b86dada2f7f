"""The direct method (method 2): the best augmenting gradient in a span, eqs. (12)–(16).

:func:`design_direct` minimises the cost (16), ``C(a) = ∫_Ω ‖G_dᵀv‖²/(n_J·v)² dq`` over
``v = Σ a_i ∇h_i`` (quadrature and exact gradient in :class:`~repik.design.span.GradientSpan`),
with SLSQP from several deterministic starts (:mod:`repik.design.optimise`), subject to

- a normalisation (``C`` and the control are invariant to scaling ``a``): entries
  ``fixed = {i: value}`` (the paper's ``γ = a_3 = 1``), or ``‖a‖ = 1`` by default;
- optional norm bounds ``‖a[group]‖ ≤ bound`` (the paper's ``√(α² + β²) ≤ r_max``);
- one sign ``σ = ±1`` of ``n_J·v`` over the region and the algorithmic-singularity
  margin ``σ(b_p·a) ≥ ε‖B_p a‖`` at the nodes, i.e. ``|n_J·v|/‖v‖ ≥ ε`` (the smooth
  ``(b_p·a)² ≥ ε² aᵀB_pᵀB_p a`` on the branch ``σ b_p·a ≥ 0``; a convex cone in ``a``).
  Under ``fixed`` both branches are tried; under ``‖a‖ = 1``, ``−a`` is the same control.

The margin of the optimum is then checked on a dense sample of Ω independent of the
nodes (a grid and uniform random points). :func:`paper_direct_design` is the paper's
PPR example, eqs. (29)–(34). :func:`region_cost` scores any two inverses by the same
integral ``∫_Ω ‖G − G_d‖²_F dq`` (eqs. (9)–(11), (25)), for comparing controls.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields

import numpy as np

from repik._validation import FloatArray, count
from repik.design.bases import GradientBasis
from repik.design.optimise import best_run, solve_slsqp, starting_points
from repik.design.span import (
    BasisLike,
    GradientSpan,
    NormBound,
    SpanConstraints,
    linear_basis,
)
from repik.errors import DesignError, InputError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_OPTIMISER_STARTS
from repik.manipulators.base import Manipulator
from repik.manipulators.planar import ppr_arm
from repik.region import Box

DENSE_GRID = 4096  # about this many grid points in the dense check, plus DENSE_RANDOM
DENSE_RANDOM = 1024


@dataclass(frozen=True)
class DirectResult:
    """A direct-method design: ``v = Σ a_i ∇h_i`` and its repeatable inverse ``G_r``.

    ``cost`` is ``C(a)`` (eq. (16)) by the quadrature of ``span``; ``sign`` is the sign
    ``σ`` of ``n_J·v`` on Ω. ``min_singularity_margin`` is the smallest
    ``σ n_J·v/‖v‖`` on the dense sample (``|n_J·v|/‖v‖`` there), at ``min_margin_at``
    ``(n,)``; ``node_margin`` is the smallest one at the quadrature nodes.
    ``message``, ``status`` and ``iterations`` are SLSQP's for the best start (its last
    cutting-plane round); ``starts_converged`` counts the runs SLSQP reported converged.
    """

    coefficients: FloatArray
    basis: GradientBasis
    cost: float
    inverse: AugmentedInverse
    sign: int
    min_singularity_margin: float
    min_margin_at: FloatArray
    node_margin: float
    span: GradientSpan
    message: str
    status: int
    iterations: int
    starts_tried: int
    starts_converged: int

    @property
    def quadrature_points(self) -> int:
        """Gauss–Legendre points per free joint."""
        return self.span.quadrature_points

    @property
    def node_count(self) -> int:
        """Number of quadrature nodes ``P``."""
        return int(self.span.weights.shape[0])


@dataclass(frozen=True)
class PaperDirectResult(DirectResult):
    """The PPR design of eqs. (29)–(34), ``v = (α, β, γ)``, ``αs − βc = r cos(θ₃ − ψ)``."""

    @property
    def alpha(self) -> float:
        return float(self.coefficients[0])

    @property
    def beta(self) -> float:
        return float(self.coefficients[1])

    @property
    def gamma(self) -> float:
        return float(self.coefficients[2])

    @property
    def r(self) -> float:
        """``√(α² + β²)``."""
        return float(np.hypot(self.alpha, self.beta))

    @property
    def psi(self) -> float:
        """``arctan(−α/β)`` on the branch with ``r sin ψ = α``, ``r cos ψ = −β``."""
        return float(np.arctan2(self.alpha, -self.beta))


def design_direct(
    manipulator: Manipulator,
    basis: BasisLike,
    region: Box,
    *,
    desired: GeneralizedInverse | None = None,
    fixed: Mapping[int, float] | None = None,
    norm_bounds: Sequence[NormBound] = (),
    margin: float = 0.0,
    quadrature_points: int = 64,
    starts: int = 6,
) -> DirectResult:
    """The direct method (eqs. (12)–(16)) for an ``r = 1`` arm over the box ``region``.

    ``basis``: ``N`` scalar functions ``h_i`` (their gradients span ``v``); ``desired``:
    ``G_d`` (default the pseudoinverse); ``fixed``: normalisation ``{index: value}``
    (default ``‖a‖ = 1``); ``norm_bounds``: ``[(indices, bound), …]`` meaning
    ``‖a[indices]‖ ≤ bound``; ``margin``: ``ε`` in ``|n_J·v|/‖v‖ ≥ ε`` at the nodes;
    ``quadrature_points`` per free joint (``P = points^d`` nodes; the margin holds at
    all of them, imposed by cutting planes); ``starts``: deterministic starts. Raises
    :class:`~repik.errors.DesignError` when no start converges to a feasible design or
    the design has an algorithmic singularity between the nodes.
    """
    if manipulator.r != 1:
        raise InputError(
            f"the direct method needs r = 1 (one redundant degree), {manipulator.name} has "
            f"r = {manipulator.r}; repik.design_inverse handles any r"
        )
    starts = count(starts, "starts", 1, MAX_OPTIMISER_STARTS)  # before any work
    span = GradientSpan.build(manipulator, basis, region, desired, quadrature_points)
    cons = SpanConstraints.build(span, fixed, norm_bounds, margin)
    runs = [solve_slsqp(cons, sign, x0) for x0, sign in starting_points(cons, starts)]
    best = best_run(runs, cons)
    margins = best.sign * span.margins_at(best.a, dense := _dense_sample(region))
    worst = int(np.argmin(margins))
    if margins[worst] <= 0:
        where = np.array2string(dense[worst], precision=4)
        raise DesignError(
            f"the design has an algorithmic singularity in the region near q = {where} "
            "(n_J·v changes sign between nodes); raise margin or quadrature_points"
        )
    return DirectResult(
        coefficients=best.a,
        basis=span.basis,
        cost=span.cost(best.a),
        inverse=span.inverse(best.a),
        sign=best.sign,
        min_singularity_margin=float(margins[worst]),
        min_margin_at=dense[worst],
        node_margin=float((best.sign * span.margins(best.a)).min()),
        span=span,
        message=str(best.result.message),
        status=int(best.result.status),
        iterations=int(best.result.nit),
        starts_tried=len(runs),
        starts_converged=sum(bool(run.result.success) for run in runs),
    )


def paper_direct_design(
    region: tuple[float, float] = (-np.pi / 12, np.pi / 12),
    r_max: float | None = 0.9,
    *,
    margin: float = 0.0,
    quadrature_points: int = 64,
    starts: int = 6,
) -> PaperDirectResult:
    """The PPR example (eqs. (29)–(34)): ``v = (α, β, 1)``, ``√(α² + β²) ≤ r_max``.

    ``region = (a, b)`` bounds ``θ₃`` (``d₁ = d₂ = 0``: they do not enter ``J``);
    ``r_max = None`` drops the bound. For ``[−π/12, π/12]`` and ``r_max = 0.9`` the
    paper's optimum is ``α = 0, β = −0.9, γ = 1`` (eq. (34)), ``ψ* = (a + b)/2`` (eq. (33)).
    """
    lower, upper = (float(t) for t in region)
    if not (np.isfinite(lower) and np.isfinite(upper) and lower < upper):
        raise InputError(f"region must be a finite interval (a, b) with a < b, got {region!r}")
    bounds: tuple[NormBound, ...] = () if r_max is None else (((0, 1), r_max),)
    result = design_direct(
        ppr_arm(),
        linear_basis(3),
        Box.around(np.zeros(3), {2: (lower, upper)}),
        fixed={2: 1.0},
        norm_bounds=bounds,
        margin=margin,
        quadrature_points=quadrature_points,
        starts=starts,
    )
    return PaperDirectResult(**{f.name: getattr(result, f.name) for f in fields(result)})


def region_cost(
    G: GeneralizedInverse, desired: GeneralizedInverse, region: Box, points: int = 64
) -> float:
    """``∫_Ω ‖G − G_d‖²_F dq`` (eqs. (9)–(11)), Gauss–Legendre with ``points`` per free joint.

    Raises a :class:`~repik.errors.SingularityError` if either inverse is singular at a node.
    """
    if (G.n, G.m) != (desired.n, desired.m) or region.n != G.n:
        raise InputError(
            f"region_cost: G ({G.n}×{G.m}), desired ({desired.n}×{desired.m}) and region "
            f"(n = {region.n}) must belong to the same arm"
        )
    nodes, weights = region.gauss_legendre(points)
    D = G(nodes) - desired(nodes)
    return float(weights @ np.sum(D**2, axis=(-2, -1)))


def _dense_sample(region: Box) -> FloatArray:
    """A grid of about ``DENSE_GRID`` points plus ``DENSE_RANDOM`` uniform ones: ``(k, n)``."""
    d = len(region.free)
    per_joint = max(2, round(DENSE_GRID ** (1 / d))) if d else 1
    return np.concatenate([region.grid(per_joint), region.sample(DENSE_RANDOM, seed=20240601)])
