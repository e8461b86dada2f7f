"""Drift maps on a Dask cluster and in drift.zarr stores: the same map, to the bit."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from repik.cli import main
from repik.experiment import drift_dask, load_experiment
from repik.experiment.drift import DriftMap, drift_map
from repik.experiment.drift_dask import cluster, cluster_dispatch
from repik.experiment.spec import Experiment
from repik.report.drift_store import STORE_NAME, StoreSink, read_store

EXAMPLE = Path(__file__).parents[2] / "examples" / "three_link_circle.toml"
COUNT, SEED = 23, 5


@pytest.fixture(scope="module")
def experiment() -> Experiment:
    return load_experiment(EXAMPLE).with_cycles(2)


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    with cluster(workers=2) as running:
        yield running


@pytest.fixture(scope="module")
def in_process(experiment: Experiment) -> DriftMap:
    return drift_map(experiment, count=COUNT, seed=SEED)


def same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert sorted(a) == sorted(b)
    for key in a:
        assert a[key].shape == b[key].shape, key
        assert a[key].dtype == b[key].dtype or key == "controls", key
        assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key


def summary(result: DriftMap) -> dict[str, Any]:
    data = result.results_dict()
    data["drift_map"].pop("seconds")
    return data


@pytest.mark.parametrize("chunk", [4, 9])
def test_two_workers_give_the_in_process_map_to_the_bit(
    experiment: Experiment, client: Any, in_process: DriftMap, chunk: int
) -> None:
    result = drift_map(
        experiment, count=COUNT, seed=SEED, chunk=chunk, dispatch=cluster_dispatch(client)
    )
    assert np.isfinite(in_process.arrays()["effort"]).all()  # a map with numbers to compare
    same(in_process.arrays(), result.arrays())
    assert summary(result) == summary(in_process)


def test_a_store_holds_the_npz_arrays_and_gives_the_same_summary(
    experiment: Experiment, client: Any, in_process: DriftMap, tmp_path: Path
) -> None:
    names = [c.name for c in experiment.controls]
    sink = StoreSink(tmp_path / STORE_NAME, names, COUNT, experiment.cycles, 3, 6)
    lines: list[str] = []
    result = drift_map(
        experiment,
        count=COUNT,
        seed=SEED,
        chunk=6,
        dispatch=cluster_dispatch(client),
        sink=sink,
        progress=lines.append,
    )
    sink.finish(result)
    stored = read_store(tmp_path / STORE_NAME)
    kinds = stored.pop("kind")
    speeds = stored.pop("max_joint_speed")
    same(in_process.arrays(), stored)
    expected = np.stack([c.measures.max_joint_speed for c in in_process.controls])
    assert np.array_equal(speeds, expected, equal_nan=True)
    assert kinds.shape == (len(names), COUNT) and not kinds.any()
    assert summary(result) == summary(in_process)
    assert result.controls[0].end_of_cycle.shape == (0, experiment.cycles, 3)
    assert sum("chunk 4/4" in line for line in lines) == len(names)  # 23 starts, blocks of 6


def test_the_cli_writes_a_store_and_replaces_its_own(tmp_path: Path) -> None:
    base = ["drift", str(EXAMPLE), "--starts", "7", "--cycles", "1", "--control", "pinv"]
    flags = ["--no-figures", "--quiet", "--chunk", "3"]
    assert main([*base, *flags, "--out", str(tmp_path / "npz")]) == 0
    out = tmp_path / "zarr"
    for seed in ("1", "0"):  # the second run replaces the first run's store
        assert main([*base, *flags, "--zarr", "--seed", seed, "--out", str(out)]) == 0
    with np.load(tmp_path / "npz" / "drift.npz") as npz:
        expected = dict(npz)
    stored = read_store(out / STORE_NAME)
    for extra in ("kind", "max_joint_speed"):
        stored.pop(extra)
    same(expected, stored)
    assert not [p for p in out.iterdir() if p.name.endswith(".partial")]  # no stage left


@pytest.mark.parametrize(
    "extra",
    [
        ["--workers", "0"],
        ["--workers", "-3"],
        ["--workers", "100000"],
        ["--workers", "2", "--scheduler", "tcp://127.0.0.1:9"],
        ["--scheduler", " "],
        ["--chunk", "0"],
    ],
)
def test_bad_cluster_options_exit_2_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str]
) -> None:
    out = tmp_path / "out"
    assert main(["drift", str(EXAMPLE), "--starts", "3", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("repik: error:") and "\n" not in err
    assert not out.exists()


def test_an_unreachable_scheduler_is_refused_after_the_timeout(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(drift_dask, "CONNECT_TIMEOUT", 0.5)
    out = tmp_path / "out"
    clock = time.perf_counter()
    args = ["drift", str(EXAMPLE), "--starts", "3", "--quiet", "--out", str(out)]
    assert main([*args, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert time.perf_counter() - clock < 5.0
    err = capsys.readouterr().err.strip()
    assert "--scheduler tcp://127.0.0.1:9" in err and "0.5 s" in err and "\n" not in err
    assert not out.exists()


def test_a_store_labels_its_rows_as_the_map_runs_them(tmp_path: Path) -> None:
    """Controls named out of the file's order, one twice: the store's labels and rows are
    drift.npz's (the map runs each control once, in the file's order)."""
    base = ["drift", str(EXAMPLE), "--starts", "5", "--cycles", "1", "--no-figures", "--quiet"]
    chosen = ["--control", "keep-orientation", "--control", "pinv", "--control", "pinv"]
    assert main([*base, *chosen, "--out", str(tmp_path / "npz")]) == 0
    assert main([*base, *chosen, "--zarr", "--out", str(tmp_path / "zarr")]) == 0
    with np.load(tmp_path / "npz" / "drift.npz") as npz:
        expected = dict(npz)
    assert list(expected["controls"]) == ["pinv", "keep-orientation"]
    stored = read_store(tmp_path / "zarr" / STORE_NAME)
    for extra in ("kind", "max_joint_speed"):
        stored.pop(extra)
    same(expected, stored)


def test_a_scheduler_without_workers_is_refused_after_the_timeout(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from distributed import LocalCluster

    monkeypatch.setattr(drift_dask, "CONNECT_TIMEOUT", 0.5)
    out = tmp_path / "out"
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as empty:
        args = ["drift", str(EXAMPLE), "--starts", "3", "--quiet", "--out", str(out)]
        clock = time.perf_counter()
        assert main([*args, "--scheduler", empty.scheduler_address]) == 2
        assert time.perf_counter() - clock < 10.0
    err = capsys.readouterr().err.strip()
    assert "has no worker within 0.5 s" in err and "\n" not in err
    assert not out.exists()
