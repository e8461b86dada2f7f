"""Damped least squares: ``G = Jᵀ(JJᵀ + λ²I)⁻¹`` (KDL's wdls, RTB, MoveIt Servo).

``q̇ = G ẋ`` minimises ``‖J q̇ − ẋ‖² + λ²‖q̇‖²``. It is the top ``n×m`` block of the
pseudoinverse of the wide matrix ``J_λ = [J  λI_m]`` (m × (n+m)), since
``J_λ J_λᵀ = JJᵀ + λ²I``: computed like :func:`~repik.inverses.pseudoinverse.pinv_full_row_rank`
from a QR factorisation of ``J_λᵀ``, it keeps the conditioning of ``J_λ``. In the singular
values ``σ_i`` of ``J``, ``G`` has gains ``σ_i/(σ_i² + λ²) ≤ 1/(2λ)``.

Not exact (``exact = False``): ``J G = JJᵀ(JJᵀ + λ²I)⁻¹ ≠ I``, so the task lags ``ẋ``
by ``λ²(JJᵀ + λ²I)⁻¹ẋ`` and the simulations report the tracking error.

Margin. ``G`` exists for every ``q``, at kinematic singularities too. Its margin
(contract item 3) is that of the matrix it inverts,
``σ_min(J_λ)/σ_max(J_λ) = √((σ_min² + λ²)/(σ_max² + λ²))``, positive everywhere: at a
singularity of ``J`` it falls to ``λ/√(σ_max² + λ²)``, which :data:`DAMPING_RANGE`'s
lower end keeps above ``singularity_tol = 1e-9`` for any ``σ_max(J) < 10³``. So the
singularity check of the simulators never stops a damped run; a run near a singularity
shows as a tracking error instead.

Derivative: that of ``J_λ⁺`` (:func:`~repik.inverses.pseudoinverse.pinv_derivative`
with ``∂J_λ = [∂J  0]``), top block.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import simplify_expr
from repik._validation import FloatArray
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse, kinematic_margin
from repik.inverses.pseudoinverse import pinv_derivative, pinv_full_row_rank
from repik.manipulators.base import Manipulator
from repik.manipulators.kinematics import Kinematics

DAMPING_RANGE = (1e-6, 1e2)  # λ, in the units of the task rows (m, rad)


class DampedPseudoinverse(GeneralizedInverse):
    """``G = Jᵀ(JJᵀ + λ²I)⁻¹`` with the damping ``λ`` (``damping``, in
    :data:`DAMPING_RANGE`); see the module docstring."""

    name: ClassVar[str] = "damped_pseudoinverse"
    exact: ClassVar[bool] = False

    def __init__(self, manipulator: Manipulator, damping: float) -> None:
        super().__init__(manipulator)
        low, high = DAMPING_RANGE
        if isinstance(damping, bool) or not isinstance(damping, int | float | np.floating):
            raise InputError(f"damping must be a number, got {damping!r}")
        if not low <= float(damping) <= high:  # NaN fails too
            raise InputError(f"damping must be in [{low:g}, {high:g}], got {damping!r}")
        self.damping = float(damping)

    def _wide(self, J: FloatArray) -> FloatArray:
        """``J_λ = [J  λI]``: ``(..., m, n) → (..., m, n + m)``."""
        scaled = np.broadcast_to(self.damping * np.eye(self.m), (*J.shape[:-2], self.m, self.m))
        return np.concatenate([J, scaled], axis=-1)

    def _evaluate(self, q: FloatArray) -> FloatArray:
        return self._evaluate_at(self._kinematics(q))

    def _evaluate_at(self, k: Kinematics) -> FloatArray:
        return pinv_full_row_rank(self._wide(k.J))[..., : self.n, :]

    def rank_margin(self, q: FloatArray) -> FloatArray:
        """``σ_min(J_λ)/σ_max(J_λ)``, positive everywhere (module docstring)."""
        return self._rank_margin_at(self._kinematics(q))

    def _rank_margin_at(self, k: Kinematics) -> FloatArray:
        return kinematic_margin(self._wide(k.J))

    def derivative(self, q: ArrayLike) -> FloatArray:
        q = self.manipulator.check_q(q)
        A = self._wide(self.manipulator._jacobian(q))
        dJ = self.manipulator._jacobian_derivative(q)
        dA = np.concatenate([dJ, np.zeros((*dJ.shape[:-2], self.m, self.n))], axis=-2)
        return pinv_derivative(A, dA, pinv_full_row_rank(A))[..., : self.n, :, :]

    def symbolic(self) -> sp.Matrix:
        """``Jᵀ(JJᵀ + λ²I)⁻¹`` with ``λ²`` as an exact rational."""
        J = self.manipulator.symbolic().J
        lam2 = sp.nsimplify(self.damping) ** 2
        gram = (J * J.T + lam2 * sp.eye(self.m)).applyfunc(simplify_expr)
        return (J.T * gram.inv()).applyfunc(simplify_expr)

    def symbolic_distribution(self) -> sp.Matrix:
        """``Jᵀ``: ``(JJᵀ + λ²I)⁻¹`` is invertible, so ``span(G)`` is the row space of ``J``."""
        return self.manipulator.symbolic().J.T

    def __repr__(self) -> str:
        return f"<{type(self).__name__} of {self.manipulator.name}, λ = {self.damping:g}>"
