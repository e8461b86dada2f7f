"""``repik reproduce`` end to end (issue 6): wall time and its breakdown.

Runs the paper's reproduction as the command does (designs, three simulations,
figures into a temporary folder) ``--repeats`` times in this process and prints the
median of each stage, with the first (cold) run reported apart: it pays the imports.

    python -m benchmarks.reproduce [--repeats R]
"""

from __future__ import annotations

import argparse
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
        repro = reproduce_paper(progress=heard)
        computed = time.perf_counter()
        heard("drawing figures")
        controls = {k: (run.label, run.simulation) for k, run in repro.controls.items()}
        paper_figures(controls, out, region=repro.region)
    done = time.perf_counter()
    return {
        "imports": imported - began,
        **repro.timings,
        "figures": done - computed,
        "total": done - began,
    }


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    print(machine())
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
