"""``repik inspect``: the experiment as built, against independent evaluations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.experiment import load_experiment

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["three_link_circle", "panda_circle"])
def test_inspect_prints_what_the_file_builds_and_writes_nothing(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    example = ROOT / "examples" / f"{name}.toml"
    experiment = load_experiment(example)
    monkeypatch.chdir(tmp_path)
    assert main(["inspect", str(example)]) == 0
    text = capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []
    tip = experiment.manipulator.fk(experiment.q0)
    assert "f(q0) = [" + ", ".join(f"{x:.6g}" for x in tip) + "]" in text
    sigma = np.linalg.svd(experiment.manipulator.jacobian(experiment.q0), compute_uv=False)
    assert f"σ_min = {sigma[-1]:.4g}, σ_min/σ_max = {sigma[-1] / sigma[0]:.4g}" in text
    assert f"{experiment.path.length:.6g} m long" in text
    for control in experiment.controls:
        assert f"  {control.name}" in text
    assert ("joint limits: none" in text) == (name == "three_link_circle")
    assert ("speed limits: q1 ≤ 2.175" in text) == (name == "panda_circle")
    assert "at a position limit: each control stops" in text


def test_inspect_of_a_bad_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "bad.toml").write_text("[robot]\nkind = 'nope'\n")
    assert main(["inspect", str(tmp_path / "bad.toml")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "robot" in err
