"""Augmented-Jacobian (repeatable) inverses, eqs. (12)–(15).

Given ``r`` scalar functions ``h₁ … h_r`` with gradients ``V = [∇h₁ … ∇h_r]`` (n×r),
``G_r`` is the first ``m`` columns of ``J_v⁻¹``, ``J_v = [J; Vᵀ]`` (eq. (12)). Then
``J G_r = I`` and ``Vᵀ G_r = 0``: the level sets of ``h`` are the stable surfaces,
so ``G_r`` is repeatable. For ``r = 1`` and any desired inverse ``G_d``,
``G_r = G_d + n_J wᵀ`` with ``w = −G_dᵀv/(n_J·v)`` (eq. (15)).

*Algorithmic singularities* are the regular configurations of ``J`` where ``J_v`` is
singular, ``n_J·v = 0`` for ``r = 1``. The algorithmic margin is
``σ_min(N_Jᵀ V̂)`` with ``V̂`` the column-normalised ``V`` (``|n_J·v|/‖v‖`` for ``r = 1``).
The derivative is analytic: ``∂J_v⁻¹ = −J_v⁻¹ (∂J_v) J_v⁻¹`` with ``∂J_v`` from ``∂J``
and the Hessians of ``h``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar, TypeAlias

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import simplify_expr
from repik._validation import FloatArray, as_float_array
from repik.errors import InputError
from repik.inverses.base import HOOKS, GeneralizedInverse
from repik.inverses.nullspace import null_space_basis
from repik.manipulators.base import Manipulator
from repik.manipulators.kinematics import Kinematics
from repik.scalar import ScalarFunction

HLike: TypeAlias = ScalarFunction | sp.Expr | str


class AugmentedInverse(GeneralizedInverse):
    """``G_r`` = first ``m`` columns of ``[J; ∇h₁ᵀ; …; ∇h_rᵀ]⁻¹`` (eqs. (12)–(13)).

    Give either ``h`` (one function, or ``r`` of them: SymPy expressions in
    ``q1 … qn`` or :class:`ScalarFunction`) or ``gradient`` (a constant ``v`` of shape
    ``(n,)``, or ``(r, n)`` for several), not both.
    """

    name: ClassVar[str] = "augmented"
    _HOOKS: ClassVar[tuple[str, ...]] = (
        *HOOKS,
        "gradients",
        "augmented_jacobian",
    )

    def __init__(
        self,
        manipulator: Manipulator,
        h: HLike | Sequence[HLike] | None = None,
        *,
        gradient: ArrayLike | None = None,
    ) -> None:
        super().__init__(manipulator)
        self._h = _functions(manipulator, h, gradient)
        self._linear = all(f.is_linear for f in self._h)
        self._rhs = np.eye(manipulator.n)[:, : manipulator.m]

    @property
    def functions(self) -> tuple[ScalarFunction, ...]:
        """``h₁ … h_r`` as :class:`ScalarFunction`."""
        return self._h

    def stable_surface_functions(self) -> tuple[ScalarFunction, ...]:
        """The functions ``h`` themselves: their level sets are the stable surfaces."""
        return self.functions

    def gradients(self, q: FloatArray) -> FloatArray:
        """``V = [∇h₁ … ∇h_r]``: ``(..., n) → (..., n, r)``."""
        return np.stack([f.gradient(q) for f in self.functions], axis=-1)

    def _gradients_at(self, k: Kinematics) -> FloatArray:
        """``gradients(k.q)``, reading the kinematics it needs from ``k``."""
        return self.gradients(k.q)

    def _V(self, k: Kinematics) -> FloatArray:
        """``V`` at ``k.q``, computed once per call and kept in ``k.memo``."""
        V = k.memo.get("gradients")
        if V is None:
            own = "gradients" in self._uses_at
            V = self._gradients_at(k) if own else self.gradients(k.q)
            k.memo["gradients"] = V
        return V

    def hessians(self, q: FloatArray) -> FloatArray:
        """``∇²h_j``: ``(..., n) → (..., r, n, n)``."""
        return np.stack([f.hessian(q) for f in self.functions], axis=-3)

    def augmented_jacobian(self, q: FloatArray) -> FloatArray:
        """``J_v = [J; Vᵀ]``: ``(..., n) → (..., n, n)``."""
        return self._augmented_jacobian_at(self._kinematics(q))

    def _augmented_jacobian_at(self, k: Kinematics) -> FloatArray:
        return np.concatenate([k.J, np.swapaxes(self._V(k), -1, -2)], axis=-2)

    def _evaluate(self, q: FloatArray) -> FloatArray:
        return self._evaluate_at(self._kinematics(q))

    def _evaluate_at(self, k: Kinematics) -> FloatArray:
        if "augmented_jacobian" in self._uses_at:
            J_v = self._augmented_jacobian_at(k)
        else:
            J_v = self.augmented_jacobian(k.q)
        rhs = np.broadcast_to(self._rhs, (*J_v.shape[:-1], self.m))
        return np.asarray(np.linalg.solve(J_v, rhs), dtype=np.float64)

    def algorithmic_margin(self, q: FloatArray) -> FloatArray:
        return self._algorithmic_margin_at(self._kinematics(q))

    def _algorithmic_margin_at(self, k: Kinematics) -> FloatArray:
        V = self._V(k)
        norms = np.linalg.norm(V, axis=-2, keepdims=True)
        # ∇h = 0 or not finite (e.g. sqrt at 0): J_v is singular or undefined there.
        vanishing = np.any((norms == 0.0) | ~np.isfinite(norms), axis=(-2, -1))
        V = np.where(np.isfinite(V), V, 0.0)
        V_hat = V / np.where((norms == 0.0) | ~np.isfinite(norms), 1.0, norms)
        N = null_space_basis(k.J)
        sigma = np.linalg.svd(np.swapaxes(N, -1, -2) @ V_hat, compute_uv=False)
        return np.where(vanishing, 0.0, sigma[..., -1])

    def derivative(self, q: ArrayLike) -> FloatArray:
        q = self.manipulator.check_q(q)
        J_v_inv = np.linalg.inv(self.augmented_jacobian(q))
        G = J_v_inv[..., : self.m]
        dJ = self.manipulator._jacobian_derivative(q)  # (..., m, n, n)
        if self._linear:
            dV_T = np.zeros((*q.shape[:-1], self.manipulator.r, self.n, self.n))
        else:
            dV_T = self.hessians(q)
        dJ_v = np.concatenate([dJ, dV_T], axis=-3)  # (..., n, n, n_q)
        return np.asarray(-np.einsum("...ab,...bck,...cj->...ajk", J_v_inv, dJ_v, G))

    def symbolic(self) -> sp.Matrix:
        J = self.manipulator.symbolic().J
        V_T = sp.Matrix.vstack(*[f.gradient_expr.T for f in self.functions])
        J_v = sp.Matrix.vstack(J, V_T)
        return J_v.inv()[:, : self.m].applyfunc(simplify_expr)

    def symbolic_distribution(self) -> sp.Matrix:
        """The first ``m`` columns of ``adj(J_v) = det(J_v) J_v⁻¹``: polynomial, same span."""
        J = self.manipulator.symbolic().J
        V_T = sp.Matrix.vstack(*[f.gradient_expr.T for f in self.functions])
        return sp.Matrix.vstack(J, V_T).adjugate()[:, : self.m].applyfunc(sp.expand)

    def symbolic_null_vector(self) -> sp.Matrix:
        """``∇h``: orthogonal to ``span(G_r)`` since ``∇hᵀ G_r = 0``."""
        if len(self.functions) != 1:
            return super().symbolic_null_vector()
        return self.functions[0].gradient_expr

    def __repr__(self) -> str:
        hs = ", ".join(str(f) for f in self.functions)
        return f"<AugmentedInverse of {self.manipulator.name}: h = ({hs})>"


def _functions(
    manipulator: Manipulator,
    h: HLike | Sequence[HLike] | None,
    gradient: ArrayLike | None,
) -> tuple[ScalarFunction, ...]:
    r, n = manipulator.r, manipulator.n
    if (h is None) == (gradient is None):
        raise InputError("give exactly one of h (scalar functions) or gradient (constant v)")
    if gradient is not None:
        V = np.atleast_2d(as_float_array(gradient, "gradient"))
        if V.shape != (r, n):
            shapes = f"({n},) or (1, {n})" if r == 1 else f"({r}, {n}): one row per h"
            raise InputError(f"gradient must have shape {shapes}, got {np.shape(gradient)}")
        functions = tuple(ScalarFunction.linear(v) for v in V)
    elif isinstance(h, ScalarFunction | sp.Expr | str):
        functions = (_as_function(h, n),)
    elif isinstance(h, Sequence):
        functions = tuple(_as_function(item, n) for item in h)
    else:
        raise InputError(
            f"h must be an expression (text or SymPy) or a list of them, got {type(h).__name__}"
        )
    if len(functions) != r:
        raise InputError(
            f"{manipulator.name} has r = {r} redundant degree(s): "
            f"give {r} function(s) h, got {len(functions)}"
        )
    return functions


def _as_function(item: HLike, n: int) -> ScalarFunction:
    if isinstance(item, ScalarFunction):
        if item.n != n:
            raise InputError(f"h is a function of {item.n} joints, the arm has {n}")
        return item
    return ScalarFunction(item, n)
