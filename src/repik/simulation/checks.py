"""The checks the simulators share: the inverse and the path, the start, and the stops.

- :class:`Setup`: the checked arguments of one single-start run.
- :func:`check_pair`: the inverse and the path fit each other (their arm and dimension).
- :func:`check_start`: ``q0`` puts the end effector on the path's start and is regular.
- :func:`margins`: the kinematic and algorithmic margins at one configuration.
- :func:`stop_error`: the :class:`~repik.errors.SingularityError` for a run that stops.

:func:`~repik.simulation.simulate.simulate`, :func:`~repik.simulation.fixed.simulate_fixed`
and :func:`~repik.simulation.batch.integrate_batch` use them, so all three refuse the
same arguments with the same messages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray
from repik.errors import (
    AlgorithmicSingularityError,
    InputError,
    KinematicSingularityError,
    PathError,
    RepikError,
    SingularityError,
)
from repik.inverses.base import GeneralizedInverse
from repik.manipulators.base import Manipulator
from repik.simulation.paths import Path

HEALTHY_MARGIN = 1e-6  # a NaN stage after a state this far from any singularity: G undefined


@dataclass(frozen=True)
class Setup:
    """The checked arguments of one single-start run (``rtol``, ``atol`` NaN at fixed steps)."""

    inverse: GeneralizedInverse
    path: Path
    speed: float
    method: str
    rtol: float
    atol: float
    samples: int  # samples per piece, both ends included
    hold: FloatArray  # the held task coordinates, (m − d,)
    feedback: float = 0.0  # K (1/s) of ẋ = ẋ_d + K e (repik.simulation.feedback)


def check_pair(inverse: GeneralizedInverse, path: Path) -> Manipulator:
    """The arm of ``inverse``, once ``inverse`` and ``path`` are of the right types and the
    path's dimension is the arm's number of task-position coordinates; an
    :class:`~repik.errors.InputError` or :class:`~repik.errors.PathError` otherwise."""
    if not isinstance(inverse, GeneralizedInverse):
        raise InputError(f"inverse must be a GeneralizedInverse, got {type(inverse).__name__}")
    if not isinstance(path, Path):
        raise InputError(f"path must be a Path, got {type(path).__name__}")
    arm = inverse.manipulator
    if path.dim != arm.position_dim:
        raise PathError(
            f"path is {path.dim}-D but {arm.name}'s task has {arm.position_dim} "
            "position coordinates"
        )
    if path.task_names is not None and path.task_names != arm.task_names:
        raise PathError(
            f"path is built for the task rows {list(path.task_names)} but {arm.name}'s task "
            f"has {list(arm.task_names)}"
        )
    return arm


def check_start(setup: Setup, q0: FloatArray, start_tol: float) -> None:
    """Refuse a checked ``q0: (n,)`` whose position is more than ``start_tol`` (m) from the
    path's start (a :class:`~repik.errors.PathError`) or whose margin is below
    ``singularity_tol`` (the :func:`stop_error` at ``s = 0``)."""
    arm = setup.inverse.manipulator
    p = arm._fk(q0)[: arm.position_dim]
    gap = float(np.linalg.norm(p - setup.path.start))
    if gap > start_tol:
        raise PathError(
            f"q0 puts the end effector at {np.array2string(p, precision=9)} but the path starts "
            f"at {np.array2string(setup.path.start, precision=9)} (distance {gap:.3g} m > "
            f"start_tol = {start_tol:g})"
        )
    if setup.path.task_names is not None:
        x_d = setup.path.task_value(0.0, setup.hold)
        off = float(arm._task_error(q0, x_d))
        if off > start_tol:
            raise PathError(
                f"q0 puts the end effector {off:.3g} off the path's start pose (> start_tol = "
                f"{start_tol:g})"
            )
    if float(setup.inverse.margin(q0)) < setup.inverse.singularity_tol:
        raise stop_error(setup, q0, 0.0, "at the start configuration")


def margins(inverse: GeneralizedInverse, q: FloatArray) -> tuple[float, ...]:
    """The kinematic margin at a checked ``q: (n,)`` and, where the inverse has one, the
    algorithmic margin."""
    kin = float(inverse.rank_margin(q))
    alg = inverse.algorithmic_margin(q)
    return (kin,) if alg is None else (kin, float(alg))


def stop_error(
    setup: Setup, q: FloatArray, s: float, reason: str, nan_after: bool = False
) -> SingularityError:
    """The error for a stop at ``q`` and cumulative arclength ``s``, by the smaller margin
    (kinematic or algorithmic, ``reason`` in parentheses); a plain
    :class:`~repik.errors.SingularityError` naming the inverse where ``G(q)`` itself is
    NaN or infinite, or where ``G`` turned NaN just after (``nan_after``) while ``q`` is
    far from any singularity."""
    q = np.array(q, dtype=np.float64)
    with np.errstate(all="ignore"):
        try:
            undefined = not np.all(np.isfinite(setup.inverse._evaluate(q[None])))
        except (np.linalg.LinAlgError, RepikError):
            undefined = False
    values = margins(setup.inverse, q)
    if undefined or (nan_after and min(values) > HEALTHY_MARGIN):
        return _not_finite(setup, q, s)
    cycle, s_in = divmod(s, setup.path.length)
    where = (
        f"at s = {s:.9g} m (cycle {int(cycle) + 1}, s = {s_in:.9g} m into it), "
        f"q = {np.array2string(q, precision=9, separator=', ')}"
    )
    if len(values) == 2 and values[1] < values[0]:
        return AlgorithmicSingularityError(
            f"algorithmic singularity {where}: |n_J·v|/‖v‖ = {values[1]:.2e}, the augmented "
            f"Jacobian is singular ({reason})",
            q=q,
            s=s,
        )
    return KinematicSingularityError(
        f"kinematic singularity {where}: σ_min/σ_max = {values[0]:.2e}, J loses rank ({reason})",
        q=q,
        s=s,
    )


def _not_finite(setup: Setup, q: FloatArray, s: float) -> SingularityError:
    """The error for ``G(q) ẋ`` turning NaN or infinite after the last good ``q`` at ``s``:
    it names the inverse as its user wrote it (``h = …``), cut short."""
    inverse = repr(setup.inverse)
    inverse = inverse if len(inverse) <= 120 else inverse[:117] + "…"
    where = np.array2string(np.asarray(q), precision=9, separator=", ")
    return SingularityError(
        f"G(q)ẋ is not finite at or just after s = {s:.9g} m, q = {where}: the inverse {inverse} "
        "is undefined there (e.g. sqrt or log of a negative number)",
        q=np.array(q, dtype=np.float64),
        s=s,
    )
