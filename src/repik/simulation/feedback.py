"""Task-space feedback: the closed-loop task velocity ``ẋ = ẋ_d + K e``.

``e`` is the task error in the rows of the task velocity (names as in
:attr:`repik.manipulators.base.Manipulator.task_names`):

- position rows: ``e_p = p_d − p`` (m);
- a planar heading ``phi``: ``φ_d − φ`` wrapped to ``(−π, π]`` (rad);
- all three angular rows ``wx, wy, wz``: ``log(R_d Rᵀ)``, the world-frame rotation
  vector that turns ``R`` onto ``R_d`` (rad), with ``R = exp([x_ω]×)`` from the
  rotation-vector coordinates of :mod:`repik.manipulators.tasks`;
- a partial angular selection: zero (no function of the task coordinates measures the
  orientation then; see :mod:`repik.manipulators.tasks`).

With ``K > 0`` (1/s) the error decays like ``e^{−Kt}`` where the inverse follows ``ẋ``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from repik._validation import FloatArray
from repik.manipulators.tasks import COMPONENTS, rotation_matrix, rotation_vector

__all__ = ["closed_loop_velocity", "task_error_vector"]


def task_error_vector(names: Sequence[str], x: FloatArray, x_desired: FloatArray) -> FloatArray:
    """``e`` of task coordinates ``x`` from ``x_desired`` (module docstring): ``(..., m)``."""
    e = np.asarray(x_desired - x, dtype=np.float64).copy()
    angular = [i for i, name in enumerate(names) if name in COMPONENTS[3:]]
    for i, name in enumerate(names):
        if name == "phi":
            e[..., i] = np.angle(np.exp(1j * e[..., i]))
    if len(angular) == 3:
        R = rotation_matrix(x[..., angular])
        R_d = rotation_matrix(x_desired[..., angular])
        e[..., angular] = rotation_vector(R_d @ np.swapaxes(R, -1, -2))
    elif angular:
        e[..., angular] = 0.0
    return e


def closed_loop_velocity(
    names: Sequence[str],
    xdot_desired: FloatArray,
    x: FloatArray,
    x_desired: FloatArray,
    gain: float,
) -> FloatArray:
    """``ẋ_d + K e(x, x_d)``: ``(..., m)``; ``ẋ_d`` itself where ``gain`` is zero."""
    if gain == 0.0:
        return xdot_desired
    return np.asarray(xdot_desired + gain * task_error_vector(names, x, x_desired))
