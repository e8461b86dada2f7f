"""``repik reproduce`` end to end (issues 6 and 19): wall and CPU time, and the breakdown.

First the whole process as a user meets it (issue 19): ``python -m repik reproduce``
into a temporary folder, ``--repeats`` times after a warm-up run, with its wall time and
the CPU time of the process (``resource.getrusage`` of the child), printed next to the
target (≤ 3 s) and to the in-process time measured below. Then the reproduction
in this process (designs, three simulations, figures) ``--repeats`` times, the median
of each stage, the first (cold) run apart: it pays the imports.

    python -m benchmarks.reproduce [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from benchmarks._common import machine


def run_once(out: Path, label: str = "") -> dict[str, float]:
    """One reproduction with figures, each stage said on stderr after ``label``; the
    seconds per stage."""
    began = time.perf_counter()

    def say(message: str) -> None:
        print(f"  … {label}{time.perf_counter() - began:6.1f} s  {message}", file=sys.stderr)

    say("importing repik")
    from repik.design.progress import Heartbeat
    from repik.paper import reproduce_paper
    from repik.report.figures_paper import paper_figures

    imported = time.perf_counter()
    with Heartbeat(say) as heard:  # a silent stage is said again every 10 s
        repro = reproduce_paper(progress=heard, parallel=True)
        computed = time.perf_counter()
        heard("drawing figures")
        controls = {k: (run.label, run.simulation) for k, run in repro.controls.items()}
        paper_figures(controls, out, region=repro.region, parallel=True)
    done = time.perf_counter()
    return {
        "imports": imported - began,
        **repro.timings,
        "figures": done - computed,
        "total": done - began,
    }


TARGET_S = 3.0  # issue 19: the whole process, warm, with the figures


def whole_process(out: Path) -> tuple[float, float]:
    """Wall and CPU seconds (user + system) of one ``python -m repik reproduce --out out``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    command = [sys.executable, "-m", "repik", "reproduce", "--out", str(out), "--quiet"]
    subprocess.run(command, env=env, check=True)
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    print(machine())
    with tempfile.TemporaryDirectory() as folder:
        whole_process(Path(folder) / "warm-up")  # the first run fills the caches
        timing = [whole_process(Path(folder) / f"w{i}") for i in range(args.repeats)]
    wall, cpu = (float(np.median(v)) for v in zip(*timing, strict=True))
    verdict = "met" if wall <= TARGET_S else f"{wall / TARGET_S:.1f}× above"
    print(f"repik reproduce, whole process, warm, with figures (median of {args.repeats}):")
    print(f"  wall {wall:5.2f} s  CPU {cpu:5.2f} s; target ≤ {TARGET_S:.0f} s: {verdict}")
    runs = []
    with tempfile.TemporaryDirectory() as folder:
        for i in range(args.repeats + 1):
            kind = "cold" if i == 0 else "warm"
            runs.append(run_once(Path(folder) / f"run{i}", f"run {i + 1} ({kind}) "))
            print(
                f"  … run {i + 1} of {args.repeats + 1} ({kind}): {runs[-1]['total']:.2f} s",
                file=sys.stderr,
                flush=True,
            )
    cold, warm = runs[0], runs[1:]
    median = np.median([r["total"] for r in warm])
    print(
        f"repik reproduce (paper example, 5 cycles, figures): cold {cold['total']:.2f} s, "
        f"warm median {median:.2f} s over {len(warm)} runs"
    )
    for stage in cold:
        if stage == "total":
            continue
        values = [r[stage] for r in warm]
        print(
            f"  {stage:<28} cold {cold[stage]:6.2f} s   warm median {np.median(values):6.2f} s "
            f"[{min(values):.2f}, {max(values):.2f}]"
        )


if __name__ == "__main__":
    main()
