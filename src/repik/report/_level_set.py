"""Level sets ``h(q) = h(q₀)`` of a scalar function on a 3-D joint box, as a graph.

The stable surfaces of a repeatable inverse are level sets of its functions ``h``
(eq. (12)). To draw one, solve for the coordinate ``q_i`` with the largest
``|∂h/∂q_i(q₀)|`` (locally the surface is a graph over the other two, by the implicit
function theorem) on a ``grid × grid`` mesh of the other two over the box:

1. sample ``h − h(q₀)`` at ``samples`` values of ``q_i`` across the box and take, per
   mesh point, the sign change nearest ``q₀[i]`` between two finite samples;
2. bisect that bracket to round-off (``BISECTIONS`` halvings, vectorised);
3. keep the root only where ``|h − h(q₀)|`` is below ``tol``: this rejects brackets
   that straddle a pole rather than a root (method 1's ``h`` has
   ``log(sec θ₃ + tan θ₃)``, infinite where ``cos θ₃ = 0`` and NaN beyond);
4. keep only the connected piece of the mesh through the point nearest ``q₀``: other
   leaves of the foliation can share the value of ``h`` (method 1's leaves repeat
   every ``2π`` in ``θ₃``, walled off by the vertical leaves ``cos θ₃ = 0``), but only
   the leaf through ``q₀`` is its stable surface.

Mesh points without an accepted root are NaN. Everything stays finite elsewhere:
non-finite samples of ``h`` are never used as bracket ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from repik._validation import FloatArray, as_vector
from repik.errors import InputError
from repik.scalar import ScalarFunction

BISECTIONS = 64


@dataclass(frozen=True)
class LevelSet:
    """The surface ``h(q) = level`` as ``points: (grid, grid, 3)`` (NaN where absent)."""

    points: FloatArray
    axis: int  # the coordinate solved for
    level: float

    @property
    def valid(self) -> np.ndarray:
        """Mask of the mesh points on the surface: ``(grid, grid)``."""
        return np.asarray(np.all(np.isfinite(self.points), axis=-1))


def level_set(
    h: ScalarFunction,
    q0: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    grid: int = 40,
    samples: int = 64,
    tol: float = 1e-9,
) -> LevelSet:
    """The level set of ``h`` through ``q0: (3,)`` in the box ``[lower, upper]``; see module."""
    q0 = as_vector(q0, "q0", 3)
    lo, hi = as_vector(lower, "lower", 3), as_vector(upper, "upper", 3)
    if h.n != 3 or not np.all(lo < hi):
        raise InputError("level_set needs h of 3 joints and a box with lower < upper")
    level = float(h.value(q0))
    axis = int(np.argmax(np.abs(h.gradient(q0))))
    if not np.isfinite(level) or not np.any(h.gradient(q0)):
        raise InputError(f"h has no regular level set through q0 = {q0.tolist()}")
    mesh = _mesh(lo, hi, axis, grid)  # (grid, grid, 3), q[axis] to be solved
    t = np.linspace(lo[axis], hi[axis], samples)
    bracket = _bracket(h, mesh, axis, t, level, q0[axis])
    root = _bisect(h, mesh, axis, *bracket, level)
    points = mesh.copy()
    points[..., axis] = root
    residual = np.abs(_values(h, points) - level)
    with np.errstate(invalid="ignore"):
        on_surface = np.isfinite(root) & (residual <= tol * max(1.0, abs(level)))
    points[~_piece_through(points, on_surface, q0)] = np.nan
    return LevelSet(points, axis, level)


def _piece_through(points: FloatArray, valid: np.ndarray, q0: FloatArray) -> np.ndarray:
    """The connected part of ``valid: (grid, grid)`` holding the valid point nearest ``q0``."""
    if not np.any(valid):
        return valid
    pieces, _ = ndimage.label(valid)
    distance = np.where(valid, np.linalg.norm(np.nan_to_num(points) - q0, axis=-1), np.inf)
    nearest = np.unravel_index(int(np.argmin(distance)), valid.shape)
    return np.asarray(pieces == pieces[nearest])


def _mesh(lo: FloatArray, hi: FloatArray, axis: int, grid: int) -> FloatArray:
    a, b = (j for j in range(3) if j != axis)
    u, v = np.meshgrid(np.linspace(lo[a], hi[a], grid), np.linspace(lo[b], hi[b], grid))
    mesh = np.zeros((grid, grid, 3))
    mesh[..., a], mesh[..., b] = u, v
    return mesh


def _values(h: ScalarFunction, q: FloatArray) -> FloatArray:
    """``h(q)`` with NaN (not warnings) outside its real domain."""
    with np.errstate(all="ignore"):
        return np.asarray(h.value(np.nan_to_num(q)), dtype=np.float64)


def _bracket(
    h: ScalarFunction, mesh: FloatArray, axis: int, t: FloatArray, level: float, near: float
) -> tuple[FloatArray, FloatArray]:
    """Per mesh point, the sign-change interval of ``h − level`` nearest ``near`` (NaN if none)."""
    q = np.repeat(mesh[..., None, :], len(t), axis=-2)
    q[..., axis] = t
    f = _values(h, q) - level
    with np.errstate(invalid="ignore"):
        change = (
            np.isfinite(f[..., :-1]) & np.isfinite(f[..., 1:]) & (f[..., :-1] * f[..., 1:] <= 0)
        )
    distance = np.where(change, np.abs(0.5 * (t[:-1] + t[1:]) - near), np.inf)
    k = np.argmin(distance, axis=-1)
    found = np.isfinite(np.take_along_axis(distance, k[..., None], axis=-1)[..., 0])
    return np.where(found, t[k], np.nan), np.where(found, t[k + 1], np.nan)


def _bisect(
    h: ScalarFunction,
    mesh: FloatArray,
    axis: int,
    lo: FloatArray,
    hi: FloatArray,
    level: float,
) -> FloatArray:
    """Bisect ``h − level`` on ``[lo, hi]`` per mesh point (a sign change at both ends)."""
    q = mesh.copy()

    def f(x: FloatArray) -> FloatArray:
        q[..., axis] = x
        return _values(h, q) - level

    f_lo = f(lo)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        left = np.sign(f_mid) == np.sign(f_lo)  # the root is in [mid, hi]
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
        f_lo = np.where(left, f_mid, f_lo)
    return np.asarray(0.5 * (lo + hi))
