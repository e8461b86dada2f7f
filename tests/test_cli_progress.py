"""Progress on stderr through the CLI's waits, one mechanism (``  … line``), and none
under ``--quiet``."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import repik.design.progress
from repik.cli import main
from repik.experiment.schema import MINIMAL

SMALL_DESIGN = """
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 1.0, 1.0]

[region]
lower = [0.1, 0.9, 0.7]
upper = [0.3, 1.1, 0.9]

[[basis]]
kind = "linear"

[margin]
epsilon = 0.05

[quadrature]
rule = "gauss-legendre"
points = 4

[verify]
simulate = false

[figures]
sweep = false
"""


def _progress(err: str) -> list[str]:
    lines = err.splitlines()
    assert lines and all(line.startswith("  … ") for line in lines), err
    return [line[4:] for line in lines]


def test_design_says_each_stage_and_iteration_on_stderr_and_quiet_says_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "arm.toml"
    source.write_text(SMALL_DESIGN, encoding="utf-8")
    monkeypatch.setattr(repik.design.progress, "EVERY_S", 0.0)  # a fake clock: say it all
    assert main(["design", str(source), "--out", str(tmp_path / "loud"), "--no-figures"]) == 0
    captured = capsys.readouterr()
    said = _progress(captured.err)
    for stage in (
        "building the problem: ",
        "evaluating ",
        "checking the span: ",
        "optimising from start 1 of ",
        "certifying the margin",
        "proving the margin",
        "verifying: the baselines",
        "verifying: the Lie bracket residual",
    ):
        assert any(line.startswith(stage) for line in said), (stage, said)
    assert any(": iteration 1, cost " in line for line in said), said
    assert "cost ∫‖G_r − G_d‖²" in captured.out  # the table stays on stdout
    quiet = ["design", str(source), "--out", str(tmp_path / "quiet"), "--no-figures", "--quiet"]
    assert main(quiet) == 0
    assert capsys.readouterr() == ("", "")


def test_run_says_the_start_and_each_control_through_silence_and_quiet_says_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "circle.toml"
    source.write_text(MINIMAL["run"], encoding="utf-8")
    monkeypatch.setattr(repik.design.progress, "HEARTBEAT_S", 0.01)  # silence: 10 ms
    assert main(["run", str(source), "--out", str(tmp_path / "loud"), "--no-figures"]) == 0
    said = _progress(capsys.readouterr().err)
    assert said[0].startswith("f(q0) = [") and "closed" in said[0]
    simulating = next(line for line in said if line.startswith("pinv: simulating "))
    # The simulation says nothing while it integrates: the heartbeat repeats its line.
    assert any(re.fullmatch(rf"still: {re.escape(simulating)} \(\d+ s\)", x) for x in said)
    quiet = ["run", str(source), "--out", str(tmp_path / "quiet"), "--no-figures", "--quiet"]
    assert main(quiet) == 0
    assert capsys.readouterr() == ("", "")
