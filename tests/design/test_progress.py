"""Progress of the design optimisers: rate-limited lines, and results that do not
depend on being watched."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from repik.design.bases import build_basis
from repik.design.engine import design_inverse
from repik.design.optimise import solve_slsqp, starting_points
from repik.design.progress import Heartbeat, Watch
from repik.design.span import GradientSpan, SpanConstraints
from repik.design.subspace import minimise_unconstrained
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


def _cost_by_hand(span: GradientSpan, A: np.ndarray) -> float:
    """``Σ_p w_p ‖G_r(q_p) − J⁺(q_p)‖²_F`` with ``G_r`` the design's own inverse at ``A``
    and the pseudoinverse by NumPy: the cost (16) without the span's ``K``, ``b``."""
    q = span.nodes
    G_r = span.inverse(A)(q)
    J_pinv = np.linalg.pinv(span.manipulator.jacobian(q))
    return float(span.weights @ np.sum((G_r - J_pinv) ** 2, axis=(1, 2)))


@pytest.mark.parametrize("r", [1, 2])
def test_each_iteration_is_said_with_the_cost_at_its_coefficients(r: int) -> None:
    arm = ARM if r == 2 else PlanarChain("RRR", [1.0, 0.8, 0.6])
    q0 = Q0[: arm.n]
    span = GradientSpan.build(
        arm,
        build_basis(FAMILIES, arm.n),
        Box(q0 - 0.2, q0 + 0.2),
        None,
        quadrature=Box(q0 - 0.2, q0 + 0.2).quadrature("sobol", 256, 0),
    )
    said: list[str] = []
    heard: list[tuple[int, float, np.ndarray]] = []
    ticks = iter(range(0, 10_000, 10))  # every call of the clock is 10 s on: all is said
    watch = Watch(
        said.append,
        clock=lambda: float(next(ticks)),
        on_iteration=lambda k, cost, A: heard.append((k, cost, A.copy())),
    )
    watch.stage("optimising from start 1 of 1")
    start = np.linalg.qr(np.random.default_rng(1).standard_normal((span.size, r)))[0]
    found = minimise_unconstrained(span, start, watch)
    assert [k for k, _, _ in heard] == list(range(1, found.nit + 1)) and found.nit > 3
    for k, cost, A in heard[:3] + heard[-2:]:
        assert cost == pytest.approx(_cost_by_hand(span, A), rel=1e-9)
        line = f"optimising from start 1 of 1: iteration {k}, cost {cost:.6g} ("
        assert any(said_line.startswith(line) for said_line in said), (line, said)
    assert heard[-1][1] == pytest.approx(_cost_by_hand(span, found.x.reshape(-1, r)), rel=1e-9)


def test_slsqp_iterations_are_said_with_the_cost_at_their_coefficients() -> None:
    arm = PlanarChain("RRR", [1.0, 0.8, 0.6])
    box = Box(Q0[:3] - 0.2, Q0[:3] + 0.2)
    span = GradientSpan.build(
        arm, build_basis(FAMILIES, 3), box, None, quadrature=box.quadrature("sobol", 256, 0)
    )
    cons = SpanConstraints.build(span, None, (), 0.3)
    (x0, sign), *_ = starting_points(cons, 1)
    heard: list[tuple[int, float, np.ndarray]] = []
    watch = Watch(lambda line: None, on_iteration=lambda k, c, A: heard.append((k, c, A.copy())))
    run = solve_slsqp(cons, sign, x0, watch)
    assert len(heard) >= 3 and [k for k, _, _ in heard] == list(range(1, len(heard) + 1))
    for _, cost, A in heard[:3] + heard[-2:]:
        assert A.shape == (span.size, 1)
        assert cost == pytest.approx(_cost_by_hand(span, A), rel=1e-9)
    assert heard[-1][1] == pytest.approx(run.cost, rel=1e-6)


def _wait_for(said: list[str], count: int, seconds: float = 5.0) -> None:
    """Sleep until ``said`` holds ``count`` lines (a loaded machine may be slow to
    schedule the thread), at most ``seconds``."""
    deadline = time.perf_counter() + seconds
    while len(said) < count and time.perf_counter() < deadline:
        time.sleep(0.01)


def test_a_heartbeat_repeats_the_last_line_through_silence_and_stops_with_the_block() -> None:
    said: list[str] = []
    with Heartbeat(said.append, every=0.05) as say:
        time.sleep(0.15)
        assert said == []  # nothing said yet: nothing to repeat
        say("compiling")
        _wait_for(said, 3)
        say("integrating")
        _wait_for(said, 5)
    assert said[0] == "compiling" and "integrating" in said
    beats = said[1 : said.index("integrating")]
    assert beats and all(re.fullmatch(r"still: compiling \(\d+ s\)", line) for line in beats)
    assert re.fullmatch(r"still: integrating \(\d+ s\)", said[-1]), said
    ended = len(said)
    time.sleep(0.2)
    assert len(said) == ended  # stopped with the block
