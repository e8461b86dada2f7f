"""Joint limits in experiment files: ``[robot] limits``/``velocity_limits``, ``[limits]
stop``, the ``limits`` block of every control, the run table, bad input, and the
Panda's cycles-to-fault example."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.experiment import ExperimentError, load_experiment, parse_experiment, run_experiment
from repik.report.table import run_table
from repik.simulation import simulate

ROOT = Path(__file__).resolve().parents[2]
UNTIL_LIMIT = ROOT / "examples" / "panda_until_limit.toml"

BASE = """
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 1.0, 1.0]
limits = [[-1, 1], [0.9, 2.5], [-0.5, 2]]
velocity_limits = [2, 2, 0.65]

[start]
q = [0.2, 1.0, 0.8]

[path]
kind = "circle"
center = [0.6, 1.7]
cycles = 4

[[control]]
name = "pinv"
inverse = "pseudoinverse"

[[control]]
name = "keep"
inverse = "augmented"
h = "q1 + q2 + q3"
"""


def parse(text: str):  # type: ignore[no-untyped-def]
    return parse_experiment(tomllib.loads(text), "lim.toml")


def test_limits_are_read_and_replace_the_arms_own() -> None:
    experiment = parse(BASE)
    arm = experiment.manipulator
    assert arm.position_limits.tolist() == [[-1, 1], [0.9, 2.5], [-0.5, 2]]
    assert arm.velocity_limits is not None and arm.velocity_limits.tolist() == [2, 2, 0.65]
    assert experiment.stop_at_limit
    wide = f"\n[robot]\nlimits = {[[-2.5, 2.5]] * 7}\n"
    narrowed = UNTIL_LIMIT.read_text().replace("\n[robot]\n", wide)
    panda = parse_experiment(tomllib.loads(narrowed), "panda.toml")
    assert panda.manipulator.position_limits.tolist() == [[-2.5, 2.5]] * 7
    assert panda.manipulator.velocity_limits.tolist() == [2.175] * 4 + [2.61] * 3


def test_each_control_reports_its_limits_and_the_table_says_where_it_stopped() -> None:
    result = run_experiment(parse(BASE))
    data = json.loads(json.dumps(result.results_dict(), allow_nan=False))
    pinv, keep = data["controls"]["pinv"], data["controls"]["keep"]
    keys = {"first_violation", "stopped_by", "min_position_margin", "max_velocity_ratio"}
    assert set(pinv["limits"]) == keys
    first = pinv["limits"]["first_violation"]
    assert first is not None and first["kind"] == "velocity" and first["joint"] == "q3"
    assert first["cycle"] == 1 and first["bound"] in ("lower", "upper")
    # the file says where the run stopped, though the first crossing was a speed one
    stop = pinv["limits"]["stopped_by"]
    assert stop is not None and (stop["kind"], stop["joint"], stop["bound"]) == (
        "position",
        "q2",
        "lower",
    )
    assert stop["cycle"] == 3 and keep["limits"]["stopped_by"] is None
    # pinv crosses q2's lower bound in cycle 3 and stops: two cycles of drift.
    assert len(pinv["drift"]) == 2 and len(pinv["end_of_cycle"]) == 2
    assert len(keep["drift"]) == 4
    assert keep["limits"]["min_position_margin"] > 0
    table = run_table(result)
    assert (
        "limits: pinv: STOPPED at the lower position limit of q2 in cycle 3" in table
        and "after 2 complete cycle(s)" in table
    )
    assert "limits: keep: " in table and "STOPPED" not in table.split("limits: keep: ")[1]


def test_stop_false_runs_every_cycle_and_records_the_crossing() -> None:
    text = BASE.replace("[[control]]", "[limits]\nstop = false\n\n[[control]]", 1)
    experiment = parse(text)
    assert not experiment.stop_at_limit
    result = run_experiment(experiment)
    pinv = result.results_dict()["controls"]["pinv"]
    assert len(pinv["drift"]) == 4
    assert pinv["limits"]["min_position_margin"] < 0
    assert "ran on" in run_table(result)
    stopped = run_experiment(parse(BASE)).results_dict()["controls"]["pinv"]
    np.testing.assert_allclose(stopped["end_of_cycle"], pinv["end_of_cycle"][:2], atol=1e-12)


def test_an_arm_without_limits_reports_nulls() -> None:
    lines = [line for line in BASE.splitlines() if "limits" not in line]
    result = run_experiment(parse("\n".join(lines)).with_cycles(1))
    for block in result.results_dict()["controls"].values():
        assert block["limits"] == {
            "first_violation": None,
            "stopped_by": None,
            "min_position_margin": None,
            "max_velocity_ratio": None,
        }
    assert "limits:" not in run_table(result)


LIMITS = "limits = [[-1, 1], [0.9, 2.5], [-0.5, 2]]"
SPEEDS = "velocity_limits = [2, 2, 0.65]"
BAD = [
    (LIMITS, "limits = [[-1, 1], [0.9, 2]]", "[robot].limits", "3 rows [lower, upper]"),
    (LIMITS, "limits = [[-1, 1], [2, 0.9], [-0.5, 2]]", "[robot].limits", "q2: lower 2"),
    (LIMITS, 'limits = "wide"', "[robot].limits", "numbers"),
    (LIMITS, "limits = [[-1, 1], [0.9, nan], [-0.5, 2]]", "[robot].limits", "finite"),
    (SPEEDS, "velocity_limits = [2, 0, 1]", "[robot].velocity_limits", "q2: must be > 0"),
    (SPEEDS, "velocity_limits = [2, 2]", "[robot].velocity_limits", "3 numbers"),
    (LIMITS, "limits = [[-1, 1], [1.5, 2], [-0.5, 2]]", "[start].q", "outside its joint limits"),
    ("[[control]]", '[limits]\nstop = "no"\n[[control]]', "[limits].stop", "true or false"),
    ("[[control]]", "[limits]\nhalt = true\n[[control]]", "[limits].halt", "unknown key"),
]


@pytest.mark.parametrize(("old", "new", "key", "fragment"), BAD)
def test_bad_limits_name_the_key_in_one_line(old: str, new: str, key: str, fragment: str) -> None:
    with pytest.raises(ExperimentError) as info:
        parse(BASE.replace(old, new, 1))
    message = str(info.value)
    assert message.startswith(f"lim.toml: {key}: "), message
    assert fragment in message and "\n" not in message


@pytest.mark.parametrize(("old", "new", "key", "fragment"), [BAD[1], BAD[4], BAD[7]])
def test_bad_limits_exit_2_from_the_command_line_and_write_nothing(
    tmp_path: Path, old: str, new: str, key: str, fragment: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace(old, new, 1))
    out = tmp_path / "never"
    result = subprocess.run(
        [sys.executable, "-m", "repik.cli", "run", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2, result.stderr
    assert key in result.stderr and fragment in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert not out.exists()


def test_run_writes_the_limits_margin_figure(tmp_path: Path) -> None:
    path = tmp_path / "lim.toml"
    path.write_text(BASE.replace("cycles = 4", "cycles = 1"))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out)]) == 0
    assert (out / "limits_margin.png").stat().st_size > 0 and (out / "limits_margin.svg").exists()
    data = json.loads((out / "results.json").read_text())
    assert data["controls"]["keep"]["limits"]["first_violation"]["kind"] == "velocity"


def test_the_panda_pseudoinverse_faults_at_cycle_52() -> None:
    experiment = load_experiment(UNTIL_LIMIT)
    assert experiment.stop_at_limit and experiment.cycles == 60
    settings = experiment.integrator
    result = simulate(
        experiment.control("pinv").inverse,
        experiment.path,
        experiment.q0,
        cycles=experiment.cycles,
        speed=experiment.speed,
        rtol=settings.rtol,
        atol=settings.atol,
    )
    assert result.limits is not None and result.limits.stopped_by is not None
    hit = result.limits.stopped_by
    assert (hit.cycle, hit.joint, hit.bound) == (52, "q2", "lower")
    assert result.cycles == 51 and result.drift[0] == pytest.approx(0.0542, abs=1e-4)


def test_drift_maps_give_each_start_its_cycles_to_a_limit(tmp_path: Path) -> None:
    from repik.experiment.drift import drift_map
    from repik.report.table import drift_table
    from repik.simulation import integrate_batch

    text = BASE.replace(
        "[[control]]", '[integrator]\nmethod = "rk4"\nsteps_per_cycle = 200\n\n[[control]]', 1
    )
    experiment = parse(text).with_cycles(3)
    starts = experiment.q0 + np.array([[0.0, 0.0, 0.0], [0.02, -0.01, 0.0], [0.0, 0.3, 0.0]])
    result = drift_map(experiment, starts, mode="relative", controls=["pinv"], backend="numpy")
    cycles = result.arrays()["cycles_to_limit"][0]
    pinv = result.control("pinv")
    batch = integrate_batch(
        experiment.control("pinv").inverse,
        experiment.path,
        starts,
        cycles=3,
        steps_per_cycle=200,
        backend="numpy",
        relative=True,
        record_steps=True,
    )
    assert batch.q_steps is not None
    low, high = experiment.manipulator.position_limits.T
    beyond = np.any((batch.q_steps[:, 1:] < low) | (batch.q_steps[:, 1:] > high), axis=-1)
    first_cycle = np.where(beyond.any(axis=1), np.argmax(beyond, axis=1) // 200 + 1, np.nan)
    np.testing.assert_array_equal(cycles, first_cycle)
    assert cycles[0] == 3  # the start of the file crosses q2's bound in cycle 3
    summary = result.results_dict()["controls"]["pinv"]["cycles_to_limit"]
    reached = first_cycle[np.isfinite(first_cycle)]
    assert summary["reached"] == reached.size
    assert summary["median"] == pytest.approx(float(np.median(reached)))
    assert summary["min"] == float(reached.min())
    assert "cross a position limit within 3 cycle(s)" in drift_table(result)
    assert pinv.cycles_to_limit is not None


def test_the_limits_blocks_match_the_results_schema() -> None:
    import jsonschema

    from repik.report.results import results_schema

    schema = results_schema()
    limits = {"$ref": "#/$defs/limits", "$defs": schema["$defs"]}
    text = BASE.replace("[[control]]", "[limits]\nstop = false\n\n[[control]]", 1)
    result = run_experiment(parse(text).with_cycles(3))
    for block in result.results_dict()["controls"].values():
        jsonschema.validate(json.loads(json.dumps(block["limits"])), limits)
    bad = {"first_violation": {"cycle": 0}, "min_position_margin": 0.1, "max_velocity_ratio": 0.2}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, limits)
