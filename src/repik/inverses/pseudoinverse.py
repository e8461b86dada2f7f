"""The pseudoinverse ``J⁺ = Jᵀ(JJᵀ)⁻¹`` and the weighted pseudoinverse ``W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹``.

Both are computed from a QR factorisation ``Jᵀ = QR`` (``J⁺ = Q R⁻ᵀ``), which keeps the
conditioning of ``J`` rather than squaring it as the normal equations would. The
weighted one uses the Cholesky factor ``W = LLᵀ``: ``W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹ = L⁻ᵀ (J L⁻ᵀ)⁺``.

Derivatives are analytic (full row rank ``J``, ``A = J`` or ``J L⁻ᵀ``):
``∂A⁺ = (I − A⁺A) ∂Aᵀ A⁺ᵀA⁺ − A⁺ ∂A A⁺``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import generalized_cross, simplify_expr
from repik._validation import FloatArray, as_float_array
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.manipulators.base import Manipulator
from repik.manipulators.kinematics import Kinematics

WEIGHT_RANGE = (1e-100, 1e100)  # W's eigenvalues: far from under- and overflow
MAX_WEIGHT_RATIO = 1e14  # W's condition number


def pinv_full_row_rank(J: FloatArray) -> FloatArray:
    """``J⁺`` for full-row-rank ``J: (..., m, n)`` by QR of ``Jᵀ``: ``(..., n, m)``."""
    Q, R = np.linalg.qr(np.swapaxes(J, -1, -2))
    return np.swapaxes(np.linalg.solve(R, np.swapaxes(Q, -1, -2)), -1, -2)


def pinv_derivative(A: FloatArray, dA: FloatArray, A_pinv: FloatArray) -> FloatArray:
    """``∂A⁺/∂q_k`` from ``A (..., m, n)``, ``dA (..., m, n, n_q)``: ``(..., n, m, n_q)``."""
    n = A.shape[-1]
    P = np.eye(n) - A_pinv @ A  # projector onto null(A)
    gram_inv = np.swapaxes(A_pinv, -1, -2) @ A_pinv  # (AAᵀ)⁻¹
    term1 = np.einsum("...ab,...ibk,...ij->...ajk", P, dA, gram_inv)
    term2 = np.einsum("...ai,...ibk,...bj->...ajk", A_pinv, dA, A_pinv)
    return np.asarray(term1 - term2)


class Pseudoinverse(GeneralizedInverse):
    """The Moore–Penrose pseudoinverse ``J⁺``, the minimum-norm inverse.

    Its column space is the row space of ``J`` (the paper brackets the columns of
    ``Jᵀ``); the analytic :meth:`derivative` gives the Lie bracket test exact terms.
    """

    name: ClassVar[str] = "pseudoinverse"

    def _evaluate(self, q: FloatArray) -> FloatArray:
        return self._evaluate_at(self._kinematics(q))

    def _evaluate_at(self, k: Kinematics) -> FloatArray:
        return pinv_full_row_rank(k.J)

    def derivative(self, q: ArrayLike) -> FloatArray:
        q = self.manipulator.check_q(q)
        J = self.manipulator._jacobian(q)
        return pinv_derivative(J, self.manipulator._jacobian_derivative(q), pinv_full_row_rank(J))

    def symbolic(self) -> sp.Matrix:
        J = self.manipulator.symbolic().J
        gram = (J * J.T).applyfunc(simplify_expr)
        return (J.T * gram.inv()).applyfunc(simplify_expr)

    def symbolic_distribution(self) -> sp.Matrix:
        return self.manipulator.symbolic().J.T

    def symbolic_null_vector(self) -> sp.Matrix:
        return generalized_cross(self.manipulator.symbolic().J.T).applyfunc(sp.expand)


class WeightedPseudoinverse(GeneralizedInverse):
    """``G = W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹``, minimising ``q̇ᵀWq̇`` subject to ``Jq̇ = ẋ``.

    ``weights`` is the diagonal of ``W`` (shape ``(n,)``) or the full symmetric
    positive-definite ``W`` (shape ``(n, n)``), constant in ``q``.
    """

    name: ClassVar[str] = "weighted_pseudoinverse"

    def __init__(self, manipulator: Manipulator, weights: ArrayLike) -> None:
        super().__init__(manipulator)
        W = as_float_array(weights, "weights")
        n = manipulator.n
        if W.shape == (n,):
            W = np.diag(W)
        if W.shape != (n, n):
            raise InputError(f"weights must have shape ({n},) or ({n}, {n}), got {W.shape}")
        if not np.allclose(W, W.T, rtol=0, atol=1e-12 * np.abs(W).max()):
            raise InputError("weights: the full weight matrix W must be symmetric")
        try:
            L = np.linalg.cholesky(W)
        except np.linalg.LinAlgError:
            raise InputError("weights: W must be positive definite") from None
        eigenvalues = np.linalg.eigvalsh(W)
        if not (eigenvalues[0] >= WEIGHT_RANGE[0] and eigenvalues[-1] <= WEIGHT_RANGE[1]):
            raise InputError(
                f"weights: W's eigenvalues must lie in [{WEIGHT_RANGE[0]:g}, "
                f"{WEIGHT_RANGE[1]:g}], got {eigenvalues[0]:.3g} … {eigenvalues[-1]:.3g}"
            )
        if eigenvalues[-1] > MAX_WEIGHT_RATIO * eigenvalues[0]:
            raise InputError(
                f"weights: W's condition number {eigenvalues[-1] / eigenvalues[0]:.2g} exceeds "
                f"{MAX_WEIGHT_RATIO:g}; G would keep no correct digit"
            )
        self.W = W
        self._L_inv_T = np.linalg.inv(L).T

    def _evaluate(self, q: FloatArray) -> FloatArray:
        return self._evaluate_at(self._kinematics(q))

    def _evaluate_at(self, k: Kinematics) -> FloatArray:
        A = k.J @ self._L_inv_T
        return self._L_inv_T @ pinv_full_row_rank(A)

    def derivative(self, q: ArrayLike) -> FloatArray:
        q = self.manipulator.check_q(q)
        A = self.manipulator._jacobian(q) @ self._L_inv_T
        dA = np.einsum(
            "...ijk,jb->...ibk", self.manipulator._jacobian_derivative(q), self._L_inv_T
        )
        dA_pinv = pinv_derivative(A, dA, pinv_full_row_rank(A))
        dG: FloatArray = np.einsum("ab,...bik->...aik", self._L_inv_T, dA_pinv)
        return dG

    def symbolic(self) -> sp.Matrix:
        J = self.manipulator.symbolic().J
        gram = (J * self.symbolic_distribution()).applyfunc(simplify_expr)
        return (self.symbolic_distribution() * gram.inv()).applyfunc(simplify_expr)

    def symbolic_distribution(self) -> sp.Matrix:
        """``W⁻¹Jᵀ``, with ``W⁻¹`` as exact rationals."""
        W_inv = sp.Matrix(np.linalg.inv(self.W)).applyfunc(sp.nsimplify)
        return W_inv * self.manipulator.symbolic().J.T
