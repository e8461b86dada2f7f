"""The manipulator contract.

A :class:`Manipulator` maps joints ``q ∈ Rⁿ`` to task coordinates ``x = f(q) ∈ Rᵐ``
(eq. (1)) with Jacobian ``J(q) = ∂f/∂q`` (eq. (2)). Subclasses promise:

1. ``n > m`` (redundancy ``r = n − m ≥ 1``), fixed at construction.
2. ``fk(q)``, ``jacobian(q)`` and ``jacobian_derivative(q)`` accept ``q: (..., n)``
   and return ``(..., m)``, ``(..., m, n)`` and ``(..., m, n, n)`` in float64, where
   ``jacobian_derivative(q)[..., i, j, k] = ∂J_ij/∂q_k``.
3. ``J`` is the derivative of ``f`` in its position rows. Orientation rows are
   either derivatives of their coordinates too (a planar pose's ``φ``) or, for spatial
   chains, angular velocities, which are the derivative of no coordinates on SO(3)
   (see :mod:`repik.manipulators.tasks`). ``symbolic()`` is built from the same
   definition as the numeric functions, and the tests check that the numeric ``f``
   and ``J`` equal the symbolic ones and finite differences; its ``J`` is the SymPy
   derivative of its ``f`` in the rows where ``J = ∂f/∂q``.
4. The first ``position_dim`` task coordinates are positions (m); the rest are
   orientation coordinates (rad). A cyclic path moves the positions and holds the
   rest (zero task velocity in those rows). ``task_error(q, x_d)`` measures the
   distance of the task from ``x_d``: ``‖f(q) − x_d‖`` by default; spatial chains
   measure the orientation by the angle between orientations.

5. ``limits`` (a :class:`~repik.manipulators.joint_limits.JointLimits`) gives the
   joint position limits ``(n, 2)`` and the speed limits ``(n,)`` or ``None``
   (``position_limits``, ``velocity_limits``): ``default_limits()`` unless replaced by
   :meth:`Manipulator.with_limits`, which returns a copy with other limits and the same
   kinematics.

Units: metres for prismatic joints and lengths, radians for revolute joints.

Kernel interface
    ``_fk(q)``, ``_jacobian(q)``, ``_jacobian_derivative(q)`` and
    ``_task_error(q, x_desired)`` are the unchecked kernels that ``fk``, ``jacobian``,
    ``jacobian_derivative`` and ``task_error`` wrap: they take arguments already
    validated (float64, ``q: (..., n)``, ``x_desired: (..., m)``) and return what their
    public counterparts do. Subclasses implement them; repik's inverses, simulation and
    design code call them directly in their inner loops, which skips revalidating
    arrays they built themselves. They are protected: other code calls the public
    methods.

    ``_jacobian_pair(q)`` is ``(_jacobian(q), _jacobian_derivative(q))``, the same
    arrays; a subclass may override it to compute both from one evaluation of its
    geometry (spatial and planar chains do).
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, Self

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import joint_symbols
from repik._validation import FloatArray, as_batch
from repik.errors import InputError
from repik.manipulators.joint_limits import JointLimits

JointKind = Literal["R", "P"]


@dataclass(frozen=True)
class SymbolicKinematics:
    """``f(q)`` (m×1) and ``J(q) = ∂f/∂q`` (m×n) as SymPy matrices in ``q = (q1 … qn)``."""

    q: tuple[sp.Symbol, ...]
    f: sp.Matrix
    J: sp.Matrix


class Manipulator(ABC):
    """A serial manipulator with an ``m``-dimensional task; see the module docstring."""

    name: str
    joint_kinds: tuple[JointKind, ...]
    joint_names: tuple[str, ...]
    task_names: tuple[str, ...]
    position_dim: int

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_kinds)

    @property
    def m(self) -> int:
        """Task dimension."""
        return len(self.task_names)

    @property
    def r(self) -> int:
        """Degree of redundancy ``n − m``."""
        return self.n - self.m

    @property
    def limits(self) -> JointLimits:
        """The joint limits (contract item 5)."""
        replaced: JointLimits | None = getattr(self, "_replaced_limits", None)
        return self.default_limits() if replaced is None else replaced

    @property
    def position_limits(self) -> FloatArray:
        """``(n, 2)`` rows ``(lower, upper)``, ``±inf`` where a joint is unlimited."""
        return self.limits.position

    @property
    def velocity_limits(self) -> FloatArray | None:
        """``(n,)`` speed bounds (``inf`` where unknown), or ``None`` when none is known."""
        return self.limits.velocity

    def default_limits(self) -> JointLimits:
        """The model's own limits: none (subclasses that know limits override this)."""
        return JointLimits.unlimited(self.n)

    def with_limits(
        self, position: ArrayLike | None = None, velocity: ArrayLike | None = None
    ) -> Self:
        """A copy of the arm whose position limits ``(n, 2)`` and speed limits ``(n,)``
        are ``position`` and ``velocity``; either left ``None`` keeps the current ones."""
        current = self.limits
        limits = JointLimits(
            current.position if position is None else np.asarray(position, dtype=np.float64),
            current.velocity if velocity is None else np.asarray(velocity, dtype=np.float64),
        )
        if limits.n != self.n:
            raise InputError(f"{self.name}: limits for {limits.n} joints, the arm has {self.n}")
        arm = copy.copy(self)  # the same kinematics (and caches), other limits
        arm.__dict__["_replaced_limits"] = limits
        return arm

    def fk(self, q: ArrayLike) -> FloatArray:
        """Task coordinates ``f(q)``, eq. (1): ``(..., n) → (..., m)``."""
        return self._fk(self.check_q(q))

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """``J(q) = ∂f/∂q``, eq. (2): ``(..., n) → (..., m, n)``."""
        return self._jacobian(self.check_q(q))

    def jacobian_derivative(self, q: ArrayLike) -> FloatArray:
        """``∂J_ij/∂q_k`` as ``(..., m, n, n)`` indexed ``[..., i, j, k]``."""
        return self._jacobian_derivative(self.check_q(q))

    def task_error(self, q: ArrayLike, x_desired: ArrayLike) -> FloatArray:
        """Distance of the task at ``q`` from ``x_desired`` (contract item 4):
        ``(..., n), (..., m) → (...)``; ``‖f(q) − x_desired‖`` unless overridden."""
        return self._task_error(self.check_q(q), as_batch(x_desired, "x_desired", (self.m,)))

    def check_q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        """``q`` validated as a float64 array of shape ``(..., n)``."""
        return as_batch(q, name, (self.n,))

    @cached_property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        """The joint symbols ``q1 … qn``."""
        return joint_symbols(self.n)

    def symbolic(self) -> SymbolicKinematics:
        """The kinematics as SymPy matrices, from the same definition as :meth:`fk`."""
        return self._symbolic_kinematics

    @cached_property
    def _symbolic_kinematics(self) -> SymbolicKinematics:
        f = self._symbolic_fk()
        return SymbolicKinematics(q=self.symbols, f=f, J=f.jacobian(sp.Matrix(self.symbols)))

    def _task_error(self, q: FloatArray, x_desired: FloatArray) -> FloatArray:
        return np.asarray(np.linalg.norm(self._fk(q) - x_desired, axis=-1))

    @abstractmethod
    def _fk(self, q: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _jacobian(self, q: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _jacobian_derivative(self, q: FloatArray) -> FloatArray: ...

    def _jacobian_pair(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self._jacobian(q), self._jacobian_derivative(q)

    @abstractmethod
    def _symbolic_fk(self) -> sp.Matrix: ...

    _replaced_limits: JointLimits | None = None

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}: n={self.n}, m={self.m}>"
