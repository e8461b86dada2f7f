"""Expression paths and task-space feedback in experiment files: ``repik run``, ``repik
drift``, and every bad input ending with exit 2, one line naming the file and the key,
and nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.experiment import load_experiment, run_experiment
from repik.experiment.drift import drift_map
from repik.simulation.expression_path import ExpressionPath

ROOT = Path(__file__).resolve().parents[2]
FIGURE8 = ROOT / "examples" / "panda_figure8.toml"


def short(tmp_path: Path, text: str | None = None) -> Path:
    """The figure-eight example over one cycle (or ``text``), written to ``tmp_path``."""
    body = FIGURE8.read_text() if text is None else text
    file = tmp_path / "case.toml"
    file.write_text(body.replace("cycles = 5", "cycles = 1"))
    return file


def test_the_example_parses_into_an_expression_path() -> None:
    experiment = load_experiment(FIGURE8)
    path = experiment.path
    assert isinstance(path, ExpressionPath)
    assert path.period == 4.0 and experiment.speed == pytest.approx(path.length / 4.0)
    assert [c.feedback for c in experiment.controls] == [0.0, 10.0, 0.0, 10.0]


def test_run_reports_drift_tracking_error_and_feedback(tmp_path: Path) -> None:
    experiment = load_experiment(short(tmp_path))
    result = run_experiment(experiment)
    controls = result.results_dict()["controls"]
    assert controls["pinv"]["drift"][0] > 1e-2
    assert controls["pinv-feedback"]["drift"][0] == pytest.approx(controls["pinv"]["drift"][0])
    assert controls["hold-q3"]["drift"][0] < 1e-10
    assert controls["hold-q3-feedback"]["drift"][0] < 1e-10
    assert (
        controls["hold-q3-feedback"]["feedback"] == 10.0 and controls["hold-q3"]["feedback"] == 0
    )
    for name in ("pinv", "hold-q3"):
        assert max(controls[f"{name}-feedback"]["max_tracking_error"]) < max(
            controls[name]["max_tracking_error"]
        )


def test_drift_map_takes_expression_paths(tmp_path: Path) -> None:
    text = FIGURE8.read_text()
    cut = text.index('[[control]]\nname = "pinv-feedback"')
    text = text[:cut] + '[[control]]\nname = "hold-q3"\ninverse = "augmented"\nh = "q3"\n'
    adaptive = 'method = "DOP853"\nrtol = 1e-12\natol = 1e-12\n'
    assert adaptive in text  # fixed RK4 steps here; adaptive runs: tests/simulation
    text = text.replace(adaptive, 'method = "rk4"\nsteps_per_cycle = 400\n')
    experiment = load_experiment(short(tmp_path, text))
    result = drift_map(experiment, count=3, seed=1, backend="numpy")
    pinv, hold = result.controls
    assert np.all(pinv.drift[:, 0] > 1e-2)
    assert np.all(hold.drift[:, 0] < 1e-8)


BAD = [
    ('"0.02*(1 - cos(2*pi*t))"]', '"0.02*(1 - cos(2*pi*t)) + 0.01*t"]', "[path].offset", "close"),
    ('"0.1*sin(4*pi*t)"]', '"0.1*sin(4*pi*t) + q1"]', "[path].rotation", "name 'q1'"),
    ('"0.1*sin(4*pi*t)"]', '"abs(0.1*sin(4*pi*t))"]', "[path].rotation", "not differentiable"),
    ('"0.1*sin(2*pi*t)", "0.05', '"0.1*cos(2*pi*t)", "0.05', "[path].offset", "start pose"),
    ("period = 4.0 ", "speed = 1.0\nperiod = 4.0 ", "[path].speed", "unknown key"),
    ("period = 4.0 ", "period = -4.0 ", "[path].period", "positive"),
    ('offset = ["0.1*sin(2*pi*t)", ', "offset = [", "[path].offset", "needs 3 expressions"),
    ('task = "pose" ', 'task = "position" ', "[path].rotation", "no orientation rows"),
    ("feedback = 10.0", "feedback = -1.0", "control[2].feedback", "must be in"),
    (
        "rtol = 1e-12\natol = 1e-12",
        "steps_per_cycle = 100",
        "control[2].feedback",
        "adaptive [integrator]",
    ),
]


@pytest.mark.parametrize(("old", "new", "key", "message"), BAD)
def test_bad_expression_files_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, key: str, message: str
) -> None:
    text = FIGURE8.read_text()
    assert old in text
    text = text.replace(old, new, 1)
    if "steps_per_cycle" in new:
        text = text.replace('method = "DOP853"', 'method = "rk4"')
    file = short(tmp_path, text)
    out = tmp_path / "never"
    assert main(["run", str(file), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(file) in err or file.name in err
    assert key in err and message in err, err
    assert not out.exists()


def test_run_writes_results_for_the_expression_example(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = FIGURE8.read_text()
    cut = text.index('[[control]]\nname = "pinv-feedback"')
    file = short(tmp_path, text[:cut])
    out = tmp_path / "out"
    assert main(["run", str(file), "--out", str(out), "--quiet"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["experiment"]["path"]["kind"] == "expression"
    assert results["controls"]["pinv"]["feedback"] == 0.0
