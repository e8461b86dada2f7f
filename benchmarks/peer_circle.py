"""The Panda circle as a peer controller sees it, and the measures of issue 14 per cycle.

A peer (pink, mink) runs its own differential IK at a fixed control period ``dt``: at
step ``k`` it is given the target pose at ``t_{k+1} = (k + 1) dt`` and returns a joint
velocity ``v_k`` held over ``[t_k, t_{k+1}]``, so ``q_{k+1} = q_k + v_k dt``. The
target is the horizontal circle of ``examples/panda_circle.toml`` (radius 0.1 m about
``CENTER``, counterclockwise seen from above, from the start's flange position) with the
start's flange orientation held, at one cycle per ``period`` seconds.

:class:`CycleMeter` turns the steps into the measures of ``docs/peers.md``, with
``J`` the ``LOCAL_WORLD_ALIGNED`` Jacobian of ``panda_link8`` from Pinocchio (the model
of :func:`benchmarks.drift_map.pinocchio_panda`, which the tests check against repik's
built-in Panda flange):

- effort ``∮‖q̇‖² dt = Σ ‖v_k‖² dt`` (exact for a piecewise-constant ``q̇``);
- excess ``∮‖q̇ − J⁺(q)ẋ‖² dt``, by the midpoint rule on each step:
  ``‖v_k − J⁺(q_k + v_k dt/2) ẋ(t_k + dt/2)‖² dt``;
- drift ``‖q_K − q_0‖`` and cycle change ``‖q_K − q_{K−1}‖`` at the cycle ends;
- the largest flange position error ``‖p(q_{k+1}) − p_d(t_{k+1})‖`` (m) and
  orientation error ``‖log(R_dᵀ R)‖`` (rad), and the largest ``|v_k,i|`` (rad/s).
"""

from __future__ import annotations

import argparse
import importlib.metadata
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from benchmarks._common import CENTER, RADIUS, START, machine

# One cycle a second, as in docs/peers.md: this is the timing that reproduces its
# pseudoinverse effort (5.143 over cycle 1; at the example file's 0.1 m/s it is 0.819).
PERIOD = 1.0  # s
# A 1 kHz control loop: the rate of Franka's own torque and velocity interfaces.
DT = 1e-3  # s


