"""The samples of a single-start simulation: :class:`SimulationResult` and its assembly.

:func:`~repik.simulation.simulate.simulate` (adaptive steps) and
:func:`~repik.simulation.fixed.simulate_fixed` (fixed steps) both collect one
:class:`Piece` of samples per piece of the path and cycle, and :func:`assemble` turns
them into the same :class:`SimulationResult`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray, freeze_arrays
from repik.inverses.base import GeneralizedInverse
from repik.simulation.checks import Setup
from repik.simulation.feedback import closed_loop_velocity
from repik.simulation.paths import Path
from repik.simulation.watch import LimitReport


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Samples of a cyclic simulation, batch-first float64 (``K`` samples, read-only).

    Each piece of each cycle contributes ``samples_per_segment`` samples including
    both of its ends, so ``s`` is non-decreasing and repeats at every breakpoint
    (where ``joint_speed`` may jump). A run that stopped at a joint limit ends there:
    ``cycles`` counts its completed cycles and the samples of the cycle it stopped in
    follow theirs.
    """

    inverse: GeneralizedInverse
    path: Path
    q0: FloatArray  # (n,)
    speed: float
    cycles: int
    method: str
    rtol: float
    atol: float
    s: FloatArray  # (K,) cumulative arclength, m
    t: FloatArray  # (K,) time, s
    cycle_index: NDArray[np.intp]  # (K,)
    piece_index: NDArray[np.intp]  # (K,) index of the path piece
    q: FloatArray  # (K, n)
    joint_velocity: FloatArray  # (K, n) q̇ = G(q) ẋ + b(q)
    x: FloatArray  # (K, m) f(q)
    x_desired: FloatArray  # (K, m)
    h: FloatArray | None  # (K, r) stable-surface functions, where known and finite at q0
    corners: FloatArray  # (breakpoints, n) q at the breakpoints of the first cycle
    end_of_cycle: FloatArray  # (cycles, n), the completed cycles
    nfev: int
    feedback: float = 0.0  # the task-space gain K (1/s) of ẋ = ẋ_d + K e
    limits: LimitReport | None = None  # the joint limits seen, where the simulator watched them

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def tracking_error(self) -> FloatArray:
        """The manipulator's ``task_error(q, x_desired)`` (``‖f(q) − x_desired‖`` unless the
        model measures orientations by angle, as spatial chains do): ``(K,)``."""
        return self.inverse.manipulator.task_error(self.q, self.x_desired)

    @property
    def task_velocity(self) -> FloatArray:
        """The task velocity the control was given at each sample: ``(K, m)``, the path's
        ``ẋ_d(s)`` at ``speed``, plus ``K e(f(q), x_desired)`` with task feedback
        (:func:`~repik.simulation.feedback.closed_loop_velocity`), as in the run."""
        arm = self.inverse.manipulator
        xdot = self.path.task_velocity(self.s_in_cycle, self.speed, arm.m, self.piece_index)
        return closed_loop_velocity(arm.task_names, xdot, self.x, self.x_desired, self.feedback)

    @property
    def joint_speed(self) -> FloatArray:
        """``‖q̇‖``: ``(K,)``."""
        return np.asarray(np.linalg.norm(self.joint_velocity, axis=-1))

    @property
    def drift(self) -> FloatArray:
        """``‖q_end(k) − q0‖`` after each cycle ``k``: ``(cycles,)``."""
        return np.asarray(np.linalg.norm(self.end_of_cycle - self.q0, axis=-1))

    @property
    def s_in_cycle(self) -> FloatArray:
        """Arclength within the sample's cycle, ``[0, L]``: ``(K,)``."""
        return self.s - self.cycle_index * self.path.length

    @property
    def first_cycle(self) -> NDArray[np.bool_]:
        """Mask of the samples of the first cycle: ``(K,)``."""
        return np.asarray(self.cycle_index == 0)

    @property
    def max_tracking_error(self) -> float:
        """Largest tracking error over all samples (m, or mixed units for poses)."""
        return float(self.tracking_error.max())

    @property
    def max_joint_speed(self) -> float:
        """Largest ``‖q̇‖`` over the first cycle."""
        return float(self.joint_speed[self.first_cycle].max())

    @property
    def h_variation(self) -> FloatArray | None:
        """``max_K |h(q) − h(q0)|`` per function: ``(r,)``, or ``None`` without ``h``."""
        return None if self.h is None else np.asarray(np.abs(self.h - self.h[0]).max(axis=0))


class Piece(NamedTuple):
    """The samples of one piece of one cycle."""

    cycle: int
    piece: int
    s_local: FloatArray  # (N,) arclength within the cycle
    q: FloatArray  # (N, n)


def assemble(
    setup: Setup, q0: FloatArray, cycles: int, pieces: list[Piece], nfev: int
) -> SimulationResult:
    """The :class:`SimulationResult` of a run from ``q0: (n,)`` whose samples are
    ``pieces``, cycle after cycle and piece after piece (``cycles · path.n_pieces`` of
    them, and those of a cycle cut short at a joint limit), ``nfev`` evaluations of
    ``G`` in all; ``q̇``, ``f(q)``, the desired task values and ``h(q)`` are evaluated
    at every sample."""
    inverse, path, m = setup.inverse, setup.path, setup.inverse.m
    q = np.concatenate([p.q for p in pieces])
    s_local = np.concatenate([p.s_local for p in pieces])
    cycle = np.concatenate([np.full(len(p.q), p.cycle, dtype=np.intp) for p in pieces])
    piece = np.concatenate([np.full(len(p.q), p.piece, dtype=np.intp) for p in pieces])
    s = cycle * path.length + s_local
    x = inverse.manipulator._fk(q)
    x_desired = path._task_value(piece, s_local, setup.hold)
    xdot = closed_loop_velocity(
        inverse.manipulator.task_names,
        path._task_velocity(piece, s_local, setup.speed, m),
        x,
        x_desired,
        setup.feedback,
    )
    k = path.n_pieces
    return SimulationResult(
        inverse=inverse,
        path=path,
        q0=q0.copy(),
        speed=setup.speed,
        cycles=cycles,
        method=setup.method,
        rtol=setup.rtol,
        atol=setup.atol,
        s=s,
        t=s / setup.speed,
        cycle_index=cycle,
        piece_index=piece,
        q=q,
        joint_velocity=inverse._velocity(q, xdot),
        x=x,
        x_desired=x_desired,
        h=_stable_surface_values(inverse, q),
        corners=np.stack([q0] + [p.q[-1] for p in pieces[:k]]),
        end_of_cycle=np.array([p.q[-1] for p in pieces[k - 1 :: k][:cycles]]).reshape(-1, len(q0)),
        nfev=nfev,
        feedback=setup.feedback,
    )


def _stable_surface_values(inverse: GeneralizedInverse, q: FloatArray) -> FloatArray | None:
    """``h(q)`` along the trajectory, or ``None`` where no ``h`` is known or ``h`` is
    undefined at the start (the start on a singular leaf, e.g. method 1's ``k* = ±∞``
    design started at ``θ₃ = 0``, where ``h`` has a logarithmic pole)."""
    functions = inverse.stable_surface_functions()
    if functions is None:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.stack([f.value(q) for f in functions], axis=-1)
    return values if np.all(np.isfinite(values[0])) else None
