"""Experiment files: the examples run, bad files fail with one line naming the key."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import repik
from repik.errors import InputError, PathError
from repik.experiment import (
    LBC_HALF_WIDTH,
    Experiment,
    ExperimentError,
    ExperimentResult,
    lbc_region,
    load_experiment,
    parse_experiment,
    run_experiment,
)
from repik.inverses import AugmentedInverse, Pseudoinverse, WeightedPseudoinverse
from repik.manipulators import PlanarChain
from repik.report.table import run_table
from repik.simulation import Circle, Polygon

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
THREE_LINK = EXAMPLES / "three_link_circle.toml"
PPR_SQUARE = EXAMPLES / "ppr_square.toml"


@pytest.fixture(scope="module")
def three_link() -> ExperimentResult:
    return run_experiment(load_experiment(THREE_LINK))


@pytest.fixture(scope="module")
def ppr_square() -> ExperimentResult:
    return run_experiment(load_experiment(PPR_SQUARE).with_cycles(2))


# --- the examples ------------------------------------------------------------------------------


def test_three_link_example_builds_what_it_says() -> None:
    experiment = load_experiment(str(THREE_LINK))
    arm = experiment.manipulator
    assert isinstance(arm, PlanarChain)
    assert (arm.joint_kinds, arm.lengths.tolist(), arm.task) == (("R",) * 3, [1.0] * 3, "position")
    np.testing.assert_array_equal(experiment.q0, [0.2, 1.0, 0.8])
    assert isinstance(experiment.path, Circle)
    np.testing.assert_array_equal(experiment.path.center, [0.6, 1.7])
    np.testing.assert_allclose(experiment.path.start, arm.fk(experiment.q0), rtol=0, atol=1e-15)
    assert (experiment.speed, experiment.cycles) == (1.0, 3)
    assert (experiment.integrator.method, experiment.integrator.rtol) == ("DOP853", 1e-12)
    kinds = [type(c.inverse) for c in experiment.controls]
    assert kinds == [Pseudoinverse, WeightedPseudoinverse, AugmentedInverse]
    weighted = experiment.control("wpinv").inverse
    assert isinstance(weighted, WeightedPseudoinverse)
    np.testing.assert_array_equal(weighted.W, np.diag([1.0, 2.0, 3.0]))
    assert experiment.raw == tomllib.loads(THREE_LINK.read_text())
    assert experiment.source == str(THREE_LINK)


def test_three_link_pseudoinverses_drift_and_the_augmented_inverse_returns(
    three_link: ExperimentResult,
) -> None:
    pinv, wpinv, keep = (three_link.control(n) for n in ("pinv", "wpinv", "keep-orientation"))
    assert np.all(pinv.simulation.drift > 1e-4) and np.all(np.diff(pinv.simulation.drift) > 0)
    assert np.all(wpinv.simulation.drift > 1e-4)
    assert keep.simulation.drift.max() <= 1e-9
    assert keep.lbc_residual <= 1e-9
    assert pinv.lbc_residual > 1e-3 and wpinv.lbc_residual > 1e-3
    for result in three_link.controls:
        assert result.simulation.max_tracking_error <= 1e-8
        assert result.simulation.cycles == 3
    assert list(three_link.simulations) == ["pinv", "wpinv", "keep-orientation"]
    assert three_link.simulations["wpinv"] is wpinv.simulation


def test_three_link_example_stays_clear_of_singularities(three_link: ExperimentResult) -> None:
    """The margins quoted in the example file's comment."""
    for result in three_link.controls:
        sim = result.simulation
        margin = sim.inverse.margin(sim.q).min()
        assert margin > (0.18 if result.name == "keep-orientation" else 0.28)


def test_ppr_square_is_the_papers_setup(ppr_square: ExperimentResult) -> None:
    experiment = ppr_square.experiment
    assert experiment.manipulator.name == "ppr"
    assert isinstance(experiment.path, Polygon)
    np.testing.assert_array_equal(
        experiment.path.corners, [[1, 0], [4, 0], [4, 3], [1, 3], [1, 0]]
    )
    assert experiment.cycles == 2 and experiment.raw["path"]["cycles"] == 2
    pinv, optimal, direct = ppr_square.controls
    assert pinv.simulation.drift.min() > 1.0
    assert pinv.lbc_residual > 0.1
    for result in (optimal, direct):
        assert result.simulation.drift.max() <= 1e-9
        assert result.lbc_residual <= 1e-9
    # The optimal repeatable inverse follows the pseudoinverse exactly up to corner C.
    np.testing.assert_allclose(
        optimal.simulation.corners[:3], pinv.simulation.corners[:3], atol=1e-8
    )
    assert np.abs(optimal.simulation.corners[3] - pinv.simulation.corners[3]).max() > 0.1


