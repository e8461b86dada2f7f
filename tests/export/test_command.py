"""``repik export design.json``: a design written by ``repik design``, exported, compiled
and compared with the design as Python loads it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from c_build import batch, build
from repik.cli import main
from repik.experiment.design_store import load_design
from repik.export import ExportedC

B = 2000


def test_the_exported_design_is_the_loaded_design(small_design: Path, tmp_path: Path) -> None:
    out = tmp_path / "dj"
    assert main(["export", str(small_design), "--prefix", "dj", "--out", str(out)]) == 0
    header = (out / "dj.h").read_text(encoding="utf-8")
    document = json.loads(small_design.read_text(encoding="utf-8"))
    assert document["margin"] is not None, "the small design's margin was not proven"
    assert f"design sha256: {document['sha256']}" in header
    assert f"Certified margin on it: {document['margin']:.6g}" in header
    exported = ExportedC("dj", header, (out / "dj.c").read_text(encoding="utf-8"))
    lib = build(exported, out)
    design = load_design(str(small_design)).inverse
    box = design.region
    rng = np.random.default_rng(3)
    inside = rng.uniform(box.lower, box.upper, (B, 7))
    # beyond the box by 1e-3 … 0.1 in one joint, else inside
    beyond = rng.uniform(box.lower, box.upper, (B // 10, 7))
    joint = rng.integers(0, 7, B // 10)
    side = rng.integers(0, 2, B // 10)
    step = rng.uniform(1e-3, 0.1, B // 10)
    rows = np.arange(B // 10)
    beyond[rows, joint] = np.where(side, box.upper[joint] + step, box.lower[joint] - step)
    Q = np.concatenate([inside, beyond])
    X = rng.normal(size=(len(Q), 6))
    got = batch(lib, 7, 6, Q, X)
    margin = design.margin(Q)
    np.testing.assert_allclose(got["margin"], margin, rtol=1e-12, atol=1e-14)
    assert margin.min() > 0.02  # regular throughout: a certified margin of 0.05
    assert np.all(got["status"][:B] == 0) and np.all(got["status"][B:] == 3)
    expected = design.apply(Q, X)
    scale = np.linalg.norm(expected, axis=-1, keepdims=True)
    assert np.all(np.abs(got["qdot"] - expected) <= 1e-12 * scale)
