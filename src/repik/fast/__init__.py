"""Compiled (Numba) kernels for batches of configurations and starts.

``compiled(inverse)`` returns a :class:`CompiledInverse` (``velocity``, ``matrix``,
``velocities``, ``explicit_rk``) or ``None`` for unsupported inverses or arms. The
kernels are generated from the arm's model (:mod:`repik.fast.model`), one generic code
path for every chain; see :mod:`repik.fast._engine` for the singularity criterion.
"""

from repik.fast.compiled import CompiledInverse, compiled

__all__ = ["CompiledInverse", "compiled"]
