"""A closed loop of straight segments through waypoint poses: :class:`SegmentLoop`.

The ``corners = true`` form of a waypoint loop (:mod:`repik.simulation.waypoint_path`
gives the waypoints and their orientations). The positions run the polygon
``p₀ → P₁ → … → P_k → p₀`` by arclength at constant speed (a
:class:`~repik.simulation.paths.Polygon`: every waypoint is a corner, where the
simulators restart their integrator). Along segment ``j`` from pose ``(P_j, R_j)`` to
``(P_{j+1}, R_{j+1})``, ``λ = (s − b_j)/ℓ_j ∈ [0, 1]``, the orientation is the slerp

``R(λ) = exp(λ [w_j]×) R_j``, ``w_j = log(R_{j+1} R_jᵀ)`` (world frame),

turning at the constant ``ω = w_j · speed/ℓ_j``; a planar heading moves linearly from
``φ_j`` to ``φ_{j+1}``. ``R_j = exp([r_j]×) R₀`` with the waypoints' rotation vectors
``r_j`` (``r₀ = 0``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_float_array, positive
from repik.errors import PathError
from repik.manipulators.base import Manipulator
from repik.manipulators.tasks import rotation_matrix, rotation_vector
from repik.simulation.cycle_path import TaskLayout, start_pose
from repik.simulation.paths import IntArray, Polygon
from repik.simulation.waypoint_path import waypoint_turns

__all__ = ["SegmentLoop"]


class SegmentLoop(Polygon):
    """Straight segments through waypoint poses; see the module docstring.

    ``positions: (k, d)`` offsets from ``start``; ``rotations`` or ``quaternions`` as
    for :class:`~repik.simulation.waypoint_path.WaypointPath`. Traversed at the
    ``speed`` the simulator is given; ``period`` (s), if given, sets :attr:`speed`
    to ``L/period``.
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
    ) -> None:
        layout = TaskLayout.build(start, task_names, orientation)
        P = as_float_array(positions, "positions")
        d = layout.p0.shape[0]
        if P.ndim != 2 or P.shape[1] != d or len(P) < 2:
            raise PathError(
                f"positions: must be at least 2 waypoints of {d} coordinates (offsets from "
                f"the start, which is not repeated), got shape {P.shape}"
            )
        try:
            super().__init__(np.concatenate([layout.p0[None], layout.p0 + P]))
        except PathError as exc:
            raise PathError(f"positions: {exc}") from None
        self.layout = layout
        k = len(P)
        turns = np.concatenate(
            [np.zeros((1, layout.turn_size)), waypoint_turns(layout, rotations, quaternions, k)]
        )
        self.turn_waypoints = turns[1:]
        closed = np.concatenate([turns, turns[:1]])
        lengths = np.diff(self.breakpoints)
        if layout.planar:
            self._headings = layout.phi0 + closed[:, 0]
            self._steps = np.diff(self._headings) / lengths
            self._orientations = np.zeros((k + 1, 3, 3))
        else:
            R = rotation_matrix(closed) @ layout.R0
            self._orientations = R[:-1]
            relative = R[1:] @ np.swapaxes(R[:-1], -1, -2)
            self._steps = rotation_vector(relative) / lengths[:, None]  # w_j/ℓ_j
            self._headings = np.zeros(k + 1)
        if period is not None and speed is None:
            self.speed = self.length / positive(period, "period")
        elif speed is not None and period is None:
            self.speed = positive(speed, "speed")
        else:
            raise PathError("give one of period and speed")
        self.period = self.length / self.speed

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
    ) -> SegmentLoop:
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

    @property
    def task_names(self) -> tuple[str, ...]:
        return self.layout.names

    def _task_value(self, piece: IntArray, s: FloatArray, hold: FloatArray) -> FloatArray:
        piece, s = np.broadcast_arrays(piece, s)
        local = s - self.breakpoints[piece]
        parts = [self._position(piece, s)]
        if self.layout.planar:
            heading = self._headings[piece] + local * self._steps[piece]
            parts.append(heading[..., None])
        elif self.layout.angular_rows:
            turn = local[..., None] * self._steps[piece]
            R = rotation_matrix(turn) @ self._orientations[piece]
            parts.append(self.layout.coordinates(R))
        return np.concatenate(parts, axis=-1)

    def _task_velocity(self, piece: IntArray, s: FloatArray, speed: float, m: int) -> FloatArray:
        piece, s = np.broadcast_arrays(piece, s)
        parts = [speed * self._tangent(piece, s)]
        if self.layout.planar:
            parts.append(speed * self._steps[piece][..., None])
        elif self.layout.angular_rows:
            parts.append(speed * self._steps[piece][..., list(self.layout.angular_rows)])
        out = np.concatenate(parts, axis=-1)
        if out.shape[-1] != m:
            raise PathError(f"the path commands {out.shape[-1]} task rows, the task has {m}")
        return out

    def __repr__(self) -> str:
        return f"SegmentLoop({len(self.turn_waypoints)} waypoints, period={self.period:.6g})"
