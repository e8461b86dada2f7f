"""Sweeps in process: the rows, resuming from checksums, a failed point, the summary."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from repik.cli import main
from repik.experiment.sweep_file import load_sweep
from repik.report.sweep import remaining, run_sweep
from repik.report.sweep_point import MANIFEST, point_folder
from sweep_files import write_sweep

METHOD1_COST = math.pi / 24 - 1 / 8  # the paper's optimum, eq. (28): reached from degree 3
GRID = '[grid]\n"basis[2].degree" = [3, 4]\n"margin.epsilon" = [0.05, 0.1]\n'


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("sweep")
    sweep = write_sweep(folder, GRID)
    out = folder / "out"
    run_sweep(load_sweep(sweep), out, point_figures=False)
    return sweep, out


def test_every_point_has_its_design_and_the_rows_its_numbers(swept: tuple[Path, Path]) -> None:
    _, out = swept
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["counts"] == {"done": 4, "kept": 0, "failed": 0}
    headline = ["cost", "margin", "margin_observed", "lbc_residual", "drift_per_cycle"]
    assert summary["headline"] == headline
    for row in summary["points"]:
        design = json.loads((out / "points" / row["id"] / "design.json").read_text())
        assert design["basis"][1]["degree"] == row["overrides"]["basis[2].degree"]
        assert design["margins"]["epsilon"] == row["overrides"]["margin.epsilon"]
        assert row["cost"] == pytest.approx(METHOD1_COST, rel=1e-6)  # closed form, not the code
        assert (
            row["margin"] == design["margins"]["certified"] >= row["overrides"]["margin.epsilon"]
        )
        assert row["margin_observed"] == design["margins"]["observed_min"] >= row["margin"]
        assert row["drift_per_cycle"] == design["drift"][-1] / len(design["drift"])
    with (out / "sweep.csv").open() as handle:
        lines = list(csv.DictReader(handle))
    assert [line["id"] for line in lines] == [row["id"] for row in summary["points"]]
    assert float(lines[0]["cost"]) == summary["points"][0]["cost"]
    assert lines[0]["error"] == ""
    assert {p.name for p in out.glob("sweep_*.png")} == {
        "sweep_basis_2_degree.png",
        "sweep_margin_epsilon.png",
    }


def test_a_rerun_keeps_the_complete_points_and_recomputes_a_tampered_one(
    swept: tuple[Path, Path],
) -> None:
    sweep, out = swept
    spec = load_sweep(sweep)
    assert remaining(spec, out) == 0
    tampered = point_folder(out, spec.points[1].id) / "design.json"
    before = json.loads(tampered.read_text())
    tampered.write_text(tampered.read_text().replace('"cost": 0.00', '"cost": 0.01', 1))
    lost = point_folder(out, spec.points[2].id) / MANIFEST
    lost.unlink()
    assert remaining(spec, out) == 2
    result = run_sweep(spec, out, point_figures=False, figures=False)
    assert [row.status for row in result.rows] == ["kept", "done", "done", "kept"]
    after = json.loads(tampered.read_text())
    assert after["cost"] == before["cost"] and lost.is_file()
    assert remaining(spec, out) == 0


def test_a_failed_point_is_a_row_with_its_error_and_the_others_run(tmp_path: Path) -> None:
    body = '[[point]]\n"margin.epsilon" = 0.999\n[[point]]\n"region.half_width" = 0.2\n'
    sweep = write_sweep(tmp_path, body)
    out = tmp_path / "out"
    spec = load_sweep(sweep)
    result = run_sweep(spec, out, point_figures=False, figures=False)
    failed, done = result.rows
    assert failed.status == "failed" and failed.error and "\n" not in failed.error
    assert not (point_folder(out, failed.id) / MANIFEST).exists()
    assert done.status == "done" and done.headline["cost"] is not None
    row = json.loads((out / "sweep.json").read_text())["points"][0]
    assert row["error"] == failed.error and row["cost"] is None
    assert remaining(spec, out) == 1  # a rerun tries the failed point again


def test_the_cli_refuses_a_folder_that_is_not_repiks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = write_sweep(tmp_path, '[[point]]\n"margin.epsilon" = 0.1\n')
    out = tmp_path / "out"
    (out / "mine").mkdir(parents=True)
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["mine"]


def test_a_changed_base_file_is_computed_again_not_kept(tmp_path: Path) -> None:
    sweep = write_sweep(tmp_path, '[[point]]\n"margin.epsilon" = 0.05\n')
    out = tmp_path / "out"
    first = run_sweep(load_sweep(sweep), out, point_figures=False, figures=False)
    base = tmp_path / "base.toml"
    base.write_text(base.read_text().replace("degree = 3", "degree = 2"))
    spec = load_sweep(sweep)
    assert remaining(spec, out) == 1  # same overrides, another document
    again = run_sweep(spec, out, point_figures=False, figures=False)
    assert again.rows[0].status == "done"
    stored = json.loads((point_folder(out, spec.points[0].id) / "design.json").read_text())
    assert stored["design"]["basis"][1]["degree"] == 2
    assert again.rows[0].headline["cost"] != first.rows[0].headline["cost"]


def test_kept_numbers_come_from_the_verified_file_not_the_manifest(tmp_path: Path) -> None:
    sweep = write_sweep(tmp_path, '[[point]]\n"margin.epsilon" = 0.05\n')
    out = tmp_path / "out"
    spec = load_sweep(sweep)
    done = run_sweep(spec, out, point_figures=False, figures=False).rows[0]
    manifest = point_folder(out, spec.points[0].id) / MANIFEST
    data = json.loads(manifest.read_text())
    data["headline"]["cost"] = 1e-30
    manifest.write_text(json.dumps(data))
    kept = run_sweep(spec, out, point_figures=False, figures=False).rows[0]
    assert kept.status == "kept" and kept.headline == done.headline
    stored = json.loads((point_folder(out, spec.points[0].id) / "design.json").read_text())
    assert kept.headline["cost"] == stored["cost"]


def test_a_named_pipe_as_manifest_is_not_read(tmp_path: Path) -> None:
    import os

    sweep = write_sweep(tmp_path, '[[point]]\n"margin.epsilon" = 0.05\n')
    out = tmp_path / "out"
    spec = load_sweep(sweep)
    run_sweep(spec, out, point_figures=False, figures=False)
    manifest = point_folder(out, spec.points[0].id) / MANIFEST
    manifest.unlink()
    os.mkfifo(manifest)  # reading it would block for ever
    assert remaining(spec, out) == 1


def test_a_sweep_begun_with_force_in_a_new_folder_resumes(tmp_path: Path) -> None:
    sweep = write_sweep(tmp_path, '[[point]]\n"margin.epsilon" = 0.05\n')
    out = tmp_path / "fresh"
    args = ["sweep", str(sweep), "--out", str(out), "--quiet", "--no-figures"]
    assert main([*args, "--force"]) == 0
    assert main(args) == 0 and main([*args, "--force"]) == 0
    rows = json.loads((out / "sweep.json").read_text())["points"]
    assert [row["status"] for row in rows] == ["kept"]


def test_an_experiment_point_whose_control_fails_is_a_failed_point(tmp_path: Path) -> None:
    example = Path(__file__).resolve().parents[2] / "examples" / "three_link_circle.toml"
    text = example.read_text(encoding="utf-8") + (
        '\n[[control]]\nname = "undefined"\ninverse = "augmented"\n'
        'h = "q2*sqrt(q1 - 0.19)**3 + q3"\n'
    )
    (tmp_path / "run.toml").write_text(text, encoding="utf-8")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "run.toml"\n[[point]]\n"path.cycles" = 1\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet", "--no-figures"]) == 3
    row = json.loads((out / "sweep.json").read_text())["points"][0]
    assert row["status"] == "failed" and "control(s) failed ('undefined')" in row["error"]
    spec = load_sweep(sweep)
    assert (point_folder(out, spec.points[0].id) / "results.json").is_file()  # says how
    assert remaining(spec, out) == 1


def test_an_unquoted_dotted_key_is_refused_not_taken_as_a_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = write_sweep(tmp_path, "[[point]]\nmargin.epsilon = 0.1\n")
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "point[1].margin: is a table" in err and '"margin.epsilon"' in err
    assert err.count("\n") == 1 and not out.exists()


def test_sweep_offers_no_report_page(tmp_path: Path) -> None:
    sweep = write_sweep(tmp_path, '[[point]]\n"margin.epsilon" = 0.1\n')
    with pytest.raises(SystemExit) as stop:  # argparse: an unknown option, exit 2
        main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--report"])
    assert stop.value.code == 2 and not (tmp_path / "out").exists()


def test_a_point_folder_replaced_by_a_link_fails_in_one_line(tmp_path: Path) -> None:
    sweep = write_sweep(tmp_path, '[[point]]\n"margin.epsilon" = 0.05\n')
    out = tmp_path / "out"
    spec = load_sweep(sweep)
    run_sweep(spec, out, point_figures=False, figures=False)
    folder = point_folder(out, spec.points[0].id)
    elsewhere = tmp_path / "elsewhere"
    folder.rename(elsewhere)
    (elsewhere / MANIFEST).unlink()  # so that the point is computed again
    folder.symlink_to(elsewhere, target_is_directory=True)
    row = run_sweep(spec, out, point_figures=False, figures=False).rows[0]
    assert row.status == "failed" and "is a symbolic link" in (row.error or "")
    assert (elsewhere / "design.json").is_file()  # nothing behind the link was touched
