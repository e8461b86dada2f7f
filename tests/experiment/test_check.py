"""``repik check``: the repeatability report of any inverse over a region.

Verdicts against known answers (the 3R pseudoinverse drifts, ``h = q1 + q2 + q3``
does not), the PPR residual statistics against an independent evaluation and the
closed form, singular points counted and left out, the CLI end to end, and bad files
(exit 2, one line, nothing written).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest

from closed_forms import ppr_pseudoinverse_residual
from repik.cli import main
from repik.experiment.check import CheckReport, load_check, parse_check, run_check
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.manipulators.planar import ppr_arm
from repik.region import Box
from repik.repeatability.lie_bracket import bracket_residuals, check_lie_bracket

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "ppr_check.toml"
PLANAR = {"kind": "planar", "joints": "RRR", "lengths": [1.0, 1.0, 1.0]}
REGION_3R = {"lower": [0.0, 0.5, 0.3], "upper": [0.4, 1.5, 1.3]}  # centre (0.2, 1.0, 0.8)
PPR_REGION = {"lower": [0.0, 0.0, -np.pi / 12], "upper": [1.0, 1.0, np.pi / 12]}
FIGURES = ("check_residual_histogram", "check_residual_map", "check_drift_per_cycle")

NUMBER_OR_NULL = {"type": ["number", "null"]}
VECTOR = {"type": "array", "items": {"type": "number"}}
SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": [
        "repik_version",
        "check",
        "robot",
        "inverse",
        "region",
        "lie_bracket",
        "drift",
        "timings_s",
    ],
    "properties": {
        "robot": {"type": "object", "required": ["name", "n", "m", "joints"]},
        "inverse": {"type": "object", "required": ["name", "kind"]},
        "region": {
            "type": "object",
            "properties": {"lower": VECTOR, "upper": VECTOR},
            "required": ["lower", "upper"],
        },
        "lie_bracket": {
            "type": "object",
            "required": [
                "samples",
                "evaluated",
                "singular",
                "undefined",
                "median",
                "q90",
                "q99",
                "max",
                "repeatable_below",
                "not_repeatable_above",
                "derivatives",
                "repeatable",
                "verdict",
                "worst",
            ],
            "properties": {
                "samples": {"type": "integer", "minimum": 1},
                "median": NUMBER_OR_NULL,
                "q90": NUMBER_OR_NULL,
                "q99": NUMBER_OR_NULL,
                "max": NUMBER_OR_NULL,
                "repeatable_below": {"type": "number"},
                "not_repeatable_above": {"type": "number"},
                "derivatives": {"enum": ["analytic", "finite-difference"]},
                "repeatable": {"type": ["boolean", "null"]},
                "worst": {
                    "type": "array",
                    "maxItems": 5,
                    "items": {
                        "type": "object",
                        "required": ["q", "residual", "pair", "margin"],
                        "properties": {"q": VECTOR, "residual": {"type": "number"}},
                    },
                },
            },
        },
        "drift": {
            "type": "object",
            "required": ["path", "start", "cycles", "error", "drift", "max_joint_speed"],
            "properties": {
                "start": VECTOR,
                "error": {"type": ["string", "null"]},
                "drift": {"oneOf": [VECTOR, {"type": "null"}]},
                "max_joint_speed": NUMBER_OR_NULL,
            },
        },
    },
}


def check(
    robot: dict[str, Any], region: dict[str, Any], inverse: dict[str, Any], **options: Any
) -> CheckReport:
    data = {"robot": robot, "region": region, "inverse": inverse}
    if options:
        data["check"] = options
    report = run_check(parse_check(data))
    jsonschema.validate(json.loads(json.dumps(report.results_dict(), allow_nan=False)), SCHEMA)
    return report


def test_pseudoinverse_of_the_3r_arm_is_not_repeatable() -> None:
    report = check(PLANAR, REGION_3R, {"inverse": "pseudoinverse"}, samples=128)
    lie = report.results_dict()["lie_bracket"]
    assert lie["repeatable"] is False and lie["derivatives"] == "analytic"
    assert lie["median"] > 1e-3 and lie["max"] >= lie["q99"] >= lie["q90"] >= lie["median"]
    assert lie["evaluated"] == 128 and lie["singular"] == 0 and len(lie["worst"]) == 5
    assert [w["residual"] for w in lie["worst"]] == sorted(
        (w["residual"] for w in lie["worst"]), reverse=True
    )
    assert lie["worst"][0]["residual"] == lie["max"]
    drift = report.results_dict()["drift"]
    assert drift["error"] is None and drift["start"] == [0.2, 1.0, 0.8]  # the region centre
    assert np.all(np.diff([0.0, *drift["drift"]]) > 1e-5)  # grows every cycle
    assert drift["max_joint_speed"] > 0.5


def test_augmented_inverse_keeping_the_orientation_is_repeatable() -> None:
    inverse = {"inverse": "augmented", "h": "q1 + q2 + q3", "name": "keep"}
    report = check(PLANAR, REGION_3R, inverse, samples=128, cycles=2)
    lie = report.results_dict()["lie_bracket"]
    assert lie["repeatable"] is True and lie["max"] <= 1e-12
    assert lie["verdict"].startswith("keep: repeatable")
    drift = report.drift.simulation
    assert drift is not None and drift.cycles == 2 and float(drift.drift.max()) <= 1e-10


def test_ppr_pseudoinverse_statistics_match_an_independent_evaluation() -> None:
    report = check({"kind": "ppr"}, PPR_REGION, {"inverse": "pseudoinverse"}, samples=256, seed=3)
    region = Box(PPR_REGION["lower"], PPR_REGION["upper"])
    points = region.sobol(256, seed=3)[0]
    np.testing.assert_array_equal(report.bracket.points, points)
    inverse = Pseudoinverse(ppr_arm())
    residual = bracket_residuals(inverse, points)[:, 0]
    lie = report.results_dict()["lie_bracket"]
    for key, level in (("median", 0.5), ("q90", 0.9), ("q99", 0.99), ("max", 1.0)):
        assert lie[key] == pytest.approx(float(np.quantile(residual, level)), rel=1e-14)
    assert lie["max"] == pytest.approx(check_lie_bracket(inverse, points).max_residual, rel=1e-14)
    np.testing.assert_allclose(residual, ppr_pseudoinverse_residual(points[:, 2]), rtol=1e-12)
    worst = lie["worst"][0]
    assert worst["pair"] == ["x", "y"] and worst["residual"] == lie["max"]


def test_the_residual_map_is_the_closed_form_over_the_last_free_joints() -> None:
    report = check({"kind": "ppr"}, PPR_REGION, {"inverse": "pseudoinverse"}, samples=8)
    grid = report.residual_map
    assert grid is not None and grid.joints == (1, 2)
    q2, q3 = np.meshgrid(*grid.axes, indexing="ij")
    np.testing.assert_allclose(grid.axes[1][[0, -1]], [-np.pi / 12, np.pi / 12], rtol=1e-15)
    # the PPR pseudoinverse's residual depends on q3 alone (tests/closed_forms.py)
    np.testing.assert_allclose(grid.residual, ppr_pseudoinverse_residual(q3), rtol=1e-12)
    assert grid.residual.shape == q2.shape
    four = {"kind": "planar", "joints": "RRRR", "lengths": [1.0, 1.0, 1.0, 1.0]}
    box = {"lower": [0.0, 0.5, 0.5, 0.5], "upper": [0.3, 1.0, 1.0, 1.0]}
    assert check(four, box, {"inverse": "pseudoinverse"}, samples=8).residual_map is None


def test_singular_points_are_counted_and_left_out() -> None:
    # h = d₁: n_J·e₁/‖e₁‖ = sin θ₃/√2, below singularity_tol = 1e-9 for |θ₃| < √2·1e-9.
    region = {"lower": [0.0, 0.0, -3e-9], "upper": [1.0, 1.0, 3e-9]}
    report = check({"kind": "ppr"}, region, {"inverse": "augmented", "h": "q1"}, samples=64)
    theta = report.bracket.points[:, 2]
    singular = int(np.count_nonzero(np.abs(np.sin(theta)) / np.sqrt(2) < 1e-9))
    lie = report.results_dict()["lie_bracket"]
    assert 0 < singular < 64 and lie["singular"] == singular
    assert lie["evaluated"] == 64 - singular and lie["max"] is not None
    assert all(abs(np.sin(w["q"][2])) / np.sqrt(2) >= 1e-9 for w in lie["worst"])
    drift = report.results_dict()["drift"]  # the centre θ₃ = 0 is singular for this h
    assert drift["drift"] is None and "algorithmic singularity" in drift["error"]


def test_a_region_where_every_point_is_singular_is_undetermined() -> None:
    region = {"lower": [0.0, 0.0, 0.0], "upper": [1.0, 1.0, 0.0]}
    report = check({"kind": "ppr"}, region, {"inverse": "augmented", "h": "q1"}, samples=16)
    lie = report.results_dict()["lie_bracket"]
    assert lie["evaluated"] == 0 and lie["singular"] == 16
    assert lie["repeatable"] is None and lie["max"] is None and lie["worst"] == []
    assert "undetermined" in lie["verdict"]


@pytest.fixture(scope="module")
def design_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small PPR design (linear basis), saved as design.json."""
    from repik.experiment.design_document import design_document
    from repik.experiment.design_file import parse_design_spec, run_design
    from repik.experiment.design_store import save_design

    spec = parse_design_spec(
        {
            "robot": {"kind": "ppr"},
            "region": PPR_REGION,
            "basis": [{"kind": "linear"}],
            "quadrature": {"rule": "gauss-legendre", "points": 8},
            "optimiser": {"starts": 1},
            "verify": {"baselines": False, "simulate": False, "lbc_samples": 8},
            "figures": {"sweep": False},
        }
    )
    return save_design(design_document(run_design(spec)), tmp_path_factory.mktemp("d") / "d.json")


