"""Joint limits of an arm: position bounds ``lower ≤ q ≤ upper`` and speed bounds ``|q̇| ≤ v_max``.

Every :class:`~repik.manipulators.base.Manipulator` has a :class:`JointLimits`
(``arm.limits``, with ``arm.position_limits`` and ``arm.velocity_limits`` for its
arrays): spatial chains take theirs from their joints (URDF ``<limit>``, DH tables,
the built-in arms' published values); planar arms have none unless given
(:meth:`~repik.manipulators.base.Manipulator.with_limits`). Unknown bounds are
``±inf`` (positions) and ``inf`` (speeds); an arm with no speed bound at all has
``velocity = None``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, freeze_arrays
from repik.errors import InputError


@dataclass(frozen=True, eq=False)
class JointLimits:
    """``position: (n, 2)`` rows ``(lower, upper)`` (rad for R joints, m for P joints;
    ``±inf`` where unlimited) and ``velocity: (n,)`` speed bounds ``v_max,i > 0`` (rad/s
    or m/s; ``inf`` where unknown), or ``None`` when no joint has one."""

    position: FloatArray
    velocity: FloatArray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", position_bounds(self.position))
        n = self.position.shape[0]
        if self.velocity is not None:
            velocity = velocity_bounds(self.velocity, n)
            object.__setattr__(self, "velocity", None if np.all(np.isinf(velocity)) else velocity)
        freeze_arrays(self)

    @classmethod
    def unlimited(cls, n: int) -> JointLimits:
        """No bound on any of ``n`` joints."""
        return cls(np.tile([-np.inf, np.inf], (n, 1)))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.position.shape[0])

    @property
    def lower(self) -> FloatArray:
        """Lower position bounds ``(n,)``."""
        return self.position[:, 0]

    @property
    def upper(self) -> FloatArray:
        """Upper position bounds ``(n,)``."""
        return self.position[:, 1]

    @property
    def has_position(self) -> bool:
        """Whether some joint has a finite position bound."""
        return bool(np.any(np.isfinite(self.position)))

    def position_margin(self, q: ArrayLike) -> FloatArray:
        """Distance of each joint to its nearer position bound, ``min(q − lower, upper − q)``:
        ``(..., n) → (..., n)`` (negative beyond a bound, ``inf`` for an unlimited joint)."""
        q = np.asarray(q, dtype=np.float64)
        return np.asarray(np.minimum(q - self.lower, self.upper - q))

    def velocity_ratio(self, qdot: ArrayLike) -> FloatArray:
        """``|q̇ᵢ| / v_max,i``: ``(..., n) → (..., n)`` (0 for joints without a bound);
        zeros without speed bounds."""
        qdot = np.asarray(qdot, dtype=np.float64)
        if self.velocity is None:
            return np.zeros_like(qdot)
        return np.asarray(np.abs(qdot) / self.velocity)


def position_bounds(value: ArrayLike, n: int | None = None) -> FloatArray:
    """``value`` checked as ``(n, 2)`` rows ``(lower, upper)`` with ``lower < upper``, no NaN."""
    try:
        bounds = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"position limits must be numbers, got {value!r}") from None
    rows = bounds.shape[0] if bounds.ndim == 2 and n is None else n
    if bounds.ndim != 2 or bounds.shape != (rows, 2) or np.isnan(bounds).any():
        raise InputError(
            f"position limits must have shape ({rows if rows is not None else 'n'}, 2), "
            f"[lower, upper] per joint, got shape {bounds.shape}"
        )
    bad = np.flatnonzero(~(bounds[:, 0] < bounds[:, 1]))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"position limits of joint {i + 1}: lower {bounds[i, 0]:g} is not below "
            f"upper {bounds[i, 1]:g}"
        )
    return bounds


def velocity_bounds(value: ArrayLike, n: int) -> FloatArray:
    """``value`` checked as ``(n,)`` speed bounds, each ``> 0`` (``inf`` allowed)."""
    try:
        bounds = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"velocity limits must be numbers, got {value!r}") from None
    if bounds.shape != (n,):
        raise InputError(
            f"velocity limits must be {n} numbers, one per joint, got shape {bounds.shape}"
        )
    bad = np.flatnonzero(~(bounds > 0))
    if bad.size:
        i = int(bad[0])
        raise InputError(f"velocity limit of joint {i + 1} must be > 0, got {bounds[i]:g}")
    return bounds
