"""Tiny sweep bases shared by the sweep tests: a PPR design (under a second a point)."""

from __future__ import annotations

from pathlib import Path

TINY_DESIGN = """
[robot]
kind = "ppr"
[region]
lower = [0.0, 0.0, -0.2617993877991494]
upper = [1.0, 1.0,  0.2617993877991494]
[[basis]]
kind = "linear"
[[basis]]
kind = "polynomial"
joints = ["q3"]
degree = 3
[margin]
epsilon = 0.05
[quadrature]
rule = "gauss-legendre"
points = 8
[verify]
start = [0.5, 0.5, 0.0]
radius = 0.05
cycles = 1
lbc_samples = 16
baselines = false
[figures]
sweep = false
"""


def write_sweep(folder: Path, body: str, name: str = "sweep.toml") -> Path:
    """``folder/base.toml`` (the tiny design) and ``folder/name`` with ``body``."""
    (folder / "base.toml").write_text(TINY_DESIGN)
    path = folder / name
    path.write_text('base = "base.toml"\n' + body)
    return path