def test_a_saved_design_is_checked_relative_to_the_file(design_file: Path) -> None:
    path = design_file.parent / "check.toml"
    path.write_text(
        '[robot]\nkind = "ppr"\n[region]\nlower = [0, 0, -0.2]\nupper = [1, 1, 0.2]\n'
        '[inverse]\ninverse = "design"\nfile = "d.json"\n[check]\nsamples = 64\n'
    )
    report = run_check(load_check(path))
    assert report.bracket.repeatable is True and report.bracket.derivatives == "analytic"
    assert report.drift.simulation is not None
    assert float(report.drift.simulation.drift.max()) < 1e-10


def test_cli_writes_results_and_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "check"
    assert main(["check", str(EXAMPLE), "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "NOT repeatable" in table and "drift ‖q_k − q₀‖ per cycle" in table
    data = json.loads((out / "results.json").read_text())
    jsonschema.validate(data, SCHEMA)
    assert data["inverse"] == {"name": "pinv", "kind": "pseudoinverse"}
    lie, theta = data["lie_bracket"], np.array(data["lie_bracket"]["worst"][0]["q"][2])
    assert lie["samples"] == 512 and lie["max"] > 0.99
    assert lie["max"] == pytest.approx(float(ppr_pseudoinverse_residual(theta)), rel=1e-12)
    assert data["drift"]["drift"][0] > 1e-3
    for name in FIGURES:
        assert (out / f"{name}.png").stat().st_size > 0 and (out / f"{name}.svg").exists()
    # Its own folder again, JSON on standard output.
    assert main(["check", str(EXAMPLE), "--out", str(out), "--json", "--no-figures"]) == 0
    assert json.loads(capsys.readouterr().out)["inverse"]["name"] == "pinv"


def bad(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


GOOD = EXAMPLE.read_text()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (GOOD + "\n[extra]\n", "[extra]: unknown section; valid sections: check, inverse"),
        (bad(GOOD, '"pseudoinverse"  ', '"magic"'), "[inverse].inverse: unknown value 'magic'"),
        (bad(GOOD, 'name = "pinv"', 'name = "pinv"\nh = "q1"'), "[inverse].h: unknown key"),
        (bad(GOOD, "lower = [0.0, 0.0, ", "lower = ["), "[region].lower: must be a list of 3"),
        (bad(GOOD, "upper = [1.0, 1.0, ", "upper = [-1.0, 1.0, "), "[region].upper: below"),
        (
            bad(GOOD, "# start = [0.5, 0.5, 0.0]", "start = [0.5, 0.5, 1.0]"),
            "[check].start: must lie in [region]: theta3 = 1",
        ),
        (bad(GOOD, "samples = 512", "samples = 0"), "[check].samples: must be an integer ≥ 1"),
        (bad(GOOD, "cycles = 3", "loops = 3"), "[check].loops: unknown key"),
        (
            bad(GOOD, 'inverse = "pseudoinverse"', 'inverse = "augmented"\nh = "q1 +* q2"'),
            "[inverse].h",
        ),
        (bad(GOOD, 'name = "pinv"', 'name = "-x"'), "[inverse].name: must be 1–64"),
        (
            bad(GOOD, 'inverse = "pseudoinverse"', 'inverse = "design"\nfile = "none.json"'),
            "[inverse].file",
        ),
        ("[robot]\nkind = 'ppr'\n", "[region]: missing required section"),
    ],
)
def test_bad_check_files_exit_2_and_write_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "never"
    assert main(["check", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_design_for_another_robot_is_refused(
    design_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "other.toml"
    path.write_text(
        '[robot]\nkind = "planar"\njoints = "RRR"\nlengths = [1, 1, 1]\n'
        "[region]\nlower = [0, 0.5, 0.3]\nupper = [0.4, 1.5, 1.3]\n"
        f'[inverse]\ninverse = "design"\nfile = "{design_file}"\n'
    )
    out = tmp_path / "never"
    assert main(["check", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "[inverse].file" in err and "designed for a different robot" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_figures_follow_what_could_be_computed(tmp_path: Path) -> None:
    from repik.report.figures_check import check_figures

    region = {"lower": [0.0, 0.0, 0.0], "upper": [1.0, 1.0, 0.0]}
    singular = check({"kind": "ppr"}, region, {"inverse": "augmented", "h": "q1"}, samples=8)
    names = {p.name for p in check_figures(singular, tmp_path / "singular")}
    assert names == {"check_residual_map.png", "check_residual_map.svg"}  # no residual, no drift
    four = {"kind": "planar", "joints": "RRRR", "lengths": [1.0, 1.0, 1.0, 1.0]}
    box = {"lower": [0.0, 0.5, 0.5, 0.5], "upper": [0.3, 1.0, 1.0, 1.0]}
    report = check(four, box, {"inverse": "pseudoinverse"}, samples=32, cycles=1)
    names = {p.stem for p in check_figures(report, tmp_path / "four")}
    assert names == {"check_residual_histogram", "check_drift_per_cycle"}  # a map needs n = 3
