"""Drift maps: how far every control drifts from many starts near an experiment's start.

:func:`drift_map` takes an :class:`~repik.experiment.spec.Experiment` and ``N`` start
configurations (drawn by :func:`~repik.simulation.starts.sample_box` in a box about
``[start].q``, clipped to the joint limits, or given) and, in one of two
:data:`MODES`,

- ``"project"``: projects every start onto the path's start pose
  (:func:`~repik.simulation.starts.project_starts`, to ``1e-12``); starts that do not
  converge are reported and left out;
- ``"relative"``: lets every start follow the path translated to its own tip
  (``ẋ`` is unchanged, only the start pose differs);

then drives every control ``cycles`` times around with the batched fixed-step
integrator (:func:`~repik.simulation.batch.integrate_batch`, the experiment's
``[integrator]`` when it is fixed-step, else ``"rk4"`` at 1000 steps per cycle), in
chunks of :data:`CHUNK` starts. Singular starts are flagged, not fatal. A control's
task-space ``feedback`` is left out (the batches integrate the open-loop ``ẋ = ẋ_d``),
and a note says so.
:meth:`DriftMap.results_dict` is the ``results.json`` summary and
:meth:`DriftMap.arrays` the arrays of ``drift.npz``, where NaN is the one fill value:
the rows of a start left out (``valid`` false) and the cycles from a control's singular
stop on (``singular`` true, ``s_stop`` where) hold NaN. Where the arm has position
limits, ``cycles_to_limit`` gives each start the cycle (from 1) in which it first
crosses one (:attr:`~repik.simulation.batch.BatchResult.limit_cycle`, from the step of
the crossing, which both backends check after every step), NaN where it never does
within the run (or was left out); the summary gives their
quantiles over the starts that cross and how many do.

Every start is also measured cycle by cycle from its recorded step boundaries
(:func:`~repik.simulation.measures.batch_measures`, with the experiment's ``[compare]
desired`` inverse): ``effort``, ``excess_effort``, ``cycle_change`` and
``max_tracking_error`` (the last at every
:data:`~repik.experiment.drift_chunk.TRACK_STRIDE`-th step and at the
piece ends), arrays ``(N, cycles)`` in ``drift.npz`` and quantiles per cycle over the
completed starts in the summary. The chunks are cut to hold at most
:data:`TRAJECTORY_BYTES` of recorded states.
"""

from __future__ import annotations

import io
import os
import pathlib
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from repik._validation import FloatArray, as_batch, freeze_arrays
from repik._version import __version__
from repik.errors import InputError, UnknownNameError
from repik.experiment.controls import ControlSpec
from repik.experiment.drift_chunk import (
    MEASURE_KEYS,
    SINGULAR_KINDS,
    ChunkJob,
    Dispatch,
    MemorySink,
    Sink,
    blocks,
    run_in_process,
)
from repik.experiment.fields import plain
from repik.experiment.robots import joint_limits
from repik.experiment.spec import Experiment
from repik.fast import BATCH_KERNELS, compiled, load_batch_kernels
from repik.files import FileReadError, read_input
from repik.limits import MAX_DRIFT_WORK, require_memory
from repik.simulation.batch import integrate_batch
from repik.simulation.measures import RESULT_KEYS, CycleMeasures
from repik.simulation.starts import project_starts, sample_box
from repik.simulation.tableaus import FIXED_METHODS

DRIFT_BYTES_PER_VALUE = 8 * 4  # float64 ends, drifts, the npz copy and its compression
MEASURES_PER_CYCLE = 5  # a drift map's effort, excess, cycle change, tracking, joint speed

MODES = ("project", "relative")
HALF_WIDTH = 0.2  # rad or m: the default half-width of the box of starts
DEFAULT_METHOD, DEFAULT_STEPS = "rk4", 1000
CHUNK = 256
QUANTILES = (5, 25, 50, 75, 95)
WORST = 5
TRAJECTORY_BYTES = 2**27  # recorded states per chunk, at most (one start at least)


