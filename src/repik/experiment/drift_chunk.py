"""One task of a drift map: one control from one contiguous block of starts.

:func:`drift_chunk` integrates the valid starts among ``q: (b, n)`` (the rows
``begin … begin + b − 1`` of the map) and measures them; its :class:`DriftChunk` holds
full-height arrays, NaN (or ``False``, or kind code 0) on the rows left out, so that
every block is written into the map's arrays, in memory or in a ``drift.zarr`` store, as
one slice ``[begin : begin + b]``. The batched kernels are batch-invariant (a start
gives the same numbers to the bit whatever the batch around it), so the map does not
depend on how its starts are cut into blocks, nor on where each block runs.

:func:`blocks` cuts ``N`` starts into such blocks; :func:`run_in_process` runs them one
after the other here (a :data:`Dispatch`; :mod:`repik.experiment.drift_dask` runs them
on a Dask cluster instead).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik.experiment.spec import Experiment
from repik.simulation.batch import BatchResult, integrate_batch
from repik.simulation.measures import RESULT_KEYS, batch_measures

SINGULAR_KINDS = ("kinematic", "algorithmic", "lost")  # as in BatchResult.kinds
TRACK_STRIDE = 10  # steps between the samples of the tracking error (and piece ends)
MEASURE_KEYS = (*RESULT_KEYS, "max_joint_speed")
AHEAD_NAME = "repik-drift-ahead"  # the thread integrating the next block in process


@dataclass(frozen=True)
class ChunkJob:
    """What every block of one control shares: the integrator, the mode, the size cap."""

    control: str
    mode: str  # "project" or "relative"
    method: str
    steps: int
    backend: str
    force_large: bool


@dataclass(frozen=True, eq=False)
class DriftChunk:
    """One control's results on ``b`` consecutive starts (see the module).

    ``arrays`` holds ``end_of_cycle (b, K, n)``, ``drift``, ``cycle_change`` and the
    :data:`MEASURE_KEYS` ``(b, K)``, ``singular``, ``s_stop``, ``cycles_to_limit``
    ``(b,)`` and ``kind (b,)`` (0 for none, else 1 + the index in
    :data:`SINGULAR_KINDS`).
    """

    arrays: dict[str, NDArray[Any]]
    first_error: str | None  # the message of the first singular start of the block
    backend: str  # the one that ran: "numpy" or "compiled" ("numpy" for an empty block)
    integrated: int  # the valid starts of the block


Dispatch = Callable[
    [Experiment, ChunkJob, FloatArray, NDArray[np.bool_], Sequence[tuple[int, int]]],
    Iterator[tuple[int, DriftChunk]],
]


def blocks(count: int, size: int) -> list[tuple[int, int]]:
    """``[(begin, end), …]`` cutting ``count`` rows into blocks of ``size`` (the last
    shorter)."""
    return [(begin, min(begin + size, count)) for begin in range(0, count, max(1, size))]


def drift_chunk(
    experiment: Experiment, job: ChunkJob, q: FloatArray, valid: NDArray[np.bool_]
) -> DriftChunk:
    """The block of starts ``q: (b, n)``, integrating the rows where ``valid: (b,)``."""
    return measure_chunk(experiment, job, q, valid, integrate_chunk(experiment, job, q, valid))


def integrate_chunk(
    experiment: Experiment, job: ChunkJob, q: FloatArray, valid: NDArray[np.bool_]
) -> BatchResult | None:
    """The first half of :func:`drift_chunk`: the valid rows of ``q`` integrated (with
    their steps recorded), ``None`` where no row is valid."""
    rows = np.flatnonzero(valid)
    if not rows.size:
        return None
    return integrate_batch(
        experiment.control(job.control).inverse,
        experiment.path,
        q[rows],
        cycles=experiment.cycles,
        speed=experiment.speed,
        steps_per_cycle=job.steps,
        method=job.method,
        backend=job.backend,
        relative=job.mode == "relative",
        record_steps=True,
        force_large=job.force_large,
    )


def measure_chunk(
    experiment: Experiment,
    job: ChunkJob,
    q: FloatArray,
    valid: NDArray[np.bool_],
    batch: BatchResult | None,
) -> DriftChunk:
    """The second half of :func:`drift_chunk`: the block's arrays from ``batch``, the
    :func:`integrate_chunk` of the same ``q`` and ``valid``."""
    b, K, n = len(q), experiment.cycles, experiment.manipulator.n
    out: dict[str, NDArray[Any]] = {
        "end_of_cycle": np.full((b, K, n), np.nan),
        "singular": np.zeros(b, dtype=bool),
        "s_stop": np.full(b, np.nan),
        "kind": np.zeros(b, dtype=np.int8),
        "cycles_to_limit": np.full(b, np.nan),
        **{key: np.full((b, K), np.nan) for key in MEASURE_KEYS},
    }
    rows, first, used = np.flatnonzero(valid), None, "numpy"
    if batch is not None:
        first, used = _measure(experiment, batch, rows, out)
    out["drift"] = np.linalg.norm(out["end_of_cycle"] - q[:, None], axis=-1)
    ends = np.concatenate([q[:, None], out["end_of_cycle"]], axis=1)
    out["cycle_change"] = np.linalg.norm(np.diff(ends, axis=1), axis=-1)
    return DriftChunk(out, first, used, int(rows.size))


def _measure(
    experiment: Experiment,
    batch: BatchResult,
    rows: NDArray[np.intp],
    out: dict[str, NDArray[Any]],
) -> tuple[str | None, str]:
    """Measure ``batch`` (the valid rows ``rows`` of the block) into ``out``."""
    measures = batch_measures(batch, experiment.desired, track_stride=TRACK_STRIDE)
    for key in MEASURE_KEYS:
        out[key][rows] = getattr(measures, key)
    out["end_of_cycle"][rows] = batch.end_of_cycle
    out["singular"][rows], out["s_stop"][rows] = batch.singular, batch.s_stop
    out["kind"][rows] = [0 if k is None else 1 + SINGULAR_KINDS.index(k) for k in batch.kinds]
    cycle = batch.limit_cycle
    if cycle is not None:
        out["cycles_to_limit"][rows] = np.where(cycle > 0, cycle, np.nan)
    return next((str(e) for e in batch.errors if e is not None), None), batch.backend


def run_in_process(
    experiment: Experiment,
    job: ChunkJob,
    q: FloatArray,
    valid: NDArray[np.bool_],
    spans: Sequence[tuple[int, int]],
) -> Iterator[tuple[int, DriftChunk]]:
    """The :data:`Dispatch` of an in-process map: each block here, in order, the next
    block integrating (on the compiled kernels' threads, which release the GIL) while
    this thread measures the one before, so that no core waits on the NumPy measures.
    Each block's numbers are those of :func:`drift_chunk`."""
    import numba

    threads = numba.get_num_threads()  # numba's setting is per thread: the caller's holds
    with ThreadPoolExecutor(
        1, AHEAD_NAME, initializer=numba.set_num_threads, initargs=(threads,)
    ) as ahead:

        def start(index: int) -> Future[BatchResult | None]:
            begin, end = spans[index]
            return ahead.submit(integrate_chunk, experiment, job, q[begin:end], valid[begin:end])

        pending = start(0) if spans else None
        for index, (begin, end) in enumerate(spans):
            assert pending is not None
            batch = pending.result()
            pending = start(index + 1) if index + 1 < len(spans) else None
            yield begin, measure_chunk(experiment, job, q[begin:end], valid[begin:end], batch)


class Sink(Protocol):
    """Where a map's blocks go as they complete, control by control (``index``)."""

    location: str | None  # the store's path, None in memory

    def write(self, index: int, begin: int, chunk: DriftChunk) -> None:
        """Put ``chunk``'s arrays at rows ``begin …`` of control ``index``."""

    def read(self, index: int, key: str) -> NDArray[Any]:
        """Control ``index``'s whole ``(N, …)`` array ``key`` (not ``end_of_cycle``)."""

    def ends(self, index: int, rows: NDArray[np.intp]) -> FloatArray:
        """Control ``index``'s ends of cycle at ``rows``: ``(S, K, n)``."""

    def end_of_cycle(self, index: int) -> FloatArray:
        """Control ``index``'s ends of cycle held in memory: ``(N, K, n)``, or
        ``(0, K, n)`` for a store, which holds them itself."""


class MemorySink:
    """The :class:`Sink` of an in-memory map: NumPy arrays ``(controls, N, …)``."""

    location: str | None = None

    def __init__(self, controls: int, count: int, cycles: int, n: int) -> None:
        self.arrays = {
            key: np.full((controls, count, *shape), np.nan)
            for key, shape in row_shapes(cycles, n).items()
        }
        self.arrays["singular"] = np.zeros((controls, count), dtype=bool)
        self.arrays["kind"] = np.zeros((controls, count), dtype=np.int8)

    def write(self, index: int, begin: int, chunk: DriftChunk) -> None:
        for key, values in chunk.arrays.items():
            self.arrays[key][index, begin : begin + len(values)] = values

    def read(self, index: int, key: str) -> NDArray[Any]:
        return np.asarray(self.arrays[key][index])

    def ends(self, index: int, rows: NDArray[np.intp]) -> FloatArray:
        return np.asarray(self.arrays["end_of_cycle"][index, rows])

    def end_of_cycle(self, index: int) -> FloatArray:
        return np.asarray(self.arrays["end_of_cycle"][index])


def row_shapes(cycles: int, n: int) -> dict[str, tuple[int, ...]]:
    """The shape after the start axis of each array of a :class:`DriftChunk`."""
    per_cycle = dict.fromkeys((*MEASURE_KEYS, "drift"), (cycles,))
    per_start = dict.fromkeys(("singular", "s_stop", "kind", "cycles_to_limit"), ())
    return {"end_of_cycle": (cycles, n), **per_cycle, **per_start}
