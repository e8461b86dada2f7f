"""The NumPy explicit Runge–Kutta kernel of :func:`~repik.simulation.batch.integrate_batch`.

:func:`explicit_rk_numpy` has the contract of the compiled kernels'
``CompiledInverse.explicit_rk`` (:mod:`repik.fast`), so the two are interchangeable.
It evaluates ``inverse._evaluate`` on the whole batch of active starts per stage, so
it serves every :class:`~repik.inverses.base.GeneralizedInverse`. Rows are
independent: every operation is elementwise or a per-matrix LAPACK call, so a start
gets the same bits in a batch of one as in a batch of many. A batched call that
raises for some row (a :class:`numpy.linalg.LinAlgError` at an exactly singular
matrix) is repeated row by row and only the failing rows are flagged.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik.inverses.base import GeneralizedInverse


def explicit_rk_numpy(
    inverse: GeneralizedInverse,
    q0: FloatArray,
    xdot: FloatArray,
    h: FloatArray,
    a: FloatArray,
    b: FloatArray,
    save: NDArray[np.int64],
    *,
    bounds: FloatArray | None = None,
    crossed: NDArray[np.int64] | None = None,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Explicit Runge–Kutta steps of ``q̇ = G(q) ẋ + b(q)`` for a batch, in NumPy.

    ``q0: (B, n)``; ``xdot: (S, s, m)`` the task velocity at every stage of every step;
    ``h: (S,)`` the step times; ``a: (s, s)``, ``b: (s,)`` the tableau; ``save: (K,)``
    ascending step indices after which the state is saved. Returns ``states: (B, K, n)``
    and ``singular_step: (B,)``: ``−1``, or the step ``j`` that failed (``0`` also for a
    singular ``q0``), the start then frozen at the state entering step ``j``, which every
    later saved entry holds. The contract of ``CompiledInverse.explicit_rk``.

    With position ``bounds: (n, 2)`` and ``crossed: (B,)`` (filled with ``−1``), the
    first step ``j`` after which a start's state lies beyond a bound is written to
    ``crossed`` (the start runs on).
    """
    q = np.array(q0, dtype=np.float64)
    states = np.empty((q.shape[0], len(save), q.shape[1]))
    singular_step = np.where(regular(inverse, q), -1, 0).astype(np.int64)
    active = np.flatnonzero(singular_step < 0)
    saved = 0
    for j in range(len(h)):
        if active.size:
            q_new, ok = _rk_step(inverse, q[active], xdot[j], float(h[j]), a, b)
            ok[ok] = regular(inverse, q_new[ok])
            q[active[ok]] = q_new[ok]
            if bounds is not None and crossed is not None:
                _flag_crossings(q, active[ok], bounds, crossed, j)
            singular_step[active[~ok]] = j
            active = active[ok]
        while saved < len(save) and save[saved] == j:
            states[:, saved] = q
            saved += 1
    return states, singular_step


def _flag_crossings(
    q: FloatArray, rows: NDArray[np.intp], bounds: FloatArray, crossed: NDArray[np.int64], j: int
) -> None:
    """Write step ``j`` to ``crossed`` for the ``rows`` of ``q`` first beyond a bound."""
    fresh = rows[crossed[rows] < 0]
    if fresh.size:
        y = q[fresh]
        out = np.any((y < bounds[:, 0]) | (y > bounds[:, 1]), axis=-1)
        crossed[fresh[out]] = j


def _rk_step(
    inverse: GeneralizedInverse,
    q: FloatArray,
    xdot: FloatArray,
    h: float,
    a: FloatArray,
    b: FloatArray,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """One step from ``q: (B', n)`` with stage velocities ``xdot: (s, m)``; rows that fail
    a stage are left out of the later ones and marked in the mask."""
    k = np.zeros((len(b), *q.shape))
    ok = np.ones(len(q), dtype=bool)
    for i in range(len(b)):
        rows = np.flatnonzero(ok)
        y = q[rows] + h * _combine(a[i, :i], k[:i, rows])
        k[i, rows], good = _velocity(inverse, y, xdot[i])
        ok[rows[~good]] = False
    return q + h * _combine(b, k), ok


def _combine(weights: FloatArray, k: FloatArray) -> FloatArray:
    """``Σ_i w_i k_i`` over the nonzero weights, in order: ``(s,), (s, B, n) → (B, n)``."""
    total = np.zeros(k.shape[1:])
    for w, k_i in zip(weights, k, strict=True):
        if w != 0.0:
            total += w * k_i
    return total


def _velocity(
    inverse: GeneralizedInverse, y: FloatArray, xdot: FloatArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``q̇ = G(y) ẋ + b(y)`` for ``y: (B', n)`` and whether each row is finite."""
    qdot = np.full(y.shape, np.nan)
    finite = np.flatnonzero(np.all(np.isfinite(y), axis=-1))
    if finite.size:
        G = _rows(inverse._evaluate, y[finite], (inverse.n, inverse.m))
        qdot[finite] = np.sum(G * xdot, axis=-1)  # elementwise: the same bits in any batch
        if inverse.affine:
            qdot[finite] += _rows(_bias_of(inverse), y[finite], (inverse.n,))
    return qdot, np.all(np.isfinite(qdot), axis=-1)


def _bias_of(inverse: GeneralizedInverse) -> Callable[[FloatArray], FloatArray]:
    """The bias kernel of an affine ``inverse`` as a function of a batch (zero if ``None``)."""

    def bias(q: FloatArray) -> FloatArray:
        b = inverse._bias(q)
        return np.zeros(q.shape) if b is None else b

    return bias


def regular(inverse: GeneralizedInverse, q: FloatArray) -> NDArray[np.bool_]:
    """``margin(q) ≥ singularity_tol`` for finite rows of ``q: (B', n)``; ``(B',)``."""
    ok: NDArray[np.bool_] = np.all(np.isfinite(q), axis=-1)
    rows = np.flatnonzero(ok)
    if rows.size:
        margin = _rows(inverse.margin, q[rows], ())
        ok[rows] = margin >= inverse.singularity_tol  # NaN compares False
    return ok


def _rows(
    function: Callable[[FloatArray], FloatArray], q: FloatArray, shape: tuple[int, ...]
) -> FloatArray:
    """``function(q)`` on the batch, row by row (NaN where a row fails) if the batch fails."""
    with np.errstate(all="ignore"):
        try:
            return np.asarray(function(q), dtype=np.float64)
        except (np.linalg.LinAlgError, ArithmeticError, ValueError):
            out = np.full((len(q), *shape), np.nan)
            for i in range(len(q)):
                with contextlib.suppress(np.linalg.LinAlgError, ArithmeticError, ValueError):
                    out[i] = function(q[i : i + 1])[0]
            return out
