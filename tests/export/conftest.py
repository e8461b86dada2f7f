"""Fixtures the export tests share: a small Panda box design and a 3R tube design,
written by ``repik design``."""

from __future__ import annotations

from pathlib import Path

import pytest

from repik.cli import main

# The box of examples/panda_design.toml with a 10-function basis: `repik design` writes
# its design.json in about 3 s. The margin proof takes about 1 s; 60 s is its budget
# only, so that a loaded machine still proves it.
SMALL_DESIGN = """\
[robot]
kind = "panda"
task = "pose"

[region]
lower = [-0.3, -0.6, -0.3, -2.5, -0.3, 1.7, 0.485]
upper = [ 0.3,  0.0,  0.3, -1.9,  0.3, 2.3, 1.085]

[[basis]]
kind = "linear"
[[basis]]
kind = "polynomial"
joints = ["q1", "q3"]
degree = 2

[margin]
epsilon = 0.05
proof_seconds = 60.0

[quadrature]
rule = "sobol"
points = 512

[optimiser]
starts = 1

[verify]
start = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]
radius = 0.1
cycles = 1
lbc_samples = 16
baselines = false
simulate = false

[figures]
sweep = false
"""


@pytest.fixture(scope="session")
def small_design(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``design.json`` of :data:`SMALL_DESIGN`, written once per test session."""
    folder = tmp_path_factory.mktemp("small-design")
    (folder / "small.toml").write_text(SMALL_DESIGN, encoding="utf-8")
    out = folder / "out"
    args = ["design", str(folder / "small.toml"), "--out", str(out), "--no-figures", "--quiet"]
    assert main(args) == 0
    return out / "design.json"


# The 3R tube design of tests/experiment/test_design_tube_file.py with a 64-sample centre
# line (the augmented control's own circle); the proof takes about a second, and its 60 s
# budget only keeps a loaded machine from leaving the margin unproven.
TUBE_ARM = """\
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 0.8, 0.6]

[start]
q = [0.3, 0.9, 0.7]

[path]
kind = "circle"
center_offset = [-0.3, 0.0]
speed = 1.8849555921538759
cycles = 1

[integrator]
method = "rk8"
steps_per_cycle = 64

[[control]]
name = "keep"
inverse = "augmented"
h = "q1 + q2 + q3"
"""
TUBE_DESIGN = """\
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 0.8, 0.6]

[region]
kind = "tube"
radius = 0.05
experiment = "arm.toml"
control = "keep"

[[basis]]
kind = "linear"
[[basis]]
kind = "polynomial"
degree = 3

[margin]
epsilon = 0.05
proof_seconds = 60.0

[quadrature]
along = 32
points = 8

[verify]
cycles = 1
"""


@pytest.fixture(scope="session")
def tube_design(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``design.json`` of :data:`TUBE_DESIGN` (a tube region), written once."""
    folder = tmp_path_factory.mktemp("tube-design")
    (folder / "arm.toml").write_text(TUBE_ARM, encoding="utf-8")
    (folder / "tube.toml").write_text(TUBE_DESIGN, encoding="utf-8")
    out = folder / "out"
    args = ["design", str(folder / "tube.toml"), "--out", str(out), "--no-figures", "--quiet"]
    assert main(args) == 0
    return out / "design.json"
