"""The single-redundancy family ``G = J⁺ + n_J wᵀ`` (eq. (5)).

Every generalized inverse of an ``r = 1`` manipulator is of this form for a unique
``w = Gᵀ n_J`` (``n_J`` with the sign convention of :mod:`repik.inverses.nullspace`).
A null vector of ``Gᵀ`` is ``n_G = Jᵀw − n_J`` (eq. (6)); since ``‖n_J‖ = 1``,
``‖G − G_d‖_F = ‖w − w_d‖`` (eqs. (9)–(11)).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import numpy as np
import sympy as sp

from repik._symbolic import generalized_cross, lambdify_batch, simplify_expr
from repik._validation import FloatArray
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.inverses.nullspace import null_vector
from repik.inverses.pseudoinverse import Pseudoinverse, pinv_full_row_rank
from repik.manipulators.base import Manipulator
from repik.scalar import ScalarFunction


def w_of(inverse: GeneralizedInverse, q: FloatArray) -> FloatArray:
    """``w = Gᵀ n_J`` of any inverse of an ``r = 1`` arm: ``(..., n) → (..., m)``."""
    J = inverse.manipulator._jacobian(q)
    w: FloatArray = np.einsum("...am,...a->...m", inverse._evaluate(q), null_vector(J))
    return w


def symbolic_unit_null_vector(manipulator: Manipulator) -> sp.Matrix:
    """``n_J`` as a SymPy n×1 vector (the normalised generalized cross product)."""
    c = generalized_cross(manipulator.symbolic().J.T).applyfunc(sp.expand)
    norm = sp.sqrt(simplify_expr((c.T * c)[0, 0]))
    return (c / norm).applyfunc(simplify_expr)


class NullSpaceInverse(GeneralizedInverse):
    """``G = J⁺ + n_J wᵀ`` for a given ``w(q)`` (eq. (5)), for ``r = 1`` arms.

    ``w`` is a SymPy m×1 matrix in ``q1 … qn`` (compiled for batches), or a callable
    ``(..., n) → (..., m)`` when no closed form is wanted (then no symbolic form).
    ``stable_surface`` optionally records a function whose level sets are the stable
    surfaces (when ``G`` is repeatable and one is known).
    """

    name: ClassVar[str] = "null_space"

    def __init__(
        self,
        manipulator: Manipulator,
        w: sp.Matrix | Callable[[FloatArray], FloatArray],
        *,
        label: str | None = None,
        stable_surface: ScalarFunction | None = None,
    ) -> None:
        super().__init__(manipulator)
        if manipulator.r != 1:
            raise InputError(
                f"null-space inverses G = J⁺ + n_J wᵀ need r = 1, got r = {manipulator.r}"
            )
        if isinstance(w, sp.MatrixBase):
            if w.shape != (manipulator.m, 1):
                raise InputError(f"w must be an {manipulator.m}×1 matrix, got {w.shape}")
            self.w_expr: sp.Matrix | None = sp.Matrix(w)
            compiled = lambdify_batch(self.w_expr, manipulator.n)
            self._w: Callable[[FloatArray], FloatArray] = lambda q: compiled(q)[..., 0]
        elif callable(w):
            self.w_expr = None
            self._w = w
        else:
            raise InputError("w must be a SymPy matrix or a callable q -> (..., m)")
        self.label = label or "null-space inverse"
        self._stable_surface = stable_surface

    def stable_surface_functions(self) -> tuple[ScalarFunction, ...] | None:
        """The stable-surface function given at construction (e.g. method 1's ``h``)."""
        return None if self._stable_surface is None else (self._stable_surface,)

    def w(self, q: FloatArray) -> FloatArray:
        """``w(q)``: ``(..., n) → (..., m)``."""
        return self._w(self.manipulator.check_q(q))

    def _evaluate(self, q: FloatArray) -> FloatArray:
        J = self.manipulator._jacobian(q)
        return pinv_full_row_rank(J) + null_vector(J)[..., :, None] * self._w(q)[..., None, :]

    def symbolic(self) -> sp.Matrix:
        if self.w_expr is None:
            return super().symbolic()
        n_J = symbolic_unit_null_vector(self.manipulator)
        return (Pseudoinverse(self.manipulator).symbolic() + n_J * self.w_expr.T).applyfunc(
            simplify_expr
        )

    def symbolic_null_vector(self) -> sp.Matrix:
        """``n_G = Jᵀw − n_J`` (eq. (6))."""
        if self.w_expr is None:
            return super().symbolic_null_vector()
        J = self.manipulator.symbolic().J
        n_J = symbolic_unit_null_vector(self.manipulator)
        return (J.T * self.w_expr - n_J).applyfunc(simplify_expr)
