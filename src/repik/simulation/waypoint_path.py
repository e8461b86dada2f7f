"""A smooth closed loop through waypoint poses: :class:`WaypointPath`.

The waypoints are offsets from the start pose ``(p₀, R₀)``, the start not repeated:
positions ``P_i − p₀`` (m) and, optionally, orientations as world-frame rotation
vectors ``r_i`` (``R_i = exp([r_i]×) R₀``, ``‖r_i‖ < π``) or unit quaternions
``(w, x, y, z)`` of ``R_i R₀ᵀ`` (``q`` and ``−q`` alike), or planar heading offsets.

Positions. The loop ``0 → P₁ − p₀ → … → P_k − p₀ → 0`` is parametrised by cumulative
chord length, ``τ_i = Σ_{j<i} ‖P_{j+1} − P_j‖ / Σ ‖·‖`` over the closed loop, and
interpolated by a periodic cubic spline (C², :class:`scipy.interpolate.CubicSpline`
with ``bc_type = "periodic"``).

Orientation. The rotation-vector offsets ``0, r₁, …, r_k, 0`` are interpolated by the
same periodic cubic spline in ``τ``, and ``R(τ) = exp([r(τ)]×) R₀``: smooth (C² in
``τ``, ``exp`` being smooth), closed, through every waypoint orientation, with the
exact angular velocity ``ω = J_l(r) r'(τ) τ̇`` (:mod:`repik.simulation.cycle_path`).
It suits loops whose orientation stays within ``π`` of the start's (each ``r_i`` is
the unique rotation vector of ``R_i R₀ᵀ`` below ``π``).

Every waypoint is a breakpoint of the path (its third derivative jumps there), where
the simulators restart their integrator. The loop is traversed in ``period`` s, or at
the mean ``speed`` (m/s) over its arclength (``period = L/speed``). Refused with a
:class:`~repik.errors.PathError` naming the waypoint: fewer than two waypoints, a
waypoint at the previous one's position (or the last at the start), a rotation of
``π`` or more, a quaternion that is not unit to 1e-9, and waypoints of the wrong
length.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from repik._validation import FloatArray, as_float_array
from repik.errors import PathError
from repik.manipulators.base import Manipulator
from repik.manipulators.tasks import rotation_vector
from repik.simulation.cycle_path import CyclePath, TaskLayout, start_pose

__all__ = ["UNIT_TOL", "WaypointPath", "quaternion_matrix", "waypoint_turns"]

UNIT_TOL = 1e-9  # | ‖q‖ − 1 | of a waypoint quaternion
COINCIDE = 1e-9  # m: consecutive waypoints closer than this coincide


def quaternion_matrix(q: FloatArray) -> FloatArray:
    """The rotation matrix of unit quaternions ``(w, x, y, z)``: ``(..., 4) → (..., 3, 3)``."""
    w, x, y, z = (q[..., i] for i in range(4))
    rows = [
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def waypoint_turns(
    layout: TaskLayout, rotations: ArrayLike | None, quaternions: ArrayLike | None, k: int
) -> FloatArray:
    """The rotation-vector (or heading) offsets of ``k`` waypoints, ``(k, 3 | 1)``, from
    ``rotations`` or ``quaternions`` (zeros without either), checked as the module says."""
    size = layout.turn_size
    if rotations is not None and quaternions is not None:
        raise PathError("rotations: give one of rotations and quaternions, not both")
    if (rotations is not None or quaternions is not None) and not layout.turns:
        key = "rotations" if rotations is not None else "quaternions"
        raise PathError(f"{key}: the task has no orientation rows to turn")
    if quaternions is not None:
        if layout.planar:
            raise PathError("quaternions: a planar pose turns by heading rotations")
        Q = as_float_array(quaternions, "quaternions")
        if Q.shape != (k, 4) or not np.all(np.isfinite(Q)):
            raise PathError(f"quaternions: must be {k} finite (w, x, y, z), got {Q.shape}")
        for i, norm in enumerate(np.linalg.norm(Q, axis=-1)):
            if abs(norm - 1.0) > UNIT_TOL:
                raise PathError(f"quaternions[{i + 1}]: not a unit quaternion (‖q‖ = {norm:.12g})")
        turns = rotation_vector(quaternion_matrix(Q))
    elif rotations is not None:
        R = as_float_array(rotations, "rotations")
        R = R.reshape(k, 1) if layout.planar and R.shape == (k,) else R
        if R.shape != (k, size) or not np.all(np.isfinite(R)):
            raise PathError(f"rotations: must be {k} finite rows of {size}, got {R.shape}")
        turns = R
    else:
        return np.zeros((k, size))
    if not layout.planar:
        for i, angle in enumerate(np.linalg.norm(turns, axis=-1)):
            if angle >= np.pi - 1e-9:
                raise PathError(
                    f"rotations[{i + 1}]: turns by {angle:.6g} rad from the start; the "
                    "interpolation needs less than π"
                )
    return np.asarray(turns, dtype=np.float64)


class WaypointPath(CyclePath):
    """The smooth closed loop through waypoint poses; see the module docstring.

    ``positions: (k, d)`` offsets; ``rotations: (k, 3)`` (spatial; ``(k, 1)`` or
    ``(k,)`` heading offsets for a planar pose) or ``quaternions: (k, 4)``, at most one
    of them; exactly one of ``period`` and ``speed``. ``knots: (k + 2,)``, from 0 to 1
    and strictly increasing, replaces the chord-length parameter (the waypoints' times
    over the period, for a sampled trajectory). ``start``, ``task_names`` and
    ``orientation`` as for :class:`~repik.simulation.cycle_path.CyclePath`;
    :meth:`for_arm` reads them from an arm at ``q0``.
    """

    def __init__(
        self,
        positions: ArrayLike,
        *,
        start: ArrayLike,
        task_names: Sequence[str],
        rotations: ArrayLike | None = None,
        quaternions: ArrayLike | None = None,
        orientation: ArrayLike | None = None,
        period: float | None = None,
        speed: float | None = None,
        knots: ArrayLike | None = None,
    ) -> None:
        super().__init__(start=start, task_names=task_names, orientation=orientation)
        d = self.dim
        P = as_float_array(positions, "positions")
        if P.ndim != 2 or P.shape[1] != d or len(P) < 2:
            raise PathError(
                f"positions: must be at least 2 waypoints of {d} coordinates (offsets from "
                f"the start, which is not repeated), got shape {P.shape}"
            )
        if not np.all(np.isfinite(P)):
            raise PathError("positions: must be finite")
        k = len(P)
        loop = np.concatenate([np.zeros((1, d)), P, np.zeros((1, d))])
        chords = np.linalg.norm(np.diff(loop, axis=0), axis=-1)
        for i, chord in enumerate(chords if knots is None else ()):
            if chord <= COINCIDE:
                which = f"positions[{i + 1}]" if i < k else f"positions[{k}]"
                other = "the start" if i in (0, k) else f"positions[{i}]"
                raise PathError(f"{which}: coincides with {other}; the chord has zero length")
        self.waypoints = P
        if knots is None:
            nodes = np.concatenate([[0.0], np.cumsum(chords)]) / chords.sum()
            nodes[-1] = 1.0
        else:
            nodes = as_float_array(knots, "knots")
            if (
                nodes.shape != (k + 2,)
                or nodes[0] != 0.0
                or nodes[-1] != 1.0
                or np.any(np.diff(nodes) <= 0.0)
            ):
                raise PathError(f"knots: must rise strictly from 0 to 1 in {k + 2} values")
        self.knots = nodes
        turns = waypoint_turns(self.layout, rotations, quaternions, k)
        self.position_spline = CubicSpline(nodes, loop, bc_type="periodic")
        self._position_rate = self.position_spline.derivative()
        loop_r = np.concatenate(
            [np.zeros((1, self.turn_size)), turns, np.zeros((1, self.turn_size))]
        )
        self.turn_waypoints = turns
        self.turn_spline = CubicSpline(nodes, loop_r, bc_type="periodic")
        self._turn_rate_spline = self.turn_spline.derivative()
        self._close(period, speed, nodes, split=True)

    @classmethod
    def for_arm(
        cls,
        arm: Manipulator,
        q0: ArrayLike,
        positions: ArrayLike,
        *,
        rotations: ArrayLike | None = None,
        quaternions: ArrayLike | None = None,
        period: float | None = None,
        speed: float | None = None,
    ) -> WaypointPath:
        """The loop of ``arm`` from ``q0: (n,)``: the start pose read by
        :func:`~repik.simulation.cycle_path.start_pose`."""
        p0, names, orientation = start_pose(arm, q0)
        return cls(
            positions,
            start=p0,
            task_names=names,
            rotations=rotations,
            quaternions=quaternions,
            orientation=orientation,
            period=period,
            speed=speed,
        )

    def _offset(self, tau: FloatArray) -> FloatArray:
        return np.asarray(self.position_spline(np.mod(tau, 1.0)))

    def _offset_rate(self, tau: FloatArray) -> FloatArray:
        return np.asarray(self._position_rate(np.mod(tau, 1.0)))

    def _turn(self, tau: FloatArray) -> FloatArray:
        return np.asarray(self.turn_spline(np.mod(tau, 1.0)))

    def _turn_rate(self, tau: FloatArray) -> FloatArray:
        return np.asarray(self._turn_rate_spline(np.mod(tau, 1.0)))

    def __repr__(self) -> str:
        return f"WaypointPath({len(self.waypoints)} waypoints, period={self.period:.6g})"
