"""Joint limits watched along a simulation: :class:`LimitWatch`, :class:`LimitReport`.

The adaptive simulator (:func:`~repik.simulation.simulate.simulate`) hands the events of
a :class:`LimitWatch` to ``solve_ivp`` next to its singularity event:

- position: ``g_p(q) = minᵢ min(qᵢ − lowerᵢ, upperᵢ − qᵢ)`` over the bounded joints,
  which turns negative where a joint first crosses a bound (terminal when the run
  stops at a limit);
- velocity, where the arm has speed limits: ``g_v(t, q) = 1 − maxᵢ |q̇ᵢ| / v_max,i``
  with ``q̇ = G(q) ẋ(t)``, never terminal.

Both are continuous, so ``solve_ivp`` locates their first zero on its dense output to
round-off (far below 1e-9 s). A bound already crossed where a piece begins (a joint
speed that jumps at a polygon corner) counts at that piece's start. The joint and the
bound of a crossing are those whose term is smallest at the event. The
:class:`LimitReport` adds the smallest margin ``min_position_margin`` and the largest
``max |q̇ᵢ| / v_max,i`` over the samples of the result.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from repik._validation import FloatArray
from repik.manipulators.base import Manipulator
from repik.manipulators.joint_limits import JointLimits

Bound = Literal["lower", "upper"]
Kind = Literal["position", "velocity"]
Rhs = Callable[[float, FloatArray], FloatArray]


@dataclass(frozen=True)
class Violation:
    """The first crossing of a limit: in ``cycle`` (1-based) at time ``time_s`` (s from
    the start of the run) and cumulative arclength ``s`` (m, summed over cycles), by
    joint ``joint`` (the arm's joint name) through its ``bound`` of ``kind``."""

    cycle: int
    time_s: float
    s: float
    joint: str
    bound: Bound
    kind: Kind

    def summary(self) -> dict[str, Any]:
        """The violation in plain JSON types."""
        return {
            "cycle": self.cycle,
            "time_s": self.time_s,
            "s": self.s,
            "joint": self.joint,
            "bound": self.bound,
            "kind": self.kind,
        }


@dataclass(frozen=True)
class LimitReport:
    """The limits seen by one run: ``first_violation`` (``None`` if none), the smallest
    distance to a position bound over the samples (``None`` without position limits),
    the largest ``|q̇ᵢ| / v_max,i`` (``None`` without speed limits), and ``stopped``: the
    run ended at ``stopped_by``, its first position-limit crossing."""

    first_violation: Violation | None
    min_position_margin: float | None
    max_velocity_ratio: float | None
    stopped_by: Violation | None = None

    @property
    def stopped(self) -> bool:
        """Whether the run stopped at a position limit."""
        return self.stopped_by is not None

    @property
    def watched(self) -> bool:
        """Whether the arm had any limit to watch (position or speed)."""
        return self.min_position_margin is not None or self.max_velocity_ratio is not None

    def summary(self) -> dict[str, Any]:
        """The ``limits`` entry of a control in the results file."""
        first, stop = self.first_violation, self.stopped_by
        return {
            "first_violation": None if first is None else first.summary(),
            "stopped_by": None if stop is None else stop.summary(),
            "min_position_margin": self.min_position_margin,
            "max_velocity_ratio": self.max_velocity_ratio,
        }


def position_crossing(limits: JointLimits, q: FloatArray) -> tuple[int, Bound]:
    """The joint and bound whose margin is smallest at ``q: (n,)``."""
    terms = np.concatenate([q - limits.lower, limits.upper - q])
    k = int(np.argmin(terms))
    return k % limits.n, "lower" if k < limits.n else "upper"


def velocity_crossing(limits: JointLimits, qdot: FloatArray) -> tuple[int, Bound]:
    """The joint whose ``|q̇ᵢ| / v_max,i`` is largest at ``qdot: (n,)``, and the bound it
    meets (``upper`` moving up, ``lower`` moving down)."""
    j = int(np.argmax(limits.velocity_ratio(qdot)))
    return j, "upper" if qdot[j] > 0 else "lower"


class _PositionEvent:
    """``g_p(q)`` (solve_ivp reads ``terminal`` and ``direction``)."""

    direction = -1.0

    def __init__(self, limits: JointLimits, terminal: bool) -> None:
        self.limits = limits
        self.terminal = terminal
        self.bounded = np.isfinite(limits.position).any(axis=1)

    def __call__(self, t: float, q: FloatArray) -> float:
        if not np.all(np.isfinite(q)):
            return float("nan")
        return float(np.min(self.limits.position_margin(q)[self.bounded]))


class _VelocityEvent:
    """``g_v(t, q)``, never terminal."""

    terminal = False
    direction = -1.0

    def __init__(self, limits: JointLimits, rhs: Rhs) -> None:
        self.limits = limits
        self.rhs = rhs

    def __call__(self, t: float, q: FloatArray) -> float:
        if not np.all(np.isfinite(q)):
            return float("nan")
        qdot = self.rhs(t, q)
        if not np.all(np.isfinite(qdot)):
            return float("nan")
        return 1.0 - float(np.max(self.limits.velocity_ratio(qdot)))


class LimitWatch:
    """The limit events of one run of ``arm`` and the first crossings they find; with
    ``stop``, the run ends at the first position-limit crossing."""

    def __init__(self, arm: Manipulator, stop: bool) -> None:
        self.limits = arm.limits
        self.names: Sequence[str] = arm.joint_names
        self.stop = stop
        self.first: Violation | None = None
        self.stopped_by: Violation | None = None

    @property
    def stopped(self) -> bool:
        """Whether the run has met the position limit it stops at."""
        return self.stopped_by is not None

    def events(self, rhs: Rhs) -> list[Any]:
        """The events for one piece whose right-hand side is ``rhs``: position (if any
        joint is bounded), then velocity (if the arm has speed limits)."""
        found: list[Any] = []
        if self.limits.has_position:
            found.append(_PositionEvent(self.limits, self.stop))
        if self.limits.velocity is not None:
            found.append(_VelocityEvent(self.limits, rhs))
        return found

    def piece_start(self, q: FloatArray, rhs: Rhs, cycle: int, s0: float, speed: float) -> bool:
        """Record a bound already crossed at a piece's start ``q`` (cycle ``cycle``,
        0-based, cumulative arclength ``s0``); whether the run stops there."""
        if self.limits.has_position and np.min(self.limits.position_margin(q)) < 0:
            self._record(self._position(q, cycle, s0, speed), stops=True)
        if self.limits.velocity is not None:
            qdot = rhs(0.0, q)
            if np.all(np.isfinite(qdot)) and np.max(self.limits.velocity_ratio(qdot)) > 1:
                self._record(self._velocity(qdot, cycle, s0, speed), stops=False)
        return self.stopped

    def observe(
        self, sol: Any, first_event: int, rhs: Rhs, cycle: int, s0: float, speed: float
    ) -> float | None:
        """Record the crossings of ``solve_ivp``'s result ``sol``, whose limit events
        start at index ``first_event``; the piece's local stop time, or ``None``."""
        index = first_event
        stop: float | None = None
        if self.limits.has_position:
            times = sol.t_events[index]
            if times.size:
                q = np.asarray(sol.y_events[index][0])
                violation = self._position(q, cycle, s0 + speed * float(times[0]), speed)
                self._record(violation, stops=True)
                if self.stop:
                    stop = float(times[0])
            index += 1
        if self.limits.velocity is not None:
            times = sol.t_events[index]
            if times.size and (stop is None or times[0] <= stop):
                t, q = float(times[0]), np.asarray(sol.y_events[index][0])
                violation = self._velocity(rhs(t, q), cycle, s0 + speed * t, speed)
                self._record(violation, stops=False)
        return stop

    def report(self, q: FloatArray, qdot: FloatArray) -> LimitReport:
        """The :class:`LimitReport` of the run whose samples are ``q``, ``qdot``: ``(K, n)``."""
        margin = ratio = None
        if self.limits.has_position:
            margin = float(np.min(self.limits.position_margin(q)))
        if self.limits.velocity is not None:
            ratio = float(np.max(self.limits.velocity_ratio(qdot)))
        return LimitReport(self.first, margin, ratio, self.stopped_by)

    def _record(self, violation: Violation, stops: bool) -> None:
        if self.first is None or violation.time_s < self.first.time_s:
            self.first = violation
        if stops and self.stop and self.stopped_by is None:
            self.stopped_by = violation

    def _position(self, q: FloatArray, cycle: int, s: float, speed: float) -> Violation:
        j, bound = position_crossing(self.limits, q)
        return Violation(cycle + 1, s / speed, s, self.names[j], bound, "position")

    def _velocity(self, qdot: FloatArray, cycle: int, s: float, speed: float) -> Violation:
        j, bound = velocity_crossing(self.limits, qdot)
        return Violation(cycle + 1, s / speed, s, self.names[j], bound, "velocity")
