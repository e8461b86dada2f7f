"""Everything a kernel needs about one inverse, packed into one float and one int array.

Two flat arrays keep the compiled entry points' argument lists short (numba's dispatch
cost grows with every argument). :func:`pack` writes the sections below;
:func:`repik.fast._engine.unpack` reads them back as views.

Integer header ``I[0:8]``: ``n, m, r, mode`` (0 pseudoinverse, 1 weighted, 2 augmented,
3 the extended Jacobian: augmented, ``∇h`` from :mod:`repik.fast._extended` and the
expression tape of ``∇φ, ∇²φ`` in the sections ``tape`` (``K × 3``), ``tout``, ``tconst``;
with ``scalars = [tol, λ_min(W), λ², k]`` a damping ``λ² > 0`` makes mode 0 damped least
squares and a gain ``k > 0`` makes mode 0 or 1 the posture task about ``rest``),
``nft`` (value slots: factor tables and monomials, or the tape's registers and its
scratch), ``ntab`` (factor-table slots), ``E`` (gradient-field entries;
:mod:`repik.fast._tables`), ``nreg`` (the tape's registers, else 0).
``I[8 + 2k], I[9 + 2k]`` bound int section ``k`` of :data:`INT_SECTIONS` in ``I``;
``I[32 + 2k], I[33 + 2k]`` bound float section ``k`` of :data:`FLOAT_SECTIONS` in ``F``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from repik._validation import FloatArray
from repik.fast._extended import scratch
from repik.fast._tape import Tape
from repik.fast.model import ChainModel, IntArray

INT_SECTIONS = (
    *("prismatic", "rows", "lmax", "kmax", "toff", "mptr", "mslot", "optr", "oidx"),
    *("tape", "tout"),
)
FLOAT_SECTIONS = (
    *("geo", "winv", "scalars", "v0", "coef", "center", "scale", "linvt", "rest"),
    "tconst",
)
MODES = {"pseudoinverse": 0, "weighted": 1, "augmented": 2, "extended": 3}
HEADER = 56


@dataclass(frozen=True)
class Field:
    """``V_ci(q) = v0[i, c] + Σ_e coef[e] value[oidx[e]]`` (``v0 (n, r)``) with the value
    tables of :mod:`repik.fast._tables`; no entries for constant gradients."""

    v0: FloatArray
    coef: FloatArray = field(default_factory=lambda: np.zeros(0))
    tables: dict[str, IntArray] = field(default_factory=dict)
    center: FloatArray | None = None
    scale: FloatArray | None = None
    ntab: int = 0
    nmon: int = 0


def pack(
    model: ChainModel,
    mode: str,
    tol: float,
    *,
    W: FloatArray | None = None,
    gradients: Field | None = None,
    damping: float = 0.0,
    gain: float = 0.0,
    rest: FloatArray | None = None,
    tape: Tape | None = None,
) -> tuple[FloatArray, IntArray]:
    """``(F, I)`` for the chain ``model`` and one inverse (see the module docstring):
    ``damping`` ``λ`` of damped least squares (mode ``"pseudoinverse"``), ``gain`` ``k``
    and ``rest`` ``q_rest (n,)`` of the posture task (mode ``"pseudoinverse"`` or
    ``"weighted"``); zero for neither; ``tape`` the objective's ``∇φ, ∇²φ`` (mode
    ``"extended"``, with ``gradients`` a zero ``Field`` of one column)."""
    n, m = model.n, model.m
    r = 0 if gradients is None else gradients.v0.shape[1]
    W = np.eye(n) if W is None else W
    L = np.linalg.cholesky(W)
    lam_w = float(np.linalg.eigvalsh(W)[0])
    g = gradients if gradients is not None else Field(np.zeros((n, 0)))
    E = g.coef.shape[0]
    zeros_n = np.zeros(n, dtype=np.int64)
    ints: dict[str, IntArray] = {
        "prismatic": model.prismatic,
        "rows": model.rows,
        "lmax": g.tables.get("lmax", zeros_n - 1),
        "kmax": g.tables.get("kmax", zeros_n),
        "toff": g.tables.get("toff", zeros_n),
        "mptr": g.tables.get("mptr", np.zeros(1, dtype=np.int64)),
        "mslot": g.tables.get("mslot", np.zeros(0, dtype=np.int64)),
        "optr": g.tables.get("optr", np.zeros(r * n + 1, dtype=np.int64)),
        "oidx": g.tables.get("oidx", np.zeros(0, dtype=np.int64)),
        "tape": np.zeros(0, dtype=np.int64) if tape is None else tape.code,
        "tout": np.zeros(0, dtype=np.int64) if tape is None else tape.outputs,
    }
    floats: dict[str, FloatArray] = {
        "geo": model.geo,
        "winv": np.asarray(np.linalg.inv(W), dtype=np.float64),
        "scalars": np.array([tol, lam_w, damping * damping, gain]),
        "v0": g.v0,
        "coef": g.coef,
        "center": g.center if g.center is not None else np.zeros(n),
        "scale": g.scale if g.scale is not None else np.ones(n),
        "linvt": np.asarray(np.linalg.inv(L).T, dtype=np.float64),
        "rest": np.zeros(n) if rest is None else rest,
        "tconst": np.zeros(0) if tape is None else tape.constants,
    }
    nft, nreg = g.ntab + g.nmon, 0
    if tape is not None:
        nreg = tape.registers
        nft = nreg + scratch(n, model.m)
    header = [n, m, r, MODES[mode], nft, g.ntab, E, nreg]
    I = np.zeros(HEADER, dtype=np.int64)
    I[:8] = header
    int_parts: list[IntArray] = []
    start = HEADER
    for k, name in enumerate(INT_SECTIONS):
        part = np.ascontiguousarray(ints[name], dtype=np.int64).ravel()
        I[8 + 2 * k : 10 + 2 * k] = start, start + part.size
        int_parts.append(part)
        start += part.size
    float_parts: list[FloatArray] = []
    start = 0
    for k, name in enumerate(FLOAT_SECTIONS):
        values = np.ascontiguousarray(floats[name], dtype=np.float64).ravel()
        I[32 + 2 * k : 34 + 2 * k] = start, start + values.size
        float_parts.append(values)
        start += values.size
    return np.concatenate(float_parts), np.concatenate([I, *int_parts])
