"""Compiled (Numba) kernels for batches of configurations and starts.

``compiled(inverse)`` returns a :class:`CompiledInverse` (``velocity``, ``matrix``,
``velocities``, ``explicit_rk``) or ``None`` for unsupported inverses or arms. The
kernels are generated from the arm's model (:mod:`repik.fast.model`), one generic code
path for every chain; see :mod:`repik.fast._engine` for the singularity criterion.
Importing the package first drops cached kernels compiled from other sources
(:mod:`repik.fast._cache`).
"""

from pathlib import Path

from repik.fast._cache import drop_stale_caches

drop_stale_caches(Path(__file__).parent)  # before any kernel is loaded from the cache

from repik.fast.compiled import (  # noqa: E402
    BATCH_KERNELS,
    CompiledInverse,
    compiled,
    load_batch_kernels,
)

__all__ = ["BATCH_KERNELS", "CompiledInverse", "compiled", "load_batch_kernels"]
