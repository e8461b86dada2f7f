"""Rigorous affine arithmetic over boxes, for the margin proof.

A box ``q = q_c + δ ⊙ ε``, ``ε ∈ [−1, 1]^d`` (``d`` free joints). An
:class:`AffineForm` ``x₀ + Σ_k g_k ε_k ± r`` encloses a function of ``q`` on the box: for
every ``ε`` the function's value lies within ``r`` of ``x₀ + g·ε``. Sums and products
keep the linear parts exactly (so correlated errors cancel: the dependency problem of
plain interval arithmetic) and move what is nonlinear into ``r``:
``(x₀ + g·ε ± r_x)(y₀ + h·ε ± r_y) ⊆ x₀y₀ + (x₀h + y₀g)·ε ± (|x₀|r_y + |y₀|r_x + R_xR_y)``
with ``R = Σ|g| + r`` the radius. A function ``f`` of one form is its first-order
Taylor polynomial at ``x₀`` plus ``max|f''| R²/2`` over the form's range. Floating-point
rounding of every centre and coefficient is bounded (``2u`` relative per operation,
``u = 2⁻⁵²``, generously) and added to ``r``; ``cos``/``sin`` values are taken within
``TRIG_SLACK`` of the true ones. So :meth:`AffineForm.lower` is a lower bound of the
real-valued function over the box, not of its floating-point evaluation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray

EPS = float(np.finfo(np.float64).eps)
TRIG_SLACK = 1e-15  # absolute error allowed for the library cos and sin (a few ulp of 1)
TINY = 1e-300  # absorbs underflow


def up(x: FloatArray) -> FloatArray:
    """``x`` rounded up generously: a sum of a few rounded non-negative terms."""
    return np.asarray(x * (1 + 8 * EPS) + TINY)


def _abs_sum(g: FloatArray) -> FloatArray:
    return np.asarray(np.sum(np.abs(g), axis=-1))


@dataclass(frozen=True, eq=False)
class AffineForm:
    """``x₀ (...)``, ``g (..., d)``, ``r (...) ≥ 0``; see the module docstring.

    :meth:`taylor` encloses ``f`` of the form from its first-order Taylor polynomial at
    ``x₀`` and a bound on ``|f''|`` over the form's range (the rule of the module
    docstring); :meth:`cos`, :meth:`sin`, :meth:`reciprocal` and :meth:`sqrt` use it.
    """

    x0: FloatArray
    g: FloatArray
    r: FloatArray

    @property
    def radius(self) -> FloatArray:
        """``R = Σ|g_k| + r``: the form lies in ``[x₀ − R, x₀ + R]``."""
        return up(_abs_sum(self.g) + self.r)

    def lower(self) -> FloatArray:
        """``min`` over the box: ``x₀ − R`` rounded down (NaN as ``−∞``)."""
        low = np.nextafter(self.x0 - up(self.radius), -np.inf)
        return np.asarray(np.where(np.isnan(low), -np.inf, low))

    def upper(self) -> FloatArray:
        high = np.nextafter(self.x0 + up(self.radius), np.inf)
        return np.asarray(np.where(np.isnan(high), np.inf, high))

    def __add__(self, other: AffineForm | float | FloatArray) -> AffineForm:
        if isinstance(other, AffineForm):
            x0, g = self.x0 + other.x0, self.g + other.g
            size = np.abs(self.x0) + np.abs(other.x0) + _abs_sum(self.g) + _abs_sum(other.g)
            return AffineForm(x0, g, up(self.r + other.r + EPS * size))
        x0 = self.x0 + other
        return AffineForm(x0, self.g, up(self.r + EPS * (np.abs(self.x0) + np.abs(other))))

    __radd__ = __add__

    def __neg__(self) -> AffineForm:
        return AffineForm(-self.x0, -self.g, self.r)

    def __sub__(self, other: AffineForm | float | FloatArray) -> AffineForm:
        return self + (-other)

    def __mul__(self, other: AffineForm | float | FloatArray) -> AffineForm:
        if not isinstance(other, AffineForm):
            c = np.asarray(other, dtype=np.float64)
            size = np.abs(c) * (np.abs(self.x0) + _abs_sum(self.g))
            return AffineForm(
                self.x0 * c, self.g * c[..., None], up(self.r * np.abs(c) + EPS * size)
            )
        x0, y0 = self.x0, other.x0
        g = x0[..., None] * other.g + y0[..., None] * self.g
        spread_x, spread_y = _abs_sum(self.g), _abs_sum(other.g)  # each reduced once
        size = np.abs(x0 * y0) + np.abs(x0) * spread_y + np.abs(y0) * spread_x
        radii = up(spread_x + self.r) * up(spread_y + other.r)  # the two radii R
        r = np.abs(x0) * other.r + np.abs(y0) * self.r + radii
        return AffineForm(x0 * y0, g, up(r + 2 * EPS * size))

    __rmul__ = __mul__

    def square(self) -> AffineForm:
        return self * self

    def cos(self) -> AffineForm:
        """``cos``: ``|cos''| ≤ 1``."""
        return self.taylor(np.cos, lambda x: -np.sin(x), 1.0, TRIG_SLACK)

    def sin(self) -> AffineForm:
        return self.taylor(np.sin, np.cos, 1.0, TRIG_SLACK)

    def reciprocal(self) -> AffineForm:
        """``1/x`` by its Chebyshev (min-range) line on the range ``[a, b]``: the secant
        slope ``α = −1/(ab)``, tangent at ``u = ±√(ab)``; unbounded when the range
        reaches 0."""
        a, b = self._range()
        same = (a > 0) | (b < 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = np.where(same, a, 1.0), np.where(same, b, 1.0)
            alpha = -1.0 / (a * b)
            u = np.sign(a) * np.sqrt(a * b)
        form = self.chebyshev(lambda x: 1.0 / x, a, b, alpha, u)
        return AffineForm(form.x0, form.g, np.where(same, form.r, np.inf))

    def sqrt(self) -> AffineForm:
        """``√x`` by its Chebyshev (min-range) line on the range ``[a, b]``: the secant
        slope ``α = 1/(√a + √b)``, tangent at ``u = ((√a + √b)/2)²``; unbounded when the
        range reaches 0."""
        a, b = self._range()
        positive = a > 0
        a, b = np.where(positive, a, 1.0), np.where(positive, b, 1.0)
        alpha = 1.0 / (np.sqrt(a) + np.sqrt(b))
        u = ((np.sqrt(a) + np.sqrt(b)) / 2) ** 2
        form = self.chebyshev(np.sqrt, a, b, alpha, u)
        return AffineForm(form.x0, form.g, np.where(positive, form.r, np.inf))

    def _range(self) -> tuple[FloatArray, FloatArray]:
        """``[a, b] ⊇ [x₀ − R, x₀ + R]``, rounded outwards."""
        R = up(self.radius)
        low = np.nextafter(self.x0 - R, -np.inf)
        high = np.nextafter(self.x0 + R, np.inf)
        return np.asarray(low * (1 + 4 * EPS * np.sign(-low))), np.asarray(
            high * (1 + 4 * EPS * np.sign(high))
        )

    def chebyshev(
        self,
        f: Callable[[FloatArray], FloatArray],
        a: FloatArray,
        b: FloatArray,
        alpha: FloatArray,
        u: FloatArray,
    ) -> AffineForm:
        """``f`` of the form for ``f`` convex or concave on its range ``[a, b]``: the
        line ``αx + ζ ± δ``, where the error ``e(x) = f(x) − αx`` has its extremes on
        ``[a, b]`` at ``a``, ``b`` and the stationary point ``u`` (``f'(u) = α``; left out
        when it is not in ``[a, b]``), ``ζ`` the middle of their range and ``δ`` its
        half-width, plus rounding: any ``α`` gives an enclosure, the secant the
        tightest."""
        inside = (u >= a) & (u <= b)
        ends = np.stack([f(a) - alpha * a, f(b) - alpha * b])
        middle = np.where(inside, f(u) - alpha * u, ends[0])
        top = np.maximum(ends.max(axis=0), middle)
        bottom = np.minimum(ends.min(axis=0), middle)
        zeta, delta = (top + bottom) / 2, (top - bottom) / 2
        spread = _abs_sum(self.g)
        scale = np.abs(f(a)) + np.abs(f(b)) + np.abs(alpha) * (np.abs(a) + np.abs(b))
        rounding = 8 * EPS * (scale + np.abs(alpha * self.x0) + np.abs(alpha) * spread)
        with np.errstate(invalid="ignore"):
            r = np.abs(alpha) * self.r + delta + rounding
        r = np.where(np.isfinite(r), r, np.inf)
        return AffineForm(alpha * self.x0 + zeta, alpha[..., None] * self.g, up(r))

    def __truediv__(self, other: AffineForm) -> AffineForm:
        return self * other.reciprocal()

    def taylor(
        self,
        f: Callable[[FloatArray], FloatArray],
        df: Callable[[FloatArray], FloatArray],
        second: FloatArray | float,
        slack: float,
    ) -> AffineForm:
        """``f`` of the form: ``f(x₀) + f'(x₀)(g·ε) ± (|f'(x₀)| r + second·R²/2)`` for
        ``df = f'`` and ``second ≥ max|f''|`` over ``[x₀ − R, x₀ + R]``, with rounding and
        ``slack`` (the absolute error of the library ``f`` and ``f'``) added."""
        value, slope = f(self.x0), df(self.x0)
        R = self.radius
        spread = _abs_sum(self.g)
        rounding = 2 * EPS * (np.abs(value) + np.abs(slope) * spread) + slack * (1 + spread)
        with np.errstate(invalid="ignore"):
            r = np.abs(slope) * self.r + np.asarray(second) * R * R / 2 + rounding
        r = np.where(np.isnan(r), np.inf, r)
        return AffineForm(value, slope[..., None] * self.g, up(r))


def total(items: Sequence[AffineForm]) -> AffineForm:
    """``Σ`` of forms of one shape."""
    out = items[0]
    for item in items[1:]:
        out = out + item
    return out


def variables(lower: FloatArray, upper: FloatArray, free: Sequence[int]) -> list[AffineForm]:
    """The joints over boxes ``lower, upper (B, n)`` as forms in the noise symbols of
    the joints ``free``: ``q_j = c_j + δ_j ε_j`` with ``[c − δ, c + δ] ⊇ [lower, upper]``."""
    c = (lower + upper) / 2
    delta = np.nextafter(np.maximum(upper - c, c - lower), np.inf)
    out = []
    zero = np.zeros(c.shape[:-1])
    for j in range(lower.shape[-1]):
        g = np.zeros((*c.shape[:-1], len(free)))
        if j in free:
            g[..., list(free).index(j)] = delta[..., j]
        out.append(AffineForm(c[..., j].copy(), g, zero))
    return out


def stack(items: Sequence[AffineForm]) -> AffineForm:
    """Stack forms of one shape ``(...)`` along a new last value axis: ``(..., k)``."""
    return AffineForm(
        np.stack([i.x0 for i in items], axis=-1),
        np.stack([i.g for i in items], axis=-2),
        np.stack([i.r for i in items], axis=-1),
    )


def combine(x: AffineForm, a: FloatArray) -> AffineForm:
    """``Σ_t a_t x_t`` over the last value axis, in one pass (rounding bounded by
    ``t·u`` times the sum of magnitudes)."""
    terms = x * a
    count = a.shape[-1]
    x0 = np.sum(terms.x0, axis=-1)
    g = np.sum(terms.g, axis=-2)
    size = np.sum(np.abs(terms.x0), axis=-1) + np.sum(np.abs(terms.g), axis=(-2, -1))
    return AffineForm(x0, g, up(np.sum(terms.r, axis=-1) + count * EPS * size))
