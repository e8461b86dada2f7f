"""Task-objective design files (``[objective] kind = "task"``) end to end: ``repik
design`` writes a design.json holding the tube, floors, checks and certificate; it
loads back with the tube as its region; ``repik run`` with it closes and warns only
when the joints leave the tube; every bad input is one line, exit 2, nothing written."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from repik.cli import main
from repik.design.tube import Tube
from repik.experiment.design_file import parse_design_spec
from repik.experiment.design_store import load_design, margin_status
from repik.experiment.design_task_file import TaskDesignSpec
from repik.experiment.fields import ExperimentError

# The 3R arm of tests/design/test_task.py: a 0.3 m circle from its start, one cycle per second.
EXPERIMENT = f"""
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 0.8, 0.6]

[start]
q = [0.3, 0.9, 0.7]

[path]
kind = "circle"
center_offset = [{{offset}}, 0.0]
speed = {2 * math.pi * 0.3!r}
cycles = 2

[integrator]
method = "DOP853"
rtol = 1e-10
atol = 1e-10

[[control]]
name = "pinv"
inverse = "pseudoinverse"

[[control]]
name = "posture"
inverse = "posture"
gain = 10.0

[[control]]
name = "dls"
inverse = "damped_pseudoinverse"
damping = 0.01
"""

DESIGN = """
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 0.8, 0.6]

[objective]
kind = "task"
experiment = "arm.toml"
control = "pinv"

[region]
kind = "tube"
radius = 0.05

[[basis]]
kind = "linear"
[[basis]]
kind = "polynomial"
degree = 3

[margin]
epsilon = 0.05
proof_seconds = 120.0

[verify]
cycles = 2
"""

DESIGNED = """
[[control]]
name = "designed"
inverse = "design"
file = "task-design/design.json"
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    here = tmp_path_factory.mktemp("task")
    (here / "arm.toml").write_text(EXPERIMENT.replace("{offset}", "-0.3"), encoding="utf-8")
    (here / "task.toml").write_text(DESIGN, encoding="utf-8")
    return here


@pytest.fixture(scope="module")
def designed(folder: Path) -> Path:
    """``repik design task.toml`` (figures included): its output folder."""
    out = folder / "task-design"
    assert main(["design", str(folder / "task.toml"), "--out", str(out), "--quiet"]) == 0
    return out


def run_with_design(folder: Path, offset: float, capsys: pytest.CaptureFixture[str]) -> Any:
    """``repik run`` of the circle at ``offset`` with the pseudoinverse and the design."""
    name = f"run{abs(offset):g}"
    experiment = folder / f"{name}.toml"
    experiment.write_text(EXPERIMENT.replace("{offset}", repr(offset)) + DESIGNED, "utf-8")
    capsys.readouterr()
    out = folder / f"{name}-results"
    assert main(["run", str(experiment), "--out", str(out), "--no-figures"]) == 0
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    return results["controls"]["designed"], capsys.readouterr().err


def test_the_design_file_writes_the_task_design(designed: Path) -> None:
    document = json.loads((designed / "design.json").read_text(encoding="utf-8"))
    assert document["objective"]["kind"] == "task"
    as_read = tomllib.loads((designed.parent / "task.toml").read_text("utf-8"))
    assert document["design"] == as_read, "the design file as read"
    assert document["region"]["kind"] == "tube" and document["region"]["radius"] == [0.05] * 3
    (task,) = document["objective"]["tasks"]
    (check,) = document["checks"]
    assert task["name"] == check["name"] == "arm"
    assert check["floor"] == task["floor"] > 0
    assert len(check["excess"]) == len(check["drift"]) == len(check["cycle_change"]) == 2
    assert max(check["drift"]) < 1e-9 and check["left_tube_at_s"] is None
    assert 0 <= check["above_floor"] < 0.05  # at the floor of any closing control
    margins = document["margins"]
    assert margins["proof"]["status"] == "proven" and margins["certified"] >= 0.05
    assert len(margins["proofs"]) == margins["proof"]["cover_boxes"]
    assert margin_status(document).startswith("certified margin ≥")
    for figure in ("design_task_joints", "design_task_excess"):
        assert (designed / f"{figure}.png").is_file() and (designed / f"{figure}.svg").is_file()


def test_it_loads_back_with_the_tube_as_its_region(designed: Path) -> None:
    loaded = load_design(designed / "design.json")
    region = loaded.inverse.region
    assert isinstance(region, Tube) and region is loaded.region
    document = loaded.document
    np.testing.assert_allclose(region.lines[0], document["region"]["lines"][0])
    start = np.array(document["objective"]["tasks"][0]["start"])
    assert region.first_exit(start[None]) is None  # the lift starts at the task's start


