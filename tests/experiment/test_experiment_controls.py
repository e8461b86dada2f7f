"""The damped and posture controls in experiment, check and design files."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.experiment import (
    ExperimentError,
    load_experiment,
    parse_experiment,
    run_experiment,
)
from repik.experiment.check import parse_check
from repik.experiment.design_file import parse_design_spec as parse_design
from repik.experiment.schema import MINIMAL
from repik.inverses import DampedPseudoinverse, PostureInverse

ROOT = Path(__file__).resolve().parents[2]
PEERS = ROOT / "examples" / "panda_peers.toml"


def test_the_example_reads_its_three_controls() -> None:
    experiment = load_experiment(PEERS)
    pinv, dls, posture = (c.inverse for c in experiment.controls)
    assert pinv.exact and not pinv.affine
    assert isinstance(dls, DampedPseudoinverse) and dls.damping == 0.01
    assert isinstance(posture, PostureInverse) and posture.gain == 10.0
    np.testing.assert_array_equal(posture.rest, experiment.q0)  # rest defaults to the start
    assert posture.weights is None
    np.testing.assert_allclose(experiment.speed * experiment.cycles, 3 * 2 * np.pi * 0.1)


def _with_control(extra: str) -> dict:  # type: ignore[type-arg]
    return tomllib.loads(MINIMAL["run"] + '\n[[control]]\nname = "c"\n' + extra)


def test_rest_and_weights_are_read() -> None:
    text = 'inverse = "posture"\ngain = 2\nrest = [0.1, 0.2, 0.3]\nweights = [1.0, 2.0, 3.0]\n'
    posture = parse_experiment(_with_control(text)).controls[1].inverse
    assert isinstance(posture, PostureInverse)
    np.testing.assert_array_equal(posture.rest, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(posture.weights, np.diag([1.0, 2.0, 3.0]))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('inverse = "posture"\ngain = -1.0\n', "control[2].gain: must be in [1e-06, 1e+06]"),
        ('inverse = "posture"\ngain = 1.0\nrest = [0.0, 1.0]\n', "control[2].rest: must be a"),
        ('inverse = "posture"\n', "control[2].gain: missing required key"),
        ('inverse = "damped_pseudoinverse"\ndamping = 0.0\n', "control[2].damping: must be in"),
        ('inverse = "damped_pseudoinverse"\ndamping = -1\n', "control[2].damping: must be in"),
        ('inverse = "damped_pseudoinverse"\nlambda = 0.1\n', "control[2].lambda: unknown key"),
    ],
)
def test_bad_parameters_exit_2_with_one_line_and_no_files(
    extra: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "bad.toml"
    file.write_text(MINIMAL["run"] + '\n[[control]]\nname = "c"\n' + extra, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(file), "--out", str(out)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and str(file) in error and message in error, error
    assert not out.exists()


def test_check_and_design_files_refuse_the_affine_posture() -> None:
    check = tomllib.loads(MINIMAL["check"].replace('"pseudoinverse"', '"posture"'))
    with pytest.raises(
        ExperimentError, match=r"\[inverse\].inverse: 'posture' is an affine control"
    ):
        parse_check(check)
    design = tomllib.loads(MINIMAL["design"] + '\n[desired]\ninverse = "posture"\ngain = 1.0\n')
    with pytest.raises(
        ExperimentError, match=r"\[desired\].inverse: 'posture' is an affine control"
    ):
        parse_design(design)
    damped = MINIMAL["check"].replace('"pseudoinverse"', '"damped_pseudoinverse"\ndamping = 0.1')
    assert isinstance(parse_check(tomllib.loads(damped)).inverse, DampedPseudoinverse)


def test_run_gives_no_bracket_residual_for_the_affine_posture() -> None:
    text = 'inverse = "posture"\ngain = 5.0\n'
    result = run_experiment(parse_experiment(_with_control(text)))
    summary = result.results_dict()["controls"]
    assert summary["c"]["lbc_residual"] is None and summary["c"]["error"] is None
    assert summary["pinv"]["lbc_residual"] > 0.1  # the pseudoinverse's is still measured
    assert summary["c"]["drift"][0] < summary["pinv"]["drift"][0]
