"""The command line: every subcommand, every class of bad input (exit 2, one line, no files)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from repik.cli import main
from repik.report.output import MARKER

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "three_link_circle.toml"


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    """The installed entry point in a fresh interpreter, as a user would run it."""
    return subprocess.run(
        [sys.executable, "-m", "repik.cli", *args], capture_output=True, text=True, check=False
    )


def test_help_lists_the_commands() -> None:
    result = run_cli("--help")
    assert result.returncode == 0
    assert "reproduce" in result.stdout and "run" in result.stdout
    for command in ("reproduce", "run"):
        sub = run_cli(command, "--help")
        assert sub.returncode == 0 and "--out" in sub.stdout and "--json" in sub.stdout


def test_reproduce_writes_results_and_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "paper"
    assert main(["reproduce", "--out", str(out), "--cycles", "2"]) == 0
    table = capsys.readouterr().out
    assert "k* = 0" in table and "α = 0, β = -0.9, γ = 1" in table
    data = json.loads((out / "results.json").read_text())
    assert set(data["controls"]) == {"pseudoinverse", "optimal_repeatable", "direct"}
    for name in (
        "fig2_path",
        "fig3_joint_space_3d",
        "fig4_orthogonal_views",
        "fig5_theta3",
        "fig6_joint_speed",
        "fig7_drift_per_cycle",
    ):
        assert (out / f"{name}.png").stat().st_size > 0 and (out / f"{name}.svg").exists()
    # A second run into its own folder is allowed (the marker says repik made it).
    assert main(["reproduce", "--out", str(out), "--cycles", "1", "--quiet", "--no-figures"]) == 0
    assert json.loads((out / "results.json").read_text())["cycles"] == 1


def test_reproduce_json_to_stdout(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "j"
    assert main(["reproduce", "--out", str(out), "--cycles", "1", "--json", "--no-figures"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((out / "results.json").read_text())


def test_reproduce_cw_and_region(tmp_path: Path) -> None:
    out = tmp_path / "cw"
    args = ["reproduce", "--out", str(out), "--cycles", "1", "--orientation", "cw"]
    assert (
        main([*args, "--region", "-0.3", "0.2", "--r-max", "0.8", "--quiet", "--no-figures"]) == 0
    )
    data = json.loads((out / "results.json").read_text())
    assert data["orientation"] == "cw" and data["region"] == [-0.3, 0.2]
    assert data["direct"]["r_max"] == 0.8


def test_run_example(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["run", str(EXAMPLE), "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "keep-orientation" in table
    data = json.loads((out / "results.json").read_text())
    assert data["experiment"]["robot"]["joints"] == "RRR"
    controls = data["controls"]
    assert (
        controls["pinv"]["drift"][-1] > 1e-3 and controls["keep-orientation"]["drift"][-1] < 1e-9
    )
    assert (out / "joints_along_path.png").exists()


def test_never_overwrites_a_users_folder(tmp_path: Path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("precious")
    result = run_cli("reproduce", "--out", str(out), "--cycles", "1")
    assert result.returncode == 2 and "not created by repik" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert (
        main(
            ["reproduce", "--out", str(out), "--cycles", "1", "--force", "--quiet", "--no-figures"]
        )
        == 0
    )
    assert (out / "notes.txt").read_text() == "precious" and (out / "results.json").exists()
    assert not (out / MARKER).exists()  # still the user's folder: the next run needs --force
    again = run_cli("reproduce", "--out", str(out), "--cycles", "1", "--no-figures")
    assert again.returncode == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["reproduce", "--cycles", "0"], "--cycles must be in 1…10000, got 0"),
        (["reproduce", "--region", "1", "0"], "0 < b − a < 2π"),
        (["reproduce", "--r-max", "1.5"], "r_max must lie in (0, 1)"),
        (["reproduce", "--r-max", "0"], "r_max must lie in (0, 1)"),
        (["reproduce", "--orientation", "up"], "invalid choice: 'up'"),
        (["reproduce", "--cycles", "many"], "invalid int value"),
        (["bogus"], "invalid choice: 'bogus'"),
        (["run", "missing.toml"], "missing.toml"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    out = tmp_path / "never"
    result = run_cli(*args, "--out", str(out)) if args[0] != "bogus" else run_cli(*args)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[robot]\nkind = 'scara'\n", "[robot].kind"),
        ("not toml at all [", "TOML"),
        (EXAMPLE.read_text().replace('h = "q1 + q2 + q3"', 'h = "__import__(1)"'), "control[3].h"),
        (
            EXAMPLE.read_text().replace("weights = [1.0, 2.0, 3.0]", "weights = [1.0]"),
            "control[2].weights",
        ),
        (EXAMPLE.read_text().replace('kind = "circle"', 'kind = "spiral"'), "[path].kind"),
        (EXAMPLE.read_text().replace("cycles = 3", "cycles = 3\nloops = 2"), "loops"),
        (EXAMPLE.read_text().replace('h = "q1 + q2 + q3"', 'h = "q1 +* q2"'), "control[3].h"),
        (
            EXAMPLE.read_text().replace("cycles = 3", "cycles = 3\nstart = [1.0, 2.0]"),
            "[path].start",
        ),
        (EXAMPLE.read_text().replace("q = [0.2, 1.0, 0.8]", "q = [0.2, 1.0]"), "[start].q"),
        (
            EXAMPLE.read_text()
            .replace('kind = "circle"', 'kind = "polygon"\nvertices = [[1.0, 2.0], [1.0, 2.0]]')
            .replace("center = [0.6, 1.7]         # m\n", "")
            .replace('direction = "ccw"\n', ""),
            "[path].vertices",
        ),
    ],
)
def test_bad_experiment_files(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "never"
    result = run_cli("run", str(path), "--out", str(out))
    assert result.returncode == 2, result.stderr
    assert key in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


# --- repik drift -------------------------------------------------------------------------


def small_drift_example(tmp_path: Path) -> Path:
    """The three-link example at 60 fixed steps per cycle and two cycles."""
    text = EXAMPLE.read_text()
    text = text[: text.index("[integrator]")] + text[text.index("[[control]]") :]
    text = text.replace("cycles = 3", "cycles = 2").replace(
        "[[control]]", '[integrator]\nmethod = "rk4"\nsteps_per_cycle = 60\n\n[[control]]', 1
    )
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


def test_drift_writes_arrays_results_and_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import numpy as np

    out = tmp_path / "drift"
    args = ["drift", str(small_drift_example(tmp_path)), "--starts", "8", "--out", str(out)]
    assert main([*args, "--box", "0.1", "0.2", "0.1", "--seed", "4", "--joints", "1", "3"]) == 0
    captured = capsys.readouterr()
    assert "keep-orientation" in captured.out and "8/8 start(s)" in captured.err
    data = json.loads((out / "results.json").read_text())
    assert data["drift_map"]["half_width"] == [0.1, 0.2, 0.1] and data["drift_map"]["seed"] == 4
    assert data["controls"]["pinv"]["completed"] == 8
    with np.load(out / "drift.npz") as arrays:
        assert arrays["drift"].shape == (3, 8, 2) and arrays["starts"].shape == (8, 3)
        assert list(arrays["controls"]) == ["pinv", "wpinv", "keep-orientation"]
        np.save(tmp_path / "starts.npy", arrays["samples"][:3])
    for name in ("drift_histogram", "drift_map", "drift_per_cycle"):
        assert (out / f"{name}.png").stat().st_size > 0 and (out / f"{name}.svg").exists()
    again = tmp_path / "again"
    starts = str(tmp_path / "starts.npy")
    more = ["--json", "--no-figures", "--mode", "relative", "--control", "pinv", "--cycles", "1"]
    assert main(["drift", args[1], "--from-file", starts, "--out", str(again), *more]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((again / "results.json").read_text())
    assert list(printed["controls"]) == ["pinv"] and printed["drift_map"]["source"] == "given"
    assert sorted(p.name for p in again.iterdir()) == [MARKER, "drift.npz", "results.json"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--starts", "4", "--control", "nope"], "unknown control 'nope'"),
        (["--starts", "4", "--box", "-0.1"], "half_width must be"),
        (["--starts", "4", "--box", "0.1", "0.2"], "one per joint"),
        (["--starts", "0"], "--starts must be in 1…10000000"),
        (["--starts", "4", "--joints", "1", "4"], "--joints 1 4"),
        (["--starts", "4", "--mode", "sideways"], "invalid choice: 'sideways'"),
        (["--from-file", "STARTS", "--box", "0.1"], "--box sets the box"),
        (["--from-file", "STARTS"], "one row of 3 joint values per start, got shape (2, 2)"),
        ([], "one of the arguments --starts --from-file is required"),
    ],
)
def test_bad_drift_input_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    import numpy as np

    np.save(tmp_path / "starts.npy", np.zeros((2, 2)))
    extra = [str(tmp_path / "starts.npy") if e == "STARTS" else e for e in extra]
    out = tmp_path / "never"
    try:  # in-process (argparse's own errors exit through SystemExit)
        status = main(["drift", str(small_drift_example(tmp_path)), *extra, "--out", str(out)])
    except SystemExit as exit_:
        status = int(exit_.code or 0)
    stderr = capsys.readouterr().err
    assert status == 2, stderr
    assert message in stderr and "Traceback" not in stderr
    assert not out.exists()


def test_drift_errors_are_one_line_from_the_command_line(tmp_path: Path) -> None:
    out = tmp_path / "never"
    path = str(small_drift_example(tmp_path))
    result = run_cli("drift", path, "--starts", "4", "--control", "nope", "--out", str(out))
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "unknown control 'nope'" in result.stderr and not out.exists()


def test_a_failing_control_exits_3_and_keeps_the_others(tmp_path: Path) -> None:
    text = EXAMPLE.read_text(encoding="utf-8") + (
        '\n[[control]]\nname = "undefined"\ninverse = "augmented"\n'
        'h = "q2*sqrt(q1 - 0.19)**3 + q3"\n'
    )
    (tmp_path / "e.toml").write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    result = run_cli("run", str(tmp_path / "e.toml"), "--out", str(out), "--no-figures")
    assert result.returncode == 3
    assert result.stderr.strip().splitlines()[-1] == (
        "repik: 1 control(s) failed ('undefined'); the others' results are written"
    )
    assert "FAILED: control 'undefined'" in result.stdout
    controls = json.loads((out / "results.json").read_text())["controls"]
    assert controls["pinv"]["error"] is None and len(controls["pinv"]["drift"]) == 3
    assert controls["undefined"]["drift"] is None
    assert controls["undefined"]["error"].startswith("control 'undefined': G(q)ẋ is not finite")


def test_help_names_the_file_each_command_prints_and_the_default_folder(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for command, printed, suffix in [
        ("design", "design.json", "-design"),
        ("run", "results.json", "-results"),
        ("drift", "results.json", "-drift"),
    ]:
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert f"print {printed} to standard output" in text
        assert f"default: the file's name with {suffix} for its extension" in text


def test_python_dash_m_repik_is_the_repik_command() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "repik", "schema", "nope"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [
        "repik: error: unknown schema 'nope'; valid choices: check, design, drift, run"
    ]
