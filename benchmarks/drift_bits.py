"""Is ``drift.npz`` bit-identical between two source trees? ``repik drift`` of
``examples/panda_circle.toml`` (its ``[integrator]`` replaced by fixed RK4 steps, as
``drift_map.py`` runs it) under each tree, for each configuration below, and every array
of the two ``drift.npz`` files compared bit for bit (``np.array_equal`` on the raw bytes,
so NaN payloads and signed zeros count too).

    PYTHONPATH=src python -m benchmarks.drift_bits --old /tmp/old-stage/src

compares ``--old`` against this checkout's ``src``; it prints one line per configuration
and exits 1 if any array differs. Each configuration is ``(starts, cycles, controls,
chunk, threads)``: the whole map of the benchmark (10⁴ starts, pinv, one cycle), and a
smaller map of both controls over two cycles at several chunk sizes and thread counts.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "panda_circle.toml"
HERE = Path(__file__).resolve().parents[1] / "src"
Config = tuple[int, int, tuple[str, ...], int, int]
CONFIGS: list[Config] = [
    (10000, 1, ("pinv",), 256, 2),
    (600, 2, ("pinv", "hold-q3"), 100, 2),
    (600, 2, ("pinv", "hold-q3"), 64, 1),
    (600, 2, ("pinv", "hold-q3"), 1000, 2),
]


def run(src: Path, experiment: Path, out: Path, config: Config) -> None:
    """``repik drift`` of ``experiment`` into ``out`` with the package at ``src``."""
    starts, cycles, controls, chunk, threads = config
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_NUM_THREADS": str(threads)}
    command = [sys.executable, "-m", "repik", "drift", str(experiment), "--starts", str(starts),
               "--cycles", str(cycles), "--chunk", str(chunk), "--out", str(out), "--quiet",
               "--no-figures"]  # fmt: skip
    for control in controls:
        command += ["--control", control]
    subprocess.run(command, check=True, env=env)


def differences(old: Path, new: Path) -> list[str]:
    """The arrays of ``old/drift.npz`` and ``new/drift.npz`` whose bytes differ."""
    with np.load(old / "drift.npz") as a, np.load(new / "drift.npz") as b:
        if sorted(a.files) != sorted(b.files):
            return [f"keys {sorted(a.files)} != {sorted(b.files)}"]
        return [
            key
            for key in a.files
            if a[key].dtype != b[key].dtype
            or a[key].shape != b[key].shape
            or a[key].tobytes() != b[key].tobytes()
        ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, required=True, help="the other tree's src folder")
    parser.add_argument("--small", action="store_true", help="skip the 10⁴-start map")
    args = parser.parse_args()
    text = EXAMPLE.read_text(encoding="utf-8")
    fixed = '[integrator]\nmethod = "rk4"\nsteps_per_cycle = 1000\n\n'
    text, count = re.subn(r"\[integrator\][^\[]*", fixed, text, count=1)
    assert count == 1, "examples/panda_circle.toml has no [integrator] section"
    failed = False
    with tempfile.TemporaryDirectory(prefix="repik-bits-") as tmp:
        experiment = Path(tmp) / "panda_circle_rk4.toml"
        experiment.write_text(text, encoding="utf-8")
        for index, config in enumerate(CONFIGS[1:] if args.small else CONFIGS):
            old, new = Path(tmp) / f"old{index}", Path(tmp) / f"new{index}"
            run(args.old, experiment, old, config)
            run(HERE, experiment, new, config)
            with np.load(new / "drift.npz") as b:
                arrays = len(b.files)
            wrong = differences(old, new)
            failed = failed or bool(wrong)
            verdict = f"DIFFER: {', '.join(wrong)}" if wrong else "bit-identical"
            print(f"starts, cycles, controls, chunk, threads = {config}: {arrays} arrays", verdict)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
