"""A tube in joint space around closed joint paths: the region a task-aware design certifies.

The tube of radius ``ρ (n,)`` (rad, or m for prismatic joints) around centre lines
``c_k (K_k, n)`` (each a closed polyline through its samples) is the set of ``q`` with
``min_k min_{s} max_j |q_j − c_k(s)_j| / ρ_j ≤ 1``: a box of half-widths ``ρ`` swept
along each line. :meth:`Tube.distance` is that scaled ∞-norm distance, exact for the
polylines; "leaving the tube" is a distance above 1.

A proof over a box covers every configuration in it, so :meth:`Tube.cover` returns
boxes whose union contains the tube: consecutive stretches of a line, each boxed with
its bounding box widened by ``ρ``. :meth:`Tube.meets` tells the boxes of a proof's
search that may hold a point of the tube from those certainly outside it, which need
no proof: on a segment ``c(s) = a + s d``, ``s ∈ [0, 1]``, the scaled distance to a box,
``g(s) = max_j dist(c_j(s), [l_j, u_j])/ρ_j``, is convex with Lipschitz constant
``L = max_j |d_j|/ρ_j``, so ``K`` midpoints ``s_k = (k + ½)/K`` give
``min g ≥ min_k g(s_k) − L/(2K)`` (``K`` per segment, so that ``L/(2K) ≤ MEET_SLACK``);
a box is outside when that bound exceeds 1, plus a rounding slack, for every segment.

:meth:`Tube.quadrature` integrates over the tube by its parametrisation ``q = c(s) + u``,
``s`` uniform in the arclength of the lines and ``u`` uniform in the box ``[−ρ, ρ]``: the
mean ``(1/L) ∫₀ᴸ (1/|□|) ∫_□ f(c(s) + u) du ds``, so its weights sum to 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from repik._validation import FloatArray, as_float_array, count
from repik.errors import InputError
from repik.limits import MAX_POINTS
from repik.region import Box, Quadrature

COVER_WIDTH = 2.0  # a cover box's stretch of centre line spans at most this many ρ per joint
MEET_SLACK = 0.05  # Tube.meets: the midpoint rule's L/(2K) stays below this (tube units)
MEET_BLOCK = 1 << 22  # Tube.meets: values of one (boxes × midpoints × joints) block
EPS = float(np.finfo(np.float64).eps)


@dataclass(frozen=True, eq=False)
class Tube:
    """The tube of :attr:`radius` ``(n,)`` around :attr:`lines`, closed polylines ``(K, n)``."""

    lines: tuple[FloatArray, ...]
    radius: FloatArray

    @classmethod
    def around(cls, lines: Sequence[ArrayLike], radius: float | ArrayLike) -> Tube:
        """Validate: at least one line of ≥ 2 finite samples of one ``n``; ``radius`` one
        positive number or one per joint."""
        checked = tuple(as_float_array(line, "tube line") for line in lines)
        if not checked or any(c.ndim != 2 or c.shape[0] < 2 for c in checked):
            raise InputError("tube: give at least one centre line of shape (K ≥ 2, n)")
        n = checked[0].shape[1]
        if any(c.shape[1] != n or not np.all(np.isfinite(c)) for c in checked):
            raise InputError(f"tube: every centre line must be finite with {n} joints")
        return cls(checked, tube_radius(radius, n))

    @property
    def n(self) -> int:
        return int(self.radius.shape[0])

    def bounding_box(self) -> Box:
        """The smallest box holding the tube."""
        points = np.concatenate(self.lines)
        return Box(points.min(axis=0) - self.radius, points.max(axis=0) + self.radius)

    def distance(self, q: ArrayLike) -> FloatArray:
        """``min_s max_j |q_j − c(s)_j|/ρ_j`` over every segment of every line:
        ``(..., n) → (...)``."""
        q = np.asarray(q, dtype=np.float64)
        flat = q.reshape(-1, self.n) / self.radius
        best = np.full(flat.shape[0], np.inf)
        for line in self.lines:
            a = line / self.radius
            b = np.roll(a, -1, axis=0)  # closed: the last sample joins the first
            for start, end in zip(a, b, strict=True):
                best = np.minimum(best, _segment_distance(flat, start, end))
        return best.reshape(q.shape[:-1])

    def first_exit(self, q: ArrayLike, rtol: float = 1e-9) -> tuple[int, int] | None:
        """The first row of ``q: (k, n)`` outside the tube (distance above ``1 + rtol``) and
        the joint farthest out there (from the nearest sample), or ``None``."""
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        outside = np.flatnonzero(self.distance(q) > 1 + rtol)
        if outside.size == 0:
            return None
        row = int(outside[0])
        samples = np.concatenate(self.lines)
        nearest = samples[np.argmin(np.max(np.abs(samples - q[row]) / self.radius, axis=1))]
        return row, int(np.argmax(np.abs(q[row] - nearest) / self.radius))

    def sample(self, size: int, seed: int = 0) -> FloatArray:
        """``size`` points of the tube: a uniform point of a random segment, plus a uniform
        offset in the box of half-widths ``ρ``: ``(size, n)``."""
        rng = np.random.default_rng(seed)
        starts = np.concatenate(self.lines)
        ends = np.concatenate([np.roll(line, -1, axis=0) for line in self.lines])
        k = rng.integers(0, starts.shape[0], size)
        s = rng.uniform(0.0, 1.0, (size, 1))
        centre = starts[k] + s * (ends[k] - starts[k])
        return np.asarray(centre + self.radius * rng.uniform(-1.0, 1.0, (size, self.n)))

    def quadrature(self, along: int = 64, points: int = 16, seed: int = 0) -> Quadrature:
        """Nodes ``(along·P, n)`` and equal weights ``1/(along·P)`` of the tube's mean
        (module docstring): the centre points ``c(s_i)`` at the midpoints
        ``s_i = (i + ½) L/along`` of ``along`` equal pieces of the lines' total arclength
        ``L`` (measured in tube units, ``‖Δc/ρ‖₂``; each line closed by its last segment),
        each plus the same ``P`` offsets ``u_k``: ``points`` scrambled Sobol points of the
        box ``[−ρ, ρ]`` (rounded up to a power of two, scrambled with ``seed``). Every
        node lies in the tube; a centre line's stretch gets nodes in proportion to its
        length. ``rule`` is ``"tube"``, ``points`` ``P``."""
        along = count(along, "along", maximum=MAX_POINTS)
        offsets, _ = Box(-self.radius, self.radius).sobol(points, seed)
        if along * offsets.shape[0] > MAX_POINTS:
            raise InputError(
                f"tube quadrature: {along} × {offsets.shape[0]} nodes exceed {MAX_POINTS}"
            )
        starts = np.concatenate(self.lines)
        ends = np.concatenate([np.roll(line, -1, axis=0) for line in self.lines])
        lengths = np.linalg.norm((ends - starts) / self.radius, axis=1)
        edges = np.concatenate([[0.0], np.cumsum(lengths)])
        total = float(edges[-1])
        if total == 0.0:  # every line a single point
            centres = np.repeat(starts[:1], along, axis=0)
        else:
            s = (np.arange(along) + 0.5) * total / along
            k = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, lengths.size - 1)
            t = np.clip((s - edges[k]) / np.where(lengths[k] > 0, lengths[k], 1.0), 0.0, 1.0)
            centres = starts[k] + t[:, None] * (ends[k] - starts[k])
        nodes = (centres[:, None, :] + offsets[None, :, :]).reshape(-1, self.n)
        size = nodes.shape[0]
        return Quadrature(nodes, np.full(size, 1.0 / size), "tube", int(offsets.shape[0]), seed)

    def meets(self, lower: FloatArray, upper: FloatArray) -> NDArray[np.bool_]:
        """For boxes ``lower, upper (B, n)``: ``False`` where the box certainly holds no
        point of the tube (module docstring), ``True`` where it may: ``(B,)``."""
        lo, hi = lower / self.radius, upper / self.radius
        a = np.concatenate(self.lines) / self.radius
        b = np.concatenate([np.roll(line, -1, axis=0) for line in self.lines]) / self.radius
        near = np.all(
            (np.minimum(a, b) <= hi.max(axis=0) + 1) & (np.maximum(a, b) >= lo.min(axis=0) - 1),
            axis=1,
        )
        a, d = a[near], (b - a)[near]
        meets = np.zeros(lo.shape[0], dtype=bool)
        if a.shape[0] == 0:
            return meets
        # each segment in K_s pieces of Lipschitz constant ≤ 2·MEET_SLACK, one midpoint each
        lipschitz = np.max(np.abs(d), axis=1)  # (S,)
        pieces = np.maximum(1, np.ceil(lipschitz / (2 * MEET_SLACK))).astype(np.int64)
        segment = np.repeat(np.arange(a.shape[0]), pieces)
        k = np.arange(segment.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)
        s_mid = (k + 0.5) / pieces[segment]
        mid = a[segment] + s_mid[:, None] * d[segment]  # (P, n)
        half = lipschitz[segment] / (2 * pieces[segment])  # (P,)
        scale = max(float(np.max(np.abs(lo))), float(np.max(np.abs(hi))), 1.0)
        slack = 1e-9 + 64 * EPS * scale  # rounding of the scaled coordinates
        step = max(1, MEET_BLOCK // max(1, lo.shape[0] * lo.shape[1]))
        for first in range(0, mid.shape[0], step):
            c = mid[first : first + step]
            gap = np.maximum(lo[:, None, :] - c, c - hi[:, None, :])  # (B, p, n)
            g = np.max(np.maximum(gap, 0.0), axis=-1) - half[first : first + step]
            meets |= np.any(g <= 1 + slack, axis=1)
        return meets

    def cover(self) -> tuple[Box, ...]:
        """Boxes whose union contains the tube (module docstring)."""
        boxes = []
        for line in self.lines:
            closed = np.concatenate([line, line[:1]])
            first = 0
            while first < closed.shape[0] - 1:
                last = first + 1
                while last + 1 < closed.shape[0]:
                    span = np.ptp(closed[first : last + 2], axis=0) / self.radius
                    if np.max(span) > COVER_WIDTH:
                        break
                    last += 1
                stretch = closed[first : last + 1]
                boxes.append(
                    Box(stretch.min(axis=0) - self.radius, stretch.max(axis=0) + self.radius)
                )
                first = last
        return tuple(boxes)


def tube_radius(radius: float | ArrayLike, n: int) -> FloatArray:
    """``radius`` as ``(n,)``: one positive finite number for every joint, or ``n`` of them."""
    rho = as_float_array(radius, "radius")
    if rho.shape not in ((), (1,), (n,)):
        raise InputError(f"tube radius: give one number or {n}, got shape {rho.shape}")
    rho = np.broadcast_to(rho, (n,)).copy()
    if not (np.all(np.isfinite(rho)) and np.all(rho > 0)):
        raise InputError(f"tube radius must be positive and finite, got {radius!r}")
    return rho


def _segment_distance(q: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """``min_{s ∈ [0, 1]} ‖q − (a + s(b − a))‖_∞`` for points ``q (P, n)``: ``(P,)``.

    ``g(s) = max_j |q_j − a_j − s d_j|`` is convex and piecewise linear in ``s``; its
    minimum is at an end or where two of the lines ``±(q_j − a_j − s d_j)`` cross, so
    the candidates are ``s = 0, 1`` and every crossing ``s = (e_i ± e_j)/(d_i ± d_j)``.
    """
    d = b - a
    e = q - a  # (P, n)
    with np.errstate(all="ignore"):
        plus = (e[:, :, None] + e[:, None, :]) / (d[:, None] + d[None, :])
        minus = (e[:, :, None] - e[:, None, :]) / (d[:, None] - d[None, :])
    candidates = np.concatenate(
        [
            np.zeros((q.shape[0], 1)),
            np.ones((q.shape[0], 1)),
            plus.reshape(q.shape[0], -1),
            minus.reshape(q.shape[0], -1),
        ],
        axis=1,
    )
    candidates = np.clip(np.nan_to_num(candidates, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)
    values = np.max(np.abs(e[:, None, :] - candidates[:, :, None] * d), axis=-1)
    return np.asarray(values.min(axis=1))
