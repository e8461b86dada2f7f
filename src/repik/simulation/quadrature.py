"""Integrals of sampled functions on uniform grids: Gregory's endpoint-corrected trapezoid rule.

The simulators sample every piece of every cycle on a uniform grid in arclength, hence
in time (:mod:`repik.simulation.result`), both ends included; a function of the state
is smooth within a piece and may jump at the breakpoints between pieces. Each piece is
therefore integrated on its own, by the trapezoid rule plus Gregory's end corrections
(the Euler–Maclaurin terms ``B₂ⱼ/(2j)! h²ʲ (f⁽²ʲ⁻¹⁾(b) − f⁽²ʲ⁻¹⁾(a))`` with the
derivatives replaced by exact one-sided differences over the first and last ``k``
samples):

    ∫ₐᵇ f dt ≈ h (½f₀ + f₁ + … + f_{N−2} + ½f_{N−1}) + h Σⱼ cⱼ (fⱼ + f_{N−1−j}),
    j = 0 … k − 1,

where ``Σⱼ cⱼ jᵈ = B_{d+1}/(d+1)`` for odd ``d < k`` and ``0`` for even ``d``
(Bernoulli numbers, solved in exact rationals). The rule integrates polynomials of
degree below ``k`` exactly on any grid of ``N ≥ k`` samples, so its error is
``O(hᵏ)`` for a function with ``k`` continuous derivatives. :data:`ORDER` is 8; a piece
with fewer samples takes ``k = N`` (two samples: the trapezoid rule). Measured on
``∫₀¹ (1 + t) e^{sin 2πt} dt`` (not periodic, so the plain trapezoid rule is only
second order) the error is 2e-9 with 50 samples, 1e-11 with 100 and 3e-14 (round-off)
with 200, against 8e-7 for the trapezoid rule at 200 (``tests/simulation/test_quadrature.py``).
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from repik._validation import FloatArray, as_float_array
from repik.errors import InputError

__all__ = ["ORDER", "UNIFORM_TOL", "end_corrections", "uniform_weights"]

ORDER = 8  # end-correction points, k: exact for polynomials of degree < k
UNIFORM_TOL = 1e-9  # relative spread of the spacings that still counts as uniform


@functools.cache
def end_corrections(k: int) -> tuple[float, ...]:
    """Gregory's ``c₀ … c_{k−1}`` for unit spacing (see the module), ``k ≥ 1``."""
    if k < 1:
        raise InputError(f"k must be at least 1, got {k}")
    V = sp.Matrix(k, k, lambda d, j: sp.Integer(j) ** d)
    rhs = sp.Matrix([sp.bernoulli(d + 1) / (d + 1) if d % 2 else 0 for d in range(k)])
    return tuple(float(c) for c in V.LUsolve(rhs))


def uniform_weights(t: FloatArray, order: int = ORDER) -> FloatArray:
    """Weights ``w`` with ``Σ w f(tᵢ) ≈ ∫ f dt`` over the uniformly spaced ``t: (N,)``,
    ``N ≥ 2``, ascending: ``(N,)``. Spacings that differ by more than
    :data:`UNIFORM_TOL` of their mean raise an :class:`~repik.errors.InputError`."""
    t = as_float_array(t, "t")
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"t must hold at least two samples in a row, got shape {t.shape}")
    h = float(t[-1] - t[0]) / (t.size - 1)
    spacing = np.diff(t)
    if not h > 0 or np.max(np.abs(spacing - h)) > UNIFORM_TOL * h:
        raise InputError("t must be ascending and uniformly spaced")
    k = min(order, t.size)
    w = np.ones(t.size)
    w[[0, -1]] = 0.5
    c = np.asarray(end_corrections(k))
    w[:k] += c
    w[t.size - k :] += c[::-1]
    return np.asarray(h * w)
