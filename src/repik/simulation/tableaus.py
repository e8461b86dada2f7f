"""Butcher tableaus of the fixed-step explicit Runge–Kutta methods, by name.

An explicit ``s``-stage method advances ``y' = F(t, y)`` by a step ``h`` as
``k_i = F(t + c_i h, y + h Σ_{l<i} a_il k_l)``, ``y ← y + h Σ_i b_i k_i``, with ``A``
strictly lower triangular and ``c = A·1``. :data:`TABLEAUS` maps the names that
:func:`~repik.simulation.batch.integrate_batch` and experiment files accept to them:

- ``"rk4"``: the classical 4-stage Runge–Kutta method, order 4;
- ``"rk8"``: the 12-stage, order-8 propagating formula of Dormand & Prince's DOP853
  (Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.10), the coefficients of SciPy's
  ``DOP853`` (``scipy.integrate._ivp.dop853_coefficients``) without its embedded
  error estimators and dense-output stages, so the same formula as the adaptive
  default, run at fixed steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray, freeze_arrays


@dataclass(frozen=True, eq=False)
class Tableau:
    """An explicit Runge–Kutta method: ``a: (s, s)`` strictly lower, ``b, c: (s,)``."""

    name: str
    order: int
    a: FloatArray
    b: FloatArray
    c: FloatArray

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def stages(self) -> int:
        """Number of stages ``s`` (evaluations of ``G`` per step)."""
        return int(self.b.shape[0])


def _rk4() -> Tableau:
    a = np.zeros((4, 4))
    a[1, 0], a[2, 1], a[3, 2] = 0.5, 0.5, 1.0
    b = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0
    return Tableau("rk4", 4, a, b, np.array([0.0, 0.5, 0.5, 1.0]))


def _rk8() -> Tableau:
    # SciPy's private module, stable since SciPy 1.4; the numbers are Hairer's dop853.f.
    from scipy.integrate._ivp import dop853_coefficients as dop

    s = int(dop.N_STAGES)
    a = np.array(dop.A[:s, :s], dtype=np.float64)
    return Tableau("rk8", 8, a, np.array(dop.B, dtype=np.float64), np.array(dop.C[:s]))


TABLEAUS: dict[str, Tableau] = {t.name: t for t in (_rk4(), _rk8())}
FIXED_METHODS = tuple(TABLEAUS)
