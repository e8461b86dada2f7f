"""Progress of the design optimisers: rate-limited lines, and results that do not
depend on being watched."""

from __future__ import annotations

import numpy as np

from repik.design.engine import design_inverse
from repik.design.progress import Watch
from repik.manipulators import PlanarChain
from repik.region import Box

ARM = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4])
Q0 = np.array([0.3, 0.9, 0.8, 0.7])
FAMILIES = [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}]


def test_a_watch_speaks_at_most_once_per_interval() -> None:
    said: list[str] = []
    now = [0.0]
    watch = Watch(said.append, every=2.0, clock=lambda: now[0])
    watch.stage("optimising from start 1 of 2")
    for t, cost in [(0.5, 3.0), (1.9, 2.0), (2.1, float("nan")), (3.0, 1.0), (4.2, 0.5)]:
        now[0] = t
        watch.seen(cost)
    assert said == [
        "optimising from start 1 of 2",
        "optimising from start 1 of 2: 3 cost evaluations, latest cost 2",  # NaN not taken
        "optimising from start 1 of 2: 5 cost evaluations, latest cost 0.5",
    ]
    watch.stage("optimising from start 2 of 2")
    assert watch.evaluations == 0 and said[-1] == "optimising from start 2 of 2"


def test_the_design_says_each_start_and_is_the_same_watched_or_not() -> None:
    said: list[str] = []
    for r, arm, box in [(2, ARM, Box(Q0 - 0.2, Q0 + 0.2)), (1, None, None)]:
        if arm is None:  # an r = 1 arm: the planar 3R
            arm = PlanarChain("RRR", [1.0, 0.8, 0.6])
            box = Box(Q0[:3] - 0.2, Q0[:3] + 0.2)
        assert arm.r == r and box is not None
        options = {"rule": "sobol", "points": 256, "verify": None, "starts": 2}
        quiet = design_inverse(arm, FAMILIES, box, **options)  # type: ignore[arg-type]
        said.clear()
        loud = design_inverse(arm, FAMILIES, box, progress=said.append, **options)  # type: ignore[arg-type]
        np.testing.assert_array_equal(loud.coefficients, quiet.coefficients)
        assert loud.cost == quiet.cost
        starts = [line for line in said if line.startswith("optimising from start")]
        assert starts[0] == f"optimising from start 1 of {loud.optimiser.starts_tried}", said
