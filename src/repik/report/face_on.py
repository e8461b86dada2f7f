"""The view that shows a 3-D path as it is: its best-fit plane face-on.

:func:`face_on` takes points ``p (N, d)`` of a path and returns in-plane axes
``U (2, d)`` (orthonormal rows) with their labels; a figure draws ``p Uᵀ``. For
``d = 2`` the axes are the task's own two. For ``d = 3`` the plane is the least-squares
plane through the points: its normal ``n`` is the right singular vector of the centred
points ``p − p̄`` with the smallest singular value (principal component analysis), taken
with ``n_z ≥ 0`` (seen from above). A plane whose normal is a coordinate axis keeps the
other two coordinates, in order (a horizontal circle in x–y). Otherwise
``u₁ = e_z × n / ‖e_z × n‖`` is the plane's horizontal direction (``e_x`` when ``n`` is
vertical) and ``u₂ = n × u₁`` points up the plane, so that ``u₁ × u₂ = n``: the path is
seen from the side ``n`` points to, and a circle of radius ``ρ`` in any plane is drawn
as a circle of radius ``ρ``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray
from repik.errors import InputError

AXIS_TOL = 1e-9


class PlaneView(NamedTuple):
    """In-plane axes ``U (2, d)``, their labels, and the plane's normal (``None`` in 2-D)."""

    axes: FloatArray
    labels: tuple[str, str]
    normal: FloatArray | None

    def project(self, points: ArrayLike) -> FloatArray:
        """``p Uᵀ``: ``(..., d) → (..., 2)``."""
        return np.asarray(np.asarray(points, dtype=np.float64) @ self.axes.T)


def face_on(points: ArrayLike, names: Sequence[str], unit: str = "m") -> PlaneView:
    """The face-on view (see the module) of ``points (N, d)``, ``d ∈ {2, 3}``, whose
    coordinates are named ``names`` (``d``); labels carry ``unit``."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (2, 3) or len(names) != p.shape[1] or len(p) < 3:
        raise InputError(f"face_on needs (N ≥ 3, 2 or 3) points named once each, got {p.shape}")
    d = p.shape[1]
    if d == 2:
        return PlaneView(np.eye(2), (f"{names[0]} ({unit})", f"{names[1]} ({unit})"), None)
    normal = np.linalg.svd(p - p.mean(axis=0))[2][2]
    normal = -normal if normal[2] < 0 or (normal[2] == 0 and normal.sum() < 0) else normal
    along = np.flatnonzero(np.abs(np.abs(normal) - 1.0) <= AXIS_TOL)
    if along.size:
        keep = [k for k in range(3) if k != along[0]]
        labels = (f"{names[keep[0]]} ({unit})", f"{names[keep[1]]} ({unit})")
        return PlaneView(np.eye(3)[keep], labels, np.eye(3)[along[0]])
    side = np.cross([0.0, 0.0, 1.0], normal)
    u1 = side / np.linalg.norm(side) if np.linalg.norm(side) > AXIS_TOL else np.eye(3)[0]
    u2 = np.cross(normal, u1)
    axes = np.stack([u1, u2])
    labels = (_label("u₁", u1, names, unit), _label("u₂", u2, names, unit))
    return PlaneView(axes, labels, normal)


def _label(symbol: str, direction: FloatArray, names: Sequence[str], unit: str) -> str:
    """``"u₁ = 0.707 x + 0.707 z (m)"``: the axis as a combination of the coordinates."""
    terms = [(c, n) for c, n in zip(direction, names, strict=True) if abs(c) >= 5e-4]
    if len(terms) == 1:
        return f"{'−' if terms[0][0] < 0 else ''}{terms[0][1]} ({unit})"
    parts = [f"{'−' if c < 0 else '+'} {abs(c):.3g} {n}" for c, n in terms]
    text = " ".join(parts).removeprefix("+ ").replace("− ", "−", 1 if terms[0][0] < 0 else 0)
    return f"{symbol} = {text} ({unit})"


def face_on_title(view: PlaneView, names: Sequence[str]) -> str:
    """``" (3-D path face-on: normal n = (0, −0.707, 0.707) in x, y, z)"``; empty in 2-D."""
    if view.normal is None:
        return ""
    axis = ", ".join(f"{c:.3g}".replace("-", "−") for c in view.normal + 0.0)
    return f" (3-D path face-on: normal n = ({axis}) in {', '.join(names[:3])})"