@dataclass(frozen=True, eq=False)
class ControlDrift:
    """One control's drift from every start (NaN where it did not run or stopped)."""

    name: str
    end_of_cycle: FloatArray  # (N, cycles, n)
    drift: FloatArray  # (N, cycles)
    singular: NDArray[np.bool_]  # (N,)
    s_stop: FloatArray  # (N,) arclength of the stop, NaN where none
    first_error: str | None  # the message of the first singular start
    kinds: tuple[str | None, ...] = ()  # (N,) "kinematic", "algorithmic", "lost" or None
    integration_error: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    # (S, cycles): step-doubling estimates on S completed starts (NaN where one stopped)
    cycles_to_limit: FloatArray | None = None  # (N,) the cycle of the first position-limit
    # crossing, NaN where none; None for an arm without position limits
    measures: CycleMeasures | None = None  # (N, cycles) each, NaN where drift is

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def completed(self) -> NDArray[np.bool_]:
        """The starts that ran every cycle: ``(N,)``."""
        return np.asarray(np.all(np.isfinite(self.drift), axis=-1))


@dataclass(frozen=True, eq=False)
class DriftMap:
    """The drift of every control from every start; see the module docstring."""

    experiment: Experiment
    mode: str
    samples: FloatArray  # (N, n) the starts drawn or given
    starts: FloatArray  # (N, n) the starts integrated (projected in "project" mode)
    valid: NDArray[np.bool_]  # (N,) projection converged (all True in "relative" mode)
    residual: FloatArray  # (N,) the projection's final ‖e‖ (0 in "relative" mode)
    half_width: FloatArray | None  # (n,) the box, None for given starts
    seed: int | None
    cycles: int
    method: str
    steps_per_cycle: int
    backend: str
    controls: tuple[ControlDrift, ...]
    seconds: float
    store: str | None = None  # the drift.zarr store of the arrays, None when in memory
    # (then every control's end_of_cycle is (0, cycles, n): the store holds them)

    def __post_init__(self) -> None:
        freeze_arrays(self)

    def control(self, name: str) -> ControlDrift:
        """The drift of the control called ``name``."""
        for result in self.controls:
            if result.name == name:
                return result
        raise UnknownNameError("control", name, [c.name for c in self.controls])

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The contents of ``drift.npz`` (the control axis first where there is one); a
        map written to a store (:attr:`store`) has them there, not here."""
        if self.store is not None:
            raise InputError(f"this drift map's arrays are in the store {self.store}")
        return {
            "controls": np.array([c.name for c in self.controls]),
            "samples": np.asarray(self.samples),
            "starts": np.asarray(self.starts),
            "valid": np.asarray(self.valid),
            "projection_residual": np.asarray(self.residual),
            "end_of_cycle": np.stack([c.end_of_cycle for c in self.controls]),
            "drift": np.stack([c.drift for c in self.controls]),
            "singular": np.stack([c.singular for c in self.controls]),
            "s_stop": np.stack([c.s_stop for c in self.controls]),
            **{
                key: np.stack([_measure(c, key, len(self.starts)) for c in self.controls])
                for key in RESULT_KEYS
            },
            "cycles_to_limit": np.stack(
                [
                    np.full(len(self.starts), np.nan)
                    if c.cycles_to_limit is None
                    else c.cycles_to_limit
                    for c in self.controls
                ]
            ),
        }

    def results_dict(self) -> dict[str, Any]:
        """The summary: settings, projection failures, and each control's statistics."""
        invalid = ~self.valid
        settings = {
            "mode": self.mode,
            "starts": len(self.samples),
            "source": "box" if self.half_width is not None else "given",
            "half_width": None if self.half_width is None else self.half_width.tolist(),
            "seed": self.seed,
            "cycles": self.cycles,
            "method": self.method,
            "steps_per_cycle": self.steps_per_cycle,
            "backend": self.backend,
            "failed_projections": int(invalid.sum()),
            "max_projection_residual": _finite_max(self.residual[self.valid]),
            "seconds": self.seconds,
        }
        return {
            "repik_version": __version__,
            "experiment": plain(self.experiment.raw),
            "drift_map": settings,
            "controls": {c.name: _summary(c, self.starts) for c in self.controls},
        }


def _measure(control: ControlDrift, key: str, starts: int) -> FloatArray:
    """One measure of a control's every start, NaN where it has none: ``(N, cycles)``."""
    if control.measures is None:
        return np.full((starts, control.drift.shape[1]), np.nan)
    return np.asarray(getattr(control.measures, key))


