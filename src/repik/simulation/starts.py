"""Start configurations for drift maps: boxes of starts, projection onto a pose, moved paths.

- :func:`sample_box`: ``B`` starts uniform in the box ``q0 ± half_width``, clipped to
  the joint limits where the arm has them.
- :func:`project_starts`: Gauss–Newton steps ``q ← q + J⁺(q) e(q)`` onto the
  *self-motion manifold* of a reference configuration, the ``q`` with the same task
  value ``f(q) = f(q_ref)`` (for spatial chains the same tip pose: ``e`` is the
  position error and the rotation vector ``log(R_ref Rᵀ)`` in the selected rows, the
  world-aligned twist that the Jacobian's rows measure).
- :func:`translated`: a path moved by an offset, for starts that follow the path
  from their own tip (*relative* paths: the tangent, hence ``ẋ``, is unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from repik._validation import (
    FloatArray,
    as_batch,
    as_float_array,
    as_vector,
    count,
    freeze_arrays,
    positive,
)
from repik.errors import InputError
from repik.inverses.base import SINGULARITY_TOL, kinematic_margin
from repik.inverses.pseudoinverse import pinv_full_row_rank
from repik.limits import MAX_STARTS
from repik.manipulators.base import Manipulator
from repik.manipulators.spatial import SerialChain
from repik.manipulators.tasks import rotation_vector
from repik.simulation.paths import Circle, Path, Polygon

PROJECTION_TOL = 1e-12
MAX_ITERATIONS = 50
MAX_STEP = 0.5  # rad or m: longer Gauss–Newton steps are shortened to this norm


def sample_box(
    q0: ArrayLike,
    half_width: ArrayLike,
    count_: int,
    *,
    seed: int | None = 0,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
) -> FloatArray:
    """``count_`` starts uniform in ``q0 ± half_width`` (a number or ``(n,)``), clipped to
    ``[lower, upper]`` where given: ``(count_, n)``, reproducible for a given ``seed``."""
    center = as_vector(q0, "q0")
    n = center.shape[0]
    width = np.broadcast_to(as_float_array(half_width, "half_width"), (n,)).copy()
    if np.any(width <= 0):
        raise InputError(f"half_width must be positive, got {width.tolist()}")
    rng = np.random.default_rng(seed)
    q = center + rng.uniform(-1.0, 1.0, (count(count_, "count", maximum=MAX_STARTS), n)) * width
    low = -np.inf if lower is None else as_vector(lower, "lower", n)
    high = np.inf if upper is None else as_vector(upper, "upper", n)
    return np.asarray(np.clip(q, low, high))


@dataclass(frozen=True, eq=False)
class Projection:
    """Starts projected onto the self-motion manifold of a reference (read-only)."""

    q: FloatArray  # (B, n) the projected starts (the last iterate where not converged)
    converged: NDArray[np.bool_]  # (B,) ‖e‖ ≤ tol reached at a regular J
    residual: FloatArray  # (B,) ‖e‖ at q
    iterations: NDArray[np.intp]  # (B,)

    def __post_init__(self) -> None:
        freeze_arrays(self)


def project_starts(
    arm: Manipulator,
    q: ArrayLike,
    reference: ArrayLike,
    *,
    tol: float = PROJECTION_TOL,
    max_iterations: int = MAX_ITERATIONS,
) -> Projection:
    """Gauss–Newton from every ``q: (B, n)`` to ``f = f(reference)`` (see the module).

    A start converges when ``‖e‖ ≤ tol``; one that does not within ``max_iterations``,
    or meets a Jacobian with ``σ_min/σ_max`` below ``1e-9``, is left where it got to
    and reported as not converged.
    """
    current = np.array(as_batch(q, "q", (arm.n,)), dtype=np.float64).reshape(-1, arm.n)
    target = _Target(arm, as_vector(reference, "reference", arm.n))
    tol = positive(tol, "tol")
    B = len(current)
    residual = np.full(B, np.inf)
    iterations = np.zeros(B, dtype=np.intp)
    converged = np.zeros(B, dtype=bool)
    active = np.arange(B)
    last = count(max_iterations, "max_iterations")
    for iteration in range(last + 1):
        e = target.error(current[active])
        residual[active] = np.linalg.norm(e, axis=-1)
        done = residual[active] <= tol
        converged[active[done]] = True
        active, e = active[~done], e[~done]  # J only where a step may follow
        J = arm._jacobian(current[active])
        regular = kinematic_margin(J) >= SINGULARITY_TOL
        active, e, J = active[regular], e[regular], J[regular]
        if not active.size or iteration == last:
            break
        step = np.einsum("bnm,bm->bn", pinv_full_row_rank(J), e)
        size = np.linalg.norm(step, axis=-1, keepdims=True)
        current[active] += step * np.minimum(1.0, MAX_STEP / np.maximum(size, 1e-300))
        iterations[active] += 1
    return Projection(current, converged, residual, iterations)


class _Target:
    """The task error ``e(q)`` to the task value of a reference configuration."""

    def __init__(self, arm: Manipulator, reference: FloatArray) -> None:
        self.arm = arm
        if isinstance(arm, SerialChain):
            self.pose = arm.pose(reference)
        else:
            self.x = arm._fk(reference)

    def error(self, q: FloatArray) -> FloatArray:
        arm = self.arm
        if not isinstance(arm, SerialChain):
            return np.asarray(self.x - arm._fk(q))
        T = arm.pose(q)
        twist = np.concatenate(
            [
                self.pose[:3, 3] - T[..., :3, 3],
                rotation_vector(self.pose[:3, :3] @ np.swapaxes(T[..., :3, :3], -1, -2)),
            ],
            axis=-1,
        )
        return np.asarray(twist[..., list(arm.task.rows)])


def translated(path: Path, offset: ArrayLike) -> Path:
    """``path`` moved by ``offset: (d,)``, the same tangent at every arclength."""
    shift = as_vector(offset, "offset", path.dim)
    if isinstance(path, Polygon):
        return Polygon(path.vertices + shift, labels=path.labels)
    if isinstance(path, Circle):
        normal = None
        if path.dim == 3:
            u, v = path.u, path.v
            normal = np.cross(u, v) * (1.0 if path.direction == "ccw" else -1.0)
        return Circle(
            path.center + shift,
            path.start + shift,
            path.direction,
            normal=normal,
            label=path.corner_labels[0],
        )
    raise InputError(f"translated: only Polygon and Circle paths, got {type(path).__name__}")
