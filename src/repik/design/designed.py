"""The designed repeatable inverse: augmenting ``J`` with ``V(q) = B(q) A`` (eqs. (12)–(15)).

A design (:mod:`repik.design.engine`) is a basis of gradient functions ``h_i`` and
coefficients ``A`` (N×r): the stable-surface functions are ``h̃_j = Σ_i A_ij h_i`` and
``G_r`` is the first ``m`` columns of ``[J; Vᵀ]⁻¹`` with ``V = B A``. Gradients and
Hessians come from the basis directly (no SymPy at run time); the SymPy form of
``h̃`` is built only when asked for (symbolic checks, stable-surface figures).
When the basis is made of product terms only, ``gradient_field = (terms, A)`` lets
the compiled kernels of :mod:`repik.fast` evaluate ``V(q)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_batch, as_float_array
from repik.design.bases import GradientBasis
from repik.design.terms import ProductTerms
from repik.design.tube import Tube
from repik.errors import InputError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.manipulators.base import Manipulator
from repik.region import Box
from repik.scalar import ScalarFunction


@dataclass(frozen=True)
class BasisCombination(ScalarFunction):
    """``h = Σ_i c_i h_i`` over a :class:`GradientBasis`, numbers from the basis itself."""

    basis: GradientBasis | None = field(default=None, repr=False, compare=False)
    column: FloatArray | None = field(default=None, repr=False, compare=False)

    def value(self, q: ArrayLike) -> FloatArray:
        basis, c = self._parts()
        q = as_batch(q, "q", (self.n,))
        if basis.terms is not None and not basis.functions:
            return np.asarray(basis.terms.values(q) @ c)
        return super().value(q)

    def gradient(self, q: ArrayLike) -> FloatArray:
        basis, c = self._parts()
        return np.asarray(basis.gradients(q) @ c)

    def hessian(self, q: ArrayLike) -> FloatArray:
        basis, c = self._parts()
        return np.asarray(basis.hessians(q) @ c)

    def _parts(self) -> tuple[GradientBasis, FloatArray]:
        assert self.basis is not None and self.column is not None
        return self.basis, self.column


class DesignedInverse(AugmentedInverse):
    """``G_r`` from ``V = B(q) A``: ``basis`` of ``N`` functions, ``coefficients (N, r)``;
    ``region``: the box, or a task-aware design's tube, it was designed (and its margin
    certified) on, if known; either answers ``first_exit(q)``."""

    name: ClassVar[str] = "design"

    def __init__(
        self,
        manipulator: Manipulator,
        basis: GradientBasis,
        coefficients: ArrayLike,
        region: Box | Tube | None = None,
    ) -> None:
        GeneralizedInverse.__init__(self, manipulator)
        A = as_float_array(coefficients, "coefficients")
        if A.ndim == 1:
            A = A[:, None]
        if basis.n != manipulator.n:
            raise InputError(
                f"the basis is in {basis.n} joints, {manipulator.name} has {manipulator.n}"
            )
        if A.shape != (basis.size, manipulator.r) or not np.all(np.isfinite(A)):
            raise InputError(
                f"coefficients must be finite with shape ({basis.size}, {manipulator.r}), "
                f"got {A.shape}"
            )
        A = A.copy()
        A.setflags(write=False)
        self.basis = basis
        self.coefficients = A
        self.region = region  # where it was designed and certified, when known
        self._linear = basis.is_linear
        self._rhs = np.eye(manipulator.n)[:, : manipulator.m]
        self.gradient_field: tuple[ProductTerms, FloatArray] | None = (
            (basis.terms, A) if basis.terms is not None and not basis.functions else None
        )

    @cached_property
    def functions(self) -> tuple[ScalarFunction, ...]:
        """``h̃_j = Σ_i A_ij h_i``: SymPy-backed (built on first use) but evaluated from
        the basis directly, so no expression is ever compiled for numbers."""
        exprs = self.basis.expressions()
        out = []
        for column in self.coefficients.T:
            terms = (sp.Float(float(c)) * e for c, e in zip(column, exprs, strict=True))
            expr = sum(terms, sp.Integer(0))
            out.append(BasisCombination(expr, self.n, basis=self.basis, column=column.copy()))
        return tuple(out)

    def gradients(self, q: FloatArray) -> FloatArray:
        """``V = B(q) A``: ``(..., n) → (..., n, r)``."""
        return np.asarray(self.basis.gradients(q) @ self.coefficients)

    def hessians(self, q: FloatArray) -> FloatArray:
        """``∇²h̃_j = Σ_i A_ij ∇²h_i``: ``(..., n) → (..., r, n, n)``."""
        return np.asarray(
            np.einsum("...abk,kj->...jab", self.basis.hessians(q), self.coefficients)
        )

    def __repr__(self) -> str:
        return (
            f"<DesignedInverse of {self.manipulator.name}: {self.basis.size} basis "
            f"functions, r = {self.manipulator.r}>"
        )