def trajectory_rows(chunk: int, cycles: int, steps: int, n: int) -> int:
    """Starts per chunk whose recorded states fit :data:`TRAJECTORY_BYTES` (at least one,
    at most ``chunk``)."""
    per_start = 8 * n * (cycles * steps + 1)
    return max(1, min(chunk, TRAJECTORY_BYTES // per_start))


def trajectory_bytes(experiment: Experiment, count: int) -> int:
    """Memory (bytes) a chunk's recorded states take for ``count`` starts of
    ``experiment`` (the kernel's saves and the copy with the starts prepended)."""
    _, steps = _method(experiment)
    cycles, n = experiment.cycles, experiment.manipulator.n
    rows = min(count, trajectory_rows(CHUNK, cycles, steps, n))
    return 2 * rows * 8 * n * (cycles * steps + 1)


def check_drift_job(
    experiment: Experiment, count: int, controls: int, *, force_large: bool = False
) -> None:
    """Refuse (one :class:`InputError` line) a drift map of ``count`` starts and
    ``controls`` controls whose integrator steps per control exceed
    :data:`~repik.limits.MAX_DRIFT_WORK` or whose results would not fit in the free memory,
    unless ``force_large``: the checks of ``repik drift`` and ``repik report``."""
    work = count * experiment.cycles * experiment.integrator.steps_per_cycle
    if work > MAX_DRIFT_WORK and not force_large:
        raise InputError(
            f"{count} starts × {experiment.cycles} cycles × "
            f"{experiment.integrator.steps_per_cycle} steps = {work:.2g} steps per control, "
            f"more than {MAX_DRIFT_WORK:.0e}; pass --force-large to run it anyway"
        )
    n = experiment.manipulator.n
    per_start = (experiment.cycles + 3) * n + MEASURES_PER_CYCLE * experiment.cycles
    need = DRIFT_BYTES_PER_VALUE * count * per_start * controls
    need += trajectory_bytes(experiment, count)
    require_memory(need, f"the results of {count} starts", force=force_large)


def drift_map(
    experiment: Experiment,
    starts: ArrayLike | None = None,
    *,
    count: int = 100,
    half_width: float | ArrayLike = HALF_WIDTH,
    seed: int | None = 0,
    mode: str = "project",
    controls: Sequence[str] | None = None,
    backend: str = "auto",
    chunk: int = CHUNK,
    progress: Callable[[str], None] | None = None,
    force_large: bool = False,
    dispatch: Dispatch | None = None,
    sink: Sink | None = None,
) -> DriftMap:
    """Drift of every control (or the named ``controls``) of ``experiment`` from many
    starts: ``starts: (N, n)`` if given, else ``count`` drawn in ``q0 ± half_width``
    with ``seed``; see the module docstring. The cycles are the experiment's;
    ``force_large`` goes to :func:`~repik.simulation.batch.integrate_batch`.

    The starts are cut into blocks of ``chunk`` (fewer where the recorded states would
    not fit :data:`TRAJECTORY_BYTES`), one task each, run by ``dispatch`` (here, one
    after the other, by default; :func:`repik.experiment.drift_dask.cluster_dispatch` on
    a Dask cluster) and written into ``sink`` (in memory by default; a
    :class:`repik.report.drift_store.StoreSink` writes a ``drift.zarr`` store). The
    map is the same to the bit whatever ``chunk``, ``dispatch`` and ``sink``."""
    say = progress or (lambda message: None)
    if mode not in MODES:
        raise UnknownNameError("drift-map mode", mode, MODES)
    chosen = selected_controls(experiment, controls)
    arm = experiment.manipulator
    width: FloatArray | None = None
    if starts is None:
        width = _half_width(half_width, arm.n)
        limits = joint_limits(arm)
        lower = [low for _, low, _ in limits] if limits else None
        upper = [high for _, _, high in limits] if limits else None
        samples = sample_box(experiment.q0, width, count, seed=seed, lower=lower, upper=upper)
    else:
        samples = _given(starts, arm.n)
    clock = time.perf_counter()
    if mode == "project":
        say(f"projecting {len(samples)} start(s) onto the path's start pose")
        projection = project_starts(arm, samples, experiment.q0)
        q, valid, residual = projection.q, projection.converged, projection.residual
    else:
        q, valid, residual = samples, np.ones(len(samples), bool), np.zeros(len(samples))
    method, steps = _method(experiment)
    if backend != "numpy" and dispatch is None:  # (a cluster's workers load their own)
        _load_kernels(chosen, say)
    for control in chosen:
        if control.feedback:
            say(
                f"note: {control.name}: feedback = {control.feedback:g} 1/s is left out here; "
                "the fixed-step batches run the open-loop ẋ = ẋ_d"
            )
    size = trajectory_rows(max(1, chunk), experiment.cycles, steps, arm.n)
    spans = blocks(len(q), size)
    if sink is None:
        sink = MemorySink(len(chosen), len(q), experiment.cycles, arm.n)
    runs, used = [], "numpy"
    for index, control in enumerate(chosen):
        job = ChunkJob(control.name, mode, method, steps, backend, force_large)
        run, used = _run(
            experiment, index, q, valid, job, spans, dispatch or run_in_process, sink, say
        )
        runs.append(run)
    return DriftMap(
        experiment,
        mode,
        samples,
        np.array(q),
        np.array(valid),
        np.array(residual),
        width,
        seed if starts is None else None,
        experiment.cycles,
        method,
        steps,
        used,
        tuple(runs),
        time.perf_counter() - clock,
        sink.location,
    )


def _load_kernels(controls: Sequence[ControlSpec], say: Callable[[str], None]) -> None:
    """Load (on first use, compile) the batch kernels before the first control's blocks,
    saying so: the wait is then reported as what it is."""
    for control in controls:
        if compiled(control.inverse) is not None:
            say(BATCH_KERNELS)
            seconds = load_batch_kernels(control.inverse)
            say(f"compiled batch kernels ready ({seconds:.1f} s)")
            return


def load_starts(file: str | os.PathLike[str], n: int) -> FloatArray:
    """Starts from a ``.npy`` file (an ``(N, n)`` array) or a ``.csv`` file (``N`` rows of
    ``n`` comma-separated numbers, ``#`` comments): ``(N, n)``, or an :class:`InputError`
    naming the file."""
    path = pathlib.Path(file)
    suffix = path.suffix.lower()
    if suffix not in (".npy", ".csv"):
        raise InputError(f"starts file {path}: must be a .npy or .csv file, got {suffix!r}")
    try:
        raw = read_input(path, "starts")
    except FileReadError as exc:
        raise InputError(f"starts file {path}: {exc.reason}") from None
    try:
        if suffix == ".npy":
            data = np.load(_checked_npy(raw, path), allow_pickle=False)
        else:
            text = io.StringIO(raw.decode("utf-8"))
            with warnings.catch_warnings():  # an empty file: the shape check below says so
                warnings.simplefilter("ignore", UserWarning)
                data = np.loadtxt(text, delimiter=",", ndmin=2, dtype=np.float64)
        q = np.asarray(data, dtype=np.float64)
    except UnicodeDecodeError:
        raise InputError(f"starts file {path}: not UTF-8 text") from None
    except (ValueError, TypeError, EOFError) as exc:
        reason = " ".join(str(exc).split())
        raise InputError(f"starts file {path}: not an array of numbers ({reason})") from None
    if q.ndim == 1 and q.shape[0] == n:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != n or len(q) == 0:
        raise InputError(
            f"starts file {path}: must hold one row of {n} joint values per start, "
            f"got shape {q.shape}"
        )
    if not np.all(np.isfinite(q)):
        raise InputError(f"starts file {path}: contains NaN or infinite values")
    return q


def _checked_npy(raw: bytes, path: pathlib.Path) -> io.BytesIO:
    """``raw`` as a stream once its ``.npy`` header promises a plain numeric array no
    larger than the data that follows (a header can claim any size)."""
    stream = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(stream)
        read = (
            np.lib.format.read_array_header_1_0
            if version == (1, 0)
            else (np.lib.format.read_array_header_2_0)
        )
        shape, _, dtype = read(stream, max_header_size=10_000)
    except (ValueError, SyntaxError, TypeError, EOFError) as exc:
        raise InputError(f"starts file {path}: not a .npy array ({exc})") from None
    if dtype.kind not in "biuf" or dtype.fields is not None:
        raise InputError(f"starts file {path}: must hold real numbers, got dtype {dtype}")
    size = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if size > len(raw) - stream.tell():
        raise InputError(
            f"starts file {path}: its header claims shape {shape}, more than the file holds"
        )
    stream.seek(0)
    return stream


def selected_controls(experiment: Experiment, names: Sequence[str] | None) -> list[ControlSpec]:
    """The controls a drift map runs, in the experiment's order, each once: all of them,
    or those ``names`` (each must be known)."""
    if names is None:
        return list(experiment.controls)
    known = [c.name for c in experiment.controls]
    for name in names:
        if name not in known:
            raise UnknownNameError("control", name, known)
    return [c for c in experiment.controls if c.name in names]


def _half_width(value: float | ArrayLike, n: int) -> FloatArray:
    width = np.asarray(value, dtype=np.float64)
    if width.ndim == 0:
        width = np.full(n, float(width))
    if width.shape != (n,) or not np.all(np.isfinite(width)) or np.any(width <= 0):
        raise InputError(
            f"half_width must be one positive number or {n} of them (one per joint), "
            f"got {np.asarray(value).tolist()}"
        )
    return width


def _given(starts: ArrayLike, n: int) -> FloatArray:
    q = as_batch(starts, "starts", (n,))
    if q.ndim != 2 or len(q) == 0:
        raise InputError(f"starts must have shape (N, {n}) with N ≥ 1, got {q.shape}")
    return np.array(q, dtype=np.float64)


def _method(experiment: Experiment) -> tuple[str, int]:
    settings = experiment.integrator
    if settings.method in FIXED_METHODS:
        return settings.method, settings.steps_per_cycle
    return DEFAULT_METHOD, max(DEFAULT_STEPS, experiment.path.n_pieces)


def _run(
    experiment: Experiment,
    index: int,
    q: FloatArray,
    valid: NDArray[np.bool_],
    job: ChunkJob,
    spans: Sequence[tuple[int, int]],
    dispatch: Dispatch,
    sink: Sink,
    say: Callable[[str], None],
) -> tuple[ControlDrift, str]:
    """Every valid start of one control (the ``index``-th of the ``sink``), one block of
    ``spans`` per task of ``dispatch``, progress as each block completes."""
    control = experiment.control(job.control)
    K = experiment.cycles
    firsts: dict[int, str | None] = {}
    used, done, total, clock = "numpy", 0, int(valid.sum()), time.perf_counter()
    say(f"{control.name}: integrating {total} start(s), {K} cycle(s) of {job.method}")
    for number, (begin, chunk) in enumerate(dispatch(experiment, job, q, valid, spans), 1):
        sink.write(index, begin, chunk)
        firsts[begin] = chunk.first_error
        used, done = chunk.backend if chunk.integrated else used, done + chunk.integrated
        say(
            f"{control.name}: {done}/{total} start(s), chunk {number}/{len(spans)}, {K} "
            f"cycle(s) of {job.method} at {job.steps} steps ({time.perf_counter() - clock:.1f} s)"
        )
    first = next((firsts[b] for b in sorted(firsts) if firsts[b] is not None), None)
    drift = sink.read(index, "drift")
    error = _integration_error(
        experiment, control, q, drift, lambda rows: sink.ends(index, rows), job
    )
    codes = sink.read(index, "kind")
    result = ControlDrift(
        control.name,
        sink.end_of_cycle(index),
        drift,
        sink.read(index, "singular"),
        sink.read(index, "s_stop"),
        first,
        tuple(None if k == 0 else SINGULAR_KINDS[k - 1] for k in codes.tolist()),
        error,
        sink.read(index, "cycles_to_limit")
        if experiment.manipulator.limits.has_position
        else None,
        CycleMeasures(
            "pseudoinverse" if experiment.desired is None else experiment.desired.name,
            drift=drift,
            **{key: sink.read(index, key) for key in MEASURE_KEYS},
        ),
    )
    return result, used


def _integration_error(
    experiment: Experiment,
    control: ControlSpec,
    q: FloatArray,
    drift: FloatArray,
    ends: Callable[[NDArray[np.intp]], FloatArray],
    job: ChunkJob,
) -> FloatArray:
    """Step doubling on up to :data:`ERROR_STARTS` completed starts (evenly spaced):
    ``‖q_end(k; h) − q_end(k; h/2)‖`` per checked start and cycle, ``(S, cycles)``. For a
    method of order ``p`` that is ``(1 − 2⁻ᵖ)`` times the error of the run itself;
    ``ends(rows)`` gives the run's ends of cycle of those starts, ``(S, cycles, n)``."""
    done = np.flatnonzero(np.all(np.isfinite(drift), axis=1))
    if done.size == 0:
        return np.zeros((0, experiment.cycles))
    rows = done[np.linspace(0, done.size - 1, min(ERROR_STARTS, done.size)).astype(int)]
    fine = integrate_batch(
        control.inverse,
        experiment.path,
        q[rows],
        cycles=experiment.cycles,
        speed=experiment.speed,
        steps_per_cycle=2 * job.steps,
        method=job.method,
        backend=job.backend,
        relative=job.mode == "relative",
        force_large=job.force_large,
    )
    return np.asarray(np.linalg.norm(fine.end_of_cycle - ends(rows), axis=-1))


ERROR_STARTS = 32  # completed starts rerun at half the step for the error estimate
BELOW_ERROR = 3.0  # a drift within this many times the error estimate is not resolved


def _summary(control: ControlDrift, starts: FloatArray) -> dict[str, Any]:
    """Statistics of the drift per cycle over the completed starts, and the worst ones."""
    done = np.flatnonzero(control.completed)
    drift = control.drift[done]
    stats: dict[str, Any] = {"completed": len(done), "singular": int(control.singular.sum())}
    stats["singular_by_kind"] = {kind: control.kinds.count(kind) for kind in SINGULAR_KINDS}
    for p in QUANTILES:
        key = "median" if p == 50 else f"q{p:02d}"
        stats[key] = np.percentile(drift, p, axis=0).tolist() if len(done) else None
    stats["max"] = drift.max(axis=0).tolist() if len(done) else None
    order = done[np.argsort(-control.drift[done, -1], kind="stable")][:WORST]
    stats["worst"] = [
        {"index": int(i), "q0": starts[i].tolist(), "drift": control.drift[i].tolist()}
        for i in order
    ]
    stats["first_singularity"] = control.first_error
    error = control.integration_error
    finite = error[np.all(np.isfinite(error), axis=1)]
    stats["integration_error"] = {
        "starts_checked": int(finite.shape[0]),
        "median": np.median(finite, axis=0).tolist() if finite.size else None,
        "max": finite.max(axis=0).tolist() if finite.size else None,
    }
    stats["below_integration_error"] = bool(
        finite.size and len(done) and stats["median"][-1] <= BELOW_ERROR * finite[:, -1].max()
    )
    stats["cycles_to_limit"] = _cycles_to_limit(control.cycles_to_limit)
    for key in RESULT_KEYS:
        stats[key] = _quantiles(_measure(control, key, len(starts))[done])
    return stats


def _quantiles(values: FloatArray) -> dict[str, list[float | None] | None]:
    """The quantiles and the maximum per cycle of ``values: (S, cycles)`` over the starts,
    NaN left out (``None`` per cycle where all are NaN; ``None`` for no starts)."""
    stats: dict[str, list[float | None] | None] = {}
    finite = np.isfinite(values)
    for p in (*QUANTILES, 100):
        key = "max" if p == 100 else "median" if p == 50 else f"q{p:02d}"
        if not len(values):
            stats[key] = None
            continue
        stats[key] = [
            float(np.percentile(v[f], p)) if f.any() else None
            for v, f in zip(values.T, finite.T, strict=True)
        ]
    return stats


def _cycles_to_limit(cycles: FloatArray | None) -> dict[str, Any] | None:
    """How many starts cross a position limit, and the quantiles and minimum of the cycle
    in which they do (``None`` where none does); ``None`` without position limits."""
    if cycles is None:
        return None
    reached = cycles[np.isfinite(cycles)]
    stats: dict[str, Any] = {"reached": int(reached.size)}
    for p in QUANTILES:
        key = "median" if p == 50 else f"q{p:02d}"
        stats[key] = float(np.percentile(reached, p)) if reached.size else None
    stats["min"] = float(reached.min()) if reached.size else None
    return stats


def _finite_max(values: FloatArray) -> float | None:
    return float(values.max()) if values.size else None
