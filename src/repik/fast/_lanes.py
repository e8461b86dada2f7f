# mypy: ignore-errors
# (Numba kernels: the arguments are untyped arrays and njit's stubs reject option dicts.)
"""Lane indexing shared by the kernels: slot ``k`` of a flat scratch array starts at ``at(k)``.

Offsets are unsigned so that numba emits no negative-index wraparound (which would hide
the affine addresses from LLVM and stop the lane loops from vectorising).
"""

from __future__ import annotations

import numba
import numpy as np

LANES = 128  # starts per chunk: long lane loops amortise their setup
FASTMATH = {"contract"}  # FMA contraction only: no reassociation, results stay per-lane exact
L = np.uint64(LANES)
U = numba.uint64
JIT = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}


@numba.njit(inline="always", cache=True)
def at(slot):
    """First index of slot ``slot`` (an integer ≥ 0) in a flat ``(slots × LANES)`` array."""
    return U(slot) * L


@numba.njit(cache=True, inline="always")
def fill(out, slot, value):
    """``out[slot, :] = value``."""
    o = at(slot)
    for lane in range(L):
        out[o + lane] = value
