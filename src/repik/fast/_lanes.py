"""Lane indexing shared by the kernels: slot ``k`` of a flat scratch array starts at ``at(k)``.

Offsets are unsigned so that numba emits no negative-index wraparound (which would hide
the affine addresses from LLVM and stop the lane loops from vectorising).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, TypedDict, TypeVar, cast

import numba
import numpy as np
from numpy.typing import NDArray

LANES = 128  # starts per chunk: long lane loops amortise their setup
FASTMATH = {"contract"}  # FMA contraction only: no reassociation, results stay per-lane exact
L = np.uint64(LANES)
U = numba.uint64
# False as numba types a run-time flag (bool, not Literal[bool]): a kernel called with it
# and with a computed flag compiles once, not once per literal value
UNWEIGHTED = cast(bool, np.bool_(False))
Array = NDArray[np.float64]  # a kernel's flat float64 scratch or input array
Ints = NDArray[np.int64]  # a kernel's int64 array (packed model, steps, statuses)


class JitOptions(TypedDict, total=False):
    """Options of ``numba.njit`` that the kernels pass as a dict (``**JIT``)."""

    cache: bool
    fastmath: set[str]
    error_model: Literal["python", "numpy"]
    nogil: bool
    boundscheck: bool


JIT: JitOptions = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}
# for a kernel that only other kernels call: numba makes no Python entry point for it
# (the wrapper that boxes and unboxes a Params or Workspace of 20-odd arrays is a large
# part of such a kernel's compile: benchmarks/README.md, "First use after installing")
INNER: dict[str, bool] = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}
_F = TypeVar("_F", bound=Callable[..., object])


def inner(**options: Any) -> Callable[[_F], _F]:
    """``numba.njit(**options)`` for a kernel that only other kernels call (:data:`INNER`;
    numba's type stubs do not declare these options)."""

    def decorate(function: _F) -> _F:
        jit: Any = numba.njit  # (untyped here: its stubs lack the two options)
        made: _F = jit(**INNER, **options)(function)
        return made

    return decorate


@numba.njit(inline="always", cache=True)
def at(slot: int) -> np.uint64:
    """First index of slot ``slot`` (an integer ≥ 0) in a flat ``(slots × LANES)`` array."""
    return U(slot) * L


@numba.njit(cache=True, inline="always")
def fill(out: Array, slot: int, value: float) -> None:
    """``out[slot, :] = value``."""
    o = at(slot)
    for lane in range(L):
        out[o + lane] = value
