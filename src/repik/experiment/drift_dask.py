"""Drift maps on a Dask cluster: the blocks of :mod:`repik.experiment.drift_chunk` as tasks.

:func:`cluster` opens a ``distributed.Client``: on a ``LocalCluster`` of ``workers``
single-threaded worker processes on this machine (the embedded default: nothing to
start by hand; each worker's compiled kernels run on one thread,
``NUMBA_NUM_THREADS=1``), or on the existing scheduler at ``scheduler``, which must
answer within :data:`CONNECT_TIMEOUT` seconds (an :class:`~repik.errors.InputError`
otherwise, never a wait without end). :func:`cluster_dispatch` is the
:data:`~repik.experiment.drift_chunk.Dispatch` that submits one task per block and
yields the blocks as they complete, in any order.

A worker rebuilds the experiment from its file as read (``raw``, its source and folder:
files it names, a URDF, must be at the same paths on every worker; a shared file system
on a multi-node cluster), once per process. Before a control's tasks are submitted, its
first valid start runs here once, so that the compiled kernels are compiled into (or
loaded from) this machine's on-disk cache before the workers load them, instead of each
worker compiling them at the same time.

``dask``, ``distributed`` (and ``zarr`` for stores) are imported only here, only when a
cluster is asked for.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pathlib
import pickle
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik.errors import InputError
from repik.experiment.drift_chunk import ChunkJob, Dispatch, DriftChunk, drift_chunk
from repik.experiment.fields import plain
from repik.experiment.spec import Experiment, parse_experiment

CONNECT_TIMEOUT = 5.0  # s: an existing scheduler that does not answer by then is refused
MAX_WORKERS_PER_CPU = 4  # --workers at most this many times the CPUs of this machine
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def max_workers() -> int:
    """The largest ``--workers``: :data:`MAX_WORKERS_PER_CPU` per CPU of this machine."""
    return MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)


def check_cluster_options(workers: int | None, scheduler: str | None) -> None:
    """Refuse ``workers`` outside ``1 … max_workers()``, an empty ``scheduler``, or both."""
    if workers is not None and scheduler is not None:
        raise InputError("--workers starts a local cluster and --scheduler uses one: give one")
    if workers is not None and not 1 <= workers <= max_workers():
        raise InputError(
            f"--workers must be in 1…{max_workers()} ({MAX_WORKERS_PER_CPU} per CPU here), "
            f"got {workers}"
        )
    if scheduler is not None and not scheduler.strip():
        raise InputError("--scheduler needs an address, like tcp://host:8786")


@contextlib.contextmanager
def cluster(
    workers: int | None = None, scheduler: str | None = None, *, timeout: float | None = None
) -> Iterator[Any]:
    """A ``distributed.Client`` on a new ``LocalCluster`` of ``workers`` processes, or on
    ``scheduler`` (which must answer within ``timeout`` seconds, by default
    :data:`CONNECT_TIMEOUT`); closed (the local cluster stopped) when the block ends."""
    check_cluster_options(workers, scheduler)
    from distributed import Client, LocalCluster

    if scheduler is None:
        local = LocalCluster(
            n_workers=workers or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
            env=WORKER_ENV,
        )
        with local, Client(local, set_as_default=False) as client:
            yield client
        return
    wait = CONNECT_TIMEOUT if timeout is None else timeout
    try:
        client = Client(scheduler, timeout=wait, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise InputError(
            f"--scheduler {scheduler}: no Dask scheduler answered within "
            f"{wait:g} s ({reason[:200]})"
        ) from None
    with client:
        try:  # a scheduler with no workers would take the blocks and never run them
            client.wait_for_workers(1, timeout=wait)
        except (OSError, TimeoutError) as exc:
            raise InputError(
                f"--scheduler {scheduler}: the scheduler has no worker within {wait:g} s"
            ) from exc
        yield client


@dataclass(frozen=True)
class Recipe:
    """What a worker rebuilds an experiment from: the file as read, its name, folder."""

    raw: dict[str, Any]
    source: str
    folder: str | None

    @classmethod
    def of(cls, experiment: Experiment) -> Recipe:
        source = experiment.source
        folder = None if source.startswith("<") else str(pathlib.Path(source).resolve().parent)
        return cls(plain(experiment.raw), source, folder)


_built: dict[bytes, Experiment] = {}  # this process's experiments, by their recipe


def remote_chunk(
    recipe: Recipe, job: ChunkJob, q: FloatArray, valid: NDArray[np.bool_]
) -> DriftChunk:
    """A task: one block (see :func:`~repik.experiment.drift_chunk.drift_chunk`) of the
    experiment of ``recipe``, built once per worker process."""
    key = pickle.dumps(recipe)
    experiment = _built.get(key)
    if experiment is None:
        experiment = parse_experiment(recipe.raw, recipe.source, folder=recipe.folder)
        _built[key] = experiment
    return drift_chunk(experiment, job, q, valid)


def cluster_dispatch(client: Any) -> Dispatch:
    """The :data:`~repik.experiment.drift_chunk.Dispatch` of ``client``'s cluster."""

    def dispatch(
        experiment: Experiment,
        job: ChunkJob,
        q: FloatArray,
        valid: NDArray[np.bool_],
        spans: Sequence[tuple[int, int]],
    ) -> Iterator[tuple[int, DriftChunk]]:
        from distributed import as_completed

        first = np.flatnonzero(valid)[:1]
        if first.size:  # compile or load the kernels here, once, before the workers
            drift_chunk(experiment, job, q[first], valid[first])
        recipe = client.scatter(Recipe.of(experiment), broadcast=True)
        futures, begins = [], {}
        for begin, end in spans:
            future = client.submit(
                remote_chunk, recipe, job, q[begin:end], valid[begin:end], pure=False
            )
            futures.append(future)
            begins[future.key] = begin
        for future in as_completed(futures, loop=client.loop):
            yield begins[future.key], future.result()

    return dispatch
