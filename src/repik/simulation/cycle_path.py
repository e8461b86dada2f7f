"""Closed task trajectories by a cycle parameter ``τ ∈ [0, 1]``: the :class:`CyclePath` base.

A cycle path commands the whole task, positions and orientation, from the start pose:

- the tip position ``p(τ) = p₀ + o(τ)`` (``o`` the offset, m, ``o(0) = o(1) = 0``);
- spatial tasks: ``R(τ) = exp([r(τ)]×) R₀`` with ``r`` a world-frame rotation vector
  (rad, ``r(0) = r(1) = 0``); the task's angular rows command the world-frame angular
  velocity ``ω = J_l(r) r'(τ) τ̇``, ``J_l`` the left Jacobian of SO(3)
  (:func:`repik.manipulators.tasks.left_jacobian`), and its orientation coordinates
  are those of ``R(τ)``;
- planar pose tasks: the heading ``φ(τ) = φ₀ + r(τ)`` (one row).

Parametrisation. Like every :class:`~repik.simulation.paths.Path` the cycle is
parametrised by ``s ∈ [0, L]`` and traversed at ``ds/dt = speed``; here ``s = L τ``,
the arclength the tip would cover at its mean speed, with ``L`` the arclength of
``p`` over the cycle (Gauss–Legendre quadrature on each of ``knots``' intervals;
``L = period · 1 m/s`` for a path whose position stands still). The path's
``speed = L/period`` traverses it in ``period``;
``ẋ_d = (v, ω) = (o'(τ), J_l(r) r'(τ)) · speed/L`` (``τ̇ = speed/L``).

Kernel interface
    Subclasses give the offset and the rotation vector and their ``τ``-derivatives:

    - ``_offset(tau)``, ``_offset_rate(tau)``: ``o(τ)``, ``o'(τ)``, ``(..., d)``;
    - ``_turn(tau)``, ``_turn_rate(tau)``: ``r(τ)``, ``r'(τ)``, ``(..., 3)`` (spatial) or
      ``(..., 1)`` (planar heading).

    ``tau: (...)`` float64, already validated; they return float64 arrays.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_vector, positive
from repik.errors import InputError, PathError
from repik.manipulators.base import Manipulator
from repik.manipulators.spatial import SerialChain
from repik.manipulators.tasks import COMPONENTS, left_jacobian, rotation_matrix, rotation_vector
from repik.simulation.paths import IntArray, Path

__all__ = ["CyclePath", "TaskLayout", "start_pose"]

QUADRATURE_POINTS = 64  # Gauss–Legendre nodes per knot interval for the cycle's arclength
STILL = 1e-9  # m: a cycle shorter than this has no position motion


def start_pose(
    arm: Manipulator, q0: ArrayLike
) -> tuple[FloatArray, tuple[str, ...], FloatArray | float | None]:
    """``p₀``, the task rows and the start's orientation (``R₀`` of a spatial chain's tip,
    ``φ₀`` of a planar pose, ``None`` without orientation rows) of ``arm`` at ``q0``."""
    if not isinstance(arm, Manipulator):
        raise InputError(f"arm must be a Manipulator, got {type(arm).__name__}")
    q = arm.check_q(q0, "q0")
    x0 = arm.fk(q)
    d, names = arm.position_dim, arm.task_names
    orientation: FloatArray | float | None = None
    if "phi" in names:
        orientation = float(x0[d])
    elif len(names) > d:
        if not isinstance(arm, SerialChain):
            raise InputError(f"{arm.name}: no tip pose to turn")
        orientation = arm.pose(q)[:3, :3]
    return x0[:d], names, orientation


@dataclass(frozen=True, eq=False)
class TaskLayout:
    """How a task's rows split: ``p₀`` (d,), the row names, a planar heading or the
    selected angular rows (indices into ``wx, wy, wz``), and the start orientation
    (``R₀``, or ``φ₀`` for a planar pose)."""

    p0: FloatArray
    names: tuple[str, ...]
    planar: bool
    angular_rows: tuple[int, ...]
    turns: bool  # whether the task has orientation rows
    R0: FloatArray
    phi0: float

    @property
    def turn_size(self) -> int:
        """Rotation-vector components: 1 (a planar heading) or 3."""
        return 1 if self.planar else 3

    @classmethod
    def build(
        cls, start: ArrayLike, task_names: Sequence[str], orientation: ArrayLike | None
    ) -> TaskLayout:
        """The checked layout of a path from ``start`` with the task's ``task_names``."""
        names = tuple(task_names)
        p0 = as_vector(start, "start")
        d = p0.shape[0]
        planar = "phi" in names
        angular = names[d:]
        if not planar and any(n not in COMPONENTS[3:] for n in angular):
            raise PathError(f"task rows {list(names)} do not begin with {d} position rows")
        rows = tuple(COMPONENTS[3:].index(n) for n in angular if n != "phi")
        R0, phi0 = np.eye(3), 0.0
        if angular:
            if orientation is None:
                raise PathError("orientation: a task with orientation rows needs the start's")
            if planar:
                phi0 = float(np.asarray(orientation, dtype=np.float64))
            else:
                R0 = np.asarray(orientation, dtype=np.float64)
                if R0.shape != (3, 3) or not np.allclose(R0 @ R0.T, np.eye(3), atol=1e-9):
                    raise PathError("orientation: R₀ must be a 3×3 rotation matrix")
        return cls(p0, names, planar, rows, bool(angular), R0, phi0)

    def coordinates(self, R: FloatArray) -> FloatArray:
        """The task's orientation coordinates of world orientations ``R: (..., 3, 3)``."""
        return np.asarray(rotation_vector(R)[..., list(self.angular_rows)])


