"""Faults on a real LocalCluster (2 single-threaded worker processes): a worker killed
mid-run during a sweep and during ``repik drift --scheduler`` gives the fault-free
results; Ctrl-C stops ``repik sweep`` and its cluster, and leaves the finished points
sealed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import pytest

from repik.cli import main
from repik.experiment.drift_dask import cluster
from repik.experiment.sweep_file import load_sweep
from repik.report.sweep import remaining, run_sweep
from repik.report.sweep_point import PointOutcome, point_folder, verified
from sweep_files import write_sweep

ROOT = Path(__file__).parents[2]
EXAMPLE = ROOT / "examples" / "three_link_circle.toml"
GRID = '[grid]\n"basis[2].degree" = [3, 4]\n"margin.epsilon" = [0.05, 0.1]\n'
TIMES = {"seconds", "timings_s", "sha256"}  # wall times, and the seal over them


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    with cluster(workers=2) as running:
        yield running


def kill_a_busy_worker(client: Any, prefix: str, pids: dict[str, int] | None = None) -> int | None:
    """SIGKILL the process of a worker that is running a task whose key starts with
    ``prefix``; its pid, or None if none is busy."""
    pids = pids or client.run(os.getpid)
    for address, keys in client.processing().items():
        if any(str(key).startswith(prefix) for key in keys) and address in pids:
            os.kill(pids[address], signal.SIGKILL)
            return int(pids[address])
    return None


def untimed(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if k not in TIMES}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


def test_a_worker_killed_mid_sweep_gives_the_fault_free_sweep(client: Any, tmp_path: Path) -> None:
    spec = load_sweep(write_sweep(tmp_path, GRID))
    clean = run_sweep(spec, tmp_path / "clean", point_figures=False, figures=False)
    killed: list[int] = []

    def on_point(outcome: PointOutcome) -> None:
        if not killed:  # after the first point: kill the worker busy with another
            pid = kill_a_busy_worker(client, "run_point")
            killed.extend([] if pid is None else [pid])

    faulty = run_sweep(
        spec,
        tmp_path / "faulty",
        client=client,
        point_figures=False,
        figures=False,
        on_point=on_point,
    )
    assert killed, "no worker was busy after the first point"
    assert [r.status for r in faulty.rows] == ["done"] * 4
    assert [r.headline for r in faulty.rows] == [r.headline for r in clean.rows]
    for point in spec.points:
        a = json.loads((point_folder(tmp_path / "clean", point.id) / "design.json").read_text())
        b = json.loads((point_folder(tmp_path / "faulty", point.id) / "design.json").read_text())
        assert untimed(a) == untimed(b)
        assert verified(
            point_folder(tmp_path / "faulty", point.id), point.overrides, spec.kind, point.raw
        )


def test_a_worker_killed_mid_drift_map_gives_the_fault_free_map(
    client: Any, tmp_path: Path
) -> None:
    base = ["drift", str(EXAMPLE), "--starts", "240", "--cycles", "1", "--quiet", "--no-figures"]
    assert main([*base, "--out", str(tmp_path / "clean")]) == 0
    killed: list[int] = []
    done = threading.Event()

    pids = client.run(os.getpid)

    def killer() -> None:
        while not done.is_set() and not killed:
            pid = kill_a_busy_worker(client, "remote_chunk", pids)
            if pid is not None:
                killed.append(pid)
            time.sleep(0.005)

    thread = threading.Thread(target=killer)
    thread.start()
    try:
        address = client.scheduler.address
        flags = ["--scheduler", address, "--chunk", "8", "--out", str(tmp_path / "faulty")]
        assert main([*base, *flags]) == 0
    finally:
        done.set()
        thread.join()
    assert killed, "no worker was busy with a block"
    with (
        np.load(tmp_path / "clean" / "drift.npz") as a,
        np.load(tmp_path / "faulty" / "drift.npz") as b,
    ):
        assert sorted(a) == sorted(b)
        for key in a:
            assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key


def test_ctrl_c_stops_the_cluster_and_leaves_the_finished_points_sealed(tmp_path: Path) -> None:
    sweep = write_sweep(tmp_path, GRID)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    command = [sys.executable, "-m", "repik", "sweep", str(sweep), "--out", str(out)]
    process = subprocess.Popen(
        [*command, "--workers", "1", "--no-figures"], env=env, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob("points/*/manifest.json")):
            assert process.poll() is None and time.monotonic() < deadline, "no point finished"
            time.sleep(0.02)
        children = psutil.Process(process.pid).children(recursive=True)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130 and "interrupted" in err, err
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive, "worker processes outlived the interrupted sweep"
    spec = load_sweep(sweep)
    sealed = [
        p for p in spec.points if verified(point_folder(out, p.id), p.overrides, spec.kind, p.raw)
    ]
    assert 1 <= len(sealed) < len(spec.points)
    assert remaining(spec, out) == len(spec.points) - len(sealed)
    rerun = run_sweep(spec, out, point_figures=False, figures=False)
    kept = {row.id for row in rerun.rows if row.status == "kept"}
    assert kept == {p.id for p in sealed}
    assert all(row.status in ("kept", "done") for row in rerun.rows)
