"""The null-space posture task: ``q̇ = G_d ẋ + k (I − G_d J)(q_rest − q)``.

Joint centering as Drake's DifferentialInverseKinematics, pink's and mink's
``PostureTask`` do it in the limit of a small posture cost. ``G_d`` is the pseudoinverse
``J⁺``, or with joint ``weights`` the weighted pseudoinverse ``W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹``; the
gain ``k`` (1/s) pulls the joints towards the rest posture ``q_rest`` within the null
space of ``J``, so the task still follows ``ẋ`` exactly (``J G_d = I`` gives
``J (I − G_d J) = 0``).

It is an *affine* control (contract item 6 of :mod:`repik.inverses.base`): ``G = G_d``
and the bias ``b(q) = k (I − G_d J)(q_rest − q)``. Around a closed path it settles onto
a limit cycle: after the first cycles the drift stays at a constant offset, which
falls fast as ``k`` grows, instead of growing cycle after cycle as ``G_d``'s does; the
arm does not close on its start. As ``k → ∞`` it is held on the surface
``N_Jᵀ W (q − q_rest) = const`` (``W = I`` without weights), an extended-Jacobian
constraint, which is repeatable. The Lie bracket test of ``G_d`` says nothing about
this control, so the test refuses it.

Margins, derivatives and symbolic forms are those of ``G_d``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_float_array
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.inverses.pseudoinverse import Pseudoinverse, WeightedPseudoinverse
from repik.manipulators.base import Manipulator
from repik.manipulators.kinematics import Kinematics

GAIN_RANGE = (1e-6, 1e6)  # k, 1/s: above 1e6 the null-space pull is stiffer than any path


class PostureInverse(GeneralizedInverse):
    """``q̇ = G_d ẋ + k (I − G_d J)(q_rest − q)`` with ``gain = k`` (1/s, in
    :data:`GAIN_RANGE`), ``rest = q_rest`` (``(n,)``) and optional ``weights`` (those of
    :class:`~repik.inverses.WeightedPseudoinverse`; ``G_d = J⁺`` without)."""

    name: ClassVar[str] = "posture"
    affine: ClassVar[bool] = True

    def __init__(
        self,
        manipulator: Manipulator,
        gain: float,
        rest: ArrayLike,
        weights: ArrayLike | None = None,
    ) -> None:
        super().__init__(manipulator)
        low, high = GAIN_RANGE
        if isinstance(gain, bool) or not isinstance(gain, int | float | np.floating):
            raise InputError(f"gain must be a number (1/s), got {gain!r}")
        if not low <= float(gain) <= high:  # NaN fails too
            raise InputError(f"gain must be in [{low:g}, {high:g}] (1/s), got {gain!r}")
        q_rest = as_float_array(rest, "rest")
        if q_rest.shape != (manipulator.n,):
            raise InputError(
                f"rest must be {manipulator.n} joint values (one per joint of "
                f"{manipulator.name}), got shape {q_rest.shape}"
            )
        self.gain = float(gain)
        self.rest = q_rest
        self.rest.setflags(write=False)
        self.desired: Pseudoinverse | WeightedPseudoinverse = (
            Pseudoinverse(manipulator)
            if weights is None
            else WeightedPseudoinverse(manipulator, weights)
        )

    @property
    def weights(self) -> FloatArray | None:
        """``W`` (n×n) of a weighted ``G_d``; ``None`` for ``G_d = J⁺``."""
        desired = self.desired
        return desired.W if isinstance(desired, WeightedPseudoinverse) else None

    def _evaluate(self, q: FloatArray) -> FloatArray:
        return self._evaluate_at(self._kinematics(q))

    def _evaluate_at(self, k: Kinematics) -> FloatArray:
        return self.desired._G(k)

    def _bias(self, q: FloatArray) -> FloatArray:
        """``k (I − G_d J)(q_rest − q) = k (e − G_d (J e))``, ``e = q_rest − q``: ``(..., n)``."""
        return self._bias_at(self._kinematics(q), None)

    def _bias_at(self, k: Kinematics, G: FloatArray | None) -> FloatArray:
        e = self.rest - k.q
        Je = np.einsum("...ia,...a->...i", k.J, e)
        G_d = self._G(k) if G is None else G
        return np.asarray(self.gain * (e - np.einsum("...ai,...i->...a", G_d, Je)))

    def _velocity(self, q: FloatArray, xdot: FloatArray) -> FloatArray:
        """``G_d (ẋ − k J e) + k e``, ``e = q_rest − q``: the same ``q̇`` with ``G_d`` once."""
        k = self._kinematics(q)
        return self._velocity_at(k, self._G(k), xdot)

    def _velocity_at(self, k: Kinematics, G: FloatArray, xdot: FloatArray) -> FloatArray:
        e = self.rest - k.q
        y = xdot - self.gain * np.einsum("...ia,...a->...i", k.J, e)
        return np.asarray(np.einsum("...ai,...i->...a", G, y) + self.gain * e)

    def derivative(self, q: ArrayLike) -> FloatArray:
        return self.desired.derivative(q)

    def symbolic(self) -> sp.Matrix:
        return self.desired.symbolic()

    def symbolic_distribution(self) -> sp.Matrix:
        return self.desired.symbolic_distribution()

    def __repr__(self) -> str:
        g_d = "J⁺" if self.weights is None else "weighted J⁺"
        arm = self.manipulator.name
        return f"<{type(self).__name__} of {arm}, k = {self.gain:g}, G_d = {g_d}>"
