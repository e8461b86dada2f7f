"""A branch-free ``sin``/``cos`` pair that vectorises over a batch (numba has no SVML here).

``x = kπ/2 + r`` with ``k = round(2x/π)`` and ``r`` from a three-part Cody–Waite
reduction (``π/2 = P1 + P2 + P3``, ``P1, P2`` with 33 significant bits so that ``kP1``
and ``kP2`` are exact for ``|k| < 2²⁰``), then the fdlibm kernels ``__kernel_sin`` and
``__kernel_cos`` on ``|r| ≤ π/4`` (error below 1 ulp) and the quadrant ``k mod 4``
chosen by selects. Accurate to about 1 ulp for ``|x| < 10⁵``, which covers any joint
angle; a non-finite ``x`` gives NaN.
"""

from __future__ import annotations

import numba
import numpy as np

TWO_OVER_PI = 0.636619772367581382433
P1 = 1.57079632673412561417e00
P2 = 6.07710050630396597660e-11
P3 = 2.02226624879595063154e-21
S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@numba.njit(cache=True, inline="always")
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``; see the module docstring."""
    k = np.floor(x * TWO_OVER_PI + 0.5)
    r = ((x - k * P1) - k * P2) - k * P3
    z = r * r
    s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))))
    quadrant = k - 4.0 * np.floor(0.25 * k)  # 0, 1, 2, 3
    odd = (quadrant == 1.0) | (quadrant == 3.0)  # bitwise: selects, no branches
    sin_x = c if odd else s
    cos_x = s if odd else c
    cos_x = -cos_x if (quadrant == 1.0) | (quadrant == 2.0) else cos_x
    sin_x = -sin_x if quadrant >= 2.0 else sin_x
    return sin_x, cos_x