def test_a_run_with_the_design_closes_in_its_tube(
    folder: Path, designed: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    control, err = run_with_design(folder, -0.3, capsys)
    assert max(control["drift"]) < 1e-9
    assert control["left_design_region_at_s"] is None and "WARNING" not in err


def test_a_run_leaving_the_tube_warns(
    folder: Path, designed: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    control, err = run_with_design(folder, -0.5, capsys)  # a wider circle: off the lift
    assert control["left_design_region_at_s"] is not None
    assert "WARNING" in err and "leave the design's region" in err


def test_several_tasks_with_weights_parse(folder: Path) -> None:
    data: dict[str, Any] = {
        "robot": {"kind": "planar", "joints": "RRR", "lengths": [1.0, 0.8, 0.6]},
        "objective": {
            "kind": "task",
            "tasks": [
                {"experiment": "arm.toml", "weight": 2.0, "name": "first"},
                {"experiment": "arm.toml", "name": "second"},
            ],
            "harmonics": 4,
        },
        "region": {"kind": "tube", "radius": [0.05, 0.04, 0.03]},
        "basis": [{"kind": "linear"}],
    }
    spec = parse_design_spec(data, "several.toml", folder=folder)
    assert isinstance(spec, TaskDesignSpec)
    assert [(t.name, t.weight) for t in spec.tasks] == [("first", 2.0), ("second", 1.0)]
    assert spec.desired.name == "pseudoinverse" and spec.harmonics == 4
    np.testing.assert_array_equal(spec.radius, [0.05, 0.04, 0.03])
    data["objective"]["tasks"][1]["name"] = "first"
    with pytest.raises(ExperimentError, match=r"tasks\[2\]\.name: duplicate"):
        parse_design_spec(data, "several.toml", folder=folder)


BAD = [
    ('kind = "task"', 'kind = "nearest"', "[objective].kind: unknown value 'nearest'"),
    ('experiment = "arm.toml"\n', "", "[objective].experiment: missing required key"),
    ('"arm.toml"', '"nowhere.toml"', "[objective].experiment:"),
    (
        "lengths = [1.0, 0.8, 0.6]\n\n[objective]",
        "lengths = [1.0, 1.0, 1.0]\n\n[objective]",
        "[objective].experiment: its robot",
    ),
    ('control = "pinv"', 'control = "posture"', "[objective].control: 'posture'"),
    ('control = "pinv"', 'control = "dls"', "not an exact inverse"),
    ('control = "pinv"', 'control = "nobody"', "[objective].control: no control named"),
    ("radius = 0.05", "radius = -0.05", "[region].radius"),
    ("radius = 0.05", "radius = [0.05, 0.05]", "[region].radius"),
    ('kind = "tube"', 'kind = "box"', "[region].kind: a task objective is certified on a tube"),
    ("epsilon = 0.05", "safety_lower = [0.0, 0.0, 0.0]", "[margin].safety_lower: unknown key"),
    ("[verify]", "[quadrature]\npoints = 4\n[verify]", "[quadrature]: unknown section"),
    ('control = "pinv"', 'control = "pinv"\nharmonics = 0', "[objective].harmonics"),
    ('control = "pinv"', 'tasks = [{ experiment = "arm.toml" }]', "[objective].experiment: give"),
]
TUBE_FOR_REGION = """
[robot]
kind = "ppr"

[region]
kind = "tube"
radius = 0.1
lower = [0.0, 0.0, -0.2]
upper = [0.0, 0.0, 0.2]

[[basis]]
kind = "linear"
"""


@pytest.mark.parametrize(("old", "new", "message"), BAD, ids=[b[2][:40] for b in BAD])
def test_bad_task_design_files_fail_in_one_line(
    folder: Path, old: str, new: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert old in DESIGN
    file = folder / "bad.toml"
    file.write_text(DESIGN.replace(old, new, 1), encoding="utf-8")
    _refused(file, message, capsys)


def test_a_tube_for_the_region_objective_takes_no_box_bounds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "tube.toml"
    file.write_text(TUBE_FOR_REGION, encoding="utf-8")
    _refused(file, "[region].lower: unknown key", capsys)


def _refused(file: Path, message: str, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    out = file.parent / "bad-out"
    assert main(["design", str(file), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("repik: error: ")
    assert str(file) in err and message in err, err
    assert not out.exists()


def test_an_unbounded_proof_is_written_as_null() -> None:
    from repik.design.proof import MarginProof
    from repik.experiment.design_document import union_summary
    from repik.experiment.design_store import proof_summary

    open_box = MarginProof(
        "not proven", 0.05, -math.inf, 7, 1.0, "affine", "budget", None, -math.inf
    )
    summary = proof_summary(open_box)
    assert summary is not None and summary["bound"] is None and summary["unresolved_bound"] is None
    union = union_summary((open_box,))
    assert union is not None and union["status"] == "not proven" and union["bound"] is None
    json.dumps(summary, allow_nan=False)
