"""The measures in experiment files: ``[compare] desired``, the per-cycle keys of
results.json against the schema, and their quantiles in drift maps."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from repik.cli import main
from repik.experiment import ExperimentError, parse_experiment, run_experiment
from repik.experiment.drift import drift_map
from repik.inverses import WeightedPseudoinverse
from repik.report.results import results_schema
from repik.report.table import drift_table, run_table

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "three_link_circle.toml"
FIXED = '[integrator]\nmethod = "rk4"\nsteps_per_cycle = 120\n\n'
KEYS = ("effort", "excess_effort", "cycle_change", "max_tracking_error")


def text(compare: str = "", integrator: str = FIXED, cycles: int = 2) -> str:
    base = EXAMPLE.read_text()
    base = base[: base.index("[integrator]")] + base[base.index("[[control]]") :]
    base = base.replace("cycles = 3", f"cycles = {cycles}")
    return base.replace("[[control]]", integrator + compare + "[[control]]", 1)


WPINV = (
    '[compare]\ndesired = { inverse = "weighted_pseudoinverse", weights = [1.0, 2.0, 3.0] }\n\n'
)


def test_the_desired_inverse_of_compare_measures_the_excess() -> None:
    plain = run_experiment(parse_experiment(tomllib.loads(text()), "3r.toml"))
    experiment = parse_experiment(tomllib.loads(text(WPINV)), "3r.toml")
    assert isinstance(experiment.desired, WeightedPseudoinverse)
    compared = run_experiment(experiment)
    for result in (plain, compared):
        schema = {"$ref": "#/$defs/measures", "$defs": results_schema()["$defs"]}
        for block in result.results_dict()["controls"].values():
            jsonschema.validate(json.loads(json.dumps(block, allow_nan=False)), schema)
            assert all(len(block[key]) == 2 for key in KEYS)
    before, after = plain.results_dict()["controls"], compared.results_dict()["controls"]
    assert before["pinv"]["excess_effort"][0] == 0.0 < after["pinv"]["excess_effort"][0]
    assert after["wpinv"]["excess_effort"][0] == 0.0 < before["wpinv"]["excess_effort"][0]
    assert after["wpinv"]["effort"] == before["wpinv"]["effort"]
    assert "effort" in run_table(compared) and "excess vs weighted_pseudoinverse" in run_table(
        compared
    )


def test_a_schema_violation_is_caught() -> None:
    schema = {"$ref": "#/$defs/measures", "$defs": results_schema()["$defs"]}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"effort": [1.0], "excess_effort": [-1.0]}, schema)


@pytest.mark.parametrize(
    ("compare", "key", "fragment"),
    [
        (
            '[compare]\ndesired = { inverse = "nope" }\n',
            "[compare].desired.inverse",
            "valid choices",
        ),
        (
            '[compare]\ndesired = { inverse = "pseudoinverse", weights = [1, 2, 3] }\n',
            "[compare].desired.weights",
            "unknown key for inverse 'pseudoinverse'",
        ),
        (
            '[compare]\ndesired = { inverse = "augmented", h = "q1 +" }\n',
            "[compare].desired.h",
            "",
        ),
        ("[compare]\nwanted = 1\n", "[compare].wanted", "valid keys: desired"),
        ('[compare]\ndesired = "pseudoinverse"\n', "[compare].desired", "must be a table"),
    ],
)
def test_bad_compare_tables_name_the_key(compare: str, key: str, fragment: str) -> None:
    with pytest.raises(ExperimentError) as info:
        parse_experiment(tomllib.loads(text(compare + "\n")), "3r.toml")
    message = str(info.value)
    assert message.startswith(f"3r.toml: {key}: ") and fragment in message
    assert "\n" not in message


def test_a_bad_compare_table_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text('[compare]\ndesired = { inverse = "nope" }\n\n'))
    assert main(["run", str(path), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[compare].desired.inverse" in err
    assert not (tmp_path / "never").exists()


def test_drift_maps_give_the_quantiles_of_the_measures() -> None:
    experiment = parse_experiment(tomllib.loads(text(WPINV)), "3r.toml")
    result = drift_map(experiment, count=6, backend="numpy")
    arrays = result.arrays()
    summary = result.results_dict()["controls"]
    for i, control in enumerate(result.controls):
        done = control.completed
        assert control.measures is not None
        for key in KEYS:
            assert arrays[key].shape == (3, 6, 2)
            values = arrays[key][i][done]
            np.testing.assert_allclose(summary[control.name][key]["median"], np.median(values, 0))
            assert summary[control.name][key]["max"] == values.max(axis=0).tolist()
    ends = np.concatenate([result.starts[:, None], result.controls[0].end_of_cycle], axis=1)
    np.testing.assert_allclose(
        arrays["cycle_change"][0], np.linalg.norm(np.diff(ends, axis=1), axis=-1)
    )
    assert summary["wpinv"]["excess_effort"]["max"] == [0.0, 0.0]
    assert "effort" in drift_table(result)
