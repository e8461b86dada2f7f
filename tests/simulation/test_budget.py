"""Memory estimates of the simulation front doors against the peak that ``tracemalloc``
measures of a real run, and the refusal of a run beyond the free memory, before it
starts, unless ``force_large``."""

from __future__ import annotations

import time
import tracemalloc
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import repik.limits
from repik.errors import InputError
from repik.experiment import Experiment, load_experiment
from repik.simulation import integrate_batch, simulate, simulate_fixed
from repik.simulation.budget import adaptive_bytes, batch_bytes, fixed_bytes

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
RK4_STAGES = 4


@cache
def three_link() -> Experiment:
    return load_experiment(EXAMPLES / "three_link_circle.toml")


def peak_bytes(function: Callable[..., object], *args: object, **kwargs: object) -> int:
    """The largest memory NumPy and Python held at once during the call (tracemalloc)."""
    tracemalloc.start()
    try:
        function(*args, **kwargs)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


FIXED = 2**18  # the Python objects of any call (shapes, views), which no estimate counts


def within(estimate: int, peak: int) -> None:
    """The estimate covers the measured peak but for :data:`FIXED`, and not by more than
    twice."""
    assert peak <= estimate + FIXED and estimate <= 2 * peak, (estimate, peak)


def test_the_batch_estimate_covers_the_measured_peak() -> None:
    e = three_link()
    inverse, n, m = e.controls[0].inverse, e.manipulator.n, e.manipulator.m
    integrate_batch(inverse, e.path, e.q0[None], steps_per_cycle=10, backend="numpy")  # warm
    for starts, steps, record in [(1000, 10, False), (500, 30, True)]:
        q0s = np.repeat(e.q0[None], starts, axis=0)
        peak = peak_bytes(
            integrate_batch,
            inverse,
            e.path,
            q0s,
            steps_per_cycle=steps,
            backend="numpy",
            record_steps=record,
        )
        within(batch_bytes(starts, 1, steps, n, m, RK4_STAGES, record), peak)


def test_the_single_start_estimates_cover_the_measured_peak() -> None:
    e = three_link()
    inverse, arm = e.controls[0].inverse, e.manipulator
    simulate(inverse, e.path, e.q0, speed=e.speed, rtol=1e-6, atol=1e-6)  # warm
    samples = 4000
    peak = peak_bytes(
        lambda: simulate(
            inverse, e.path, e.q0, speed=e.speed, rtol=1e-6, atol=1e-6, samples_per_segment=samples
        )
    )
    within(adaptive_bytes(1, e.path.n_pieces, samples, arm.n, arm.m, arm.r), peak)
    simulate_fixed(inverse, e.path, e.q0, speed=e.speed, steps_per_cycle=10, backend="numpy")
    peak = peak_bytes(
        lambda: simulate_fixed(
            inverse, e.path, e.q0, speed=e.speed, steps_per_cycle=100, backend="numpy"
        )
    )
    # a small run (the numpy kernel is slow under tracemalloc): its two terms are the
    # recorded batch and the samples, each checked at size above and here
    within(fixed_bytes(1, 100, e.path.n_pieces, arm.n, arm.m, arm.r, RK4_STAGES), peak)


def refused_at_once(run: Callable[[], object], pattern: str) -> None:
    began = time.perf_counter()
    with pytest.raises(InputError, match=pattern) as caught:
        run()
    assert time.perf_counter() - began < 0.5  # before any work
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("front_door", ["simulate", "simulate_fixed", "integrate_batch"])
def test_a_run_beyond_the_free_memory_is_refused_before_it_starts(
    monkeypatch: pytest.MonkeyPatch, front_door: str
) -> None:
    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**30)  # 1 GiB free
    e = three_link()
    inverse = e.controls[0].inverse
    calls: dict[str, tuple[Callable[..., object], dict[str, object], str]] = {
        "simulate": (
            simulate,
            {"q0": e.q0, "cycles": 10_000, "samples_per_segment": 1_000_000},
            r"simulate: 10000 cycle\(s\) × 1 piece\(s\) × 1000000 samples_per_segment would "
            r"need about .* GiB of memory, more than the 1\.0 GiB free; pass --force-large",
        ),
        "simulate_fixed": (
            simulate_fixed,
            {"q0": e.q0, "cycles": 10_000, "steps_per_cycle": 1_000_000},
            r"simulate_fixed: 10000 cycle\(s\) × 1000000 steps_per_cycle would need about",
        ),
        "integrate_batch": (
            integrate_batch,
            {"q0s": e.q0[None], "cycles": 10_000, "steps_per_cycle": 1000, "record_steps": True},
            # 8 B × 10⁷ steps × (2 × 4 stages × 2 + 4) + 10⁷ states × (2 × 8 B × 3 + 3)
            # + 10⁷ first stages × 8 B × 3 = 2.35 GB
            r"integrate_batch: 1 start\(s\) × 10000 cycle\(s\) × 1000 steps_per_cycle with "
            r"record_steps would need about 2\.2 GiB",
        ),
    }
    function, kwargs, pattern = calls[front_door]
    refused_at_once(lambda: function(inverse, e.path, speed=e.speed, **kwargs), pattern)


def test_force_large_runs_beyond_the_estimate(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**10)  # 1 KiB free
    e = three_link()
    inverse = e.controls[0].inverse
    with pytest.raises(InputError, match="force_large=True"):
        integrate_batch(inverse, e.path, e.q0[None], steps_per_cycle=20, backend="numpy")
    small = {"steps_per_cycle": 20, "backend": "numpy", "force_large": True}
    batch = integrate_batch(inverse, e.path, e.q0[None], **small)
    assert batch.end_of_cycle.shape == (1, 1, 3)
    fixed = simulate_fixed(inverse, e.path, e.q0, **small)
    assert fixed.cycles == 1
