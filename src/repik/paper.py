"""The paper's example end to end: both designs for a ``θ₃`` region, three controls on the square.

:func:`reproduce_paper` is the front door behind ``repik reproduce``. It designs the
optimal repeatable inverse by method 1 (eqs. (20)–(28)) and the approximate optimum by
the direct method (eqs. (29)–(34)) for ``θ₃ ∈ [a, b]``, then simulates the
pseudoinverse and both repeatable controls on the 3 m square from ``θ = 0`` at unit
end-effector speed (Section IV), and scores each control by the integral of eq. (25),
``∫_a^b ‖G − J⁺‖²_F dθ₃``. ``cycles`` is at most :data:`~repik.limits.MAX_CYCLES`,
and the three simulations' samples must fit in the free memory (checked before the
designs) unless ``force_large``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from repik._fork import forked
from repik._validation import count
from repik.design.direct import PaperDirectResult, paper_direct_design, region_cost
from repik.design.method1 import PAPER_REGION, Method1Result, design_method1
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.limits import MAX_CYCLES, require_memory
from repik.manipulators.planar import ppr_arm
from repik.region import Box
from repik.simulation.budget import adaptive_bytes
from repik.simulation.paths import paper_square
from repik.simulation.simulate import SAMPLES_PER_SEGMENT, SimulationResult, simulate

COST_POINTS = 64  # Gauss–Legendre nodes in θ₃: the integrands are smooth, error ~1e-16
IN_WORKER = "direct"  # the longest simulation; this process does the other two
LABELS = {
    "pseudoinverse": "Pseudoinverse",
    "optimal_repeatable": "Optimal repeatable (method 1)",
    "direct": "Approximate optimal (direct method)",
}


@dataclass(frozen=True)
class ControlRun:
    """One control of the comparison: its inverse, its simulation and its cost (25)."""

    key: str
    label: str
    inverse: GeneralizedInverse
    simulation: SimulationResult
    cost: float


@dataclass(frozen=True)
class PaperReproduction:
    """Everything ``repik reproduce`` reports: designs, simulations, costs, timings (s)."""

    region: tuple[float, float]
    cycles: int
    orientation: str
    r_max: float
    method1: Method1Result
    direct: PaperDirectResult
    controls: dict[str, ControlRun]
    timings: dict[str, float] = field(default_factory=dict)


def reproduce_paper(
    region: tuple[float, float] = PAPER_REGION,
    *,
    cycles: int = 5,
    orientation: str = "ccw",
    r_max: float = 0.9,
    progress: Callable[[str], None] | None = None,
    force_large: bool = False,
    parallel: bool = False,
) -> PaperReproduction:
    """Designs and simulations of the paper's Sections III–IV (see the module docstring).

    With ``parallel`` (on Linux; ``repik reproduce`` sets it, a host process such as a
    notebook need not fork) a forked worker process simulates :data:`IN_WORKER`
    while this one simulates the others (:func:`repik._fork.forked`); the results are
    the same."""
    a, b = _check(region, cycles, r_max)
    say = progress or (lambda message: None)
    path = paper_square(orientation)  # validates the orientation name
    need = len(LABELS) * adaptive_bytes(cycles, path.n_pieces, SAMPLES_PER_SEGMENT, 3, 2, 1)
    require_memory(need, f"{len(LABELS)} simulations of {cycles} cycle(s)", force=force_large)
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    say("method 1: solving the integrability condition (8) and optimising k (28)")
    method1 = design_method1((a, b))
    timings["method 1"], clock = _lap(clock)
    say(f"direct method: optimising v = (α, β, 1) with r ≤ {r_max:g}")
    direct = paper_direct_design((a, b), r_max=r_max)
    timings["direct method"], clock = _lap(clock)

    arm = ppr_arm()
    pinv = Pseudoinverse(arm)
    inverses = {
        "pseudoinverse": pinv,
        "optimal_repeatable": method1.inverse,
        "direct": direct.inverse,
    }
    box = Box.around(np.zeros(3), {2: (a, b)})

    def run(key: str) -> tuple[dict[str, Any], float, float]:
        """The simulation of ``key`` without its inverse (it need not pickle), its cost
        and its seconds."""
        began = time.perf_counter()
        inverse = inverses[key]
        sim = simulate(inverse, path, np.zeros(3), cycles=cycles, speed=1.0, force_large=True)
        cost = region_cost(inverse, pinv, box, COST_POINTS)
        parts = {f.name: getattr(sim, f.name) for f in fields(sim) if f.name != "inverse"}
        return parts, cost, time.perf_counter() - began

    runs: dict[str, tuple[dict[str, Any], float, float]] = {}
    with forked(lambda: run(IN_WORKER), parallel=parallel) as worker:
        for key in inverses:
            if key != IN_WORKER:
                say(f"simulating {LABELS[key].lower()} for {cycles} cycle(s)")
                runs[key] = run(key)
        say(f"waiting for {LABELS[IN_WORKER].lower()} ({cycles} cycle(s), worker process)")
        runs[IN_WORKER] = worker.result()
    controls: dict[str, ControlRun] = {}
    for key, inverse in inverses.items():
        parts, cost, seconds = runs[key]
        sim = SimulationResult(inverse=inverse, **parts)
        controls[key] = ControlRun(key, LABELS[key], inverse, sim, cost)
        timings[f"simulate {key}"] = seconds
    return PaperReproduction(
        (a, b), cycles, orientation, r_max, method1, direct, controls, timings
    )


def _check(region: tuple[float, float], cycles: int, r_max: float) -> tuple[float, float]:
    try:
        a, b = (float(t) for t in region)
    except (TypeError, ValueError):
        raise InputError(f"region must be two numbers a < b, got {region!r}") from None
    if not (np.isfinite(a) and np.isfinite(b) and 0 < b - a < 2 * np.pi):
        raise InputError(f"region [a, b] must satisfy 0 < b − a < 2π, got [{a}, {b}]")
    count(cycles, "cycles", 1, MAX_CYCLES)
    if not isinstance(r_max, int | float) or not 0.0 < r_max < 1.0:
        raise InputError(
            f"r_max must lie in (0, 1) to avoid algorithmic singularities, got {r_max!r}"
        )
    return a, b


def _lap(start: float) -> tuple[float, float]:
    now = time.perf_counter()
    return now - start, now
