"""Compiled entry points: chunks of ``LANES`` starts spread over the cores by threads.

A batch is cut into chunks of ``LANES`` starts; the last chunk is padded with copies of
its first start, marked dead (status 1, never solved exactly), so every start goes
through exactly the same lane arithmetic whatever the batch size: results for a start
do not depend on the batch it is in.

The chunk kernels release the GIL (``nogil``), and :func:`spread` runs the chunks on
``numba.get_num_threads()`` Python threads (by default one per CPU this process may run
on; ``NUMBA_NUM_THREADS`` or ``numba.set_num_threads`` lower it). Each kernel call
makes its workspace once for all its chunks: the kernels overwrite everything they read
but the zero padding of ``JF``, as :meth:`CompiledInverse.velocity`'s reused workspace
also relies on.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait

import numba
import numpy as np

from repik.fast._engine import Params, Workspace, apply, carve, evaluate, unpack, workspace_size
from repik.fast._kinematics import shifted_angles
from repik.fast._lanes import LANES, Array, Ints, JitOptions, at, fill, inner

GRAIN_V, GRAIN_M = 8, 4  # chunks per block of velocities and matrices (see spread)
CHUNK: JitOptions = {"cache": True, "error_model": "numpy", "nogil": True}


_pools: dict[int, ThreadPoolExecutor] = {}  # per process id: a forked child makes its own
_pools_lock = threading.Lock()
POOL_NAME = "repik-chunks"
_ran: set[object] = set()  # the kernels that have run in this process


def _pool() -> ThreadPoolExecutor:
    """The chunk threads of this process (``NUMBA_NUM_THREADS`` of them), made on first need."""
    with _pools_lock:
        pool = _pools.get(os.getpid())
        if pool is None:  # (numba's type stubs do not declare its config values)
            threads = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
            pool = ThreadPoolExecutor(threads, POOL_NAME)
            _pools[os.getpid()] = pool
        return pool


def spread(kernel: Callable[..., object], batch: int, *args: object, grain: int = 1) -> None:
    """Run ``kernel(*args, start, stop)``, which does the chunks ``start … stop − 1`` of a
    batch of ``batch`` rows, over all chunks: in blocks of ``grain`` chunks that
    ``T = numba.get_num_threads()`` threads (the calling one among them) take in turn as
    they finish one, or in one call where there is one block.

    Taking blocks in turn keeps every thread busy while another is slowed; ``grain``
    keeps the GIL and the thread hand-offs small against a block's work. The first call
    of a kernel in a process runs it on no chunks in the calling thread, so that its
    compile (or cache load) happens there. A worker's exception stops the others after
    their block and reaches the caller once all have stopped.
    """
    chunks = (batch + LANES - 1) // LANES
    if kernel not in _ran:  # its first call: compile or load it here, on no chunks
        kernel(*args, 0, 0)
        _ran.add(kernel)
    grain = max(grain, 1)
    blocks = (chunks + grain - 1) // grain
    workers = min(numba.get_num_threads(), blocks)
    if workers <= 1 or threading.current_thread().name.startswith(POOL_NAME):
        kernel(*args, 0, chunks)  # (in a chunk thread, waiting on the pool would deadlock)
        return
    order, lock, stop = iter(range(blocks)), threading.Lock(), threading.Event()

    def work() -> None:
        while not stop.is_set():
            with lock:
                block = next(order, None)
            if block is None:
                return
            try:
                kernel(*args, block * grain, min((block + 1) * grain, chunks))
            except BaseException:
                stop.set()  # the other threads stop after their block
                raise

    futures = [_pool().submit(work) for _ in range(workers - 1)]
    try:
        work()
    finally:
        wait(futures)
    for future in futures:
        future.result()  # a worker's exception, after all have stopped


@inner(cache=True, error_model="numpy")
def _load(ws: Workspace, Q: Array, lo: int, count: int, n: int) -> None:
    """Lanes ``0 … count−1`` from rows ``lo …`` of ``Q (B, n)``; padding lanes are dead."""
    for lane in range(LANES):
        src = lo + lane if lane < count else lo
        for j in range(n):
            ws.Y[at(j) + lane] = Q[src, j]
        ws.AL[lane] = 1.0 if lane < count else 0.0


@inner(cache=True)
def _chunk_workspace(P: Params) -> Workspace:
    return carve(P, np.zeros(workspace_size(P)))  # zeros: JF's padding joints


@numba.njit(cache=True)
def workspace_floats(F: Array, I: Ints) -> int:
    """Floats of the chunk workspace of the packed model ``F, I`` (:func:`velocity`'s ``buf``)."""
    return int(workspace_size(unpack(F, I)))


def velocities(Q: Array, X: Array, out: Array, F: Array, I: Ints) -> None:
    """``out[b] = G(Q[b]) X[b] + b(Q[b])`` (``X (B, m)``; the bias of a posture task);
    NaN rows where ``G`` does not exist."""
    spread(_velocities_chunks, Q.shape[0], Q, X, out, F, I, grain=GRAIN_V)


@numba.njit(**CHUNK)
def _velocities_chunks(
    Q: Array, X: Array, out: Array, F: Array, I: Ints, start: int, stop: int
) -> None:
    """Chunks ``start … stop − 1`` of :func:`velocities`."""
    P = unpack(F, I)
    ws = _chunk_workspace(P)  # one per call: the kernels overwrite all they read
    for lo in range(start * LANES, min(stop * LANES, Q.shape[0]), LANES):
        count = min(LANES, Q.shape[0] - lo)
        _load(ws, Q, lo, count, P.n)
        evaluate(P, ws, False)
        for lane in range(LANES):
            src = lo + lane if lane < count else lo
            for i in range(P.m):
                ws.X[at(i) + lane] = X[src, i]
        apply(P, ws, True)
        for lane in range(count):
            for j in range(P.n):
                out[lo + lane, j] = ws.QD[at(j) + lane]


def matrices(Q: Array, out: Array, F: Array, I: Ints) -> None:
    """``out[b] = G(Q[b])`` (``(B, n, m)``), one column per unit ``ẋ``; NaN where singular."""
    spread(_matrices_chunks, Q.shape[0], Q, out, F, I, grain=GRAIN_M)


@numba.njit(**CHUNK)
def _matrices_chunks(Q: Array, out: Array, F: Array, I: Ints, start: int, stop: int) -> None:
    """Chunks ``start … stop − 1`` of :func:`matrices`."""
    P = unpack(F, I)
    ws = _chunk_workspace(P)  # one per call: the kernels overwrite all they read
    for lo in range(start * LANES, min(stop * LANES, Q.shape[0]), LANES):
        count = min(LANES, Q.shape[0] - lo)
        _load(ws, Q, lo, count, P.n)
        evaluate(P, ws, False)
        for col in range(P.m):
            for i in range(P.m):
                for lane in range(LANES):
                    ws.X[at(i) + lane] = 1.0 if i == col else 0.0
            apply(P, ws, False)  # G alone: no bias
            for lane in range(count):
                for j in range(P.n):
                    out[lo + lane, j, col] = ws.QD[at(j) + lane]


@numba.njit(cache=True, error_model="numpy")
def velocity(q: Array, x: Array, out: Array, F: Array, I: Ints, buf: Array) -> float:
    """One configuration (``q (n,)``, ``x (m,)``) into ``out (n,)``, workspace ``buf``;
    returns the status (0 or 2 regular, 1 singular: ``out`` is then NaN)."""
    P = unpack(F, I)
    ws = carve(P, buf)
    for lane in range(LANES):
        for j in range(P.n):
            ws.Y[at(j) + lane] = q[j]
        for i in range(P.m):
            ws.X[at(i) + lane] = x[i]
        ws.AL[lane] = 1.0 if lane == 0 else 0.0
    evaluate(P, ws, False)
    apply(P, ws, True)
    for j in range(P.n):
        out[j] = ws.QD[at(j)]
    status: float = ws.ST[0]
    return status


def explicit_rk(
    Q0: Array,
    XD: Array,
    h: Array,
    a: Array,
    b: Array,
    save: Ints,
    out: Array,
    singular: Ints,
    F: Array,
    I: Ints,
    lower: Array,
    upper: Array,
    crossed: Ints,
    first: Array,
) -> None:
    """Explicit Runge–Kutta for ``q̇ = G(q) ẋ + b(q)`` from every row of ``Q0 (B, n)``.

    Step ``k`` has stages ``Y_i = q + h_k Σ_{j<i} a_ij K_j``,
    ``K_i = G(Y_i) XD[k, i] + b(Y_i)`` and ``q ← q + h_k Σ_i b_i K_i``. ``out[:, s]`` is
    the state after step ``save[s]``.
    A start whose stage is singular at step ``k`` gets ``singular = k`` (else −1) and NaN
    states from step ``k`` on; the other starts are unaffected. A live start whose state
    after step ``k`` first has a joint outside ``[lower, upper] (n,)`` gets
    ``crossed = k`` (rows already ``≥ 0`` are kept; the start runs on). The stages
    after the first take the joints' sines and cosines from the step's start
    (:func:`._kinematics.shifted_angles`).

    Where ``first`` is ``(B, S, n)`` (not size 0), ``first[:, k]`` is the first stage of
    step ``k``, ``K_0 = G(q_k) XD[k, 0] + b(q_k)`` at the state ``q_k`` before it: the
    arithmetic of :func:`velocities` on the same bits (NaN lanes where singular; rows of
    a start after its singular step are left as they are). A size-0 ``first`` records
    nothing (one run-time test, one compiled kernel for both).
    """
    spread(
        _rk_chunks,
        Q0.shape[0],
        Q0,
        XD,
        h,
        a,
        b,
        save,
        out,
        singular,
        F,
        I,
        lower,
        upper,
        crossed,
        first,
    )


@numba.njit(**CHUNK)
def _rk_chunks(
    Q0: Array,
    XD: Array,
    h: Array,
    a: Array,
    b: Array,
    save: Ints,
    out: Array,
    singular: Ints,
    F: Array,
    I: Ints,
    lower: Array,
    upper: Array,
    crossed: Ints,
    first: Array,
    start: int,
    stop: int,
) -> None:
    """Chunks ``start … stop − 1`` of :func:`explicit_rk`."""
    P = unpack(F, I)
    n, m = P.n, P.m
    steps, stages = XD.shape[0], XD.shape[1]
    ws = _chunk_workspace(P)  # one per call: the kernels overwrite all they read
    K = np.empty((stages, n * LANES))
    SCq = np.empty(2 * n * LANES)
    record = first.size > 0
    for lo in range(start * LANES, min(stop * LANES, Q0.shape[0]), LANES):
        count = min(LANES, Q0.shape[0] - lo)
        _load(ws, Q0, lo, count, n)
        q = ws.Y.copy()
        alive = ws.AL.copy()
        flag = np.full(LANES, -1, dtype=np.int64)
        saved = 0
        for k in range(steps):
            hk = h[k]
            for i in range(stages):
                _stage_point(ws.Y, q, K, a, hk, i, n)
                for c in range(m):
                    fill(ws.X, c, XD[k, i, c])
                for lane in range(LANES):
                    ws.AL[lane] = alive[lane]
                later = i > 0  # Y = q at the first stage: its angles, kept for the others
                if later:
                    shifted_angles(ws.Y, q, SCq, ws.SC, n)
                evaluate(P, ws, later)
                if not later:
                    for e in range(2 * n * LANES):
                        SCq[e] = ws.SC[e]
                apply(P, ws, True)
                Ki = K[i]
                for e in range(n * LANES):
                    Ki[e] = ws.QD[e]
                if record and not later:
                    for lane in range(count):
                        for j in range(n):
                            first[lo + lane, k, j] = ws.QD[at(j) + lane]
                for lane in range(LANES):  # branch-free: a lane found singular now dies
                    dies = (alive[lane] == 1.0) & (ws.ST[lane] == 1.0)
                    flag[lane] = k if dies else flag[lane]
                    alive[lane] = 0.0 if dies else alive[lane]
            _advance(q, K, b, hk, n, alive)
            for lane in range(count):
                if alive[lane] == 1.0 and crossed[lo + lane] < 0:
                    for j in range(n):
                        value = q[at(j) + lane]
                        if value < lower[j] or value > upper[j]:
                            crossed[lo + lane] = k
                            break
            while saved < save.shape[0] and save[saved] == k:
                for lane in range(count):
                    for j in range(n):
                        out[lo + lane, saved, j] = q[at(j) + lane]
                saved += 1
        for lane in range(count):
            singular[lo + lane] = flag[lane]


@numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _stage_point(Y: Array, q: Array, K: Array, a: Array, hk: float, i: int, n: int) -> None:
    """``Y = q + h_k Σ_{j<i} a_ij K_j``."""
    for e in range(n * LANES):
        Y[e] = q[e]
    for j in range(i):
        w = hk * a[i, j]
        if w != 0.0:
            Kj = K[j]
            for e in range(n * LANES):
                Y[e] += w * Kj[e]


@numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _advance(q: Array, K: Array, b: Array, hk: float, n: int, alive: Array) -> None:
    """``q ← q + h_k Σ_i b_i K_i``; dead lanes become NaN."""
    for i in range(K.shape[0]):
        w = hk * b[i]
        if w != 0.0:
            Ki = K[i]
            for e in range(n * LANES):
                q[e] += w * Ki[e]
    for lane in range(LANES):
        if alive[lane] == 0.0:
            for j in range(n):
                q[j * LANES + lane] = np.nan
