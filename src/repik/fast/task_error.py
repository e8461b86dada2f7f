"""The largest task error of each start over its samples, compiled: :func:`max_task_errors`.

For a :class:`~repik.manipulators.spatial.SerialChain` the tip pose of every sample is
the chain's product ``T = base · Π_i (origin_i · M_i(q_i)) · tip`` (``M_i`` the joint's
rotation ``cos q I + sin q [a]× + (1 − cos q) a aᵀ`` about its unit axis ``a``, or its
translation ``q a``), and the error is the task's
(:meth:`~repik.manipulators.tasks.TaskSelection.error`): ``√(e_p² + e_R²)``, ``e_p`` the
selected position components' distance to ``x_d``, ``e_R`` (full orientation only) the
angle ``atan2(½‖vee(M − Mᵀ)‖, ½(tr M − 1))`` of ``M = R_dᵀ R``, ``R_d = exp([w_d]×)``.

The same formulas as the NumPy path, in another order of operations: the two agree to
round-off (``tests/fast/test_task_error.py``), not to the bit. Each start is computed on
its own, in a fixed order, so its result does not depend on the batch around it.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik.manipulators.base import Manipulator
from repik.manipulators.spatial import SerialChain

Ints = NDArray[np.int64]


def max_task_errors(
    arm: Manipulator, q: FloatArray, x_desired: FloatArray, samples: Ints, starts: Ints
) -> FloatArray | None:
    """``max_s error(q[starts[b], samples[s]], x_desired[b, s])`` for every ``b``:
    ``q (B, N, n)``, ``x_desired (len(starts), S, m)``, ``samples (S,)`` indices into
    ``N``, ``starts`` indices into ``B`` → ``(len(starts),)`` (NaN where a sample's error
    is NaN); ``None`` for an arm that is not a
    :class:`~repik.manipulators.spatial.SerialChain` (its own NumPy error then)."""
    if not isinstance(arm, SerialChain):
        return None
    rows = np.asarray(samples, dtype=np.int64)
    chosen = np.asarray(starts, dtype=np.int64)
    if arm.coupling is not None:  # every joint's coordinate, from the actuated ones
        q = arm.coupling.expand(q[chosen][:, rows])
        rows, chosen = np.arange(len(rows)), np.arange(len(chosen))
    task = arm.task
    d = task.position_dim
    out = np.empty(len(chosen))
    _max_errors(
        np.ascontiguousarray(q, dtype=np.float64),
        np.ascontiguousarray(x_desired, dtype=np.float64),
        rows.astype(np.int64),
        chosen.astype(np.int64),
        arm.base,
        np.stack([joint.origin for joint in arm.joints]),
        np.stack([joint.axis for joint in arm.joints]),
        np.array([joint.kind == "R" for joint in arm.joints], dtype=np.int64),
        arm.tip,
        np.array(task.rows[:d], dtype=np.int64),
        task.full_orientation,
        out,
    )
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _max_errors(
    Q: FloatArray,
    XD: FloatArray,
    rows: Ints,
    starts: Ints,
    base: FloatArray,
    origins: FloatArray,
    axes: FloatArray,
    revolute: Ints,
    tip: FloatArray,
    position: Ints,
    orientation: bool,
    out: FloatArray,
) -> None:
    """The kernel of :func:`max_task_errors` (``T`` a 3×4 affine transform)."""
    T, F = np.empty((3, 4)), np.empty((3, 4))
    Rd, P = np.empty((3, 3)), np.empty((3, 3))
    for b in range(starts.shape[0]):
        worst = -np.inf
        for s in range(rows.shape[0]):
            q = Q[starts[b], rows[s]]
            T[:, :] = base[:3, :]
            for i in range(q.shape[0]):
                _times(T, origins[i], F)
                if revolute[i] == 1:
                    _turn(F, axes[i], q[i], T)
                else:
                    for r in range(3):
                        T[r, :3] = F[r, :3]
                        T[r, 3] = F[r, 3] + q[i] * (
                            F[r, 0] * axes[i, 0] + F[r, 1] * axes[i, 1] + F[r, 2] * axes[i, 2]
                        )
            _times(T, tip, F)
            x = XD[b, s]
            squared = 0.0
            for k in range(position.shape[0]):
                e = F[position[k], 3] - x[k]
                squared += e * e
            if orientation:
                angle = _angle(x[position.shape[0] :], F, Rd, P)
                squared += angle * angle
            error = math.sqrt(squared)
            if worst == worst and not error <= worst:  # a NaN stays, as in np.max
                worst = error
        out[b] = worst


@numba.njit(cache=True)
def _times(T: FloatArray, A: FloatArray, out: FloatArray) -> None:
    """``out = T · A`` for a 3×4 ``T`` and a 4×4 affine ``A`` (last row 0 0 0 1)."""
    for r in range(3):
        for c in range(4):
            out[r, c] = T[r, 0] * A[0, c] + T[r, 1] * A[1, c] + T[r, 2] * A[2, c]
        out[r, 3] += T[r, 3]


@numba.njit(cache=True)
def _turn(F: FloatArray, a: FloatArray, q: float, out: FloatArray) -> None:
    """``out = F · M(q)`` for the rotation ``M`` by ``q`` about the unit axis ``a``."""
    c, s = math.cos(q), math.sin(q)
    v = 1.0 - c
    R00, R01, R02 = c + v * a[0] * a[0], v * a[0] * a[1] - s * a[2], v * a[0] * a[2] + s * a[1]
    R10, R11, R12 = v * a[1] * a[0] + s * a[2], c + v * a[1] * a[1], v * a[1] * a[2] - s * a[0]
    R20, R21, R22 = v * a[2] * a[0] - s * a[1], v * a[2] * a[1] + s * a[0], c + v * a[2] * a[2]
    for r in range(3):
        f0, f1, f2 = F[r, 0], F[r, 1], F[r, 2]
        out[r, 0] = f0 * R00 + f1 * R10 + f2 * R20
        out[r, 1] = f0 * R01 + f1 * R11 + f2 * R21
        out[r, 2] = f0 * R02 + f1 * R12 + f2 * R22
        out[r, 3] = F[r, 3]


@numba.njit(cache=True)
def _angle(w: FloatArray, T: FloatArray, Rd: FloatArray, P: FloatArray) -> float:
    """The angle between ``R_d = exp([w]×)`` (Rodrigues, into ``Rd``) and ``T``'s
    rotation ``R`` (``P = R_dᵀ R`` scratch)."""
    theta = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    first = 1.0 if theta == 0.0 else math.sin(theta) / theta  # sin θ/θ
    half = 0.5 * theta
    second = 0.5 if theta == 0.0 else 0.5 * (math.sin(half) / half) ** 2  # (1 − cos θ)/θ²
    x, y, z = w[0], w[1], w[2]
    Rd[0, 0] = 1.0 - second * (y * y + z * z)
    Rd[1, 1] = 1.0 - second * (x * x + z * z)
    Rd[2, 2] = 1.0 - second * (x * x + y * y)
    Rd[0, 1], Rd[1, 0] = second * x * y - first * z, second * x * y + first * z
    Rd[0, 2], Rd[2, 0] = second * x * z + first * y, second * x * z - first * y
    Rd[1, 2], Rd[2, 1] = second * y * z - first * x, second * y * z + first * x
    for r in range(3):
        for c in range(3):
            P[r, c] = Rd[0, r] * T[0, c] + Rd[1, r] * T[1, c] + Rd[2, r] * T[2, c]
    trace = P[0, 0] + P[1, 1] + P[2, 2]
    v0, v1, v2 = P[2, 1] - P[1, 2], P[0, 2] - P[2, 0], P[1, 0] - P[0, 1]
    sine = 0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    return math.atan2(sine, 0.5 * (trace - 1.0))
