"""Scaling on Dask: a Panda drift map and a sweep, in process and on 1 and 2 workers.

1. ``repik drift``'s map (:func:`repik.experiment.drift.drift_map`) of ``--starts``
   starts (default 10⁵), one cycle of ``examples/panda_circle.toml``, its first control
   (the pseudoinverse), in process (the compiled kernels on this process's threads), then
   on a ``LocalCluster`` of 1 and of 2 single-threaded workers (blocks of ``--chunk``,
   warm workers; each cluster's start timed apart); every map is checked to be the same
   to the bit as the in-process one.
2. A sweep (:func:`repik.report.sweep.run_sweep`) of 8 small PPR designs on 1 and 2
   workers (fresh output folders, so every point is computed).

Prints the times, the speed-up of 2 workers over 1, the ratio to the in-process run and
the per-task overhead (cluster time × workers / tasks − the in-process time per task).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from repik.experiment import load_experiment
from repik.experiment.drift import drift_map
from repik.experiment.drift_dask import cluster, cluster_dispatch
from repik.experiment.sweep_file import parse_sweep
from repik.report.sweep import run_sweep

ROOT = Path(__file__).parents[1]
EXAMPLE = ROOT / "examples" / "panda_circle.toml"
SWEEP = {
    "base": "ppr_design.toml",
    "grid": {"basis[2].degree": [3, 4, 5, 6], "margin.epsilon": [0.05, 0.1]},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--starts", type=int, default=100_000)
    parser.add_argument("--chunk", type=int, default=2048)
    args = parser.parse_args()
    experiment = load_experiment(EXAMPLE).with_cycles(1)
    control = [experiment.controls[0].name]
    options = {"count": args.starts, "seed": 0, "controls": control, "chunk": args.chunk}
    drift_map(experiment, count=4, controls=control)  # load the kernels here first
    clock = time.perf_counter()
    local = drift_map(experiment, **options)  # type: ignore[arg-type]
    here = time.perf_counter() - clock
    tasks = -(-args.starts // args.chunk)
    print(f"Panda drift map, {args.starts} starts, 1 cycle, {control[0]}, {tasks} blocks")
    print(f"  in process (threads):  {here:7.2f} s")
    times = {}
    for workers in (1, 2):
        clock = time.perf_counter()
        with cluster(workers=workers) as client:
            started = time.perf_counter() - clock
            dispatch = cluster_dispatch(client)
            drift_map(experiment, count=4 * workers, chunk=2, controls=control, dispatch=dispatch)
            clock = time.perf_counter()
            remote = drift_map(experiment, dispatch=dispatch, **options)  # type: ignore[arg-type]
            times[workers] = there = time.perf_counter() - clock
        a, b = local.arrays(), remote.arrays()
        same = all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)
        overhead = there * workers / tasks - here * 2 / tasks  # in process used 2 threads
        print(
            f"  {workers} worker(s):           {there:7.2f} s (cluster start {started:.1f} s; "
            f"same to the bit: {same}; overhead ≈ {overhead * 1e3:.0f} ms per task)"
        )
    print(f"  speed-up 2 workers / 1: {times[1] / times[2]:.2f}× (target ≥ 1.7×)")
    print(f"  2 workers / in process: {times[2] / here:.2f} (target ≤ 1.15)")
    spec = parse_sweep(SWEEP, "<benchmark>", folder=ROOT / "examples")
    clock = time.perf_counter()
    rows = run_sweep(spec, tempfile.mkdtemp(), point_figures=False, figures=False).rows
    serial = time.perf_counter() - clock
    print(f"Sweep of {len(spec.points)} PPR designs (examples/ppr_design.toml)")
    print(f"  in process, one by one: {serial:7.2f} s")
    sweeps = {}
    for workers in (1, 2):
        with cluster(workers=workers) as client:
            client.run(__import__, "repik.report.sweep_point")  # warm imports
            clock = time.perf_counter()
            rows = run_sweep(
                spec, tempfile.mkdtemp(), client=client, point_figures=False, figures=False
            ).rows
            sweeps[workers] = took = time.perf_counter() - clock
        overhead = took * workers / len(rows) - serial / len(rows)
        print(
            f"  {workers} worker(s):            {took:7.2f} s "
            f"(overhead ≈ {overhead:.2f} s a point)"
        )
    print(f"  speed-up 2 workers / 1: {sweeps[1] / sweeps[2]:.2f}× (target ≥ 1.7×)")


if __name__ == "__main__":
    main()
