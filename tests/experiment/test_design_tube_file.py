"""The region objective on a tube (``[region] kind = "tube"`` with ``experiment`` and
``control``): nodes in the tube, weights its mean, the centre line the control's own
cycle, a repeatable design nearer to ``G_d`` on the tube than the box design, a
design.json that records the tube and loads back; bad files fail in one line."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from repik.cli import main
from repik.design.engine import design_inverse
from repik.design.tube import Tube
from repik.experiment.design_document import design_document
from repik.experiment.design_file import load_design_spec, run_design
from repik.experiment.design_store import load_design
from repik.experiment.design_tube_file import TubeDesignRun
from repik.inverses import AugmentedInverse, Pseudoinverse
from repik.manipulators import PlanarChain
from repik.report.figures_design import design_figures
from repik.report.table import design_table
from repik.simulation import Circle, simulate
from repik.simulation.fixed import simulate_fixed

ARM = PlanarChain("RRR", [1.0, 0.8, 0.6])
Q0 = np.array([0.3, 0.9, 0.7])
RADIUS, STEPS, ALONG, OFFSETS = 0.05, 200, 32, 8
FAMILIES = [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}]
EXPERIMENT = f"""
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 0.8, 0.6]

[start]
q = [0.3, 0.9, 0.7]

[path]
kind = "circle"
center_offset = [-0.3, 0.0]
speed = {2 * math.pi * 0.3!r}
cycles = 1

[integrator]
method = "rk8"
steps_per_cycle = {STEPS}

[[control]]
name = "pinv"
inverse = "pseudoinverse"

[[control]]
name = "keep"
inverse = "augmented"
h = "q1 + q2 + q3"
"""
DESIGN = f"""
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 0.8, 0.6]

[region]
kind = "tube"
radius = {RADIUS}
experiment = "arm.toml"
control = "keep"

[[basis]]
kind = "linear"
[[basis]]
kind = "polynomial"
degree = 3

[margin]
epsilon = 0.05
proof_seconds = 2.0

[quadrature]
along = {ALONG}
points = {OFFSETS}

