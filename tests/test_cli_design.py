"""``repik design`` end to end, and ``inverse = "design"`` in experiment files: the files
written, the table and ``--json``, the refusals (exit 2, one line, nothing written)."""

from __future__ import annotations

import contextlib
import io
import json
import math
import tomllib
from pathlib import Path

import pytest

from repik.cli import main
from repik.experiment.design_store import load_design
from repik.report.output import MARKER

ROOT = Path(__file__).resolve().parents[1]
W = math.pi / 12
CLOSED_FORM = math.pi / 24 - 1 / 8

TINY_PPR = f"""
[robot]
kind = "ppr"

[region]
lower = [0.0, 0.0, {-W!r}]
upper = [0.0, 0.0, {W!r}]

[[basis]]
kind = "linear"
[[basis]]
kind = "polynomial"
joints = ["q3"]
degree = 3

[quadrature]
rule = "gauss-legendre"
points = 10

[verify]
cycles = 1
"""

TINY_RRR = """
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 1.0, 1.0]

[region]
lower = [0.1, 0.9, 0.7]
upper = [0.3, 1.1, 0.9]

[[basis]]
kind = "linear"

[quadrature]
rule = "gauss-legendre"
points = 4

[verify]
simulate = false
baselines = false

[figures]
sweep = false
"""

FIGURES = ("design_cost_vs_size", "design_stable_surface", "design_margin_map")


def _experiment(design_file: str) -> str:
    """examples/ppr_square.toml, one cycle, with a control that loads ``design_file``."""
    text = (ROOT / "examples" / "ppr_square.toml").read_text(encoding="utf-8")
    text = text.replace("cycles = 5", "cycles = 1")
    assert tomllib.loads(text)["path"]["cycles"] == 1
    return text + f'\n[[control]]\nname = "designed"\ninverse = "design"\nfile = "{design_file}"\n'


def _stderr_line(capsys: pytest.CaptureFixture[str]) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    assert lines[0].startswith("repik: error: ")
    return lines[0]


@pytest.fixture(scope="module")
def designed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``repik design tiny.toml --out DIR`` once: the folder and what it printed."""
    folder = tmp_path_factory.mktemp("design")
    source = folder / "tiny.toml"
    source.write_text(TINY_PPR, encoding="utf-8")
    out = folder / "out"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(io.StringIO()):
        assert main(["design", str(source), "--out", str(out)]) == 0
    return out, buffer.getvalue()


# --- repik design ----------------------------------------------------------------------


def test_design_writes_the_design_and_its_figures(designed: tuple[Path, str]) -> None:
    out, _ = designed
    assert (out / MARKER).exists()
    for name in FIGURES:
        assert (out / f"{name}.png").stat().st_size > 1000, name
        assert (out / f"{name}.svg").read_text(encoding="utf-8").lstrip().startswith("<?xml")
    expected = {"design.json", MARKER} | {f"{n}.{e}" for n in FIGURES for e in ("png", "svg")}
    assert {p.name for p in out.iterdir()} == expected
    loaded = load_design(out / "design.json")
    document = loaded.document
    assert document["cost"] == pytest.approx(CLOSED_FORM, rel=1e-6)
    assert max(document["drift"]) < 1e-9
    assert [p["size"] for p in document["sweep"]] == [3, 4, 5]


def test_design_prints_the_table(designed: tuple[Path, str]) -> None:
    out, printed = designed
    document = json.loads((out / "design.json").read_text(encoding="utf-8"))
    assert f"{document['cost']:.6e}" in printed
    assert "ppr: n = 3, m = 2, r = 1" in printed
    assert "certified margin" in printed and "Lie bracket residual" in printed
    assert "best constant gradient" in printed and "singular in the region" in printed
    assert "+ polynomial ≤ 3" in printed
    assert printed.rstrip().endswith(f"wrote 7 file(s) to {out}/")


def test_the_table_warns_when_the_verification_path_leaves_the_region(
    designed: tuple[Path, str],
) -> None:
    """TINY_PPR's region fixes d₁ = d₂ = 0, so every circle leaves it at once."""
    out, printed = designed
    assert "WARNING: the verification path leaves the region at s = 0" in printed
    verification = json.loads((out / "design.json").read_text())["verification"]
    assert verification["left_region_at_s"] < 0.01  # the first sample after the start
    assert verification["left_region_joint"] in ("d1", "d2")
    assert 0 < verification["path_margin"] <= 1


def test_design_json_to_stdout_equals_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "tiny.toml"
    source.write_text(TINY_PPR + "\n[figures]\nsweep = false\n", encoding="utf-8")
    out = tmp_path / "json"
    assert main(["design", str(source), "--out", str(out), "--json", "--no-figures"]) == 0
    printed = capsys.readouterr().out
    assert json.loads(printed) == json.loads((out / "design.json").read_text(encoding="utf-8"))
    assert {p.name for p in out.iterdir()} == {"design.json", MARKER}
    assert load_design(out / "design.json").document["sweep"] == []


