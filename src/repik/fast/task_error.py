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
    """The kernel of :func:`max_task_errors`, one function (a small compile): ``T`` the
    running 3×4 transform, ``F = T · A`` for each fixed 4×4 affine ``A`` (origins, tip),
    then ``T = F · M(q)``; ``R_d`` by Rodrigues, ``P = R_dᵀ R``."""
    T, F, R = np.empty((3, 4)), np.empty((3, 4)), np.empty((3, 3))
    d = position.shape[0]
    joints = origins.shape[0]
    for b in range(starts.shape[0]):
        worst = -np.inf
        for s in range(rows.shape[0]):
            for r in range(3):
                for c in range(4):
                    T[r, c] = base[r, c]
            for i in range(joints + 1):
                A = tip if i == joints else origins[i]
                for r in range(3):
                    for c in range(4):
                        F[r, c] = T[r, 0] * A[0, c] + T[r, 1] * A[1, c] + T[r, 2] * A[2, c]
                    F[r, 3] += T[r, 3]
                if i == joints:
                    break
                a, qi = axes[i], Q[starts[b], rows[s], i]
                if revolute[i] == 1:  # M = cos q I + sin q [a]× + (1 − cos q) a aᵀ
                    co, si = math.cos(qi), math.sin(qi)
                    v = 1.0 - co
                    for r in range(3):
                        for c in range(3):
                            R[r, c] = v * a[r] * a[c] + (co if r == c else 0.0)
                    R[0, 1] -= si * a[2]
                    R[1, 0] += si * a[2]
                    R[0, 2] += si * a[1]
                    R[2, 0] -= si * a[1]
                    R[1, 2] -= si * a[0]
                    R[2, 1] += si * a[0]
                    for r in range(3):
                        for c in range(3):
                            T[r, c] = F[r, 0] * R[0, c] + F[r, 1] * R[1, c] + F[r, 2] * R[2, c]
                        T[r, 3] = F[r, 3]
                else:  # the translation q a
                    for r in range(3):
                        for c in range(3):
                            T[r, c] = F[r, c]
                        T[r, 3] = F[r, 3] + qi * (F[r, 0] * a[0] + F[r, 1] * a[1] + F[r, 2] * a[2])
            squared = 0.0
            for k in range(d):
                e = F[position[k], 3] - XD[b, s, k]
                squared += e * e
            if orientation:  # R_d = I + (sin θ/θ) K + ((1 − cos θ)/θ²) K², K = [w]×
                x, y, z = XD[b, s, d], XD[b, s, d + 1], XD[b, s, d + 2]
                theta = math.sqrt(x * x + y * y + z * z)
                half = 0.5 * theta
                one = 1.0 if theta == 0.0 else math.sin(theta) / theta
                two = 0.5 if theta == 0.0 else 0.5 * (math.sin(half) / half) ** 2
                for r in range(3):
                    for c in range(3):
                        R[r, c] = two * XD[b, s, d + r] * XD[b, s, d + c]
                R[0, 0] += 1.0 - two * theta * theta
                R[1, 1] += 1.0 - two * theta * theta
                R[2, 2] += 1.0 - two * theta * theta
                R[0, 1], R[1, 0] = R[0, 1] - one * z, R[1, 0] + one * z
                R[0, 2], R[2, 0] = R[0, 2] + one * y, R[2, 0] - one * y
                R[1, 2], R[2, 1] = R[1, 2] - one * x, R[2, 1] + one * x
                trace, v0, v1, v2 = 0.0, 0.0, 0.0, 0.0
                for c in range(3):  # P[c, c'] = Σ_r R_d[r, c] R[r, c']
                    trace += R[0, c] * F[0, c] + R[1, c] * F[1, c] + R[2, c] * F[2, c]
                P21 = R[0, 2] * F[0, 1] + R[1, 2] * F[1, 1] + R[2, 2] * F[2, 1]
                P12 = R[0, 1] * F[0, 2] + R[1, 1] * F[1, 2] + R[2, 1] * F[2, 2]
                P02 = R[0, 0] * F[0, 2] + R[1, 0] * F[1, 2] + R[2, 0] * F[2, 2]
                P20 = R[0, 2] * F[0, 0] + R[1, 2] * F[1, 0] + R[2, 2] * F[2, 0]
                P10 = R[0, 1] * F[0, 0] + R[1, 1] * F[1, 0] + R[2, 1] * F[2, 0]
                P01 = R[0, 0] * F[0, 1] + R[1, 0] * F[1, 1] + R[2, 0] * F[2, 1]
                v0, v1, v2 = P21 - P12, P02 - P20, P10 - P01
                sine = 0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                angle = math.atan2(sine, 0.5 * (trace - 1.0))
                squared += angle * angle
            error = math.sqrt(squared)
            if worst == worst and not error <= worst:  # a NaN stays, as in np.max
                worst = error
        out[b] = worst