class CyclePath(Path):
    """A closed task trajectory by ``τ``; see the module docstring.

    ``start``: ``p₀`` (d,); ``task_names``: the task rows it commands, positions first
    (``("x", "y")``, ``("x", "y", "phi")`` or a spatial selection of
    :data:`~repik.manipulators.tasks.COMPONENTS`); ``orientation``: ``R₀ (3, 3)`` for
    spatial tasks with angular rows, ``φ₀`` for a planar pose (:func:`start_pose`).
    Subclasses call this, define the kernels, then :meth:`_close` with the period.
    """

    def __init__(
        self, *, start: ArrayLike, task_names: Sequence[str], orientation: ArrayLike | None
    ) -> None:
        layout = TaskLayout.build(start, task_names, orientation)
        self.layout = layout
        self._names, self.p0 = layout.names, layout.p0
        self.planar, self.angular_rows, self.turns = (
            layout.planar,
            layout.angular_rows,
            layout.turns,
        )
        self.turn_size = layout.turn_size
        self.R0, self.phi0 = layout.R0, layout.phi0
        self.period = float("nan")

    def _close(
        self,
        period: float | None,
        speed: float | None = None,
        knots: ArrayLike = (0.0, 1.0),
        split: bool = False,
    ) -> None:
        """Measure ``L`` over ``knots``' intervals and set the breakpoints (``L`` times the
        knots with ``split``, where the path's third derivative jumps: the simulators
        restart there; else one piece) and the period (``period`` s, or from a mean
        ``speed`` in m/s: exactly one of them)."""
        nodes, weights = np.polynomial.legendre.leggauss(QUADRATURE_POINTS)
        edges = np.asarray(knots, dtype=np.float64)
        a, b = edges[:-1, None], edges[1:, None]
        tau = 0.5 * (b - a) * nodes + 0.5 * (a + b)
        rates = np.linalg.norm(self._offset_rate(tau), axis=-1)
        arclength = float(np.sum(0.5 * (b - a) * weights * rates))
        if (period is None) == (speed is None):
            raise PathError("give one of period and speed")
        if period is not None:
            self.period = positive(period, "period")
        else:
            if arclength <= STILL:
                raise PathError("speed: the position stands still; give a period instead")
            self.period = arclength / positive(speed, "speed")
        length = arclength if arclength > STILL else self.period
        if split:
            self.breakpoints = length * edges
            self.breakpoints[-1] = length
            labels = tuple(f"P{i}" for i in range(len(edges) - 1))
            self.corner_labels = (*labels, labels[0])
        else:
            self.breakpoints = np.array([0.0, length])
            self.corner_labels = ("A", "A")

    @abstractmethod
    def _offset(self, tau: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _offset_rate(self, tau: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _turn(self, tau: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _turn_rate(self, tau: FloatArray) -> FloatArray: ...

    @property
    def dim(self) -> int:
        return int(self.p0.shape[0])

    @property
    def task_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def speed(self) -> float:
        """``L/period`` (m/s): the speed that traverses the cycle in ``period``."""
        return self.length / self.period

    def tau(self, s: ArrayLike) -> FloatArray:
        """The cycle parameter ``τ = s/L`` of path parameters ``s``: ``(...)``."""
        return np.asarray(np.asarray(s, dtype=np.float64) / self.length)

    def rotation_vector(self, s: ArrayLike) -> FloatArray:
        """``r(τ)`` at ``s`` (the heading offset for planar poses): ``(..., 3 | 1)``."""
        return self._turn(self.tau(s))

    def _position(self, piece: IntArray, s: FloatArray) -> FloatArray:
        return np.asarray(self.p0 + self._offset(self.tau(s)))

    def _tangent(self, piece: IntArray, s: FloatArray) -> FloatArray:
        """``dp/ds = o'(τ)/L`` (not a unit vector: ``s`` is not the true arclength)."""
        return np.asarray(self._offset_rate(self.tau(s)) / self.length)

    def _task_value(self, piece: IntArray, s: FloatArray, hold: FloatArray) -> FloatArray:
        tau = np.broadcast_to(self.tau(s), np.broadcast_shapes(np.shape(piece), np.shape(s)))
        parts = [self.p0 + self._offset(tau)]
        if self.planar:
            parts.append(self.phi0 + self._turn(tau))
        elif self.angular_rows:
            R = rotation_matrix(self._turn(tau)) @ self.R0
            parts.append(rotation_vector(R)[..., list(self.angular_rows)])
        return np.concatenate(parts, axis=-1)

    def _task_velocity(self, piece: IntArray, s: FloatArray, speed: float, m: int) -> FloatArray:
        tau = np.broadcast_to(self.tau(s), np.broadcast_shapes(np.shape(piece), np.shape(s)))
        rate = speed / self.length  # τ̇
        parts = [self._offset_rate(tau) * rate]
        if self.planar:
            parts.append(self._turn_rate(tau) * rate)
        elif self.angular_rows:
            J_l = left_jacobian(self._turn(tau))
            omega = np.einsum("...ij,...j->...i", J_l, self._turn_rate(tau))
            parts.append(omega[..., list(self.angular_rows)] * rate)
        out = np.concatenate(parts, axis=-1)
        if out.shape[-1] != m:
            raise PathError(f"the path commands {out.shape[-1]} task rows, the task has {m}")
        return out
