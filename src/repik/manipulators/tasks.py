"""Task selection for spatial chains: which twist components the task controls.

The full task is the world-aligned twist ``[v; ω]`` of the tip origin, components
``x, y, z`` (linear velocity, m/s) and ``wx, wy, wz`` (angular velocity, rad/s).
A task selects some of them, in that canonical order, so positions always come
first (``position_dim`` of them, contract item 4 of :mod:`repik.manipulators.base`):

- ``"pose"``: all six, ``m = 6``;
- ``"position"``: ``x, y, z``, ``m = 3``;
- a sequence of component names, e.g. ``["x", "y", "z", "wx", "wy"]``.

Coordinates. Position components of ``f(q)`` are the tip position (m). Angular
components are those of the rotation vector ``log R(q)`` of the tip orientation
(rad, ``‖·‖ ≤ π``; the branch jumps at ``π``). The angular rows of ``J`` are angular
velocities, *not* derivatives of these coordinates (angular velocity is not the
derivative of any three coordinates on SO(3)); only the position rows satisfy
``J = ∂f/∂q``.

Task error. Position error ``e_p`` (m) and, when all three angular components are
selected, the angle ``e_R = ∠(R(q), R_d)`` (rad) between the orientations, with
``R_d = exp(x_d[wx, wy, wz])``: the error is ``√(e_p² + e_R²)``. A partial angular
selection leaves rotation about some axes free; the orientation reached by
``ω_selected = 0`` then depends on the path, not only on ``q``, so no function of
``q`` and ``x_d`` measures it, and the error is the position error alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from repik._validation import FloatArray
from repik.errors import InputError, UnknownNameError

COMPONENTS = ("x", "y", "z", "wx", "wy", "wz")
TASKS: dict[str, tuple[str, ...]] = {"pose": COMPONENTS, "position": COMPONENTS[:3]}


@dataclass(frozen=True)
class TaskSelection:
    """The selected twist components ``names`` (a subsequence of :data:`COMPONENTS`)."""

    names: tuple[str, ...]

    @classmethod
    def parse(cls, task: str | Sequence[str]) -> TaskSelection:
        """``"pose"``, ``"position"`` or a sequence of component names, validated."""
        if isinstance(task, str):
            if task not in TASKS:
                raise UnknownNameError("task", task, TASKS)
            return cls(TASKS[task])
        names = tuple(task)
        bad = [c for c in names if not isinstance(c, str) or c not in COMPONENTS]
        if not names or bad:
            raise InputError(
                f"task components must be a non-empty selection of {', '.join(COMPONENTS)}; "
                f"got {list(names)!r}"
            )
        if len(set(names)) != len(names) or list(names) != sorted(names, key=COMPONENTS.index):
            raise InputError(
                f"task components must be distinct and in the order {', '.join(COMPONENTS)} "
                f"(positions first), got {list(names)!r}"
            )
        return cls(names)

    @property
    def rows(self) -> tuple[int, ...]:
        """Indices of the selected components in the twist ``[v; ω]``."""
        return tuple(COMPONENTS.index(c) for c in self.names)

    @property
    def position_dim(self) -> int:
        """Number of selected position components (they come first)."""
        return sum(c in COMPONENTS[:3] for c in self.names)

    @property
    def full_orientation(self) -> bool:
        """Whether all three angular components are selected."""
        return all(c in self.names for c in COMPONENTS[3:])

    @property
    def label(self) -> str:
        """``"pose"``, ``"position"`` or the component names joined by commas."""
        named = [key for key, value in TASKS.items() if value == self.names]
        return named[0] if named else ",".join(self.names)

    def coordinates(self, T: FloatArray) -> FloatArray:
        """Task coordinates of tip poses ``T: (..., 4, 4) → (..., m)`` (module docstring)."""
        parts = [T[..., :3, 3]]
        if len(self.names) > self.position_dim:
            parts.append(rotation_vector(T[..., :3, :3]))
        return np.concatenate(parts, axis=-1)[..., list(self.rows)]

    def error(self, T: FloatArray, x_desired: FloatArray) -> FloatArray:
        """``√(e_p² + e_R²)`` of tip poses ``T: (..., 4, 4)`` from ``x_desired: (..., m)``."""
        d = self.position_dim
        position = T[..., :3, 3][..., list(self.rows[:d])]
        squared = np.sum((position - x_desired[..., :d]) ** 2, axis=-1)
        if self.full_orientation:
            R_d = rotation_matrix(x_desired[..., d:])
            squared = squared + rotation_angle(R_d, T[..., :3, :3]) ** 2
        return np.asarray(np.sqrt(squared))


def skew(w: FloatArray) -> FloatArray:
    """``[w]×`` with ``[w]× u = w × u``: ``(..., 3) → (..., 3, 3)``."""
    zero = np.zeros_like(w[..., 0])
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    rows = [np.stack(r, axis=-1) for r in ((zero, -z, y), (z, zero, -x), (-y, x, zero))]
    return np.stack(rows, axis=-2)


def rotation_matrix(w: FloatArray) -> FloatArray:
    """``exp([w]×)`` (Rodrigues): rotation vectors ``(..., 3) → (..., 3, 3)``."""
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    K = skew(w)
    # sin θ/θ and (1 − cos θ)/θ² = ½ (sin(θ/2)/(θ/2))², both smooth at θ = 0.
    first = np.sinc(theta / np.pi)
    second = 0.5 * np.sinc(theta / (2 * np.pi)) ** 2
    return np.asarray(np.eye(3) + first * K + second * (K @ K))


def left_jacobian(w: FloatArray) -> FloatArray:
    """The left Jacobian of SO(3), ``J_l(w) = I + (1 − cos θ)/θ² [w]× + (θ − sin θ)/θ³ [w]×²``
    (``θ = ‖w‖``): ``(..., 3) → (..., 3, 3)``.

    For a rotation vector path ``w(t)``, ``R(t) = exp([w(t)]×) R₀`` turns at the world-frame
    angular velocity ``ω = J_l(w) ẇ``.
    """
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    K = skew(w)
    first = 0.5 * np.sinc(theta / (2 * np.pi)) ** 2
    small = theta < 1e-2
    safe = np.where(small, 1.0, theta)
    series = 1.0 / 6.0 - theta**2 / 120.0 + theta**4 / 5040.0 - theta**6 / 362880.0
    second = np.where(small, series, (safe - np.sin(safe)) / safe**3)
    return np.asarray(np.eye(3) + first * K + second * (K @ K))


def rotation_vector(R: FloatArray) -> FloatArray:
    """``log R`` as a rotation vector ``θu``, ``θ ∈ [0, π]``: ``(..., 3, 3) → (..., 3)``.

    For ``θ ≤ π/2`` it is ``θ/sin θ`` times the axial vector of ``(R − Rᵀ)/2``; beyond,
    where that vector is small, the axis comes from the symmetric part
    ``(R + Rᵀ)/2 − cos θ I = (1 − cos θ) uuᵀ``, signed by the axial vector.
    """
    axial = 0.5 * _vee(R - np.swapaxes(R, -1, -2))
    s = np.linalg.norm(axial, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    theta = np.arctan2(s, c)
    near_zero = theta / np.where(s > 0.0, s, 1.0)
    small = np.where(s > 0.0, near_zero, 1.0)[..., None] * axial
    B = 0.5 * (R + np.swapaxes(R, -1, -2)) - c[..., None, None] * np.eye(3)
    diagonal = np.diagonal(B, axis1=-2, axis2=-1)
    column = np.take_along_axis(B, np.argmax(diagonal, axis=-1)[..., None, None], axis=-1)
    # u_i² = B_ii/(1 − cos θ), u = B[:, i]/((1 − cos θ) u_i); used only where cos θ < 0.
    scale = np.where(c < 0.0, diagonal.max(axis=-1) * (1.0 - c), 1.0)
    u = column[..., 0] / np.sqrt(scale)[..., None]
    u = np.where(np.sum(u * axial, axis=-1, keepdims=True) < 0.0, -u, u)
    return np.asarray(np.where((c >= 0.0)[..., None], small, theta[..., None] * u))


def rotation_angle(R_a: FloatArray, R_b: FloatArray) -> FloatArray:
    """The angle ``‖log(R_aᵀ R_b)‖ ∈ [0, π]`` between orientations: ``(..., 3, 3)² → (...)``.

    From ``atan2(sin θ, cos θ)``, accurate to round-off also for small angles.
    """
    M = np.swapaxes(R_a, -1, -2) @ R_b
    s = 0.5 * np.linalg.norm(_vee(M - np.swapaxes(M, -1, -2)), axis=-1)
    c = 0.5 * (np.trace(M, axis1=-2, axis2=-1) - 1.0)
    return np.asarray(np.arctan2(s, c))


def symbolic_rotation_vector(R: sp.Matrix) -> sp.Matrix:
    """``log R`` for a SymPy rotation matrix, the ``0 < θ < π`` branch of
    :func:`rotation_vector`: ``θ/(2 sin θ) · vee(R − Rᵀ)`` with ``cos θ = (tr R − 1)/2``."""
    c = (R.trace() - 1) / 2
    theta = sp.acos(c)
    vee = sp.Matrix([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return vee * (theta / (2 * sp.sqrt(1 - c**2)))


def _vee(S: FloatArray) -> FloatArray:
    """The vector of a skew matrix ``S = [w]×``: ``(..., 3, 3) → (..., 3)``."""
    return np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)