def test_with_cycles_leaves_the_original_alone() -> None:
    experiment = load_experiment(PPR_SQUARE)
    shorter = experiment.with_cycles(1)
    assert (experiment.cycles, experiment.raw["path"]["cycles"]) == (5, 5)
    assert (shorter.cycles, shorter.raw["path"]["cycles"]) == (1, 1)
    with pytest.raises(InputError, match="cycles must be an integer"):
        experiment.with_cycles(0)


def test_unknown_control_name_lists_the_names(three_link: ExperimentResult) -> None:
    with pytest.raises(InputError, match="valid choices: pinv, wpinv, keep-orientation"):
        three_link.control("nope")
    with pytest.raises(InputError, match="valid choices: pinv, wpinv, keep-orientation"):
        three_link.experiment.control("nope")


# --- results file ------------------------------------------------------------------------------


def test_results_dict_has_exactly_the_documented_shape(three_link: ExperimentResult) -> None:
    results = three_link.results_dict()
    assert list(results) == ["repik_version", "experiment", "controls"]
    assert results["repik_version"] == repik.__version__
    assert results["experiment"] == tomllib.loads(THREE_LINK.read_text())
    assert list(results["controls"]) == ["pinv", "wpinv", "keep-orientation"]
    for name, entry in results["controls"].items():
        assert list(entry) == [
            "end_of_cycle",
            "drift",
            "max_joint_speed",
            "effort",
            "excess_effort",
            "cycle_change",
            "max_tracking_error",
            "feedback",
            "lbc_residual",
            "left_design_region_at_s",
            "limits",
            "error",
            "stopped_at_s",
        ]
        assert entry["error"] is None and entry["stopped_at_s"] is None
        sim = three_link.control(name).simulation
        assert entry["end_of_cycle"] == sim.end_of_cycle.tolist()
        assert all(type(x) is float for row in entry["end_of_cycle"] for x in row)
        assert all(type(x) is float for x in entry["drift"])
        for key in ("max_joint_speed", "lbc_residual"):
            assert type(entry[key]) is float
        for key in ("effort", "excess_effort", "cycle_change", "max_tracking_error"):
            assert len(entry[key]) == 3 and all(type(x) is float for x in entry[key])


def test_results_dict_round_trips_through_json_at_full_precision(
    three_link: ExperimentResult,
) -> None:
    results = three_link.results_dict()
    assert json.loads(json.dumps(results)) == results
    drift = json.loads(json.dumps(results))["controls"]["pinv"]["drift"]
    np.testing.assert_array_equal(drift, three_link.control("pinv").simulation.drift)


def test_results_dict_is_a_copy(three_link: ExperimentResult) -> None:
    three_link.results_dict()["experiment"]["path"]["cycles"] = 99
    assert three_link.experiment.raw["path"]["cycles"] == 3


# --- more robots -------------------------------------------------------------------------------

POSE = """
[robot]
kind = "planar"
joints = "RRRR"
lengths = [1.0, 1.0, 1.0, 1.0]
task = "pose"

[start]
q = [0.3, 0.9, 0.8, 0.6]

[path]
kind = "circle"
center = [0.04, 2.35]
direction = "cw"
cycles = 2

[[control]]
name = "pinv"
inverse = "pseudoinverse"

[[control]]
name = "fix-q2"
inverse = "augmented"
h = "q2"
"""


