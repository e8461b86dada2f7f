"""The extended Jacobian (Baillieul 1985): an augmented inverse from an objective ``φ(q)``.

The self-motion manifold through ``q`` is the set of configurations with the same
task value ``f(q)``; ``φ`` is stationary on it where its gradient has no null-space
component. The extended Jacobian holds that optimality condition, in the form

    ``h(q) = N_J(q)ᵀ ∇φ(q) = h(q₀)``  (r equations, ``h: (..., n) → (..., r)``),

by augmenting ``J`` with ``∇hᵀ`` exactly as the direct method augments it with the
gradients of given functions (eq. (12)): ``G`` is the first ``m`` columns of
``J_v⁻¹``, ``J_v = [J; ∇hᵀ]``, so ``J G = I``, ``∇hᵀ G = 0`` and the level sets of
``h`` are the stable surfaces. It is repeatable, and started where ``h = 0`` it
follows the stationary points of ``φ`` on the self-motion manifolds. Its algorithmic
singularities are where ``N_Jᵀ ∇h`` (``n_J·∇h`` for ``r = 1``) is singular: there the
restriction of ``φ``'s second variation to the self-motions degenerates.

``N_J`` must be a smooth basis, or ``h`` would jump:

- ``r = 1``: ``n_J`` of :func:`~repik.inverses.nullspace.null_vector` (unit, with its
  sign convention), so ``h = n_J·∇φ``;
- ``r > 1``: the Löwdin basis ``N_J = P E (Eᵀ P E)^(−1/2)`` of
  :func:`~repik.inverses.nullspace.null_space_basis`, ``P = I − J⁺J``, with ``E`` the
  orthonormal null-space basis (complete QR of ``Jᵀ``) at a ``reference``
  configuration. It is smooth while ``P E`` keeps full rank; ``σ_min(P E)`` joins the
  algorithmic margin.

Gradient of ``h`` (analytic, from the manipulator's ``∂J/∂q_k``). Differentiating
``J N = 0`` and ``NᵀN = I`` gives ``∂_k N = −J⁺ (∂_k J) N + N A_k`` with ``A_k``
antisymmetric. For ``r = 1``, ``A_k = 0``: ``∂_k n_J = −J⁺ (∂_k J) n_J``. For the
Löwdin basis, ``Σ = NᵀE = (EᵀPE)^(1/2)`` is symmetric, and keeping ``(∂_k N)ᵀE``
symmetric gives the Sylvester equation ``Σ A_k + A_k Σ = C_k − C_kᵀ`` with
``C_k = Eᵀ J⁺ (∂_k J) N``, solved in ``Σ``'s eigenbasis
(``Ã_ij = (C̃_k − C̃_kᵀ)_ij / (s_i + s_j)``). Then

    ``∂h_j/∂q_k = (∂_k N)_{·j} · ∇φ + N_{·j}ᵀ ∇²φ e_k``.

The Hessians of ``h`` (for :meth:`~AugmentedInverse.derivative`) are fourth-order
central differences of that analytic gradient with step :data:`HESSIAN_STEP`
(truncation ``h⁴/30`` times ``h``'s fifth derivative, round-off about ``1e-13`` of
``∇h``), symmetrised.

``h`` has no closed form: the stable-surface functions are
:class:`StationarityFunction` objects, whose SymPy expression is the undefined
function ``h_j(q1, …, qn)`` and whose value, gradient and Hessian are the numbers
above. So the start check of experiments, ``h`` along simulated paths
(``SimulationResult.h_variation``) and the level-set figures work as for any
augmented inverse; symbolic forms (``symbolic()``, the exact bracket check) do not
exist. :mod:`repik.fast` compiles this inverse for ``r = 1`` (``∇h`` by the formula
above, evaluated in :mod:`repik.fast._extended`, with ``(∂_k J) n_J`` summed from the
twist columns in ``O(n)``); for ``r > 1``, or an objective with a function the
compiled expression tape lacks, ``repik.fast.compiled`` gives ``None`` and runs, drift
maps included, take the NumPy path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import joint_symbols
from repik._validation import FloatArray, as_batch, as_vector
from repik.errors import InputError, SymbolicError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.inverses.nullspace import null_space_basis
from repik.inverses.pseudoinverse import pinv_full_row_rank
from repik.manipulators.base import Manipulator
from repik.manipulators.kinematics import Kinematics
from repik.scalar import ScalarFunction

HESSIAN_STEP = 1e-3  # rad or m: central differences of the analytic ∇h


class ExtendedJacobianInverse(AugmentedInverse):
    """``G`` = first ``m`` columns of ``[J; ∇hᵀ]⁻¹`` with ``h = N_Jᵀ∇φ`` (module docstring).

    ``objective``: ``φ`` as text (the safe grammar of :mod:`repik.expressions`), a SymPy
    expression in ``q1 … qn`` or a :class:`ScalarFunction`; it must depend on ``q``.
    ``reference``: for ``r > 1`` only, and required there: the configuration
    ``(n,)`` whose null-space basis ``E`` anchors the smooth Löwdin basis ``N_J``
    (experiment files use the start).
    """

    name: ClassVar[str] = "extended_jacobian"

    def __init__(
        self,
        manipulator: Manipulator,
        objective: ScalarFunction | sp.Expr | str,
        *,
        reference: ArrayLike | None = None,
    ) -> None:
        GeneralizedInverse.__init__(self, manipulator)
        self.objective = _objective(objective, manipulator.n)
        self.reference = _reference(manipulator, reference)
        self._E = (
            None
            if self.reference is None
            else null_space_basis(manipulator._jacobian(self.reference))
        )
        self._linear = False
        self._rhs = np.eye(manipulator.n)[:, : manipulator.m]

    @cached_property
    def functions(self) -> tuple[ScalarFunction, ...]:
        """``h_j = (N_Jᵀ∇φ)_j`` as :class:`StationarityFunction`, ``j = 1 … r``."""
        q = joint_symbols(self.n)
        return tuple(
            StationarityFunction(sp.Function(f"h{j + 1}")(*q), self.n, inverse=self, index=j)
            for j in range(self.manipulator.r)
        )

    def null_basis(self, q: ArrayLike) -> FloatArray:
        """The smooth null-space basis ``N_J``: ``(..., n) → (..., n, r)``."""
        return self._basis(self.manipulator._jacobian(self.manipulator.check_q(q)))

    def constraint(self, q: ArrayLike) -> FloatArray:
        """``h(q) = N_J(q)ᵀ ∇φ(q)``: ``(..., n) → (..., r)``, constant along the motion."""
        return self._constraint(self.manipulator.check_q(q))

    def _kinematics(self, q: FloatArray) -> Kinematics:
        """``J`` and ``∂J/∂q`` from one evaluation of the arm: ``∇h`` needs both."""
        return Kinematics(self.manipulator, q, pair=True)

    def gradients(self, q: FloatArray) -> FloatArray:
        """``V = [∇h₁ … ∇h_r]`` (module docstring): ``(..., n) → (..., n, r)``."""
        return self._gradients_at(self._kinematics(q))

    def _gradients_at(self, k: Kinematics) -> FloatArray:
        return np.swapaxes(self._gradients_T(k.q, k.J, k.dJ), -1, -2)

    def _gradients_T(self, q: FloatArray, J: FloatArray, dJ: FloatArray) -> FloatArray:
        """``∇hᵀ``: ``(..., r, n)``, given ``J = J(q)`` and ``dJ = ∂J/∂q``
        (``(..., m, n, n_q)``)."""
        J_pinv = pinv_full_row_rank(J)
        N = self._basis(J)
        g = self.objective.gradient(q)
        y = np.einsum("...am,...a->...m", J_pinv, g)  # J⁺ᵀ∇φ
        V_T = np.einsum("...aj,...ak->...jk", N, self.objective.hessian(q))
        V_T = V_T - np.einsum("...i,...iak,...aj->...jk", y, dJ, N)
        if self._E is not None:
            A = self._rotation(J_pinv, dJ, N)  # (..., r, r, n_q)
            h = np.einsum("...aj,...a->...j", N, g)
            V_T = V_T + np.einsum("...ljk,...l->...jk", A, h)
        return np.asarray(V_T)

    def hessians(self, q: FloatArray) -> FloatArray:
        """``∇²h_j`` by central differences of :meth:`gradients`: ``(..., n) → (..., r, n, n)``."""
        n, s = self.n, HESSIAN_STEP
        offsets = np.concatenate([c * s * np.eye(n) for c in (-2.0, -1.0, 1.0, 2.0)])
        V = self.gradients(q[..., None, :] + offsets)  # (..., 4n, n, r)
        V = V.reshape(*q.shape[:-1], 4, n, n, self.manipulator.r)  # [c, k, a, j]
        V = np.moveaxis(V, -4, 0)
        H = np.moveaxis((V[0] - V[3] + 8 * (V[2] - V[1])) / (12 * s), -1, -3)  # [..., j, k, a]
        return np.asarray(0.5 * (H + np.swapaxes(H, -1, -2)))

    def algorithmic_margin(self, q: FloatArray) -> FloatArray:
        """``σ_min(N_Jᵀ V̂)`` as for any augmented inverse; for ``r > 1`` also at most
        ``σ_min(P E)``, where the Löwdin basis ``N_J`` stops being defined."""
        return self._algorithmic_margin_at(self._kinematics(q))

    def _algorithmic_margin_at(self, k: Kinematics) -> FloatArray:
        margin = super()._algorithmic_margin_at(k)
        if self._E is None:
            return margin
        J = k.J
        PE = self._E - pinv_full_row_rank(J) @ (J @ self._E)
        sigma = np.linalg.svd(PE, compute_uv=False)
        return np.asarray(np.minimum(margin, sigma[..., -1]))

    def symbolic(self) -> sp.Matrix:
        raise SymbolicError(f"{self.name}: no symbolic form is available")

    def symbolic_distribution(self) -> sp.Matrix:
        raise SymbolicError(f"{self.name}: no symbolic form is available")

    def symbolic_null_vector(self) -> sp.Matrix:
        raise SymbolicError(f"{self.name}: no symbolic form is available")

    def _basis(self, J: FloatArray) -> FloatArray:
        return null_space_basis(J, self._E)

    def _constraint(self, q: FloatArray) -> FloatArray:
        N = self._basis(self.manipulator._jacobian(q))
        h: FloatArray = np.einsum("...aj,...a->...j", N, self.objective.gradient(q))
        return h

    def _rotation(self, J_pinv: FloatArray, dJ: FloatArray, N: FloatArray) -> FloatArray:
        """``A_k = N_Jᵀ ∂_k N_J`` of the Löwdin basis (module docstring): ``(..., r, r, n_q)``."""
        E = self._E
        assert E is not None
        C = np.einsum("aj,...ai,...ibk,...bl->...jlk", E, J_pinv, dJ, N)
        Sigma = np.einsum("...aj,al->...jl", N, E)
        s, U = np.linalg.eigh(0.5 * (Sigma + np.swapaxes(Sigma, -1, -2)))
        B = np.einsum("...aj,...abk,...bl->...jlk", U, C - np.swapaxes(C, -2, -3), U)
        B = B / (s[..., :, None, None] + s[..., None, :, None])
        return np.asarray(np.einsum("...ja,...abk,...lb->...jlk", U, B, U))

    def __repr__(self) -> str:
        return f"<ExtendedJacobianInverse of {self.manipulator.name}: φ = {self.objective}>"


@dataclass(frozen=True)
class StationarityFunction(ScalarFunction):
    """``h_j(q) = (N_J(q)ᵀ ∇φ(q))_j`` of an :class:`ExtendedJacobianInverse`, evaluated
    numerically; ``expr`` is the undefined SymPy function ``h_j(q1, …, qn)``."""

    inverse: ExtendedJacobianInverse | None = field(default=None, repr=False, compare=False)
    index: int = 0

    def value(self, q: ArrayLike) -> FloatArray:
        return np.asarray(self._inverse().constraint(q)[..., self.index])

    def gradient(self, q: ArrayLike) -> FloatArray:
        return np.asarray(self._inverse().gradients(self._q(q))[..., self.index])

    def hessian(self, q: ArrayLike) -> FloatArray:
        return np.asarray(self._inverse().hessians(self._q(q))[..., self.index, :, :])

    def _q(self, q: ArrayLike) -> FloatArray:
        return as_batch(q, "q", (self.n,))

    def _inverse(self) -> ExtendedJacobianInverse:
        assert self.inverse is not None
        return self.inverse


def _objective(objective: ScalarFunction | sp.Expr | str, n: int) -> ScalarFunction:
    if isinstance(objective, ScalarFunction):
        if objective.n != n:
            raise InputError(f"objective is a function of {objective.n} joints, the arm has {n}")
        phi = objective
    elif isinstance(objective, str | sp.Expr):
        phi = ScalarFunction(objective, n)
    else:
        raise InputError(
            f"objective must be an expression in q1..q{n} (text or SymPy), "
            f"got {type(objective).__name__}"
        )
    if not phi.expr.free_symbols:
        raise InputError(f"objective must depend on q1..q{n}, got the constant {phi.expr}")
    if phi.not_twice_differentiable:  # ∇h needs ∇²φ
        raise InputError(f"objective {phi}: {phi.not_twice_differentiable}")
    return phi


def _reference(manipulator: Manipulator, reference: ArrayLike | None) -> FloatArray | None:
    r, n = manipulator.r, manipulator.n
    if r == 1:
        if reference is not None:
            raise InputError("reference is used only for r > 1 (n_J has a global sign for r = 1)")
        return None
    if reference is None:
        raise InputError(
            f"{manipulator.name} has r = {r}: give reference, the configuration whose "
            "null-space basis anchors N_J (e.g. the start)"
        )
    q = as_vector(reference, "reference", n).copy()
    q.setflags(write=False)
    return q
