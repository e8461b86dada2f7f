"""Drift map in process against a 2-worker Dask LocalCluster: ``repik drift`` on the Panda.

Runs :func:`repik.experiment.drift.drift_map` on ``examples/panda_circle.toml`` (its
first control, one cycle) for ``--starts`` starts in process (the compiled kernels on
this process's threads), then on a ``LocalCluster`` of ``--workers`` single-threaded
worker processes (the cluster's start timed apart), checks that both maps are the same
to the bit, and prints the times and their ratio.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from repik.experiment import load_experiment
from repik.experiment.drift import drift_map
from repik.experiment.drift_dask import cluster, cluster_dispatch

EXAMPLE = Path(__file__).parents[1] / "examples" / "panda_circle.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--starts", type=int, default=2000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--chunk", type=int, default=256)
    args = parser.parse_args()
    experiment = load_experiment(EXAMPLE).with_cycles(1)
    control = [experiment.controls[0].name]
    options = {"count": args.starts, "seed": 0, "controls": control, "chunk": args.chunk}
    drift_map(experiment, count=4, controls=control)  # load the kernels here first
    clock = time.perf_counter()
    local = drift_map(experiment, **options)  # type: ignore[arg-type]
    here = time.perf_counter() - clock
    clock = time.perf_counter()
    with cluster(workers=args.workers) as client:
        started = time.perf_counter() - clock
        dispatch = cluster_dispatch(client)
        drift_map(experiment, count=4, controls=control, dispatch=dispatch)  # warm workers
        clock = time.perf_counter()
        remote = drift_map(experiment, dispatch=dispatch, **options)  # type: ignore[arg-type]
        there = time.perf_counter() - clock
    a, b = local.arrays(), remote.arrays()
    same = all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)
    print(
        f"Panda drift map, {args.starts} starts, 1 cycle, control {control[0]}, chunk {args.chunk}"
    )
    print(f"in process:             {here:7.2f} s")
    print(f"LocalCluster start:     {started:7.2f} s ({args.workers} workers)")
    print(f"LocalCluster, {args.workers} workers: {there:7.2f} s (warm workers)")
    print(f"ratio cluster / in process: {there / here:.2f}; same to the bit: {same}")


if __name__ == "__main__":
    main()
