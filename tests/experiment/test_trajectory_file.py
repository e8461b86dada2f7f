"""Sampled trajectories (``kind = "file"``): a file sampled from an expression path gives
that path's drift, ``.npy`` reads like CSV, and every bad row ends with exit 2, one line
naming the file, the key and the row, and nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.experiment import load_experiment, run_experiment
from repik.simulation.waypoint_path import WaypointPath

ROOT = Path(__file__).resolve().parents[2]
RECORDED = ROOT / "examples" / "panda_figure8_recorded.toml"
CSV = ROOT / "examples" / "panda_figure8_recorded.csv"
FIGURE8 = ROOT / "examples" / "panda_figure8.toml"


HOLD_Q3 = '[[control]]\nname = "hold-q3"\ninverse = "augmented"\nh = "q3"\n'


def case(tmp_path: Path, rows: list[str] | None = None, suffix: str = ".csv") -> Path:
    """The recorded example over one cycle, its CSV replaced by ``rows`` (with header)."""
    lines = CSV.read_text().splitlines()
    data = lines if rows is None else rows
    if suffix == ".npy":
        table = np.array([[float(c) for c in line.split(",")] for line in data[3:]])
        np.save(tmp_path / "cycle.npy", table)
    else:
        (tmp_path / "cycle.csv").write_text("\n".join(data) + "\n")
    text = RECORDED.read_text().replace("panda_figure8_recorded.csv", f"cycle{suffix}")
    file = tmp_path / "case.toml"
    file.write_text(text.replace("cycles = 5", "cycles = 1"))
    return file


def test_a_file_sampled_from_the_expression_path_gives_its_drift(tmp_path: Path) -> None:
    sampled = run_experiment(load_experiment(case(tmp_path)))
    exact_file = tmp_path / "exact.toml"
    # Only the controls compared below: the feedback controls are independent simulations.
    figure8 = FIGURE8.read_text()
    figure8 = figure8[: figure8.index('[[control]]\nname = "pinv-feedback"')] + HOLD_Q3
    exact_file.write_text(figure8.replace("cycles = 5", "cycles = 1"))
    exact = run_experiment(load_experiment(exact_file))
    assert isinstance(sampled.experiment.path, WaypointPath)
    for name in ("pinv", "hold-q3"):
        a, b = sampled.control(name).simulation, exact.control(name).simulation
        assert a is not None and b is not None
        assert abs(a.drift[0] - b.drift[0]) < 1e-6  # the splines' interpolation error
        assert np.allclose(a.end_of_cycle, b.end_of_cycle, atol=1e-6)
    assert sampled.control("hold-q3").simulation.drift[0] < 1e-10  # type: ignore[union-attr]


def test_npy_reads_like_csv(tmp_path: Path) -> None:
    path = load_experiment(case(tmp_path, suffix=".npy")).path
    again = load_experiment(case(tmp_path)).path
    s = np.linspace(0, 1, 9) * path.length
    assert np.allclose(path.task_velocity(s, 0.1, 6), again.task_velocity(s, 0.1, 6))


def edit(row: int, column: int, value: str) -> list[str]:
    """The CSV with data row ``row`` (from 1; negative from the end) changed in ``column``."""
    lines = CSV.read_text().splitlines()
    index = 2 + row if row > 0 else len(lines) + row
    cells = lines[index].split(",")
    cells[column] = value
    lines[index] = ",".join(cells)
    return lines


LINES = CSV.read_text().splitlines()
BAD = [
    (edit(5, 0, "0.01"), "row 5: time 0.01 s does not follow row 4"),
    (edit(5, 0, "0.06"), "row 5: time 0.06 s does not follow row 4"),
    (edit(7, 2, "nan"), "row 7: NaN or infinite value"),
    ([*LINES[:5], LINES[3]], "3 samples; at least 4"),
    (edit(9, 4, "0.5"), "row 9: not a unit quaternion"),
    (edit(-1, 1, "0.48"), "row 201: does not close the cycle"),
    (edit(1, 1, "0.48"), "row 1: the pose is"),
    (edit(3, 3, "zero"), "row 3: not numbers"),
    (["t,x,y,z,qx,qy,qz,qw", *LINES[3:]], "expected 't,x,y,z,qw,qx,qy,qz'"),
]


@pytest.mark.parametrize(("rows", "message"), BAD)
def test_bad_rows_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], rows: list[str], message: str
) -> None:
    file = case(tmp_path, rows)
    out = tmp_path / "never"
    assert main(["run", str(file), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "case.toml" in err and "[path].file" in err and "cycle.csv" in err, err
    assert message in err, err
    assert not out.exists()
