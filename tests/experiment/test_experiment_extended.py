"""``inverse = "extended_jacobian"`` in experiment files: ``repik run`` and ``repik drift``
(compiled by ``repik.fast`` for r = 1, the NumPy path for r > 1), the ``reference`` of
``r > 1`` arms defaulting to the start, and bad input ending with exit 2 and one line."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.experiment import load_experiment, parse_experiment, run_experiment
from repik.experiment.check import parse_check
from repik.inverses import ExtendedJacobianInverse
from repik.repeatability.lie_bracket import check_lie_bracket

ROOT = Path(__file__).resolve().parents[2]
CENTERING = "-0.5*((q1 - 0.2)**2 + (q2 - 1.0)**2 + (q3 - 0.8)**2)"
PLANAR = f"""\
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 1.0, 1.0]

[start]
q = [0.2, 1.0, 0.8]

[path]
kind = "circle"
center_offset = [-0.33, -0.34]
cycles = 2

[[control]]
name = "pinv"
inverse = "pseudoinverse"

[[control]]
name = "centering"
inverse = "extended_jacobian"
objective = "{CENTERING}"
"""
FOUR = (
    PLANAR.replace('"RRR"', '"RRRR"')
    .replace("[1.0, 1.0, 1.0]", "[1.0, 0.8, 0.6, 0.5]")
    .replace("[0.2, 1.0, 0.8]", "[0.3, 0.9, 0.7, -0.5]")
)


def test_run_holds_the_constraint_and_closes() -> None:
    result = run_experiment(parse_experiment(tomllib.loads(PLANAR), "planar.toml"))
    sim = result.simulations["centering"]
    assert isinstance(sim.inverse, ExtendedJacobianInverse)
    assert sim.h_variation is not None and sim.h_variation[0] < 1e-10
    assert np.all(sim.drift < 1e-9) and result.simulations["pinv"].drift[-1] > 1e-3


def test_r_above_one_takes_the_start_as_reference_unless_given() -> None:
    q0 = [0.3, 0.9, 0.7, -0.5]
    experiment = parse_experiment(tomllib.loads(FOUR), "four.toml")
    inverse = experiment.controls[1].inverse
    assert isinstance(inverse, ExtendedJacobianInverse)
    np.testing.assert_array_equal(inverse.reference, q0)
    given = FOUR + "reference = [0.3, 0.9, 0.7, -0.4]\n"
    inverse = parse_experiment(tomllib.loads(given), "four.toml").controls[1].inverse
    assert isinstance(inverse, ExtendedJacobianInverse)
    np.testing.assert_array_equal(inverse.reference, [0.3, 0.9, 0.7, -0.4])


def test_drift_runs_it(tmp_path: Path) -> None:
    file = tmp_path / "planar.toml"
    file.write_text(PLANAR + '\n[integrator]\nmethod = "rk4"\nsteps_per_cycle = 100\n')
    out = tmp_path / "drift"
    args = ["--starts", "2", "--cycles", "1", "--control", "centering", "--no-figures"]
    assert main(["drift", str(file), *args, "--out", str(out)]) == 0
    data = json.loads((out / "results.json").read_text())
    assert data["controls"]["centering"]["completed"] == 2
    with np.load(out / "drift.npz") as arrays:
        assert np.all(arrays["drift"] < 1e-6)  # rk4's error at 100 steps per cycle


def test_the_panda_example_parses() -> None:
    experiment = load_experiment(ROOT / "examples" / "panda_extended.toml")
    inverse = experiment.controls[1].inverse
    assert isinstance(inverse, ExtendedJacobianInverse)
    assert float(np.abs(inverse.constraint(experiment.q0)).max()) == 0.0  # started at rest


BAD = [
    (PLANAR, CENTERING, "a*q1 + q2", "control[2].objective", "name 'a' is not allowed"),
    (PLANAR, CENTERING, "q1 + q5", "control[2].objective", "name 'q5' is not allowed"),
    (PLANAR, CENTERING, "2.0", "control[2].objective", "must depend on q1..q3"),
    (PLANAR, CENTERING, "q1 +", "control[2].objective", "cannot parse"),
    (PLANAR, CENTERING, "abs(q1) + q2**2", "control[2].objective", "not twice differentiable"),
    (PLANAR, f'"{CENTERING}"', "3.0", "control[2].objective", "must be an expression"),
    (PLANAR, f'"{CENTERING}"\n', '"q1"\nreference = [0, 0, 0]\n', "reference", "only for r > 1"),
    (FOUR, f'"{CENTERING}"\n', '"q1*q2"\nreference = [0, 0]\n', "reference", "list of 4"),
    (PLANAR, f'objective = "{CENTERING}"\n', "", "control[2].objective", "missing required"),
    (PLANAR, f'"{CENTERING}"\n', '"q1"\nh = "q2"\n', "control[2]", "unknown key"),
]


@pytest.mark.parametrize(("text", "old", "new", "key", "message"), BAD)
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    text: str,
    old: str,
    new: str,
    key: str,
    message: str,
) -> None:
    assert old in text
    file = tmp_path / "case.toml"
    file.write_text(text.replace(old, new))
    out = tmp_path / "never"
    assert main(["run", str(file), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert key in err and message in err, err
    assert not out.exists()


def test_check_files_take_it_and_find_it_repeatable() -> None:
    check = parse_check(
        {
            "robot": {"kind": "ppr"},
            "region": {"lower": [0.0, 0.0, -0.3], "upper": [1.0, 1.0, 0.3]},
            "inverse": {"inverse": "extended_jacobian", "objective": "-0.5*(q1**2 + q3**2)"},
        }
    )
    assert isinstance(check.inverse, ExtendedJacobianInverse)
    assert check_lie_bracket(check.inverse, check.region, samples=64).repeatable
