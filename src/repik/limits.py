"""Upper bounds on the size of a job, checked before any work or allocation.

Files and command lines are checked against these bounds when they are read, so that a
typing slip (``cycles = 1000000000``) ends in one line instead of a run that never
finishes or exhausts memory. Each bound is far above what the examples and benchmarks
use; the README lists them.
"""

from __future__ import annotations

import os
from typing import Any

from repik._validation import positive
from repik.errors import InputError

MAX_JOINTS = 64  # joints of a chain (a robot file's chain is checked before it is built)
MAX_CYCLES = 10_000  # cycles of a path (run, drift, design verification, check)
MAX_STEPS_PER_CYCLE = 1_000_000  # fixed-step integrator steps per cycle
MAX_SAMPLES_PER_SEGMENT = 1_000_000  # samples per path piece of an adaptive run
MAX_STARTS = 10_000_000  # starts of a drift map
MAX_SWEEP_POINTS = 10_000  # points of a parameter sweep (repik sweep)
MAX_DRIFT_WORK = 10**9  # starts × cycles × steps of one control of a drift map
MAX_POINTS = 2**22  # quadrature nodes, Sobol points, Lie bracket samples in all
MAX_GAUSS_POINTS = 1024  # Gauss–Legendre nodes per joint (the rule costs O(p³) to build)
MAX_OPTIMISER_STARTS = 1_000
SPEED_RANGE = (1e-6, 1e3)  # m/s along a path
RADIUS_MAX = 100.0  # m: a check or verification circle


def path_speed(value: Any, name: str = "speed") -> float:
    """``value`` as a speed along a path (m/s) within :data:`SPEED_RANGE`: beyond it the
    steps or the tolerances lose their meaning (a speed of 1e300 looks singular)."""
    number = positive(value, name)
    low, high = SPEED_RANGE
    if not low <= number <= high:
        raise InputError(f"{name} must be in [{low:g}, {high:g}] m/s, got {number:g}")
    return number


def free_memory() -> int | None:
    """Bytes of memory available now, reclaimable page cache included (Linux's
    ``MemAvailable``; elsewhere the free pages), ``None`` where the system does not say."""
    try:
        with open("/proc/meminfo", encoding="ascii") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def size_text(nbytes: float) -> str:
    """``nbytes`` in MiB, or GiB from 1 GiB up."""
    return f"{nbytes / 2**30:.1f} GiB" if nbytes >= 2**30 else f"{nbytes / 2**20:.0f} MiB"


def require_memory(need: float, what: str, *, force: bool = False) -> None:
    """Refuse a job whose estimated memory ``need`` (bytes) exceeds what is free now,
    with one line saying ``what`` needs it, unless ``force`` (``--force-large``)."""
    free = free_memory()
    if force or free is None or need <= free:
        return
    raise InputError(
        f"{what} would need about {size_text(need)} of memory, more than the "
        f"{size_text(free)} free; pass --force-large (force_large=True) to run it anyway"
    )