[verify]
cycles = 2
"""


def circle() -> Circle:
    p0 = ARM.fk(Q0)
    return Circle(p0 - [0.3, 0.0], p0)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    here = tmp_path_factory.mktemp("tube")
    (here / "arm.toml").write_text(EXPERIMENT, encoding="utf-8")
    (here / "tube.toml").write_text(DESIGN, encoding="utf-8")
    return here


@pytest.fixture(scope="module")
def designed(folder: Path) -> TubeDesignRun:
    run = run_design(load_design_spec(folder / "tube.toml"))
    assert isinstance(run, TubeDesignRun)
    return run


def mean_gap(inverse: Any, nodes: np.ndarray, weights: np.ndarray) -> float:
    """``Σ w_p ‖G(q_p) − J⁺(q_p)‖²_F``, written out."""
    J = ARM.jacobian(nodes)
    pinv = np.linalg.pinv(J)
    return float(weights @ np.sum((inverse(nodes) - pinv) ** 2, axis=(1, 2)))


def test_the_centre_line_is_the_controls_own_cycle(designed: TubeDesignRun) -> None:
    path = circle()
    run = simulate_fixed(
        AugmentedInverse(ARM, gradient=[1.0, 1.0, 1.0]),
        path,
        Q0,
        speed=path.length,
        method="rk8",
        steps_per_cycle=STEPS,
        stop_at_limit=False,
    )
    (line,) = designed.result.tube.lines
    assert line.shape == (STEPS, 3)
    np.testing.assert_allclose(line, run.q[:-1], atol=1e-12)


def test_the_nodes_lie_in_the_tube_and_weigh_its_mean(designed: TubeDesignRun) -> None:
    quad, tube = designed.result.quadrature, designed.result.tube
    assert quad.size == ALONG * OFFSETS and quad.rule == "tube"
    assert tube.distance(quad.nodes).max() <= 1 + 1e-12
    # independently: ‖q − c(s)‖∞ ≤ ρ at a point c(s) of the closed polyline, densely sampled
    (line,) = tube.lines
    a, b = line, np.roll(line, -1, axis=0)
    t = np.linspace(0.0, 1.0, 101)[:, None, None]
    dense = (a + t * (b - a)).reshape(-1, 3)
    step = np.max(np.abs(b - a)) / 100
    gaps = np.abs(quad.nodes[:, None, :] - dense[None]).max(axis=-1).min(axis=1)
    assert gaps.max() <= RADIUS + step
    np.testing.assert_allclose(quad.weights, 1.0 / quad.size, rtol=1e-15)
    # the mean of q is the arclength centroid of the line (offsets average out)
    lengths = np.linalg.norm((b - a) / RADIUS, axis=1)
    centroid = lengths @ ((a + b) / 2) / lengths.sum()
    assert np.abs(quad.weights @ quad.nodes - centroid).max() < 0.1 * RADIUS


def test_the_design_is_repeatable_and_nearer_on_the_tube_than_the_box_design(
    designed: TubeDesignRun,
) -> None:
    result = designed.result
    path = circle()
    run = simulate(result.inverse, path, Q0, cycles=3, speed=path.length, rtol=1e-10, atol=1e-10)
    assert run.drift.max() <= 1e-9
    assert result.check is not None and result.check.drift.max() <= 1e-9
    quad, tube = result.quadrature, result.tube
    box = tube.bounding_box()
    assert np.all(box.lower <= quad.nodes) and np.all(quad.nodes <= box.upper)
    boxed = design_inverse(
        ARM, FAMILIES, box, epsilon=0.05, points=8, verify=None, proof_seconds=1
    )
    ours = mean_gap(result.inverse, quad.nodes, quad.weights)
    np.testing.assert_allclose(result.cost, ours, rtol=1e-9)
    assert ours <= mean_gap(boxed.inverse, quad.nodes, quad.weights)
    assert result.margin.observed_min >= 0.05 * (1 - 1e-6)


def test_design_json_records_the_tube_and_loads_back(
    designed: TubeDesignRun, folder: Path
) -> None:
    document = json.loads(json.dumps(design_document(designed)))
    region = document["region"]
    assert region["kind"] == "tube" and region["radius"] == [RADIUS] * 3
    assert region["centre_line"]["control"] == "keep"
    assert region["centre_line"]["experiment"] == str((folder / "arm.toml").resolve())
    assert region["centre_line"]["samples"] == STEPS
    assert document["objective"] == {"kind": "region"}
    assert document["design"] == tomllib.loads((folder / "tube.toml").read_text("utf-8"))
    assert document["quadrature"]["nodes"] == ALONG * OFFSETS
    (check,) = document["checks"]
    assert check["floor"] is None and len(check["drift"]) == 2
    file = folder / "design.json"
    file.write_text(json.dumps(document), encoding="utf-8")
    loaded = load_design(file)
    assert isinstance(loaded.region, Tube)
    q = designed.result.quadrature.nodes[:16]
    np.testing.assert_allclose(loaded.inverse(q), designed.result.inverse(q), atol=1e-13)
    assert not np.allclose(loaded.inverse(q), Pseudoinverse(ARM)(q))
    text = design_table(designed)
    assert "region objective on a tube" in text and "'keep' of arm.toml" in text
    assert design_figures(designed, folder / "figures") == []


BAD = [
    ("radius = 0.05\n", "", "[region].radius"),
    (
        'control = "keep"',
        'control = "nobody"',
        "no control named 'nobody'; valid choices: pinv, keep",
    ),
    (
        'control = "keep"',
        'control = "pinv"',
        "[region].control: 'pinv' of arm.toml does not close",
    ),
    ('control = "keep"\n', "", "[region].control"),
    ('experiment = "arm.toml"', 'experiment = "none.toml"', "[region].experiment"),
    ("radius = 0.05", "radius = 0.05\nlower = [0, 0, 0]", "[region].lower: unknown key"),
    ("points = 8", 'points = 8\nrule = "sobol"', "[quadrature].rule: unknown key"),
    ("along = 32", "along = 0", "[quadrature].along"),
    ("cycles = 2", "cycles = 2\nradius = 0.1", "[verify].radius: unknown key"),
    (
        "[verify]",
        '[objective]\nkind = "region"\nexperiment = "arm.toml"\n[verify]',
        "[objective].experiment",
    ),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD, ids=[b[2][:40] for b in BAD])
def test_bad_tube_design_files_fail_in_one_line(
    folder: Path, old: str, new: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert old in DESIGN
    file = folder / "bad.toml"
    file.write_text(DESIGN.replace(old, new, 1), encoding="utf-8")
    capsys.readouterr()
    out = folder / "bad-out"
    assert main(["design", str(file), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("repik: error: ")
    assert str(file) in err and message in err, err
    assert not out.exists()
