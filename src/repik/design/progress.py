"""Progress of an optimisation: cost evaluations counted and reported, rate-limited.

The design optimisers call :meth:`Watch.seen` with every cost they evaluate;
:class:`Watch` passes a line to its ``say`` callback (the CLI's progress on stderr) at
most once every ``every`` seconds, naming the stage (``label``, e.g. the start being
optimised), the evaluations so far and the latest finite cost. Watching never changes
what is evaluated, so the optimisers' results do not depend on it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

EVERY_S = 2.0


@dataclass
class Watch:
    """The running count of one optimisation's cost evaluations; see the module."""

    say: Callable[[str], None]
    label: str = "optimising"
    every: float = EVERY_S
    evaluations: int = 0
    latest: float = math.nan
    clock: Callable[[], float] = time.perf_counter
    last_said: float = field(default=-math.inf)

    def stage(self, label: str) -> None:
        """Start a new stage: say ``label`` now and count its evaluations from zero."""
        self.label, self.evaluations, self.latest = label, 0, math.nan
        self.say(label)
        self.last_said = self.clock()

    def seen(self, cost: float) -> None:
        """Count one evaluation of ``cost``; report if ``every`` seconds have passed."""
        self.evaluations += 1
        if math.isfinite(cost):
            self.latest = cost
        now = self.clock()
        if now - self.last_said >= self.every:
            self.last_said = now
            self.say(
                f"{self.label}: {self.evaluations} cost evaluations, latest cost {self.latest:.6g}"
            )


def silent() -> Watch:
    """A watch that reports nothing."""
    return Watch(lambda message: None)
