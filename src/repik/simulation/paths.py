"""Closed end-effector paths in task-position space, parametrised by arclength.

A :class:`Path` is a closed curve ``p(s) ∈ R^d`` with ``‖dp/ds‖ = 1`` for
``s ∈ [0, L]`` and ``p(0) = p(L)`` (the start). It is a chain of smooth *pieces*
between ``breakpoints`` ``0 = b₀ < b₁ < … < b_k = L``: the polygon corners, where a
simulation restarts its integrator because the tangent jumps. Subclasses promise:

1. ``_position`` and ``_tangent`` (the kernel interface below) evaluate piece ``piece``
   by its own smooth formula, also at (and slightly beyond) both of its ends.
2. ``breakpoints`` is strictly increasing from ``0`` to ``length``; ``corner_labels``
   has one label per breakpoint (the last one repeats the first: the path closes).

The public :meth:`Path.position` and :meth:`Path.tangent` accept any ``s`` and read
it modulo ``L`` (a closed path is periodic); without ``piece`` the tangent at a
corner is the outgoing one.

Kernel interface
    - ``_position(piece, s)``: the position ``p(s)`` on piece ``piece``, ``(..., d)``;
    - ``_tangent(piece, s)``: the unit tangent ``dp/ds`` there, ``(..., d)``.

    Both take ``piece: (...)`` integer indices in ``[0, n_pieces)`` and ``s: (...)``
    float64 arclengths of the cycle (finite, not wrapped modulo ``L``), broadcastable
    together and already validated; they return float64 arrays and the same values as
    ``position(s, piece)`` and ``tangent(s, piece)``, the checked methods that wrap
    them. Subclasses implement them; repik's simulators call them directly in their hot
    loops (the right-hand side of the ODE, the stage tangents of the fixed-step grid,
    the desired task values of every sample), which skips revalidating arrays they
    built themselves. They are protected: other code calls the public methods.

    Task trajectory: a path also gives the desired task values and velocities over all
    ``m`` task rows, the commanded trajectory that the simulators consume (wrapped by
    ``task_value`` and ``task_velocity``):

    - ``_task_value(piece, s, hold)``: ``x_d(s)``, ``(..., m)``;
    - ``_task_velocity(piece, s, speed, m)``: ``ẋ_d`` at ``s`` traversed at ``speed``
      (``ds/dt``), ``(..., m)``.

    ``hold: (m − d,)`` is the start's orientation coordinates. The defaults here (circles
    and polygons) move the ``d`` position rows along the path, ``ẋ_d = speed·(p'(s), 0)``,
    and hold the other rows at ``hold``. A path that commands orientation too (an
    :class:`~repik.simulation.expression_path.ExpressionPath`) overrides both and names
    the task rows it was built for in ``task_names`` (``None`` here: any task with
    ``d`` position rows). Same conventions as the kernel interface above.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from repik._validation import FloatArray, as_float_array, as_vector
from repik.errors import PathError, UnknownNameError

IntArray = NDArray[np.intp]
DIRECTIONS = ("ccw", "cw")
# Coincidence tolerance for vertices, relative to the size of the polygon.
REL_TOL = 1e-12


class Path(ABC):
    """A closed arclength-parametrised path; see the module docstring for the contract."""

    breakpoints: FloatArray
    corner_labels: tuple[str, ...]

    @property
    @abstractmethod
    def dim(self) -> int:
        """Dimension ``d`` of the task-position space."""

    @property
    def length(self) -> float:
        """Total arclength ``L`` (m)."""
        return float(self.breakpoints[-1])

    @property
    def n_pieces(self) -> int:
        """Number of smooth pieces (segments between breakpoints)."""
        return len(self.breakpoints) - 1

    @property
    def start(self) -> FloatArray:
        """``p(0) = p(L)``: ``(d,)``."""
        return self._position(np.zeros((), dtype=np.intp), np.zeros(()))

    @property
    def corners(self) -> FloatArray:
        """Positions at the breakpoints, ``(k + 1, d)`` (the last one is the start)."""
        pieces = np.arange(self.n_pieces, dtype=np.intp)
        points = self._position(pieces, self.breakpoints[:-1])
        return np.concatenate([points, points[:1]], axis=0)

    def piece_index(self, s: ArrayLike) -> IntArray:
        """Index of the piece that holds ``s mod L`` (right-continuous): ``(...) → (...)``."""
        wrapped = np.mod(as_float_array(s, "s"), self.length)
        index = np.searchsorted(self.breakpoints, wrapped, side="right") - 1
        return np.asarray(np.clip(index, 0, self.n_pieces - 1), dtype=np.intp)

    def position(self, s: ArrayLike, piece: ArrayLike | None = None) -> FloatArray:
        """``p(s)``: ``(...) → (..., d)``; ``s`` modulo ``L`` unless ``piece`` is given."""
        pieces, s_arr = self._resolve(s, piece)
        return self._position(pieces, s_arr)

    def tangent(self, s: ArrayLike, piece: ArrayLike | None = None) -> FloatArray:
        """Unit tangent ``dp/ds``: ``(...) → (..., d)``; outgoing at corners unless ``piece``."""
        pieces, s_arr = self._resolve(s, piece)
        return self._tangent(pieces, s_arr)

    def _resolve(self, s: ArrayLike, piece: ArrayLike | None) -> tuple[IntArray, FloatArray]:
        s_arr = as_float_array(s, "s")
        if piece is None:
            return self.piece_index(s_arr), np.mod(s_arr, self.length)
        pieces = np.asarray(piece)
        if not np.issubdtype(pieces.dtype, np.integer) or np.any(
            (pieces < 0) | (pieces >= self.n_pieces)
        ):
            raise PathError(f"piece must be integers in [0, {self.n_pieces - 1}], got {piece!r}")
        pieces, s_arr = np.broadcast_arrays(pieces.astype(np.intp), s_arr)
        return pieces, s_arr

    @property
    def task_names(self) -> tuple[str, ...] | None:
        """The task rows the path is built for, or ``None`` for any (module docstring)."""
        return None

    def task_value(
        self, s: ArrayLike, hold: ArrayLike, piece: ArrayLike | None = None
    ) -> FloatArray:
        """``x_d(s)``: ``(...) → (..., m)``, ``hold: (m − d,)`` the held orientation rows."""
        pieces, s_arr = self._resolve(s, piece)
        return self._task_value(pieces, s_arr, as_float_array(hold, "hold").reshape(-1))

    def task_values(
        self, s: ArrayLike, holds: ArrayLike, piece: ArrayLike | None = None
    ) -> FloatArray:
        """:meth:`task_value` for each of ``B`` held orientations ``holds: (B, m − d)``:
        ``(B, ...) + (m,)``, row ``b`` equal to ``task_value(s, holds[b], piece)`` to the
        bit (the position is computed once where the path holds the orientation as it
        is given)."""
        rows = as_float_array(holds, "holds")
        if rows.ndim != 2:
            raise PathError(f"holds must have shape (B, m - d), got {rows.shape}")
        if type(self)._task_value is not Path._task_value:
            return np.stack([self.task_value(s, hold, piece) for hold in rows])
        pieces, s_arr = self._resolve(s, piece)
        position = self._position(pieces, s_arr)
        out = np.empty((len(rows), *position.shape[:-1], position.shape[-1] + rows.shape[1]))
        out[..., : position.shape[-1]] = position
        out[..., position.shape[-1] :] = rows.reshape(len(rows), *(1,) * (position.ndim - 1), -1)
        return out

    def task_velocity(
        self, s: ArrayLike, speed: float, m: int, piece: ArrayLike | None = None
    ) -> FloatArray:
        """``ẋ_d`` at ``s`` traversed at ``speed`` (m/s) in an ``m``-row task: ``(..., m)``."""
        pieces, s_arr = self._resolve(s, piece)
        return self._task_velocity(pieces, s_arr, float(speed), int(m))

    def _task_value(self, piece: IntArray, s: FloatArray, hold: FloatArray) -> FloatArray:
        position = self._position(piece, s)
        held = np.broadcast_to(hold, (*position.shape[:-1], hold.shape[-1]))
        return np.concatenate([position, held], axis=-1)

    def _task_velocity(self, piece: IntArray, s: FloatArray, speed: float, m: int) -> FloatArray:
        tangent = self._tangent(piece, s)
        out = np.zeros((*tangent.shape[:-1], m))
        out[..., : self.dim] = speed * tangent
        return out

    @abstractmethod
    def _position(self, piece: IntArray, s: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _tangent(self, piece: IntArray, s: FloatArray) -> FloatArray: ...


class Polygon(Path):
    """The closed polygon ``P₀ → P₁ → … → P_{k−1} → P₀`` through ``vertices`` ``(k, d)``.

    ``P₀`` is the start; do not repeat it at the end (the polygon closes by itself).
    Every vertex is a breakpoint. ``labels`` name the vertices (default ``A, B, …``).
    """

    def __init__(self, vertices: ArrayLike, labels: Sequence[str] | None = None) -> None:
        V = _check_vertices(vertices)
        self.vertices = V
        closed = np.concatenate([V, V[:1]], axis=0)
        edges = np.diff(closed, axis=0)
        lengths = np.linalg.norm(edges, axis=-1)
        self._directions = edges / lengths[:, None]
        self.breakpoints = np.concatenate([[0.0], np.cumsum(lengths)])
        names = tuple(labels) if labels is not None else _default_labels(len(V))
        if len(names) != len(V):
            raise PathError(f"labels must name the {len(V)} vertices, got {len(names)}")
        self.labels = names
        self.corner_labels = (*names, names[0])

    @classmethod
    def from_vertices(
        cls, start: ArrayLike, vertices: ArrayLike, labels: Sequence[str] | None = None
    ) -> Polygon:
        """The polygon ``start → vertices[0] → … → vertices[-1] → start``.

        ``vertices`` (k, d) exclude ``start`` (d,); ``labels`` name ``start`` and then
        each vertex.
        """
        p0 = as_vector(start, "start")
        V = as_float_array(vertices, "vertices")
        if V.ndim != 2 or V.shape[1] != p0.shape[0]:
            raise PathError(f"vertices must have shape (k, {p0.shape[0]}), got {V.shape}")
        if len(V) and _coincide(V[-1], p0, np.concatenate([V, p0[None]])):
            raise PathError(
                "the last vertex equals the start: list the vertices after the start "
                "without repeating it, the polygon closes back to the start by itself"
            )
        return cls(np.concatenate([p0[None], V], axis=0), labels)

    @property
    def dim(self) -> int:
        return int(self.vertices.shape[1])

    def _position(self, piece: IntArray, s: FloatArray) -> FloatArray:
        local = s - self.breakpoints[piece]
        return np.asarray(self.vertices[piece] + local[..., None] * self._directions[piece])

    def _tangent(self, piece: IntArray, s: FloatArray) -> FloatArray:
        return np.asarray(self._directions[piece] + np.zeros_like(s)[..., None])

    def __repr__(self) -> str:
        points = ", ".join(
            f"{label}{tuple(round(float(c), 6) for c in v)}"
            for label, v in zip(self.labels, self.vertices, strict=True)
        )
        return f"Polygon({points})"


class Circle(Path):
    """The circle about ``center`` through ``start``, one smooth piece of length ``2πR``.

    ``p(s) = c + R(cos(s/R) u + sin(s/R) v)`` with ``u = (start − c)/R`` and ``v`` the
    unit vector ``u`` turned by +90° (``"ccw"``) or −90° (``"cw"``) in the plane. In
    3-D the plane is given by its ``normal`` (⊥ ``u``); ``"ccw"`` is right-handed about it.
    The attributes ``center``, ``radius``, ``direction`` and the orthonormal in-plane
    basis ``u``, ``v`` (each ``(d,)``) describe it; treat them as read-only.
    """

    def __init__(
        self,
        center: ArrayLike,
        start: ArrayLike,
        direction: str = "ccw",
        *,
        normal: ArrayLike | None = None,
        label: str = "A",
    ) -> None:
        c = as_vector(center, "center")
        p0 = as_vector(start, "start", c.shape[0])
        if direction not in DIRECTIONS:
            raise UnknownNameError("direction", direction, DIRECTIONS)
        radius = float(np.linalg.norm(p0 - c))
        if radius <= REL_TOL * max(1.0, float(np.abs(c).max())):
            raise PathError(f"circle: start {p0.tolist()} is the center; the radius is zero")
        self.center, self.radius, self.direction = c, radius, direction
        self.u = (p0 - c) / radius
        self.v = _in_plane_normal(self.u, normal) * (1.0 if direction == "ccw" else -1.0)
        self.breakpoints = np.array([0.0, 2.0 * np.pi * radius])
        self.corner_labels = (label, label)

    @property
    def dim(self) -> int:
        return int(self.center.shape[0])

    def _position(self, piece: IntArray, s: FloatArray) -> FloatArray:
        angle = (s / self.radius)[..., None]
        offset = np.cos(angle) * self.u + np.sin(angle) * self.v
        return np.asarray(self.center + self.radius * offset)

    def _tangent(self, piece: IntArray, s: FloatArray) -> FloatArray:
        angle = (s / self.radius)[..., None]
        return np.asarray(-np.sin(angle) * self.u + np.cos(angle) * self.v)

    def __repr__(self) -> str:
        return (
            f"Circle(center={self.center.tolist()}, radius={self.radius:.6g}, "
            f"direction={self.direction!r})"
        )


def paper_square(orientation: str = "ccw") -> Polygon:
    """The paper's 3 m square (Section IV) from ``A(1, 0)``.

    ``"ccw"``: ``A(1,0) → B(4,0) → C(4,3) → D(1,3) → A``; ``"cw"``: ``A → D → C → B → A``.
    The labels stay with their points.
    """
    if orientation not in DIRECTIONS:
        raise UnknownNameError("orientation", orientation, DIRECTIONS)
    corners = {"A": (1.0, 0.0), "B": (4.0, 0.0), "C": (4.0, 3.0), "D": (1.0, 3.0)}
    order = "ABCD" if orientation == "ccw" else "ADCB"
    return Polygon([corners[label] for label in order], labels=tuple(order))


def _check_vertices(vertices: ArrayLike) -> FloatArray:
    V = as_float_array(vertices, "vertices")
    if V.ndim != 2 or V.shape[1] < 2:
        raise PathError(f"vertices must have shape (k, d) with d ≥ 2, got {V.shape}")
    distinct = [v for i, v in enumerate(V) if not any(_coincide(v, w, V) for w in V[:i])]
    if len(distinct) < 3:
        raise PathError(f"a polygon needs at least 3 distinct vertices, got {len(distinct)}")
    k = len(V)
    for i in range(k):
        if _coincide(V[i], V[(i + 1) % k], V):
            hint = " (do not repeat the first vertex at the end)" if i == k - 1 else ""
            raise PathError(
                f"edge {i} → {(i + 1) % k} has zero length: vertices {i} and {(i + 1) % k} "
                f"coincide at {V[i].tolist()}{hint}"
            )
    return V


def _coincide(a: FloatArray, b: FloatArray, points: FloatArray) -> bool:
    scale = max(1.0, float(np.ptp(points, axis=0).max()))
    return bool(np.linalg.norm(a - b) <= REL_TOL * scale)


def _in_plane_normal(u: FloatArray, normal: ArrayLike | None) -> FloatArray:
    """``u`` turned by +90° in the plane of the circle: ``(d,)``."""
    if u.shape[0] == 2:
        if normal is not None:
            raise PathError("normal is only for circles in 3-D; a 2-D circle lies in its plane")
        return np.array([-u[1], u[0]])
    if u.shape[0] != 3 or normal is None:
        raise PathError(f"a circle in {u.shape[0]}-D needs d = 2, or d = 3 with a normal")
    nrm = as_vector(normal, "normal", 3)
    size = float(np.linalg.norm(nrm))
    if size == 0.0 or abs(float(nrm @ u)) > 1e-9 * size:
        raise PathError(f"normal {nrm.tolist()} must be nonzero and ⊥ start − center")
    return np.cross(nrm / size, u)


def _default_labels(k: int) -> tuple[str, ...]:
    if k <= 26:
        return tuple(chr(ord("A") + i) for i in range(k))
    return tuple(f"P{i}" for i in range(k))
