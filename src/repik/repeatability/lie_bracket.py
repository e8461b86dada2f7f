"""The numeric Lie bracket condition (eq. (4), Frobenius' involutivity test).

Read the columns ``g₁ … g_m`` of ``G`` as vector fields on joint space. ``G`` is
repeatable on an open set iff every bracket ``[g_i, g_j]`` lies in ``span(G)``
(Shamir & Yomdin). The test brackets the columns of ``G`` itself, never a rescaled
spanning set, so that the residual measures the inverse the arm runs.

The residual. For a pair ``i < j`` the bracket is the difference of two terms,
``b = t − s`` with ``t = (∂g_j/∂q) g_i`` and ``s = (∂g_i/∂q) g_j``. Its part outside
``span(G)`` is ``P b`` with ``P = I − G J``, the projector onto ``null(J)`` along
``span(G)`` (``J G = I``; ``P`` needs no metric, and ``b ∈ span(G)`` iff ``P b = 0``).
For each joint ``a``::

    ρ_a = |(P b)_a| / ( |(P t)_a| + |(P s)_a| + η ((I + |G||J|) (|∂g_i| + |∂g_j|) σ)_a )

and the residual of the pair is ``max_a ρ_a``, a number in ``[0, 1)``: the fraction
of the two terms' part across ``span(G)`` that fails to cancel. It is ``0`` for a
repeatable inverse and of order one when the terms do not cancel at all, whatever
the size of the drift that results (measure that with a simulation). In the ``η``
term (:data:`ROUNDOFF_SHARE`) ``|·|`` is taken entry by entry and ``σ_k = Σ_l |G_kl|``,
so ``(|∂g_i| σ)_a`` bounds ``|(∂g_i/∂q) g_l|`` for every column ``l`` and
``I + |G||J|`` bounds ``P`` before cancellation: parts across ``span(G)`` below ``η`` of
what the derivatives of ``G`` could give count as round-off, so terms that vanish
exactly (``(∂g_i/∂q) g_j = 0``, or ``P t = 0`` when ``span(G)`` is a coordinate plane)
read as ``≈ 0`` rather than ``0/0``.

Inexact and affine controls. For an inverse with ``J G ≠ I`` (``exact = False``, damped
least squares) ``P`` is the oblique projector ``I − G (J G)⁻¹ J``, again onto
``null(J)`` along ``span(G)``, so the test still asks whether ``span(G)`` is
involutive; DLS's span is the row space of ``J``, so its verdict is the
pseudoinverse's (and it drifts in the task as well). An affine control
``q̇ = G ẋ + b(q)`` (the posture task) is refused with an
:class:`~repik.errors.InputError`: the bias moves the joints across ``span(G)``, so
the brackets of ``G`` say nothing about whether the arm returns.

Invariances, exact by construction: every entry of row ``a`` scales by ``d_a`` under a
change of joint units ``q → D q`` (``D`` diagonal, or a permutation), so ``ρ`` cannot
shrink by choosing units; scaling all task coordinates by one factor scales every
term alike (scaling one task coordinate alone changes only the round-off term); a
weighted pseudoinverse gives the same residual for ``W`` and ``cW`` (``G`` is the
same).

Verdicts. ``residual ≤ repeatable_below`` is *repeatable*, ``residual ≥
not_repeatable_above`` is *not repeatable*, anything between is *undecided* (the
derivatives are not accurate enough to tell). Inverses with analytic derivatives
(pseudoinverse, weighted, augmented, designed) have residuals at round-off,
``O(1e-12)`` or below: thresholds ``1e-9`` and ``1e-6`` (:data:`ANALYTIC`). Others use
the fourth-order central differences of :meth:`GeneralizedInverse.finite_difference`
at each step of :data:`FD_STEPS`, keeping the smallest residual (errors of ``O(1e-12)``
of ``‖∂G‖`` where ``G`` varies slowly on the scale of the step; the smaller steps keep
that near a singularity): thresholds ``1e-7`` and ``1e-5`` (:data:`FINITE_DIFFERENCE`).
Points where the residual cannot be computed (``undefined``) never make a verdict
"repeatable": with a residual above ``not_repeatable_above`` elsewhere it is "not
repeatable", else "undecided".
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, count
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_POINTS
from repik.region import Box

ROUNDOFF_SHARE = 1e-3  # η: cross-span parts below η of the terms' size count as round-off
FD_STEPS = (1e-3, 1e-4, 1e-5)  # finite-difference steps tried; the smallest residual is kept


@dataclass(frozen=True)
class Thresholds:
    """The residuals at or below which an inverse is repeatable, at or above which it is
    not; between them the test is undecided."""

    repeatable_below: float
    not_repeatable_above: float

    def __post_init__(self) -> None:
        if not 0 <= self.repeatable_below < self.not_repeatable_above:
            raise InputError(
                "thresholds: need 0 ≤ repeatable_below < not_repeatable_above, got "
                f"{self.repeatable_below:g} and {self.not_repeatable_above:g}"
            )

    def classify(self, residual: float) -> bool | None:
        """``True`` (repeatable), ``False`` (not) or ``None`` (undecided)."""
        if residual <= self.repeatable_below:
            return True
        if residual >= self.not_repeatable_above:
            return False
        return None


ANALYTIC = Thresholds(1e-9, 1e-6)
FINITE_DIFFERENCE = Thresholds(1e-7, 1e-5)


def verdict_word(repeatable: bool | None) -> str:
    """``"repeatable"``, ``"NOT repeatable"`` or ``"undecided"``."""
    return {True: "repeatable", False: "NOT repeatable", None: "undecided"}[repeatable]


def has_analytic_derivative(inverse: GeneralizedInverse) -> bool:
    """Whether the inverse overrides the finite-difference :meth:`derivative`."""
    return type(inverse).derivative is not GeneralizedInverse.derivative


def thresholds_for(inverse: GeneralizedInverse) -> Thresholds:
    """:data:`ANALYTIC` or :data:`FINITE_DIFFERENCE`, by how ``inverse`` differentiates."""
    return ANALYTIC if has_analytic_derivative(inverse) else FINITE_DIFFERENCE


@dataclass(frozen=True)
class LieBracketReport:
    """Outcome of the numeric Lie bracket test over a set of configurations.

    ``residuals[k, p]`` is the residual of pair ``pairs[p]`` at ``points[k]`` (see the
    module docstring; NaN where undefined); ``repeatable`` is ``True``, ``False`` or
    ``None`` (undecided) by ``thresholds``; ``worst_point`` and ``worst_pair`` give the
    largest finite residual.
    """

    inverse: str
    points: FloatArray
    pairs: tuple[tuple[int, int], ...]
    residuals: FloatArray
    max_residual: float
    worst_point: FloatArray
    worst_pair: tuple[int, int] | None
    thresholds: Thresholds
    derivatives: str
    repeatable: bool | None
    undefined: int = 0  # points where a residual is NaN (left out of the maximum)

    @property
    def verdict(self) -> str:
        """One line: the verdict, the largest residual against the thresholds, and where."""
        where = np.array2string(self.worst_point, precision=4)
        left_out = f"; {self.undefined} point(s) undefined" if self.undefined else ""
        return (
            f"{self.inverse}: {verdict_word(self.repeatable)} (max bracket residual "
            f"{self.max_residual:.3e}; repeatable ≤ {self.thresholds.repeatable_below:.0e}, "
            f"not ≥ {self.thresholds.not_repeatable_above:.0e}; {self.derivatives} "
            f"derivatives; worst at q = {where}{left_out})"
        )


def bracket_residuals(inverse: GeneralizedInverse, q: ArrayLike) -> FloatArray:
    """The residual of every ``[g_i, g_j]``, ``i < j`` (module docstring):
    ``(..., n) → (..., m(m−1)/2)``, each in ``[0, 1)``; NaN where it cannot be computed
    (a finite-difference stencil outside ``G``'s domain at every step).

    Finite differences are taken with each step of :data:`FD_STEPS` and the smallest
    residual kept: a truncation or round-off error only raises it (near a singularity
    the largest step reaches across it), while a bracket that does not cancel keeps it
    large at every step.
    """
    refuse_affine(inverse)
    q = inverse.manipulator.check_q(q)
    G = inverse(q)  # (..., n, m); raises at singular configurations
    J = inverse.manipulator.jacobian(q)
    if has_analytic_derivative(inverse):
        return _residuals(G, inverse.derivative(q), J, inverse.exact)
    out = _residuals(G, inverse.finite_difference(q, FD_STEPS[0]), J, inverse.exact)
    for step in FD_STEPS[1:]:
        out = np.fmin(out, _residuals(G, inverse.finite_difference(q, step), J, inverse.exact))
    return out


def refuse_affine(inverse: GeneralizedInverse) -> None:
    """An :class:`~repik.errors.InputError` for an affine control (module docstring)."""
    if inverse.affine:
        raise InputError(
            f"{inverse.name}: an affine control q̇ = G ẋ + b(q); the Lie bracket test of G "
            "says nothing about its repeatability (simulate it instead, with repik run)"
        )


def _oblique(G: FloatArray, J: FloatArray) -> FloatArray:
    """``G (J G)⁻¹`` (so that ``J G (J G)⁻¹ = I``), NaN where ``J G`` is singular to
    round-off (a damped inverse at a kinematic singularity): the residual is undefined
    there, and undefined points never make a verdict."""
    JG = J @ G
    sigma = np.linalg.svd(JG, compute_uv=False)
    singular = ~(sigma[..., -1] > 1e-12 * sigma[..., 0])
    safe = np.where(singular[..., None, None], np.eye(JG.shape[-1]), JG)
    oblique = np.asarray(G @ np.linalg.inv(safe))
    oblique[singular] = np.nan
    return oblique


def _residuals(G: FloatArray, dG: FloatArray, J: FloatArray, exact: bool = True) -> FloatArray:
    """The residuals from ``G (..., n, m)``, ``∂G (..., n, m, n)`` and ``J (..., m, n)``;
    ``exact = False`` takes the oblique projector for ``J G ≠ I``."""
    n, m = G.shape[-2:]
    oblique = G if exact else _oblique(G, J)
    P = np.eye(n) - oblique @ J
    P_bound = np.eye(n) + np.abs(oblique) @ np.abs(J)  # |P| without cancellation
    size = np.abs(dG) @ np.abs(G).sum(axis=-1)[..., None, :, None]  # (..., n, m, 1)
    out = []
    for i, j in combinations(range(m), 2):
        t = np.einsum("...ak,...k->...a", dG[..., :, j, :], G[..., :, i])
        s = np.einsum("...ak,...k->...a", dG[..., :, i, :], G[..., :, j])
        Pt, Ps = _apply(P, t), _apply(P, s)
        scale = _apply(P_bound, size[..., :, i, 0] + size[..., :, j, 0])
        denominator = np.abs(Pt) + np.abs(Ps) + ROUNDOFF_SHARE * scale
        with np.errstate(invalid="ignore"):
            ratio = np.abs(Pt - Ps) / np.where(denominator > 0, denominator, 1.0)
        out.append(ratio.max(axis=-1))
    if not out:
        return np.zeros((*G.shape[:-2], 0))
    return np.stack(out, axis=-1)


def _apply(M: FloatArray, v: FloatArray) -> FloatArray:
    out: FloatArray = np.einsum("...ab,...b->...a", M, v)
    return out


def check_lie_bracket(
    inverse: GeneralizedInverse,
    where: Box | ArrayLike,
    *,
    samples: int = 256,
    seed: int | None = 0,
    thresholds: Thresholds | None = None,
) -> LieBracketReport:
    """The Lie bracket test at configurations ``where`` (``(k, n)`` or ``(n,)``) or at
    ``samples`` uniform random points of a :class:`~repik.region.Box`.

    ``thresholds`` defaults to :func:`thresholds_for` the inverse. Raises a
    :class:`~repik.errors.SingularityError` if a point is singular for ``G``, and an
    :class:`~repik.errors.InputError` for an affine control (module docstring).
    """
    refuse_affine(inverse)
    if isinstance(where, Box):
        samples = count(samples, "samples", maximum=MAX_POINTS)
        if where.n != inverse.n:
            raise InputError(f"region has {where.n} joints, the arm has {inverse.n}")
        points = where.sample(samples, seed) if where.free else where.lower[None]
    else:
        points = np.atleast_2d(inverse.manipulator.check_q(where, "where"))
        points = points.reshape(-1, inverse.n)
        if points.shape[0] == 0:
            raise InputError("where: give at least one configuration")
    inverse.check_regular(points)
    analytic = has_analytic_derivative(inverse)
    thresholds = thresholds or thresholds_for(inverse)
    residuals = bracket_residuals(inverse, points)
    pairs = tuple(combinations(range(inverse.m), 2))
    finite = np.isfinite(residuals)
    undefined = int(np.count_nonzero(~np.all(finite, axis=-1))) if residuals.size else 0
    worst, worst_pair, max_residual = points[0], None, 0.0 if finite.all() else np.nan
    if finite.any():
        k, p = np.unravel_index(int(np.argmax(np.where(finite, residuals, -1.0))), finite.shape)
        worst, worst_pair, max_residual = points[k], pairs[p], float(residuals[k, p])
    repeatable = thresholds.classify(max_residual)
    if undefined and repeatable is not False:
        repeatable = None
    return LieBracketReport(
        inverse=getattr(inverse, "label", inverse.name),
        points=points,
        pairs=pairs,
        residuals=residuals,
        max_residual=max_residual,
        worst_point=worst,
        worst_pair=worst_pair,
        thresholds=thresholds,
        derivatives="analytic" if analytic else "finite-difference",
        repeatable=repeatable,
        undefined=undefined,
    )
