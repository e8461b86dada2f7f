"""A tube design exported: the C against the loaded Python design, and its status 3
against :meth:`Tube.first_exit` and an independent distance written here.

The design.json is ``repik design`` of the 3R tube file (``conftest.tube_design``); the
export is compiled under ``-std=c99 -O2 -Wall -Wextra -Werror -pedantic`` and called
through ctypes (``c_build``).
"""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest

from c_build import FLAGS, batch, build, compiler, write
from repik.cli import main
from repik.design.designed import DesignedInverse
from repik.design.tube import Tube
from repik.experiment.design_store import load_design
from repik.export import export_c
from repik.export.command import load_control
from repik.export.region import blocks, segments

B = 10_000
WELL = 0.1  # margin above which the C agrees with NumPy to 1e-12 relative
OUT = 1 + 1e-9  # Tube.first_exit's default: outside where the distance exceeds this


def segment_points(tube: Tube) -> tuple[np.ndarray, np.ndarray]:
    """Every segment's start and end (unscaled), the lines closed."""
    starts = np.concatenate(tube.lines)
    ends = np.concatenate([np.roll(line, -1, axis=0) for line in tube.lines])
    return starts, ends


def golden_distance(tube: Tube, Q: np.ndarray) -> np.ndarray:
    """``min_k min_s max_j |Q_j − c_k(s)_j| / ρ_j`` by golden-section search in ``s`` on
    each segment (the function is convex in ``s``), then the ends: an independent
    formula for :meth:`Tube.distance`."""
    starts, ends = segment_points(tube)
    e = (Q[:, None, :] - starts[None]) / tube.radius  # (P, S, n)
    d = ((ends - starts) / tube.radius)[None]

    def g(s: np.ndarray) -> np.ndarray:
        return np.max(np.abs(e - s[..., None] * d), axis=-1)

    lo, hi = np.zeros(e.shape[:2]), np.ones(e.shape[:2])
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(90):
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        left = g(a) < g(b)
        hi = np.where(left, b, hi)
        lo = np.where(left, lo, a)
    best = np.minimum(np.minimum(g(lo), g(hi)), np.minimum(g(np.zeros_like(lo)), g(hi * 0 + 1)))
    return np.asarray(best.min(axis=1))


def near_tube(tube: Tube, size: int, seed: int) -> np.ndarray:
    """Points ``c(s) + u`` of random segments, ``u`` uniform in ``[−1.5ρ, 1.5ρ]``."""
    rng = np.random.default_rng(seed)
    starts, ends = segment_points(tube)
    k = rng.integers(0, starts.shape[0], size)
    s = rng.uniform(0.0, 1.0, (size, 1))
    return starts[k] + s * (ends[k] - starts[k]) + tube.radius * rng.uniform(-1.5, 1.5, (size, 3))


