"""A rigorous enclosure of the algorithmic margin ``|n_J·v|/‖v‖`` over boxes (``r = 1``).

With ``n`` a null vector of ``J`` over each box (:func:`~repik.design.enclosure_null.
null_vector`, preconditioned at the box's centre, of the rows of
:func:`~repik.design.enclosure_kinematics.null_space_rows`) and ``v = B(q) a``,

    m(q) = σ (n·v)/(‖n‖ ‖v‖) ≤ |n_J·v|/‖v‖,

``σ = ±1`` the sign of ``n·v`` at the box's centre (any sign gives a lower bound of
the margin; this one makes it tight). :meth:`MarginEnclosure.over` evaluates ``m``
in the affine arithmetic of :mod:`repik.design.affine` over boxes (``n·v`` and
``‖n‖²`` as :meth:`~repik.design.enclosure_null.NullVector.dot` and ``norm2``
rearrange them); its lower end is a lower bound of the margin on each box (first
order in the box's size: the minimum of the linear part at a vertex, minus a
remainder quadratic in the size).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray
from repik.design.affine import EPS, TINY, AffineForm, total, up, variables
from repik.design.bases import GradientBasis
from repik.design.enclosure_basis import gradient_forms
from repik.design.enclosure_kinematics import null_space_rows, supports
from repik.design.enclosure_null import null_vector
from repik.design.terms import ProductTerms
from repik.manipulators.base import Manipulator
from repik.region import Box

METHOD = "affine arithmetic (outward-rounded) on J, n_J and ∇h, branch and bound"


def unsupported(manipulator: Manipulator, basis: GradientBasis) -> str | None:
    """Why no enclosure exists for this design, or ``None`` when there is one."""
    if manipulator.r != 1:
        return f"the proof covers one degree of redundancy; this arm has r = {manipulator.r}"
    if not supports(manipulator):
        mimic = " with mimic joints" if getattr(manipulator, "coupling", None) else ""
        return f"no interval kinematics for {type(manipulator).__name__} arms{mimic}"
    if basis.functions or basis.terms is None:
        return "expression basis functions have no enclosure (only product terms)"
    return None


@dataclass(frozen=True, eq=False)
class MarginEnclosure:
    """The margin of ``v = B(q) a`` for ``manipulator`` (``r = 1``) over boxes of ``region``."""

    manipulator: Manipulator
    terms: ProductTerms
    a: FloatArray
    region: Box

    @classmethod
    def build(
        cls, manipulator: Manipulator, basis: GradientBasis, a: FloatArray, region: Box
    ) -> MarginEnclosure:
        """The enclosure; raises ``ValueError`` with the reason of :func:`unsupported`."""
        reason = unsupported(manipulator, basis)
        if reason is not None:
            raise ValueError(reason)
        assert basis.terms is not None
        return cls(manipulator, basis.terms, np.asarray(a, dtype=float), region)

    def over(self, lower: FloatArray, upper: FloatArray, free: tuple[int, ...]) -> AffineForm:
        """``m`` over boxes ``lower, upper (B, n)``, noise symbols for the joints ``free``."""
        return self._over(lower, upper, free)[0]

    def _over(
        self, lower: FloatArray, upper: FloatArray, free: tuple[int, ...]
    ) -> tuple[AffineForm, FloatArray, FloatArray]:
        with np.errstate(invalid="ignore"):  # ∞·0 in unbounded remainders: NaN, read as ∞
            return self._margin(lower, upper, free)

    def _margin(
        self, lower: FloatArray, upper: FloatArray, free: tuple[int, ...]
    ) -> tuple[AffineForm, FloatArray, FloatArray]:
        """``m`` as a form, the split reach, and the ranges' quotient bound."""
        q = variables(lower, upper, free)
        n = null_vector(null_space_rows(self.manipulator, q))
        v = gradient_forms(self.terms, self.a, lower, upper, free)
        dot = n.dot(v)
        n2, v2 = n.norm2(), total([y.square() for y in v])
        size = np.sqrt(sum(y.x0**2 for y in v))
        moves_v = sum(np.abs(y.g) for y in v) / np.maximum(size, TINY)[:, None]
        form = (dot * np.where(dot.x0 < 0, -1.0, 1.0)) / (n2 * v2).sqrt()
        return form, n.reach + moves_v, ranges_quotient(dot, n2, v2)

    def lower_bounds(self, lower: FloatArray, upper: FloatArray) -> tuple[FloatArray, FloatArray]:
        """For boxes ``(B, n)``: a lower bound of ``m`` on each ``(B,)`` and the reach of
        each free joint's noise symbol ``(B, d)``, where to split: ``Σ_ij |∂E_ij/∂ε_k|``
        (:class:`~repik.design.enclosure_null.NullVector`: what makes the null vector's
        remainder), plus ``Σ_i |∂v_i/∂ε_k| / ‖v₀‖`` (what makes the remainders of ``v``
        and ``‖v‖``: a joint that ``J`` does not depend on, such as the first of a
        spatial arm, moves ``v`` only), plus ``|∂m/∂ε_k|`` where the bound is finite.
        Where ``m``'s remainder is unbounded (``‖v‖`` not bounded away from 0: ``∇h`` too
        loose), each joint also gets the row's largest reach times its width relative to
        the region's (1 for the relatively widest joint), so such a joint is split in its
        turn."""
        free = self.region.free
        form, system, ratio = self._over(lower, upper, free)
        own = np.where(np.isfinite(form.lower())[:, None], np.abs(form.g), 0.0)
        bound = np.maximum(form.lower(), ratio)
        loose = ~np.isfinite(np.asarray(form.r))
        if np.any(loose):
            span = (self.region.upper - self.region.lower)[list(free)]
            relative = (upper[loose] - lower[loose])[:, free] / span
            share = relative / np.maximum(relative.max(axis=1, keepdims=True), 1e-300)
            largest = np.max(np.where(np.isfinite(system[loose]), system[loose], 0.0), axis=1)
            own[loose] += np.maximum(largest, 1.0)[:, None] * share
        return bound, system + own

    def at_points(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Enclosures ``[lo, hi]`` of ``m`` at the configurations ``q (B, n)``."""
        form = self.over(q, q, ())
        return form.lower(), form.upper()


def ranges_quotient(dot: AffineForm, n2: AffineForm, v2: AffineForm) -> FloatArray:
    """``min |n·v| / √(max ‖n‖² · max ‖v‖²)`` over each box, rounded down: a second lower
    bound of ``m``, from the ranges alone. It keeps no correlation between ``n·v`` and
    ``‖v‖``, but takes no reciprocal or root of a form, whose remainders grow with the
    square of a range (``‖v‖²`` can vary tenfold over a box where ``m`` hardly moves)."""
    low = np.maximum(np.maximum(dot.lower(), -dot.upper()), 0.0)
    top = up(n2.upper() * v2.upper())
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = low / up(np.sqrt(top)) * (1 - 4 * EPS)
    return np.asarray(np.where(np.isfinite(ratio), ratio, 0.0))
