"""Progress lines: an optimisation's iterations and costs, rate-limited, and a
heartbeat through waits that cannot report themselves.

The design optimisers call :meth:`Watch.seen` with every cost they evaluate, and
:meth:`Watch.iterated` (through the SciPy callback of :meth:`Watch.callback`) with the
cost ``C(A)`` at each accepted iterate ``A (N, r)``. :class:`Watch` passes a line to its
``say`` callback (the CLI's progress on stderr) at most once every ``every`` seconds,
naming the stage (``label``, e.g. the start being optimised), the iteration and the
cost at it (or, before the first iteration, the evaluations so far and the latest
finite cost), and hands every iterate to ``on_iteration(k, C, A)`` if given. Watching
never changes what is evaluated, so the optimisers' results do not depend on it.

:class:`Heartbeat` covers a call that cannot report itself (the first compile of the
kernels, one long batch, a figure): while nothing is said for ``HEARTBEAT_S`` seconds,
a thread repeats the last line with the seconds since.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from repik._validation import FloatArray

EVERY_S = 2.0
HEARTBEAT_S = 10.0


@dataclass
class Watch:
    """The running count of one optimisation's iterations and cost evaluations; see the
    module."""

    say: Callable[[str], None]
    label: str = "optimising"
    every: float = field(default_factory=lambda: EVERY_S)  # read when the watch is made
    evaluations: int = 0
    latest: float = math.nan
    clock: Callable[[], float] = time.perf_counter
    last_said: float = field(default=-math.inf)
    on_iteration: Callable[[int, float, FloatArray], None] | None = None
    iterations: int = 0
    iterate_cost: float = math.nan

    def stage(self, label: str) -> None:
        """Start a new stage: say ``label`` now and count from zero."""
        self.label, self.evaluations, self.latest = label, 0, math.nan
        self.iterations, self.iterate_cost = 0, math.nan
        self.say(label)
        self.last_said = self.clock()

    def seen(self, cost: float) -> None:
        """Count one evaluation of ``cost``; report if ``every`` seconds have passed."""
        self.evaluations += 1
        if math.isfinite(cost):
            self.latest = cost
        self._report()

    def iterated(self, cost: float, A: FloatArray) -> None:
        """Count one iteration, at coefficients ``A (N, r)`` of cost ``C(A)``; hand it
        to ``on_iteration`` and report if ``every`` seconds have passed."""
        self.iterations += 1
        self.iterate_cost = cost
        if self.on_iteration is not None:
            self.on_iteration(self.iterations, cost, A)
        self._report()

    def callback(
        self, scale: float, coefficients: Callable[[FloatArray], FloatArray]
    ) -> Callable[[Any], None]:
        """A SciPy ``minimize`` callback for an objective ``C/scale`` of the variables
        ``x``: each iterate is :meth:`iterated` at ``coefficients(x)``, cost
        ``fun · scale``."""

        def intermediate(intermediate_result: Any) -> None:
            x = intermediate_result.x
            self.iterated(float(intermediate_result.fun) * scale, coefficients(x))

        return intermediate

    def _report(self) -> None:
        now = self.clock()
        if now - self.last_said < self.every:
            return
        self.last_said = now
        if self.iterations:
            self.say(
                f"{self.label}: iteration {self.iterations}, cost {self.iterate_cost:.6g} "
                f"({self.evaluations} cost evaluations)"
            )
        else:
            self.say(
                f"{self.label}: {self.evaluations} cost evaluations, latest cost {self.latest:.6g}"
            )


def silent() -> Watch:
    """A watch that reports nothing."""
    return Watch(lambda message: None)


def prefixed(say: Callable[[str], None], prefix: str) -> Callable[[str], None]:
    """``say`` with ``prefix`` before every line (a stage within a larger one)."""
    return lambda message: say(prefix + message)


class Heartbeat:
    """``say`` that speaks up through silence: called with a line, it says it; while
    entered (``with Heartbeat(say) as progress: …``), a daemon thread says ``"still:
    <the last line> (t s)"`` whenever nothing has been said for ``every`` seconds
    (default :data:`HEARTBEAT_S`), ``t`` counted from that line. It covers a call that
    cannot report itself (the kernels' first compile, one long batch, a figure); nothing
    is said once the block has ended."""

    def __init__(self, say: Callable[[str], None], every: float | None = None) -> None:
        self.say, self.every = say, HEARTBEAT_S if every is None else every
        self.last: str | None = None
        self.last_at = self.beat_at = time.perf_counter()
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._beat, name="repik-heartbeat", daemon=True)

    def __call__(self, message: str) -> None:
        with self.lock:
            self.last, self.last_at = message, time.perf_counter()
            self.beat_at = self.last_at
            self.say(message)

    def __enter__(self) -> Heartbeat:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join()

    def _beat(self) -> None:
        while not self.stop.wait(min(self.every, 1.0) / 4):
            with self.lock:
                now = time.perf_counter()
                if self.last is None or now - self.beat_at < self.every or self.stop.is_set():
                    continue
                self.beat_at = now
                self.say(f"still: {self.last} ({now - self.last_at:.0f} s)")
