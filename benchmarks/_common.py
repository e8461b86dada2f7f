"""Shared pieces of the benchmarks: the machine, the versions, robust timing, the Panda setup."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

START = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])  # examples/panda_circle.toml
CENTER = np.array([0.373724040111762, 0.0, 0.515513206152051])
RADIUS, SPEED = 0.1, 0.1


def machine() -> str:
    """CPU model, cores and package versions, one line each."""
    model = "unknown CPU"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    versions = [f"python {platform.python_version()}"]
    for name in ("numpy", "numba", "pin", "repik", "roboticstoolbox-python"):
        try:
            versions.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{name} not installed")
    return f"machine: {model}, {os.cpu_count()} cores\nversions: {', '.join(versions)}"


def timed(fn: Callable[[], object], repeats: int) -> np.ndarray:
    """Wall times in seconds of ``repeats`` calls of ``fn`` (after one warm-up call)."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return np.array(times)


def summary(times: np.ndarray, unit: float = 1.0, label: str = "s") -> str:
    """``median [min, max]`` scaled by ``unit``."""
    t = times * unit
    return f"median {np.median(t):.4g} {label} [min {t.min():.4g}, max {t.max():.4g}]"


def circle_schedule(steps: int) -> tuple[np.ndarray, np.ndarray]:
    """RK4 stage velocities ``(steps, 4, 6)`` and step sizes for one cycle of the circle."""
    period = 2 * np.pi * RADIUS / SPEED
    h = np.full(steps, period / steps)
    t = (np.arange(steps)[:, None] + np.array([0.0, 0.5, 0.5, 1.0])) * h[0]
    angle = SPEED * t / RADIUS  # counterclockwise about +z from the start (+x of the centre)
    xdot = np.zeros((steps, 4, 6))
    xdot[..., 0] = -SPEED * np.sin(angle)
    xdot[..., 1] = SPEED * np.cos(angle)
    return xdot, h


RK4_A = np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]])
RK4_B = np.array([1, 2, 2, 1]) / 6.0