def test_the_default_folder_is_named_after_the_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "arm.toml").write_text(TINY_RRR, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    assert main(["design", "arm.toml", "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    out = tmp_path / "arm-design"
    assert (out / "design.json").exists()
    # Three joints: the surface and the margin map, but no sweep figure (sweep = false).
    names = {p.name for p in out.iterdir()}
    assert {"design_stable_surface.png", "design_margin_map.svg"} <= names
    assert not any(name.startswith("design_cost_vs_size") for name in names)


def test_design_refuses_a_foreign_folder_without_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "tiny.toml"
    source.write_text(TINY_RRR, encoding="utf-8")
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["design", str(source), "--out", str(out), "--no-figures"]) == 2
    assert "not empty and was not created by repik" in _stderr_line(capsys)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert main(["design", str(source), "--out", str(out), "--no-figures", "--force"]) == 0
    assert {p.name for p in out.iterdir()} == {"notes.txt", "design.json"}
    assert (out / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (TINY_RRR.replace("[figures]", "[figure]"), ("[figure]", "unknown section")),
        (TINY_RRR.replace("lower = [0.1, 0.9, 0.7]", "lower = [0.1]"), ("[region].lower",)),
        (TINY_RRR + "[margin]\nepsilon = 1.5\n", ("[margin].epsilon",)),
        ("[robot\n", ("invalid TOML",)),
    ],
)
def test_a_bad_design_file_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, words: tuple[str, ...]
) -> None:
    source = tmp_path / "bad.toml"
    source.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["design", str(source), "--out", str(out)]) == 2
    line = _stderr_line(capsys)
    assert str(source) in line
    for word in words:
        assert word in line, (word, line)
    assert not out.exists()


def test_a_missing_design_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["design", str(tmp_path / "absent.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "absent.toml: cannot read the file" in _stderr_line(capsys)
    assert not (tmp_path / "o").exists()


# --- inverse = "design" in experiment files --------------------------------------------


def test_an_experiment_runs_a_saved_design(
    designed: tuple[Path, str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    folder = tmp_path / "experiment"
    folder.mkdir()
    (folder / "design.json").write_bytes((designed[0] / "design.json").read_bytes())
    (folder / "square.toml").write_text(_experiment("design.json"), encoding="utf-8")
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the design file is found next to the experiment file
    out = tmp_path / "results"
    argv = ["run", str(folder / "square.toml"), "--out", str(out), "--json", "--no-figures"]
    assert main(argv) == 0
    results = json.loads(capsys.readouterr().out)
    assert results == json.loads((out / "results.json").read_text(encoding="utf-8"))
    controls = results["controls"]
    assert set(controls) == {"pseudoinverse", "optimal-repeatable", "direct", "designed"}
    designed_drift = controls["designed"]["drift"]
    assert len(designed_drift) == 1 and max(designed_drift) <= 1e-9
    # The pseudoinverse does drift on the same square (README: 4.28 after one cycle).
    assert controls["pseudoinverse"]["drift"][0] > 1.0
    # The square takes θ₃ far beyond the design's ±π/12 (d₁, d₂ stay at 0: fixed in the
    # region, but the square moves them at once), and the results say where it left.
    left = controls["designed"]["left_design_region_at_s"]
    assert left is not None and 0.0 <= left < 3.0
    assert controls["pseudoinverse"]["left_design_region_at_s"] is None


def test_an_experiment_refuses_a_design_for_another_robot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "arm.toml").write_text(TINY_RRR, encoding="utf-8")
    rrr_out = tmp_path / "rrr"
    assert (
        main(
            [
                "design",
                str(tmp_path / "arm.toml"),
                "--out",
                str(rrr_out),
                "--quiet",
                "--no-figures",
            ]
        )
        == 0
    )
    capsys.readouterr()
    experiment = tmp_path / "square.toml"
    experiment.write_text(_experiment("rrr/design.json"), encoding="utf-8")
    out = tmp_path / "results"
    assert main(["run", str(experiment), "--out", str(out), "--no-figures"]) == 2
    line = _stderr_line(capsys)
    assert "control[4].file" in line and "designed for a different robot" in line
    assert "design.json" in line
    assert not out.exists()


def test_an_experiment_refuses_a_missing_design_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    experiment = tmp_path / "square.toml"
    experiment.write_text(_experiment("nowhere.json"), encoding="utf-8")
    out = tmp_path / "results"
    assert main(["run", str(experiment), "--out", str(out)]) == 2
    line = _stderr_line(capsys)
    assert "control[4].file" in line and "nowhere.json: cannot read the file" in line
    assert not out.exists()


def test_arms_of_other_than_three_joints_get_only_the_sweep_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "rrrr.toml"
    source.write_text(
        TINY_RRR.replace('joints = "RRR"', 'joints = "RRRR"\ntask = "pose"')
        .replace("[1.0, 1.0, 1.0]", "[1.0, 1.0, 1.0, 1.0]")
        .replace("[0.1, 0.9, 0.7]", "[0.1, 0.9, 0.7, 0.3]")
        .replace("[0.3, 1.1, 0.9]", "[0.3, 1.1, 0.9, 0.5]")
        .replace('kind = "linear"', 'kind = "linear"\njoints = [1, 4]')
        .replace("sweep = false", "sweep = true")
        + '\n[[basis]]\nkind = "polynomial"\njoints = ["q4"]\ndegree = 2\n',
        encoding="utf-8",
    )
    out = tmp_path / "out"
    assert main(["design", str(source), "--out", str(out), "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {MARKER, "design.json", "design_cost_vs_size.png", "design_cost_vs_size.svg"}
