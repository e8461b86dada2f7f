"""A rigorous enclosure of the algorithmic margin ``|n_J·v|/‖v‖`` over boxes (``r = 1``).

With ``c`` the generalized cross product of the rows of ``J`` (a null vector of ``J``,
:func:`~repik.design.enclosure_kinematics.cofactor_null_vector`) and ``v = B(q) a``,

    m(q) = σ (c·v)/(‖c‖ ‖v‖),

``σ = ±1`` the sign at the region's centre, is ``|n_J·v|/‖v‖`` wherever it is positive.
:meth:`MarginEnclosure.over` evaluates ``m`` in the affine arithmetic of
:mod:`repik.design.affine` over boxes; its lower end is a lower bound of ``m`` on each
box (first order in the box's size: the minimum of the linear part at a vertex,
minus a remainder quadratic in the size).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray
from repik.design.affine import AffineForm, total, variables
from repik.design.bases import GradientBasis
from repik.design.enclosure_basis import gradient_forms
from repik.design.enclosure_kinematics import cofactor_null_vector, jacobian_jets, supports
from repik.design.terms import ProductTerms
from repik.manipulators.base import Manipulator
from repik.region import Box

METHOD = "affine arithmetic (outward-rounded) on J, n_J and ∇h, branch and bound"


def unsupported(manipulator: Manipulator, basis: GradientBasis) -> str | None:
    """Why no enclosure exists for this design, or ``None`` when there is one."""
    if manipulator.r != 1:
        return f"the proof covers one degree of redundancy; this arm has r = {manipulator.r}"
    if not supports(manipulator):
        return f"no interval kinematics for {type(manipulator).__name__} arms"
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
    sign: float

    @classmethod
    def build(
        cls, manipulator: Manipulator, basis: GradientBasis, a: FloatArray, region: Box
    ) -> MarginEnclosure:
        """The enclosure with ``σ`` from the region's centre; raises ``ValueError`` with the
        reason of :func:`unsupported`."""
        reason = unsupported(manipulator, basis)
        if reason is not None:
            raise ValueError(reason)
        assert basis.terms is not None
        probe = cls(manipulator, basis.terms, np.asarray(a, dtype=float), region, 1.0)
        centre = region.center[None]
        value = float(probe.over(centre, centre, ()).x0[0])
        return cls(manipulator, basis.terms, probe.a, region, 1.0 if value >= 0 else -1.0)

    def over(self, lower: FloatArray, upper: FloatArray, free: tuple[int, ...]) -> AffineForm:
        """``m`` over boxes ``lower, upper (B, n)``, noise symbols for the joints ``free``."""
        q = variables(lower, upper, free)
        c = cofactor_null_vector(jacobian_jets(self.manipulator, q))
        v = gradient_forms(self.terms, self.a, lower, upper, free)
        dot = total([x * y for x, y in zip(c, v, strict=True)])
        norms = (total([x.square() for x in c]) * total([y.square() for y in v])).sqrt()
        return (dot * self.sign) / norms

    def lower_bounds(self, lower: FloatArray, upper: FloatArray) -> tuple[FloatArray, FloatArray]:
        """For boxes ``(B, n)``: a lower bound of ``m`` on each ``(B,)`` and ``|∂m/∂ε_k|``,
        the reach of each free joint's noise symbol ``(B, d)`` (where to split; NaN where
        the bound is not finite, as the linear part then says nothing)."""
        form = self.over(lower, upper, self.region.free)
        bound = form.lower()
        with np.errstate(invalid="ignore"):
            reach = np.where(np.isfinite(bound)[:, None], np.abs(form.g), np.nan)
        return bound, reach

    def at_points(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Enclosures ``[lo, hi]`` of ``m`` at the configurations ``q (B, n)``."""
        form = self.over(q, q, ())
        return form.lower(), form.upper()