@pytest.fixture(scope="module")
def exported(tube_design: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    design = load_design(tube_design)
    assert isinstance(design.region, Tube)
    inverse, origin = load_control(tube_design, None)
    code = export_c(inverse, "tb", origin)
    return design, code, build(code, tmp_path_factory.mktemp("tube-c"))


def test_the_c_is_the_loaded_design_and_leaves_the_tube_where_python_does(exported) -> None:  # type: ignore[no-untyped-def]
    design, _, lib = exported
    inverse, tube = design.inverse, design.region
    Q = near_tube(tube, B, 1)
    X = np.random.default_rng(2).normal(size=(B, 2))
    got = batch(lib, 3, 2, Q, X)
    margin = inverse.margin(Q)
    np.testing.assert_allclose(got["margin"], margin, rtol=1e-12, atol=1e-14)
    regular = margin > 0.02
    assert regular.sum() > B // 2
    distance = tube.distance(Q)
    outside = distance > OUT
    assert 0.2 < outside[regular].mean() < 0.8  # both sides are tested
    assert got["status"][regular].tolist() == np.where(outside, 3, 0)[regular].tolist()
    some = slice(0, 1000)
    assert np.array_equal(outside[some], [tube.first_exit(q[None]) is not None for q in Q[some]])
    mine = golden_distance(tube, Q[some])
    np.testing.assert_allclose(mine, distance[some], rtol=0, atol=1e-12)
    expected = inverse.apply(Q[regular], X[regular])  # q̇ is written outside the tube too
    scale = np.linalg.norm(expected, axis=-1, keepdims=True)
    assert np.all(np.abs(got["qdot"][regular] - expected) <= 1e-10 * scale)
    well = margin[regular] > WELL
    assert well.sum() > B // 2
    assert np.all(np.abs(got["qdot"][regular] - expected)[well] <= 1e-12 * scale[well])


def test_points_at_the_boundary_get_pythons_decision(exported) -> None:  # type: ignore[no-untyped-def]
    design, _, lib = exported
    tube = design.region
    rng = np.random.default_rng(3)
    starts, ends = segment_points(tube)
    k = rng.integers(0, starts.shape[0], 300)
    centre = starts[k] + rng.uniform(0.0, 1.0, (300, 1)) * (ends[k] - starts[k])
    v = rng.uniform(-1.0, 1.0, (300, 3))
    u = tube.radius * v / np.abs(v).max(axis=1, keepdims=True)
    leaves = tube.distance(centre + 3 * u) > OUT  # rays that leave the tube by t = 3
    assert leaves.sum() > 200
    centre, u = centre[leaves], u[leaves]
    lo, hi = np.zeros(centre.shape[0]), np.full(centre.shape[0], 3.0)
    for _ in range(80):  # bisect for the threshold along each ray
        mid = (lo + hi) / 2
        out = tube.distance(centre + mid[:, None] * u) > OUT
        hi, lo = np.where(out, mid, hi), np.where(out, lo, mid)
    steps = np.array([-1e-7, -1e-10, -1e-13, -1e-15, 0.0, 1e-15, 1e-13, 1e-10, 1e-7])
    t = (hi[:, None] * (1 + steps)).reshape(-1)
    Q = np.repeat(centre, steps.size, axis=0) + t[:, None] * np.repeat(u, steps.size, axis=0)
    distance = tube.distance(Q)
    assert np.all(np.abs(distance - OUT) < 1e-5)
    outside = distance > OUT
    assert 0.3 < outside.mean() < 0.7
    assert design.inverse.margin(Q).min() > 0.02
    got = batch(lib, 3, 2, Q, np.ones((Q.shape[0], 2)))
    assert got["status"].tolist() == np.where(outside, 3, 0).tolist()
    mine = golden_distance(tube, Q)
    clear = np.abs(distance - OUT) > 1e-11
    assert clear.sum() > Q.shape[0] // 3
    assert np.array_equal(mine[clear] > OUT, outside[clear])


def test_a_dense_tube_of_two_lines_is_decided_as_python_decides(exported, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The design's line cut in two (256 segments in all, 16 blocks of 16) and a second line
    shifted 3ρ from it: points near either line, far from both, and bisected onto the
    boundary get Python's decision; the block boxes hold their segments."""
    design, _, _ = exported
    line = design.region.lines[0]
    ends = np.roll(line, -1, axis=0)
    s = np.arange(2)[:, None, None] / 2.0
    dense = (line[None] + s * (ends - line)[None]).transpose(1, 0, 2).reshape(-1, 3)
    tube = Tube.around([dense, dense[::-1] + 3 * design.region.radius], design.region.radius)
    inverse = design.inverse
    lib = build(
        export_c(
            DesignedInverse(inverse.manipulator, inverse.basis, inverse.coefficients, tube), "dt"
        ),
        tmp_path,
    )
    a, d = segments(tube)
    size, lo, hi = blocks(a, d)
    assert a.shape[0] == 2 * dense.shape[0] and size == 16 and lo.shape[0] == 16
    for b in range(lo.shape[0]):  # each box holds its segments' sample points
        k = slice(b * size, (b + 1) * size)
        for t in np.linspace(0.0, 1.0, 5):
            p = a[k] + t * d[k]
            assert np.all(p >= lo[b] - 1e-12) and np.all(p <= hi[b] + 1e-12)
    near = near_tube(tube, 3000, 5)
    rng = np.random.default_rng(7)
    sign = rng.choice([-1.0, 1.0], (300, 3))  # ≥ 8ρ per joint: ≥ 3.5ρ from both lines
    far = near[:300] + tube.radius * sign * rng.uniform(8.0, 40.0, (300, 3))
    starts, stops = segment_points(tube)
    k = rng.integers(0, starts.shape[0], 60)
    centre = starts[k] + rng.uniform(0.0, 1.0, (60, 1)) * (stops[k] - starts[k])
    v = rng.uniform(-1.0, 1.0, (60, 3))
    u = tube.radius * v / np.abs(v).max(axis=1, keepdims=True)
    lo_t, hi_t = np.zeros(60), np.full(60, 6.0)
    for _ in range(56):
        mid = (lo_t + hi_t) / 2
        out = tube.distance(centre + mid[:, None] * u) > OUT
        hi_t, lo_t = np.where(out, mid, hi_t), np.where(out, lo_t, mid)
    t = (hi_t[:, None] * (1 + np.array([-1e-13, -1e-15, 0.0, 1e-15, 1e-13]))).reshape(-1)
    edge = np.repeat(centre, 5, axis=0) + t[:, None] * np.repeat(u, 5, axis=0)
    Q = np.concatenate([near, far, edge])
    outside = tube.distance(Q) > OUT
    assert 0.2 < outside[:3000].mean() < 0.8 and outside[3000:3300].all()
    assert 0.2 < outside[3300:].mean() < 0.8
    got = batch(lib, 3, 2, Q, np.ones((Q.shape[0], 2)))
    decided = (got["status"] == 0) | (got["status"] == 3)
    assert decided.mean() > 0.9
    assert got["status"][decided].tolist() == np.where(outside, 3, 0)[decided].tolist()


def test_the_region_test_itself_agrees_at_nan_and_infinite_configurations(
    exported, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    """``tb_outside`` (static; reached by including the source) against ``Tube.distance``
    where a joint is NaN (Python: not outside) or ±inf (outside), which ``P_velocity``
    reports as singular before it asks."""
    design, code, _ = exported
    tube = design.region
    write(code, tmp_path)
    (tmp_path / "probe.c").write_text(
        '#include "tb.c"\nint probe(const double *q) { return tb_outside(q); }\n', "utf-8"
    )
    command = [compiler(), *FLAGS, "-shared", "-fPIC", "probe.c", "-o", "libprobe.so", "-lm"]
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    probe = ctypes.CDLL(str(tmp_path / "libprobe.so")).probe
    base = near_tube(tube, 40, 8)
    for j in range(3):
        for value in (np.nan, np.inf, -np.inf):
            Q = base.copy()
            Q[:, j] = value
            with np.errstate(invalid="ignore"):
                expected = (tube.distance(Q) > OUT).astype(int).tolist()
            got = [probe(ctypes.c_void_p(np.ascontiguousarray(q).ctypes.data)) for q in Q]
            assert got == expected, (j, value)


def test_the_header_documents_the_tube_and_its_margin(exported, tube_design: Path) -> None:  # type: ignore[no-untyped-def]
    design, code, _ = exported
    tube = design.region
    header = " ".join(code.header.replace(" * ", " ").split())
    segments = sum(line.shape[0] for line in tube.lines)
    assert f"Certified region (tube): 1 closed centre line(s), {segments} segments" in header
    assert "radius rho = [0.05, 0.05, 0.05]" in header
    assert "scaled max-norm distance" in header and "d(q) > 1 + 1e-09" in header
    assert f"Certified margin on it: {design.document['margin']:.6g}" in header
    assert f"design sha256: {design.document['sha256']}" in header
    assert f"static const double tb_tube_a[{segments}][tb_N]" in code.source


def test_repik_export_writes_the_tube_design(tube_design: Path, tmp_path: Path) -> None:
    out = tmp_path / "tb"
    assert main(["export", str(tube_design), "--prefix", "tb", "--out", str(out)]) == 0
    inverse, origin = load_control(tube_design, None)
    code = export_c(inverse, "tb", origin)
    assert (out / "tb.h").read_text(encoding="utf-8") == code.header
    assert (out / "tb.c").read_text(encoding="utf-8") == code.source
