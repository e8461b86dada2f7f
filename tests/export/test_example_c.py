"""``examples/c``: its Makefile exports and builds ``cycle.c``, whose printed drift per
cycle is that of an RK4 written here over the Python inverses."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from c_build import compiler
from repik.experiment import load_experiment
from repik.experiment.design_store import load_design
from repik.fast import compiled
from repik.inverses.base import GeneralizedInverse

ROOT = Path(__file__).parents[2]
EXAMPLE = ROOT / "examples" / "c"
CIRCLE = ROOT / "examples" / "panda_circle.toml"
STEPS = 1000


@pytest.fixture(scope="module")
def printed(small_design: Path, tmp_path_factory: pytest.TempPathFactory) -> str:
    """``make run`` in a copy of examples/c, exporting the small design."""
    make = shutil.which("make")
    assert make, "no make on PATH: .ci/run installs it"
    folder = tmp_path_factory.mktemp("example-c")
    for name in ("cycle.c", "Makefile"):
        shutil.copy(EXAMPLE / name, folder / name)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    variables = [
        f"REPIK={sys.executable} -m repik",
        f"CC={compiler()}",
        f"EXAMPLES={ROOT / 'examples'}",
        f"DESIGN={small_design}",
    ]
    done = subprocess.run(
        [make, "run", *variables], cwd=folder, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert sorted(p.name for p in (folder / "build").iterdir()) == [
        ".repik-output",
        "designed.c",
        "designed.h",
        "pinv.c",
        "pinv.h",
        "pinv_task.h",
    ]
    return done.stdout


RK4_A = np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]])
RK4_B = np.array([1, 2, 2, 1]) / 6.0
C = np.array([0.0, 0.5, 0.5, 1.0])


def task(cycles: int) -> tuple[np.ndarray, float]:
    """ẋ at every RK4 stage of ``cycles`` cycles of the experiment's circle, from its own
    path ``(cycles·STEPS, 4, m)``, and the step ``h`` (s)."""
    experiment = load_experiment(CIRCLE)
    path, speed = experiment.path, experiment.speed
    h = path.length / speed / STEPS
    t = (np.arange(cycles * STEPS)[:, None] + C) * h
    return path.task_velocity(speed * t, speed, experiment.manipulator.m), h


def rk4(inverse: GeneralizedInverse, cycles: int) -> tuple[np.ndarray, np.ndarray]:
    """repik.fast's fixed-step RK4 over ``cycles`` cycles: ‖q − q0‖ after each cycle, and
    the states after every step ``(cycles·STEPS, n)``."""
    q0 = load_experiment(CIRCLE).q0
    XD, h = task(cycles)
    fast = compiled(inverse)
    assert fast is not None
    steps = len(XD)
    states, singular = fast.explicit_rk(
        q0[None], XD, np.full(steps, h), RK4_A, RK4_B, list(range(steps))
    )
    assert singular[0] == -1
    ends = states[0, STEPS - 1 :: STEPS]
    return np.linalg.norm(ends - q0, axis=-1), states[0]


def test_the_reference_rk4_is_classical_rk4_over_the_python_inverse() -> None:
    """The first 100 steps of :func:`rk4`, written out here over ``inverse.apply``."""
    inverse = load_experiment(CIRCLE).control("pinv").inverse
    _, states = rk4(inverse, 1)
    XD, h = task(1)
    q = load_experiment(CIRCLE).q0.copy()
    for k in range(100):
        K: list[np.ndarray] = []
        for i in range(4):
            K.append(inverse.apply(q + (C[i] * h * K[-1] if K else 0.0), XD[k, i]))
        q = q + h / 6.0 * (K[0] + 2.0 * K[1] + 2.0 * K[2] + K[3])
        np.testing.assert_allclose(states[k], q, rtol=0, atol=1e-13)
    assert np.linalg.norm(q - states[0]) > 1e-3  # it moved


def test_the_printed_drift_is_pythons_rk4_drift(printed: str, small_design: Path) -> None:
    rows = re.findall(r"^\s*(\d+)\s+(\S+)\s+(\S+)$", printed, flags=re.M)
    cycles = load_experiment(CIRCLE).cycles
    assert [int(r[0]) for r in rows] == list(range(1, cycles + 1)), printed
    c_pinv, c_designed = (np.array([float(r[j]) for r in rows]) for j in (1, 2))
    pinv, _ = rk4(load_experiment(CIRCLE).control("pinv").inverse, cycles)
    design = load_design(str(small_design)).inverse
    designed, _ = rk4(design, cycles)
    assert pinv[0] > 0.1 and designed[-1] < 1e-9  # the pseudoinverse drifts, the design not
    np.testing.assert_allclose(c_pinv, pinv, rtol=0, atol=1e-10)
    np.testing.assert_allclose(c_designed, designed, rtol=0, atol=1e-10)
    # the circle leaves the box the design is certified on: status 3, qdot still written
    outside = r"^designed: [1-9]\d* of 20000 calls outside its certified box"
    assert re.search(outside, printed, flags=re.M)


def test_the_readmes_printed_pseudoinverse_drift_is_pythons() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("```\nPanda circle, RK4, 1000 steps per cycle", 1)[1].split("```", 1)[0]
    rows = re.findall(r"^\s*(\d+)\s+(\S+)\s+(\S+)$", block, flags=re.M)
    assert len(rows) == 5
    pinv, _ = rk4(load_experiment(CIRCLE).control("pinv").inverse, 5)
    np.testing.assert_allclose([float(r[1]) for r in rows], pinv, rtol=0, atol=1e-10)
    assert max(float(r[2]) for r in rows) < 1e-10  # the design closes
