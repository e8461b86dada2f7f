"""The paper's qualitative results (Sections III–IV), checked on a 10-cycle reproduction."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest

from repik.errors import InputError, UnknownNameError
from repik.paper import PaperReproduction, reproduce_paper
from repik.report.results import dumps, paper_results, results_schema

A, B, C, D = 0.0, 3.0, 6.0, 9.0  # arclength of the corners on the 3 m square


@pytest.fixture(scope="module")
def repro() -> PaperReproduction:
    return reproduce_paper(cycles=10)


def test_pseudoinverse_drifts_along_the_fibre_of_A(repro: PaperReproduction) -> None:
    sim = repro.controls["pseudoinverse"].simulation
    assert sim.drift[0] > 1.0 and sim.drift[-1] > 5 * sim.drift[0]  # large and growing
    assert np.all(np.diff(sim.drift[::2]) > 0)
    fk = sim.inverse.manipulator.fk(sim.end_of_cycle)
    np.testing.assert_allclose(fk, np.tile([1.0, 0.0], (10, 1)), atol=1e-9)  # the fibre of (1, 0)


@pytest.mark.parametrize("key", ["optimal_repeatable", "direct"])
def test_repeatable_controls_close_within_1e_9(repro: PaperReproduction, key: str) -> None:
    sim = repro.controls[key].simulation
    assert sim.drift.max() <= 1e-9
    assert sim.max_tracking_error <= 1e-9
    assert sim.h is not None and np.ptp(sim.h) <= 1e-9  # stays on its stable surface


def test_method1_equals_pseudoinverse_up_to_corner_C_and_departs_after(
    repro: PaperReproduction,
) -> None:
    pinv = repro.controls["pseudoinverse"].simulation
    opt = repro.controls["optimal_repeatable"].simulation
    first = (pinv.cycle_index == 0) & (pinv.s <= C)
    np.testing.assert_allclose(opt.q[first[: len(opt.s)]], pinv.q[first], atol=1e-9)
    np.testing.assert_allclose(opt.corners[:3], pinv.corners[:3], atol=1e-9)  # A, B, C
    assert np.linalg.norm(opt.corners[3] - pinv.corners[3]) > 0.1  # D differs


def test_direct_method_is_faster_near_C_and_D(repro: PaperReproduction) -> None:
    """Fig. 6: outside the design region the approximate inverse needs larger joint speeds."""
    speeds = {k: run.simulation for k, run in repro.controls.items()}
    for corner in (C, D):
        peaks = {}
        for key, sim in speeds.items():
            near = (sim.cycle_index == 0) & (np.abs(sim.s - corner) < 0.5)
            peaks[key] = sim.joint_speed[near].max()
        assert peaks["direct"] > 1.5 * max(peaks["pseudoinverse"], peaks["optimal_repeatable"])


def test_costs_order_and_closed_forms(repro: PaperReproduction) -> None:
    """Method 1's optimum beats the direct method's; costs equal the designs' own costs."""
    costs = {k: run.cost for k, run in repro.controls.items()}
    assert costs["pseudoinverse"] == 0.0
    assert costs["optimal_repeatable"] < costs["direct"]
    # C(k*) of eq. (25) with k* = 0: ½∫ sin² over [−π/12, π/12] = (π/12 − sin(π/6)/2)/2.
    a = np.pi / 12
    assert costs["optimal_repeatable"] == pytest.approx((a - np.sin(2 * a) / 2) / 2, rel=1e-12)
    assert repro.method1.cost == pytest.approx(costs["optimal_repeatable"], rel=1e-12)
    assert repro.direct.cost == pytest.approx(costs["direct"], rel=1e-10)
    assert (repro.direct.alpha, repro.direct.beta, repro.direct.gamma) == pytest.approx(
        (0.0, -0.9, 1.0), abs=1e-6
    )


def test_results_json_matches_the_schema(repro: PaperReproduction) -> None:
    data = json.loads(dumps(paper_results(repro)))
    jsonschema.Draft202012Validator.check_schema(results_schema())
    jsonschema.validate(data, results_schema())
    pinv = data["controls"]["pseudoinverse"]
    assert len(pinv["corners"]) == 5 and len(pinv["drift"]) == 10
    assert pinv["drift"][0] == float(repro.controls["pseudoinverse"].simulation.drift[0])
    assert data["method1"] == {
        "k_star": 0.0,
        "k_star_is_infinite": False,
        "k_star_unique": True,
        "cost": repro.method1.cost,
    }


def test_schema_rejects_a_broken_file(repro: PaperReproduction) -> None:
    data = json.loads(dumps(paper_results(repro)))
    del data["controls"]["direct"]["drift"]
    with pytest.raises(jsonschema.ValidationError, match="'drift' is a required property"):
        jsonschema.validate(data, results_schema())


def test_infinite_k_star_is_null_in_json() -> None:
    repro = reproduce_paper((np.pi / 2 - 0.2, np.pi / 2 + 0.2), cycles=1, r_max=0.5)
    data = paper_results(repro)
    assert data["method1"]["k_star"] is None and data["method1"]["k_star_is_infinite"]
    jsonschema.validate(json.loads(dumps(data)), results_schema())


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"region": (0.3, 0.1)}, InputError, "0 < b − a < 2π"),
        ({"region": (0.0, 7.0)}, InputError, "0 < b − a < 2π"),
        ({"cycles": 0}, InputError, "cycles must be an integer in 1…10000, got 0"),
        ({"cycles": 10**9}, InputError, "cycles must be an integer in 1…10000, got 1000000000"),
        ({"r_max": 1.0}, InputError, r"r_max must lie in \(0, 1\)"),
        ({"r_max": 0.0}, InputError, r"r_max must lie in \(0, 1\)"),
        ({"orientation": "up"}, UnknownNameError, "valid choices: ccw, cw"),
    ],
)
def test_bad_arguments(kwargs: dict[str, object], error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        reproduce_paper(**kwargs)  # type: ignore[arg-type]


def test_the_worker_process_changes_no_number() -> None:
    """The direct simulation runs in a forked worker; the sequential run is the reference."""
    both = [reproduce_paper(cycles=1, parallel=p) for p in (True, False)]
    worker, here = (paper_results(r) for r in both)
    for r in (worker, here):
        r.pop("timings_s")
    assert dumps(worker) == dumps(here)
    for key in both[1].controls:
        a, b = both[0].controls[key].simulation, both[1].controls[key].simulation
        assert a.inverse is both[0].controls[key].inverse
        assert all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("q", "t", "x", "s"))