@dataclass(frozen=True)
class Circle:
    """The target ``p_d(t) = CENTER + RADIUS (cos ωt, sin ωt, 0)``, ``ω = 2π / period``."""

    period: float = PERIOD
    center: np.ndarray = field(default_factory=lambda: CENTER.copy())
    radius: float = RADIUS

    @property
    def omega(self) -> float:
        return 2 * np.pi / self.period

    def position(self, t: float) -> np.ndarray:
        """``p_d(t)``, m, shape ``(3,)``."""
        a = self.omega * t
        return self.center + self.radius * np.array([np.cos(a), np.sin(a), 0.0])

    def twist(self, t: float) -> np.ndarray:
        """``ẋ(t) = (ṗ_d, ω_d = 0)``, shape ``(6,)``: linear then angular, world axes."""
        a, s = self.omega * t, self.radius * self.omega
        return np.array([-s * np.sin(a), s * np.cos(a), 0.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class PeerRun:
    """One peer on the circle for ``cycles`` cycles; every array has one value per cycle."""

    peer: str  # "pink" or "mink", with its solver
    posture_cost: float
    dt: float  # s, the control period
    period: float  # s, one cycle
    drift: np.ndarray  # (cycles,) rad, ‖q_k − q_0‖
    cycle_change: np.ndarray  # (cycles,) rad, ‖q_k − q_{k−1}‖
    effort: np.ndarray  # (cycles,) rad²/s, ∮‖q̇‖² dt
    excess_effort: np.ndarray  # (cycles,) rad²/s, ∮‖q̇ − J⁺ẋ‖² dt
    max_tracking_error: np.ndarray  # (cycles,) m
    max_orientation_error: np.ndarray  # (cycles,) rad
    max_joint_speed: np.ndarray  # (cycles,) rad/s, max_k max_i |v_k,i|
    step_time: float  # s, mean wall time of one control step (solve and integrate)
    step_time_median: float  # s, its median, less sensitive to a shared machine
    q: np.ndarray  # (cycles + 1, 7) rad, the configurations at the cycle ends


class CycleMeter:
    """Accumulates the measures of one run step by step, with its own Pinocchio data."""

    def __init__(self, circle: Circle, dt: float, q0: np.ndarray = START) -> None:
        import pinocchio as pin

        from benchmarks.drift_map import pinocchio_panda

        self._pin = pin
        self.model: Any
        self.data: Any
        self.model, self.data, self.frame = pinocchio_panda()
        self.circle, self.dt = circle, dt
        self.steps_per_cycle = round(circle.period / dt)
        if not np.isclose(self.steps_per_cycle * dt, circle.period, rtol=0, atol=1e-12):
            raise ValueError(f"dt = {dt} s does not divide the period {circle.period} s")
        self.rotation = self.pose(q0)[1]  # the orientation held
        self.ends = [np.array(q0, dtype=float)]
        self.cycles: list[np.ndarray] = []
        self._sums = np.zeros(5)  # effort, excess, position, orientation, speed

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flange position ``(3,)`` and rotation ``(3, 3)`` at ``q``."""
        self._pin.framesForwardKinematics(self.model, self.data, q)
        placement = self.data.oMf[self.frame]
        return placement.translation.copy(), placement.rotation.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        pin = self._pin
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        J: np.ndarray = pin.getFrameJacobian(
            self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED
        )
        return J

    def step(self, k: int, q: np.ndarray, v: np.ndarray, q_next: np.ndarray) -> None:
        """Record step ``k``: ``v`` held from ``q`` at ``t_k`` to ``q_next`` at ``t_{k+1}``."""
        dt, t = self.dt, k * self.dt
        J = self.jacobian(q + 0.5 * dt * v)
        xdot = self.circle.twist(t + 0.5 * dt)
        w = J.T @ np.linalg.solve(J @ J.T, xdot)
        p, R = self.pose(q_next)
        angle = np.linalg.norm(self._pin.log3(self.rotation.T @ R))
        s = self._sums
        s[0] += v @ v * dt
        s[1] += (v - w) @ (v - w) * dt
        s[2] = max(s[2], float(np.linalg.norm(p - self.circle.position(t + dt))))
        s[3] = max(s[3], float(angle))
        s[4] = max(s[4], float(np.abs(v).max()))
        if (k + 1) % self.steps_per_cycle == 0:
            self.ends.append(np.array(q_next, dtype=float))
            self.cycles.append(s.copy())
            s[:] = 0.0

    def result(self, peer: str, posture_cost: float, step_times: np.ndarray) -> PeerRun:
        """The run, from the wall times ``(steps,)`` of its control steps, s."""
        ends, per = np.array(self.ends), np.array(self.cycles).reshape(-1, 5)
        return PeerRun(
            peer=peer,
            posture_cost=posture_cost,
            dt=self.dt,
            period=self.circle.period,
            drift=np.linalg.norm(ends[1:] - ends[0], axis=1),
            cycle_change=np.linalg.norm(np.diff(ends, axis=0), axis=1),
            effort=per[:, 0],
            excess_effort=per[:, 1],
            max_tracking_error=per[:, 2],
            max_orientation_error=per[:, 3],
            max_joint_speed=per[:, 4],
            step_time=float(np.mean(step_times)),
            step_time_median=float(np.median(step_times)),
            q=ends,
        )


def missing(peer: str, distributions: Sequence[str]) -> str | None:
    """One line naming the absent ``distributions``, or ``None`` when all are installed."""
    absent = []
    for name in distributions:
        try:
            importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            absent.append(name)
    if not absent:
        return None
    return f"{peer} peer skipped: {', '.join(absent)} not installed (pip install -e '.[bench]')"


def versions(distributions: Sequence[str]) -> str:
    """``name version`` of each distribution, one line."""
    found = []
    for name in distributions:
        try:
            found.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            found.append(f"{name} not installed")
    return ", ".join(found)


def table(runs: Sequence[PeerRun]) -> str:
    """The head-to-head columns of issue 14, one line a run (``cK``: the last cycle)."""
    lines = [
        f"{'peer':<12} {'posture':>7} {'drift c1':>9} {'drift cK':>9} {'change cK':>9} "
        f"{'E c1':>7} {'X c1':>8} {'track m':>8} {'orient':>8} {'speed':>6} {'µs mean':>7} "
        f"{'median':>6}"
    ]
    for r in runs:
        lines.append(
            f"{r.peer:<12} {r.posture_cost:>7.0e} {r.drift[0]:>9.2e} {r.drift[-1]:>9.2e} "
            f"{r.cycle_change[-1]:>9.2e} {r.effort[0]:>7.4f} {r.excess_effort[0]:>8.2e} "
            f"{r.max_tracking_error.max():>8.2e} {r.max_orientation_error.max():>8.1e} "
            f"{r.max_joint_speed.max():>6.3f} {r.step_time * 1e6:>7.0f} "
            f"{r.step_time_median * 1e6:>6.0f}"
        )
    return "\n".join(lines)


def progress_dots(cycle: int) -> None:
    """A ``progress`` callback: prints `` k`` after cycle ``k``, on the same line."""
    print(f" {cycle}", end="", flush=True)


def peer_main(
    peer: str,
    run: Callable[..., PeerRun],
    required: Sequence[str],
    distributions: Sequence[str],
    argv: list[str] | None,
    description: str | None,
) -> None:
    """The standalone run of a peer module: its table for each posture cost."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--cycles", type=int, default=10)
    parser.add_argument("--dt", type=float, default=DT, help="control period, s")
    parser.add_argument("--period", type=float, default=PERIOD, help="one cycle, s")
    parser.add_argument("--costs", type=float, nargs="+", default=[1e-3, 1e-1])
    args = parser.parse_args(argv)
    print(machine())
    reason = missing(peer, required)
    if reason is not None:
        print(reason)
        return
    print(f"peer versions: {versions(distributions)}")
    print(
        f"{peer} on the Panda circle: 0.1 m, {args.period:g} s a cycle, dt = {args.dt * 1e3:g} ms "
        f"({round(args.period / args.dt)} steps a cycle), {args.cycles} cycles, orientation held"
    )
    runs = []
    for cost in args.costs:
        print(f"  posture cost {cost:g}: cycle", end="", flush=True)
        runs.append(run(cost, args.cycles, args.dt, args.period, progress=progress_dots))
        print()
    print(table(runs))