def test_a_pose_task_holds_the_orientation_and_the_augmented_inverse_returns() -> None:
    lines: list[str] = []
    result = run_experiment(parse_experiment(tomllib.loads(POSE)), progress=lines.append)
    pinv, fixed = result.controls
    assert result.experiment.manipulator.m == 3
    assert pinv.simulation.drift.min() > 1e-4 and pinv.lbc_residual > 1e-3
    assert fixed.simulation.drift.max() <= 1e-9 and fixed.lbc_residual <= 1e-9
    for control in result.controls:
        np.testing.assert_allclose(control.simulation.x[:, 2], 2.6, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fixed.simulation.q[:, 1], 0.9, rtol=0, atol=1e-9)
    assert len(lines) == 5 and all("\n" not in line for line in lines)
    tip = np.asarray(result.experiment.manipulator.fk(result.experiment.q0))
    assert lines[0] == (
        f"f(q0) = [{', '.join(f'{x:.6g}' for x in tip)}]; the path is "
        f"{result.experiment.path.length:.6g} m long, closed"
    )
    assert lines[1].startswith("pinv: simulating 2 cycle(s)") and "fix-q2" in lines[-1]


def test_offsets_and_gradients_and_full_weight_matrices() -> None:
    text = _edit(
        BASE_3R,
        "lengths = [1.0, 1.0, 1.0]",
        "lengths = [1.0, 1.0, 1.0]\noffsets = [0.0, 0.1, 0.0]",
    )
    text = _edit(text, 'inverse = "pseudoinverse"', WEIGHTS_FULL)
    text += '\n[[control]]\nname = "gradient"\ninverse = "augmented"\ngradient = [1, 1, 1]\n'
    experiment = parse_experiment(tomllib.loads(text))
    arm, weighted = experiment.manipulator, experiment.controls[0].inverse
    assert isinstance(arm, PlanarChain) and isinstance(weighted, WeightedPseudoinverse)
    np.testing.assert_array_equal(arm.offsets, [0.0, 0.1, 0.0])
    assert weighted.W.tolist() == [
        [2.0, 0.5, 0.0],
        [0.5, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ]
    G = experiment.controls[1].inverse(experiment.q0)
    np.testing.assert_allclose(G.sum(axis=0), 0.0, atol=1e-12)  # ∇hᵀG = 0 for h = q1 + q2 + q3


def test_two_redundant_degrees_take_lists_of_functions_or_gradients() -> None:
    text = _edit(BASE_3R, 'joints = "RRR"\n' + LENGTHS, 'joints = "RRRR"\nlengths = [1, 1, 1, 1]')
    text = _edit(text, Q, "q = [0.2, 1.0, 0.8, 0.5]")
    text = _edit(text, PINV, 'inverse = "augmented"\nh = ["q1", "q3 + q4"]')
    text += (
        '[[control]]\nname = "v"\ninverse = "augmented"\ngradient = [[1, 0, 0, 0], [0, 0, 1, 1]]\n'
    )
    by_h, by_gradient = (c.inverse for c in parse_experiment(tomllib.loads(text)).controls)
    q = np.array([0.3, 0.9, 0.7, 0.4])
    np.testing.assert_allclose(by_h(q), by_gradient(q), rtol=0, atol=1e-12)


def test_lbc_region_is_the_documented_box() -> None:
    experiment = load_experiment(THREE_LINK)
    box = lbc_region(experiment)
    np.testing.assert_allclose(box.lower, experiment.q0 - 0.1)
    np.testing.assert_allclose(box.upper, experiment.q0 + LBC_HALF_WIDTH)


def test_a_singularity_on_the_way_is_recorded_with_the_control_and_where() -> None:
    # A circle of radius 0.67 m outwards from f(q0), |f(q0)| = 2.24 m: it leaves the 3 m reach.
    text = _edit(BASE_3R, "center = [0.6, 1.7]", "center = [1.2, 2.65]")
    result = run_experiment(parse_experiment(tomllib.loads(text)))
    (failure,) = result.failures
    assert failure.name == "pinv" and failure.simulation is None
    assert failure.error is not None
    assert failure.error.startswith("control 'pinv': kinematic singularity")
    assert failure.stopped_at_s is not None and 0 < failure.stopped_at_s < 2 * np.pi * 0.67
    entry = result.results_dict()["controls"]["pinv"]
    assert entry["error"] == failure.error and entry["drift"] is None


def test_a_second_control_failing_keeps_the_first_controls_results() -> None:
    """The three-link example with a fourth control whose h is undefined for q1 < 0.19,
    which the circle reaches: the other three are complete and equal to a run without it."""
    text = THREE_LINK.read_text(encoding="utf-8") + (
        '\n[[control]]\nname = "undefined"\ninverse = "augmented"\n'
        'h = "q2*sqrt(q1 - 0.19)**3 + q3"\n'
    )
    result = run_experiment(parse_experiment(tomllib.loads(text)))
    assert [f.name for f in result.failures] == ["undefined"]
    assert "not finite at or just after s = " in str(result.control("undefined").error)
    alone = run_experiment(load_experiment(THREE_LINK))
    for name in ("pinv", "wpinv", "keep-orientation"):
        np.testing.assert_array_equal(
            result.control(name).simulation.end_of_cycle,
            alone.control(name).simulation.end_of_cycle,
        )
    table = run_table(result)
    assert "FAILED at s = " in table and "FAILED: control 'undefined'" in table


# --- bad files ---------------------------------------------------------------------------------

BASE_3R = """
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 1.0, 1.0]

[start]
q = [0.2, 1.0, 0.8]

[path]
kind = "circle"
center = [0.6, 1.7]
cycles = 1

[[control]]
name = "pinv"
inverse = "pseudoinverse"
"""

BASE_PPR = """
[robot]
kind = "ppr"

[start]
q = [0.0, 0.0, 0.0]

[path]
kind = "polygon"
vertices = [[4.0, 0.0], [4.0, 3.0], [1.0, 3.0]]

[[control]]
name = "direct"
inverse = "augmented"
gradient = [0.0, -0.9, 1.0]
"""

WEIGHTS_FULL = (
    'inverse = "weighted_pseudoinverse"\nweights = [[2.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0, 0, 1]]'
)
PINV = 'inverse = "pseudoinverse"'
WPINV = 'inverse = "weighted_pseudoinverse"'
CONTROL = '[[control]]\nname = "pinv"\n' + PINV + "\n"
LENGTHS = "lengths = [1.0, 1.0, 1.0]"
Q = "q = [0.2, 1.0, 0.8]"
CENTER = "center = [0.6, 1.7]"
VERTS = "[[4.0, 0.0], [4.0, 3.0], [1.0, 3.0]]"
AUG = "gradient = [0.0, -0.9, 1.0]"


def _edit(base: str, old: str, new: str) -> str:
    assert base.count(old) == 1, old
    return base.replace(old, new)


def _case(base: str, old: str, new: str, key: str, *also: str) -> Any:
    change = new.splitlines()[-1] if new else f"without {old.splitlines()[0]}"
    return pytest.param(_edit(base, old, new), key, also, id=f"{key} {change}"[:70])


BAD = [
    # sections
    _case(
        BASE_3R,
        "[start]",
        "[starts]",
        "[starts]",
        "unknown section",
        "valid sections: compare, control",
    ),
    _case(BASE_3R, '[robot]\nkind = "planar"', '[robot]\nkind = "planar"\n[extra]', "[extra]"),
    _case(BASE_PPR, '[robot]\nkind = "ppr"\n', "", "[robot]", "missing required"),
    _case(BASE_PPR, '[robot]\nkind = "ppr"\n', 'robot = "ppr"\n', "[robot]", "must be a table"),
    _case(BASE_PPR, "[start]\nq = [0.0, 0.0, 0.0]\n", "", "[start]", "missing required"),
    # [robot]
    _case(
        BASE_3R, 'kind = "planar"', 'kind = "scara"', "[robot].kind", "valid choices: planar, ppr"
    ),
    _case(BASE_3R, 'kind = "planar"\n', "", "[robot].kind", "missing required key"),
    _case(
        BASE_3R,
        LENGTHS,
        "lenghts = [1.0, 1.0, 1.0]",
        "[robot].lenghts",
        "valid keys: joints, kind, lengths, limits, offsets, task, velocity_limits",
    ),
    _case(
        BASE_PPR,
        'kind = "ppr"',
        'kind = "ppr"\njoints = "PPR"',
        "[robot].joints",
        "for a ppr robot",
        "valid keys: kind",
    ),
    _case(BASE_3R, 'joints = "RRR"', 'joints = "RXR"', "[robot].joints", "'R' or 'P'"),
    _case(BASE_3R, 'joints = "RRR"', 'joints = "rrr"', "[robot].joints"),
    _case(BASE_3R, 'joints = "RRR"', "joints = 3", "[robot].joints", "must be a string"),
    _case(BASE_3R, 'joints = "RRR"\n', "", "[robot].joints", "missing required key"),
    _case(
        BASE_3R,
        'joints = "RRR"\nlengths = [1.0, 1.0, 1.0]',
        'joints = "RR"\nlengths = [1.0, 1.0]',
        "[robot].joints",
        "redundant",
    ),
    _case(
        BASE_3R,
        LENGTHS,
        "lengths = [1.0, 1.0, 1.0]\ntask = 'pose'",
        "[robot].joints",
        "pose task needs more than 3",
    ),
    _case(BASE_3R, LENGTHS, "lengths = [1.0, 1.0]", "[robot].lengths", "3 numbers", "got 2"),
    _case(BASE_3R, LENGTHS, 'lengths = "1, 1, 1"', "[robot].lengths", "numbers"),
    _case(BASE_3R, LENGTHS, "lengths = [true, 1.0, 1.0]", "[robot].lengths"),
    _case(BASE_3R, LENGTHS, "lengths = [1.0, -1.0, 1.0]", "[robot].lengths", "≥ 0"),
    _case(BASE_3R, LENGTHS, "lengths = [1.0, nan, 1.0]", "[robot].lengths", "finite"),
    _case(
        BASE_3R,
        LENGTHS,
        "lengths = [1.0, 1.0, 1.0]\noffsets = [0.1]",
        "[robot].offsets",
        "3 numbers",
    ),
    _case(
        BASE_3R,
        LENGTHS,
        "lengths = [1.0, 1.0, 1.0]\ntask = 'orientation'",
        "[robot].task",
        "valid choices: position, pose",
    ),
    # [start]
    _case(BASE_3R, Q, "q = [0.2, 1.0]", "[start].q", "3 numbers", "got 2"),
    _case(BASE_3R, Q, "q = [[0.2, 1.0, 0.8]]", "[start].q", "shape (1, 3)"),
    _case(BASE_3R, Q, "q = [0.2, 1.0, 'x']", "[start].q"),
    _case(BASE_3R, Q, "q = [0.2, 1.0, 0.8]\nqdot = 0", "[start].qdot", "valid keys: q"),
    _case(BASE_3R, Q, "q = [0.2, 0.0, 0.0]", "[start].q", "kinematic singularity"),
    _case(BASE_3R, "q = [0.2, 1.0, 0.8]\n", "", "[start].q", "missing required key"),
    # [path]
    _case(
        BASE_3R,
        'kind = "circle"',
        'kind = "square"',
        "[path].kind",
        "valid choices: circle, polygon",
    ),
    _case(BASE_3R, "center = [0.6, 1.7]\n", "", "[path].center", "missing required key"),
    _case(BASE_3R, CENTER, "center = [0.6, 1.7, 0.0]", "[path].center", "2 numbers"),
    _case(
        BASE_PPR,
        'kind = "polygon"\nvertices = [[4.0, 0.0], [4.0, 3.0], [1.0, 3.0]]',
        'kind = "circle"\ncenter = [1.0, 0.0]',
        "[path].center",
        "radius is zero",
    ),
    _case(
        BASE_3R,
        CENTER,
        "center = [0.6, 1.7]\ndirection = 'clockwise'",
        "[path].direction",
        "valid choices: ccw, cw",
    ),
    _case(
        BASE_3R,
        CENTER,
        "center = [0.6, 1.7]\nvertices = [[0, 0]]",
        "[path].vertices",
        "for a circle path",
    ),
    _case(
        BASE_PPR,
        "vertices = " + VERTS,
        "center = [4.0, 0.0]",
        "[path].center",
        "for a polygon path",
    ),
    _case(BASE_PPR, "vertices = " + VERTS, "", "[path].vertices", "missing required key"),
    _case(
        BASE_PPR,
        "[1.0, 3.0]]",
        "[1.0, 3.0], [1.0, 0.0]]",
        "[path].vertices",
        "last vertex equals the start",
    ),
    _case(BASE_PPR, VERTS, "[[4.0, 0.0]]", "[path].vertices", "at least 3 distinct"),
    _case(
        BASE_PPR, VERTS, "[[4.0, 0.0], [4.0, 0.0], [4.0, 3.0]]", "[path].vertices", "zero length"
    ),
    _case(BASE_PPR, VERTS, "[[2.0, 0.0], [4.0, 0.0]]", "[path].vertices", "one line"),
    _case(
        BASE_PPR, VERTS, "[[4.0, 0.0, 0.0], [4.0, 3.0, 0.0]]", "[path].vertices", "[x, y] points"
    ),
    _case(BASE_PPR, VERTS, "[]", "[path].vertices", "non-empty"),
    _case(BASE_PPR, VERTS, "[[4.0, 0.0], [4.0]]", "[path].vertices"),
    _case(
        BASE_PPR,
        'kind = "polygon"',
        'kind = "polygon"\nstart = [1.1, 0.0]',
        "[path].start",
        "[start].q maps to (1, 0) but [path].start is (1.1, 0)",
    ),
    _case(
        BASE_PPR,
        'kind = "polygon"',
        'kind = "polygon"\nstart = [1.0]',
        "[path].start",
        "2 numbers",
    ),
    _case(BASE_3R, "cycles = 1", "cycles = 0", "[path].cycles", "integer ≥ 1"),
    _case(BASE_3R, "cycles = 1", "cycles = 1.5", "[path].cycles", "integer ≥ 1"),
    _case(BASE_3R, "cycles = 1", "cycles = true", "[path].cycles", "integer ≥ 1"),
    _case(BASE_3R, "cycles = 1", "speed = 0.0", "[path].speed", "positive"),
    _case(BASE_3R, "cycles = 1", "speed = 'fast'", "[path].speed", "positive"),
    _case(BASE_3R, "cycles = 1", "speed = inf", "[path].speed", "positive finite"),
    # [integrator]
    _case(
        BASE_3R,
        "[[control]]",
        "[integrator]\nmethod = 'Euler'\n[[control]]",
        "[integrator].method",
        "valid choices: BDF, DOP853",
    ),
    _case(
        BASE_3R,
        "[[control]]",
        "[integrator]\nrtol = -1e-9\n[[control]]",
        "[integrator].rtol",
        "positive",
    ),
    _case(
        BASE_3R,
        "[[control]]",
        "[integrator]\nmax_step = 0.1\n[[control]]",
        "[integrator].max_step",
        "valid keys: atol, method, rtol",
    ),
    _case(BASE_3R, "[robot]", "integrator = 1\n[robot]", "[integrator]", "must be a table"),
    # [[control]]
    _case(BASE_3R, CONTROL, "", "[[control]]", "at least one"),
    _case(
        _edit(BASE_3R, "[robot]", "control = []\n[robot]"),
        CONTROL,
        "",
        "[[control]]",
        "at least one",
    ),
    _case(BASE_3R, "[[control]]", "[control]", "[[control]]", "array of tables"),
    _case(BASE_3R, 'name = "pinv"\n', "", "control[1].name", "missing required key"),
    _case(BASE_3R, 'name = "pinv"', 'name = "my control"', "control[1].name", "letters, digits"),
    _case(BASE_3R, 'name = "pinv"', "name = 7", "control[1].name", "must be a string"),
    _case(
        BASE_3R,
        PINV,
        PINV + '\n[[control]]\nname = "pinv"\n' + PINV,
        "control[2].name",
        "duplicate control name 'pinv' (also control[1])",
    ),
    _case(
        BASE_3R,
        PINV,
        'inverse = "transpose"',
        "control[1].inverse",
        "valid choices: pseudoinverse, weighted_pseudoinverse, augmented",
    ),
    _case(BASE_3R, PINV + "\n", "", "control[1].inverse", "missing required key"),
    _case(
        BASE_3R,
        PINV,
        PINV + "\nweights = [1, 2, 3]",
        "control[1].weights",
        "for inverse 'pseudoinverse'",
    ),
    _case(BASE_3R, PINV, WPINV, "control[1].weights", "missing required key"),
    _case(
        BASE_3R, PINV, WPINV + "\nweights = [1, 2]", "control[1].weights", "shape (3,) or (3, 3)"
    ),
    _case(
        BASE_3R, PINV, WPINV + "\nweights = [1, -2, 3]", "control[1].weights", "positive definite"
    ),
    _case(BASE_3R, PINV, WPINV + '\nweights = ["1", 2, 3]', "control[1].weights", "numbers"),
    _case(
        BASE_3R, PINV, WPINV + "\nweights = [[1, 2, 3], [4, 5]]", "control[1].weights", "numbers"
    ),
    _case(
        BASE_3R,
        PINV,
        'inverse = "augmented"',
        "control[1]",
        "exactly one of h or gradient, got neither",
    ),
    _case(
        BASE_PPR, AUG, AUG + '\nh = "q3"', "control[1]", "exactly one of h or gradient, got both"
    ),
    _case(BASE_PPR, AUG, "gradient = [0.0, -0.9]", "control[1].gradient", "shape (3,)"),
    _case(BASE_PPR, AUG, "gradient = [0.0, 0.0, 0.0]", "control[1].gradient", "zero vector"),
    _case(
        BASE_PPR,
        AUG,
        "gradient = [0.0, 1.0, 1.0]",
        "control[1].gradient",
        "algorithmic singularity at the start",
    ),
    _case(BASE_PPR, AUG, 'h = "q3 +"', "control[1].h", "cannot parse"),
    _case(
        BASE_PPR,
        AUG,
        "h = \"__import__('os').system('echo hacked')\"",
        "control[1].h",
        "not allowed",
    ),
    _case(BASE_PPR, AUG, 'h = "q3.real"', "control[1].h", "not allowed"),
    _case(BASE_PPR, AUG, 'h = "(lambda: 1)()"', "control[1].h", "not allowed"),
    _case(BASE_PPR, AUG, 'h = "q4"', "control[1].h", "name 'q4' is not allowed"),
    _case(BASE_PPR, AUG, "h = 5", "control[1].h", "must be an expression in q1..q3"),
    _case(BASE_PPR, AUG, 'h = ["q1", "q2"]', "control[1].h", "r = 1"),
    _case(BASE_PPR, AUG, 'h = "2"', "control[1].h", "algorithmic singularity at the start"),
    _case(BASE_PPR, AUG, 'h = "sqrt(q3 - 1)"', "control[1].h", "not finite"),
    _case(
        BASE_PPR,
        AUG,
        AUG + "\nweights = [1, 1, 1]",
        "control[1].weights",
        "for inverse 'augmented'",
        "valid keys: feedback, gradient, h, inverse, name",
    ),
]


@pytest.mark.parametrize(("text", "key", "also"), BAD)
def test_bad_files_name_the_key_in_one_line(text: str, key: str, also: tuple[str, ...]) -> None:
    with pytest.raises(ExperimentError) as info:
        parse_experiment(tomllib.loads(text), "case.toml")
    message = str(info.value)
    assert message.startswith(f"case.toml: {key}: "), message
    assert info.value.key == key and info.value.source == "case.toml"
    assert "\n" not in message
    for fragment in also:
        assert fragment in message


def test_errors_from_deeper_down_keep_their_cause() -> None:
    text = _edit(BASE_PPR, "[1.0, 3.0]]", "[1.0, 3.0], [1.0, 0.0]]")
    with pytest.raises(ExperimentError) as info:
        parse_experiment(tomllib.loads(text))
    assert isinstance(info.value.__cause__, PathError)
    assert isinstance(info.value, InputError)
    assert str(info.value).startswith("<dict>: [path].vertices: the last vertex")


def test_a_file_that_is_not_toml(tmp_path: Path) -> None:
    file = tmp_path / "broken.toml"
    file.write_text('[robot]\nkind = "planar\n')
    with pytest.raises(ExperimentError, match=r"broken\.toml: invalid TOML: .*line 2") as info:
        load_experiment(file)
    assert "\n" not in str(info.value)


def test_a_file_that_is_not_text(tmp_path: Path) -> None:
    file = tmp_path / "binary.toml"
    file.write_bytes(b'kind = "\xff\xfe"\n')
    with pytest.raises(ExperimentError, match=r"binary\.toml: invalid TOML"):
        load_experiment(file)


def test_a_file_that_is_missing(tmp_path: Path) -> None:
    with pytest.raises(ExperimentError, match=r"nothing\.toml: cannot read the file"):
        load_experiment(tmp_path / "nothing.toml")


def test_a_document_that_is_not_a_table() -> None:
    with pytest.raises(ExperimentError, match="must be a table"):
        parse_experiment([1, 2, 3])  # type: ignore[arg-type]


def test_the_document_may_be_any_mapping() -> None:
    data = tomllib.loads(BASE_PPR)
    data["path"]["vertices"] = tuple(tuple(v) for v in data["path"]["vertices"])
    experiment = parse_experiment(data)
    assert isinstance(experiment, Experiment)
    assert experiment.raw["path"]["vertices"] == [[4.0, 0.0], [4.0, 3.0], [1.0, 3.0]]
    assert math.isclose(experiment.path.length, 12.0)


def test_paths_relative_to_the_start_equal_the_absolute_ones() -> None:
    """PPR from q = 0: f(q0) = (1, 0), so the square's vertices are offsets (3, 0), (3, 3),
    (0, 3); the 3R circle's centre is f(q0) + offset."""
    absolute = parse_experiment(tomllib.loads(BASE_PPR))
    text = _edit(BASE_PPR, f"vertices = {VERTS}", "vertex_offsets = [[3, 0], [3, 3], [0, 3]]")
    relative = parse_experiment(tomllib.loads(text))
    np.testing.assert_array_equal(relative.path.vertices, absolute.path.vertices)
    arm_3r = parse_experiment(tomllib.loads(BASE_3R))
    offset = np.array([0.6, 1.7]) - arm_3r.manipulator.fk(arm_3r.q0)
    text = _edit(BASE_3R, CENTER, f"center_offset = [{float(offset[0])!r}, {float(offset[1])!r}]")
    circle = parse_experiment(tomllib.loads(text)).path
    np.testing.assert_allclose(circle.center, arm_3r.path.center, rtol=0, atol=1e-15)
    assert circle.radius == pytest.approx(arm_3r.path.radius, rel=1e-15)


def test_a_circle_radius_moves_the_centre_along_its_direction_from_the_start() -> None:
    plain = parse_experiment(tomllib.loads(BASE_3R))
    p0 = plain.manipulator.fk(plain.q0)
    towards = (np.array([0.6, 1.7]) - p0) / np.linalg.norm(np.array([0.6, 1.7]) - p0)
    for radius in (0.05, 0.3, 1.2):
        circle = parse_experiment(
            tomllib.loads(_edit(BASE_3R, CENTER, f"{CENTER}\nradius = {radius}"))
        ).path
        assert circle.radius == pytest.approx(radius, rel=1e-14)
        np.testing.assert_allclose(circle.center, p0 + radius * towards, rtol=0, atol=1e-14)
        assert circle.direction == plain.path.direction
    # in 3-D the centre stays in the circle's plane: the Panda's circle of 0.1 m at 0.05 m
    text = (EXAMPLES / "panda_circle.toml").read_text(encoding="utf-8")
    text = text.replace("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 0.0, 1.0]\nradius = 0.05")
    small = parse_experiment(tomllib.loads(text)).path
    start = np.array([0.473724040111762, 0.0, 0.515513206152051])
    np.testing.assert_allclose(small.center, start - [0.05, 0.0, 0.0], rtol=0, atol=1e-12)
    assert small.radius == pytest.approx(0.05, rel=1e-12)
    for bad in ("0.0", "-0.1", '"big"', "1e-12"):
        with pytest.raises(ExperimentError, match=r"\[path\]\.radius"):
            parse_experiment(tomllib.loads(_edit(BASE_3R, CENTER, f"{CENTER}\nradius = {bad}")))


@pytest.mark.parametrize(
    ("base", "old", "new", "key"),
    [
        (BASE_3R, CENTER, CENTER + "\ncenter_offset = [0.1, 0.0]", "both"),
        (BASE_3R, CENTER, "", r"missing required key \(or center_offset"),
        (BASE_3R, CENTER, "center_offset = [0.0, 0.0]", "is zero"),
        (BASE_PPR, f"vertices = {VERTS}", "", r"missing required key \(or vertex_offsets"),
    ],
)
def test_relative_and_absolute_keys_exclude_each_other(
    base: str, old: str, new: str, key: str
) -> None:
    with pytest.raises(ExperimentError, match=key):
        parse_experiment(tomllib.loads(_edit(base, old, new)))
