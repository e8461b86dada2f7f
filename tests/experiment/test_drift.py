"""Fixed-step integrators in experiment files, and drift maps: projection onto the start
pose, relative paths, the results and arrays, the figures, and their input checks."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from repik.errors import InputError, UnknownNameError
from repik.experiment import (
    Experiment,
    ExperimentError,
    parse_experiment,
    run_experiment,
)
from repik.experiment.drift import drift_map, load_starts
from repik.report.figures_drift import check_joints, drift_figures
from repik.report.results import dumps
from repik.report.table import drift_table
from repik.simulation import integrate_batch, project_starts, simulate_fixed

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
FIXED = '[integrator]\nmethod = "rk4"\nsteps_per_cycle = 120\n'


def three_link(integrator: str = FIXED) -> Experiment:
    text = (EXAMPLES / "three_link_circle.toml").read_text()
    start = text.index("[integrator]")
    end = text.index("[[control]]")
    return parse_experiment(tomllib.loads(text[:start] + integrator + text[end:]), "3r.toml")


# --- [integrator] with fixed steps -------------------------------------------------------


def test_fixed_step_integrators_parse_and_run_like_the_adaptive_one() -> None:
    fixed = three_link()
    assert fixed.integrator.fixed_step and fixed.integrator.steps_per_cycle == 120
    assert not three_link("").integrator.fixed_step
    result = run_experiment(fixed.with_cycles(2))
    adaptive = run_experiment(three_link("").with_cycles(2))
    for name, block in result.results_dict()["controls"].items():
        reference = adaptive.results_dict()["controls"][name]
        assert set(block) == set(reference)
        np.testing.assert_allclose(block["drift"], reference["drift"], rtol=1e-4, atol=1e-8)
    sim = result.simulations["pinv"]
    assert sim.method == "rk4" and len(sim.s) == 2 * 121


@pytest.mark.parametrize(
    ("integrator", "key", "fragment"),
    [
        ('method = "rk4"\nrtol = 1e-9\n', "[integrator].rtol", "valid keys: method, steps_per"),
        ("steps_per_cycle = 100\n", "[integrator].steps_per_cycle", "valid keys: atol, method"),
        ('method = "rk4"\nsteps_per_cycle = 0\n', "[integrator].steps_per_cycle", "≥ 1"),
        ('method = "rk4"\nsteps_per_cycle = 2.5\n', "[integrator].steps_per_cycle", "integer"),
        ('method = "rk9"\n', "[integrator].method", "rk4, rk8"),
    ],
)
def test_bad_fixed_step_settings_name_the_key(integrator: str, key: str, fragment: str) -> None:
    with pytest.raises(ExperimentError) as info:
        three_link("[integrator]\n" + integrator)
    assert str(info.value).startswith(f"3r.toml: {key}: ") and fragment in str(info.value)


def test_fixed_steps_need_one_step_per_polygon_edge() -> None:
    text = (EXAMPLES / "ppr_square.toml").read_text()
    text = text.replace("[[control]]", FIXED.replace("120", "3") + "[[control]]", 1)
    with pytest.raises(ExperimentError, match=r"steps_per_cycle: .*≥ 4, got 3"):
        parse_experiment(tomllib.loads(text), "sq.toml")


# --- drift maps --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def projected() -> object:
    return drift_map(three_link(), count=12, seed=3, half_width=0.1)


def test_projected_starts_hold_the_start_pose(projected) -> None:  # type: ignore[no-untyped-def]
    e = projected.experiment
    assert projected.valid.all() and projected.residual.max() <= 1e-12
    errors = e.manipulator.task_error(projected.starts, e.manipulator.fk(e.q0))
    assert errors.max() < 1e-10
    assert np.all(np.abs(projected.samples - e.q0) <= 0.1)


def test_drift_maps_separate_repeatable_and_drifting_controls(projected) -> None:  # type: ignore[no-untyped-def]
    pinv, keep = projected.control("pinv"), projected.control("keep-orientation")
    assert pinv.completed.all() and np.all(pinv.drift[:, 0] > 1e-3)
    assert np.all(keep.drift < 1e-8)  # rk4's error at 120 steps: repeatable to round-off
    data = json.loads(dumps(projected.results_dict()))
    block = data["controls"]["pinv"]
    assert block["completed"] == 12 and block["singular"] == 0 and len(block["worst"]) == 5
    assert block["q05"][0] <= block["median"][0] <= block["q95"][0] <= block["max"][0]
    worst = block["worst"][0]
    assert worst["drift"] == pinv.drift[worst["index"]].tolist()
    assert data["drift_map"]["mode"] == "project" and data["drift_map"]["method"] == "rk4"
    arrays = projected.arrays()
    assert arrays["drift"].shape == (3, 12, 3) and arrays["end_of_cycle"].shape == (3, 12, 3, 3)
    table = drift_table(projected)
    assert "keep-orientation" in table and "after each cycle k = 1 … 3" in table
    medians = np.median(pinv.drift, axis=0)  # every start completed
    row = next(line for line in table.splitlines()[5:] if line.startswith("pinv "))
    assert row.split()[1:] == [f"{x:.3e}" for x in medians]


def test_relative_mode_reproduces_the_experiment_for_the_nominal_start() -> None:
    e = three_link()
    result = drift_map(e, e.q0[None], mode="relative", controls=["pinv"])
    sim = simulate_fixed(
        e.control("pinv").inverse, e.path, e.q0, cycles=e.cycles, steps_per_cycle=120
    )
    np.testing.assert_array_equal(result.control("pinv").end_of_cycle[0], sim.end_of_cycle)
    assert [c.name for c in result.controls] == ["pinv"]


def test_starts_that_do_not_project_are_left_out() -> None:
    e = three_link()
    far = e.q0 + np.array([[0.3, 0.0, 0.0]])
    projection = project_starts(e.manipulator, far, e.q0, max_iterations=1)
    assert not projection.converged[0] and projection.iterations[0] == 1
    bad = np.array([e.q0, [0.0, 0.0, 0.0]])  # the stretched arm: J loses rank
    result = drift_map(e, bad, controls=["pinv"])
    assert result.valid.tolist() == [True, False]
    assert np.isnan(result.control("pinv").drift[1]).all()
    assert result.results_dict()["drift_map"]["failed_projections"] == 1


def test_the_figures_are_written(projected, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    files = drift_figures(projected, tmp_path, joints=(0, 2))
    assert sorted(p.name for p in files) == [
        "drift_histogram.png",
        "drift_histogram.svg",
        "drift_map.png",
        "drift_map.svg",
        "drift_per_cycle.png",
        "drift_per_cycle.svg",
    ]
    assert all(p.stat().st_size > 0 for p in files)
    with pytest.raises(InputError, match="two distinct joints"):
        check_joints((1, 1), 3)


def test_bad_drift_input() -> None:
    e = three_link()
    with pytest.raises(UnknownNameError, match="valid choices: keep-orientation, pinv, wpinv"):
        drift_map(e, count=2, controls=["nope"])
    with pytest.raises(InputError, match="half_width"):
        drift_map(e, count=2, half_width=[0.1, 0.1])
    with pytest.raises(InputError, match="half_width"):
        drift_map(e, count=2, half_width=-0.1)
    with pytest.raises(UnknownNameError, match="mode"):
        drift_map(e, count=2, mode="absolute")
    with pytest.raises(InputError, match="starts must have shape"):
        drift_map(e, np.zeros((2, 4)))


def test_starts_files(tmp_path: Path) -> None:
    q = np.array([[0.2, 1.0, 0.8], [0.25, 0.9, 0.85]])
    np.save(tmp_path / "s.npy", q)
    np.savetxt(tmp_path / "s.csv", q, delimiter=",", header="q1,q2,q3")
    np.testing.assert_array_equal(load_starts(tmp_path / "s.npy", 3), q)
    np.testing.assert_allclose(load_starts(tmp_path / "s.csv", 3), q, rtol=1e-15)
    with pytest.raises(InputError, match=r"one row of 7 joint values per start, got .*\(2, 3\)"):
        load_starts(tmp_path / "s.npy", 7)
    (tmp_path / "bad.csv").write_text("1, 2, x\n")
    with pytest.raises(InputError, match="not an array of numbers"):
        load_starts(tmp_path / "bad.csv", 3)
    with pytest.raises(InputError, match="cannot read"):
        load_starts(tmp_path / "missing.npy", 3)
    with pytest.raises(InputError, match=r"\.npy or \.csv"):
        load_starts(tmp_path / "s.txt", 3)


def test_singular_starts_carry_their_kind() -> None:
    """A wide box in relative mode: some starts lose the path or meet a singularity."""
    result = drift_map(three_link(), count=60, seed=1, half_width=0.8, mode="relative")
    data = result.results_dict()["controls"]
    assert sum(block["singular"] for block in data.values()) > 0
    table = drift_table(result)
    for control in result.controls:
        block = data[control.name]
        counts = block["singular_by_kind"]
        assert sum(counts.values()) == block["singular"] == int(control.singular.sum())
        flagged = [k is not None for k in control.kinds]
        assert flagged == control.singular.tolist()
        if block["singular"]:
            assert f"{control.name}: {block['singular']} singular start(s) (" in table


def test_the_integration_error_is_estimated_and_a_drift_below_it_is_flagged() -> None:
    """RK4 at 40 steps a cycle: the repeatable control's 'drift' is the integrator's error.
    The step-doubling estimate is checked against an independent reference, the same
    starts at 4× the steps (for order 4, ‖q(h) − q(h/2)‖ / ‖q(h) − q(h/4)‖ = 240/255)."""
    experiment = three_link('[integrator]\nmethod = "rk4"\nsteps_per_cycle = 40\n').with_cycles(1)
    result = drift_map(experiment, count=8, seed=2, half_width=0.05, mode="relative")
    data = result.results_dict()["controls"]
    keep, pinv = data["keep-orientation"], data["pinv"]
    assert keep["below_integration_error"] and not pinv["below_integration_error"]
    assert "keep-orientation: its median drift is within 3×" in drift_table(result)
    control = result.control("keep-orientation")
    estimate = control.integration_error[:, 0]
    assert estimate.shape == (8,) and np.all(estimate > 1e-9)
    reference = integrate_batch(
        experiment.controls[2].inverse,
        experiment.path,
        result.starts,
        cycles=1,
        speed=experiment.speed,
        steps_per_cycle=160,
        method="rk4",
        relative=True,
    )
    truth = np.linalg.norm(control.end_of_cycle[:, 0] - reference.end_of_cycle[:, 0], axis=-1)
    np.testing.assert_allclose(estimate / truth, 240 / 255, rtol=0.05)


def test_the_drift_map_panels_share_one_colour_scale_with_a_unit(projected) -> None:  # type: ignore[no-untyped-def]
    from repik.report.figures_drift import map_figure

    fig = map_figure(projected, (0, 1))
    panels = [ax for ax in fig.axes if ax.get_title()]  # one per control; the colourbar has none
    assert len(panels) == len(projected.controls)
    coloured = [c for ax in panels for c in ax.collections if c.get_array() is not None]
    norms = {(c.norm.vmin, c.norm.vmax) for c in coloured}
    assert len(coloured) == len(panels) and len(norms) == 1
    low, high = norms.pop()
    drifts = np.concatenate([c.drift[c.completed, 0] for c in projected.controls])
    assert low <= max(drifts.min(), 1e-16) and high >= drifts.max()  # every drift on the scale
    (bar,) = [ax for ax in fig.axes if ax not in panels]
    assert "q_end(1) − q₀" in bar.get_ylabel() and "(rad)" in bar.get_ylabel()


def test_the_drift_per_cycle_shows_every_cycle(projected) -> None:  # type: ignore[no-untyped-def]
    from repik.report.figures_drift import per_cycle_figure

    (ax,) = per_cycle_figure(projected).axes
    assert "(rad)" in ax.get_ylabel()
    for control in projected.controls:
        name = control.name + " ("
        (line,) = [line for line in ax.get_lines() if str(line.get_label()).startswith(name)]
        assert list(line.get_xdata()) == [1, 2, 3]  # every cycle of the map
        # independent: the median over the starts of ‖q_end(k) − q₀‖, cycle by cycle
        done = control.completed
        ends, starts = control.end_of_cycle[done], projected.starts[done]  # (N, 3, n), (N, n)
        drift = np.linalg.norm(ends - starts[:, None], axis=-1)
        np.testing.assert_allclose(line.get_ydata(), np.maximum(np.median(drift, 0), 1e-16))


def test_a_compiled_drift_map_says_it_loads_the_kernels_before_the_first_control() -> None:
    """The wait for the batch kernels (their compile on first use) is said as what it is,
    before the first control's blocks; the NumPy backend has no such wait."""
    from repik.fast import BATCH_KERNELS

    said: list[str] = []
    drift_map(three_link(), count=3, seed=1, half_width=0.1, progress=said.append)
    first = next(i for i, line in enumerate(said) if line.startswith("pinv: integrating"))
    assert said.index(BATCH_KERNELS) == first - 2
    assert re.fullmatch(r"compiled batch kernels ready \(\d+\.\d s\)", said[first - 1])
    said.clear()
    drift_map(three_link(), count=3, seed=1, half_width=0.1, backend="numpy", progress=said.append)
    assert BATCH_KERNELS not in said and not any("kernels ready" in line for line in said)
