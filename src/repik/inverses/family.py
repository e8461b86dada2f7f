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
from numpy.typing import ArrayLike

from repik._symbolic import generalized_cross, lambdify_batch, simplify_expr
from repik._validation import FloatArray, as_float_array
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.inverses.nullspace import null_space_basis, null_vector
from repik.inverses.pseudoinverse import Pseudoinverse, pinv_full_row_rank
from repik.manipulators.base import Manipulator
from repik.manipulators.kinematics import Kinematics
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
    """``G = J⁺ + N_J Wᵀ`` for a given ``W(q)``: eq. (5) for ``r = 1`` (``N_J = n_J``,
    ``W = w``), and its generalisation for ``r > 1``.

    ``w`` is a SymPy m×r matrix in ``q1 … qn`` (m×1 for ``r = 1``; compiled for
    batches), or a callable ``q ↦ (..., m)`` (``r = 1``) or ``(..., m, r)`` when no
    closed form is wanted (then no symbolic form). For ``r > 1``, ``N_J`` is the smooth
    Löwdin basis of :func:`~repik.inverses.nullspace.null_space_basis` built from the
    constant ``reference`` (n×r, required; a good choice is ``N_J`` at a nominal
    configuration, since fixed coordinate axes can lie in the row space of ``J``
    everywhere, e.g. the Panda's shoulder axes); ``G`` is undefined where the
    reference loses rank in the null space, which the
    algorithmic margin ``σ_min(P E)/σ_max(E)`` reports. ``stable_surface`` optionally
    records a function whose level sets are the stable surfaces (``r = 1``).
    """

    name: ClassVar[str] = "null_space"

    def __init__(
        self,
        manipulator: Manipulator,
        w: sp.Matrix | Callable[[FloatArray], FloatArray],
        *,
        label: str | None = None,
        stable_surface: ScalarFunction | None = None,
        reference: ArrayLike | None = None,
    ) -> None:
        super().__init__(manipulator)
        m, r = manipulator.m, manipulator.r
        if isinstance(w, sp.MatrixBase):
            if w.shape != (m, r):
                raise InputError(f"w must be an {m}×{r} matrix, got {w.shape[0]}×{w.shape[1]}")
            self.w_expr: sp.Matrix | None = sp.Matrix(w)
            compiled = lambdify_batch(self.w_expr, manipulator.n)
            self._w: Callable[[FloatArray], FloatArray] = (
                (lambda q: compiled(q)[..., 0]) if r == 1 else compiled
            )
        elif callable(w):
            self.w_expr = None
            self._w = w
        else:
            raise InputError(f"w must be a SymPy {m}×{r} matrix or a callable of q")
        self._reference = _reference(manipulator, reference)
        self.label = label or "null-space inverse"
        self._stable_surface = stable_surface

    def basis(self, q: FloatArray) -> FloatArray:
        """``N_J(q)``: ``(..., n) → (..., n, r)`` (``n_J`` for ``r = 1``)."""
        return null_space_basis(self.manipulator._jacobian(q), self._reference)

    def algorithmic_margin(self, q: FloatArray) -> FloatArray | None:
        return self._algorithmic_margin_at(self._kinematics(q))

    def _algorithmic_margin_at(self, k: Kinematics) -> FloatArray | None:
        if self._reference is None:
            return None
        J = k.J
        PE = self._reference - pinv_full_row_rank(J) @ (J @ self._reference)
        sigma = np.linalg.svd(PE, compute_uv=False)
        return np.asarray(sigma[..., -1] / np.linalg.norm(self._reference, 2), dtype=np.float64)

    def stable_surface_functions(self) -> tuple[ScalarFunction, ...] | None:
        """The stable-surface function given at construction (e.g. method 1's ``h``)."""
        return None if self._stable_surface is None else (self._stable_surface,)

    def w(self, q: FloatArray) -> FloatArray:
        """``w(q)``: ``(..., n) → (..., m)`` for ``r = 1``, ``W(q)``: ``(..., m, r)`` otherwise."""
        return self._w(self.manipulator.check_q(q))

    def _evaluate(self, q: FloatArray) -> FloatArray:
        return self._evaluate_at(self._kinematics(q))

    def _evaluate_at(self, k: Kinematics) -> FloatArray:
        J, q = k.J, k.q
        W = self._w(q)
        if self.manipulator.r == 1:
            return pinv_full_row_rank(J) + null_vector(J)[..., :, None] * W[..., None, :]
        N = null_space_basis(J, self._reference)
        G: FloatArray = pinv_full_row_rank(J) + N @ np.swapaxes(W, -1, -2)
        return G

    def symbolic(self) -> sp.Matrix:
        if self.w_expr is None or self.manipulator.r != 1:
            return super().symbolic()
        n_J = symbolic_unit_null_vector(self.manipulator)
        return (Pseudoinverse(self.manipulator).symbolic() + n_J * self.w_expr.T).applyfunc(
            simplify_expr
        )

    def symbolic_null_vector(self) -> sp.Matrix:
        """``n_G = Jᵀw − n_J`` (eq. (6))."""
        if self.w_expr is None or self.manipulator.r != 1:
            return super().symbolic_null_vector()
        J = self.manipulator.symbolic().J
        n_J = symbolic_unit_null_vector(self.manipulator)
        return (J.T * self.w_expr - n_J).applyfunc(simplify_expr)


def _reference(manipulator: Manipulator, reference: ArrayLike | None) -> FloatArray | None:
    n, r = manipulator.n, manipulator.r
    if r == 1:
        if reference is not None:
            raise InputError("reference applies to r > 1; for r = 1 the basis is n_J")
        return None
    if reference is None:
        raise InputError(
            f"r = {r}: give reference (an {n}×{r} matrix) for the smooth null-space basis, "
            "e.g. null_space_basis(J(q0)) at a nominal configuration q0"
        )
    E = as_float_array(reference, "reference")
    if E.shape != (n, r):
        raise InputError(f"reference must have shape ({n}, {r}), got {E.shape}")
    if np.linalg.matrix_rank(E) < r:
        raise InputError(f"reference must have rank {r}")
    return E
