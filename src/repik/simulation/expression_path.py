"""Closed task trajectories written as expressions of a cycle parameter: :class:`ExpressionPath`.

The cycle runs ``τ ∈ [0, 1]`` (``τ = time/period`` at the path's own ``speed``). The
tip position is ``p(τ) = p₀ + o(τ)`` with the ``offset`` expressions ``o`` (one per
position row of the task, m). With ``rotation`` the orientation turns too:

- spatial tasks: ``R(τ) = exp([r(τ)]×) R₀``, ``r`` a world-frame rotation vector (three
  expressions, rad); the task's angular rows command the world-frame angular velocity
  ``ω = J_l(r) r'(τ) τ̇`` with ``J_l`` the left Jacobian of SO(3)
  (:func:`repik.manipulators.tasks.left_jacobian`);
- planar pose tasks: the heading ``φ(τ) = φ₀ + θ(τ)`` (one expression, rad).

Without ``rotation`` the orientation rows are held. Derivatives are SymPy's, exact.

Parametrisation. Like every :class:`~repik.simulation.paths.Path` the cycle is
parametrised by ``s ∈ [0, L]`` and traversed at ``ds/dt = speed``; here ``s = L τ``,
the arclength the tip would cover at its mean speed, with ``L`` the arclength of
``p`` over the cycle (Gauss–Legendre quadrature; ``L = period · 1 m/s`` for a path
whose position stands still). The path's ``speed = L/period`` traverses it in
``period``; ``ẋ_d = (v, ω) = (o'(τ), J_l r'(τ)) · speed/L`` (``τ̇ = speed/L``).

Refused with a :class:`~repik.errors.PathError` naming the expression (``offset[2]``,
``rotation[1]``): a name other than ``t``, an offset or rotation that is not zero at
``t = 0`` and ``t = 1`` to :data:`CLOSE_TOL` (the path must start at the start pose
and close), and one that is not differentiable (SymPy's derivative holds ``sign``,
``Heaviside``, ``Piecewise`` or an unevaluated derivative) or not finite with its
derivative on :data:`CHECK_POINTS` points of ``[0, 1]``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_vector, positive
from repik.errors import InputError, PathError
from repik.expressions import parse_expression
from repik.manipulators.base import Manipulator
from repik.manipulators.spatial import SerialChain
from repik.manipulators.tasks import COMPONENTS, left_jacobian, rotation_matrix, rotation_vector
from repik.simulation.paths import IntArray, Path

__all__ = ["CLOSE_TOL", "ExpressionPath", "cycle_expressions"]

CLOSE_TOL = 1e-12  # |o(0)|, |o(1)|, |r(0)|, |r(1)|: the path starts at the start pose and closes
CHECK_POINTS = 1025  # points of [0, 1] where values and derivatives must be finite
QUADRATURE_POINTS = 256  # Gauss–Legendre nodes for the cycle's arclength
STILL = 1e-9  # m: a cycle shorter than this has no position motion
T = sp.Symbol("t", real=True)
NOT_SMOOTH = (sp.sign, sp.Heaviside, sp.DiracDelta, sp.Piecewise, sp.Derivative, sp.Subs)
Compiled = Callable[[FloatArray], FloatArray]


def cycle_expressions(texts: Sequence[str], size: int, what: str) -> tuple[sp.Expr, ...]:
    """The ``size`` expressions of ``t`` in ``texts``, checked as the module says.

    ``what`` names them in messages (``"offset"``); a bad one is named by its index.
    """
    if isinstance(texts, str) or not isinstance(texts, Sequence) or len(texts) != size:
        got = f"{len(texts)}" if isinstance(texts, Sequence) else type(texts).__name__
        raise PathError(f"{what}: needs {size} expressions of t, got {got}")
    exprs = []
    for index, text in enumerate(texts, 1):
        label = f"{what}[{index}] = {text!r}" if isinstance(text, str) else f"{what}[{index}]"
        try:
            expr = parse_expression(text, 0, variables={"t": T})
        except InputError as exc:
            raise PathError(f"{label}: {exc}") from None
        exprs.append(_checked(expr, label))
    return tuple(exprs)


def _checked(expr: sp.Expr, label: str) -> sp.Expr:
    """``expr`` once it closes at zero and is differentiable and finite on ``[0, 1]``."""
    derivative = sp.diff(expr, T)
    if derivative.has(*NOT_SMOOTH):
        raise PathError(f"{label}: is not differentiable in t (its derivative is {derivative})")
    grid = np.linspace(0.0, 1.0, CHECK_POINTS)
    with np.errstate(all="ignore"):
        values = _compile((expr, derivative))(grid)
    if not np.all(np.isfinite(values)):
        bad = grid[np.flatnonzero(~np.all(np.isfinite(values), axis=-1))[0]]
        raise PathError(f"{label}: it or its derivative is not finite at t = {bad:.6g}")
    for t in (0.0, 1.0):
        value = float(values[0 if t == 0.0 else -1, 0])
        if abs(value) > CLOSE_TOL:
            reason = "start at the start pose" if t == 0.0 else "close"
            raise PathError(
                f"{label}: is {value:.3g} at t = {t:g}, not 0 to {CLOSE_TOL:g}: the path must "
                f"{reason}"
            )
    return expr


def _compile(exprs: Sequence[sp.Expr]) -> Compiled:
    """``τ: (...) → (..., len(exprs))`` for expressions of ``t``."""
    function = sp.lambdify(T, list(exprs), modules="numpy")

    def evaluate(tau: FloatArray) -> FloatArray:
        tau = np.asarray(tau, dtype=np.float64)
        out = np.empty((*tau.shape, len(exprs)))
        for index, value in enumerate(function(tau)):
            out[..., index] = np.broadcast_to(np.asarray(value, dtype=np.float64), tau.shape)
        return out

    return evaluate


class ExpressionPath(Path):
    """A closed task trajectory of expressions in ``t``; see the module docstring.

    ``start``: ``p₀`` (d,); ``task_names``: the rows of the task it commands, positions
    first (``("x", "y")``, ``("x", "y", "phi")`` or a spatial selection of
    :data:`~repik.manipulators.tasks.COMPONENTS`); ``orientation``: the start's
    orientation, ``R₀ (3, 3)`` for spatial tasks with angular rows, ``φ₀`` for a planar
    pose. :meth:`for_arm` reads all three from an arm at ``q0``.
    """

    def __init__(
        self,
        offset: Sequence[str],
        *,
        period: float,
        start: ArrayLike,
        task_names: Sequence[str],
        rotation: Sequence[str] | None = None,
        orientation: ArrayLike | None = None,
    ) -> None:
        names = tuple(task_names)
        p0 = as_vector(start, "start")
        d = p0.shape[0]
        self.period = positive(period, "period")
        self._names, self.p0 = names, p0
        self.planar = "phi" in names
        angular = names[d:]
        if not self.planar and any(n not in COMPONENTS[3:] for n in angular):
            raise PathError(f"task rows {list(names)} do not begin with {d} position rows")
        self.angular_rows = tuple(COMPONENTS[3:].index(n) for n in angular if n != "phi")
        self.offset = cycle_expressions(offset, d, "offset")
        if rotation is not None and not angular:
            raise PathError("rotation: the task has no orientation rows to turn")
        size = 1 if self.planar else 3
        self.rotation = None if rotation is None else cycle_expressions(rotation, size, "rotation")
        self.R0, self.phi0 = self._orientation(orientation, bool(angular))
        self._p = _compile(self.offset)
        self._dp = _compile([sp.diff(e, T) for e in self.offset])
        rot = self.rotation or tuple(sp.Integer(0) for _ in range(size))
        self._r = _compile(rot)
        self._dr = _compile([sp.diff(e, T) for e in rot])
        self._arclength = self._cycle_arclength()
        length = self._arclength if self._arclength > STILL else self.period
        self.breakpoints = np.array([0.0, length])
        self.corner_labels = ("A", "A")

    @classmethod
    def for_arm(
        cls,
        arm: Manipulator,
        q0: ArrayLike,
        offset: Sequence[str],
        *,
        period: float,
        rotation: Sequence[str] | None = None,
    ) -> ExpressionPath:
        """The path of ``arm`` from ``q0: (n,)``: ``p₀``, the task rows and the start's
        orientation read from ``f(q0)`` (and the tip pose of a spatial chain)."""
        if not isinstance(arm, Manipulator):
            raise InputError(f"arm must be a Manipulator, got {type(arm).__name__}")
        q = arm.check_q(q0, "q0")
        x0 = arm.fk(q)
        d, names = arm.position_dim, arm.task_names
        orientation: FloatArray | float | None = None
        if "phi" in names:
            orientation = float(x0[d])
        elif len(names) > d:
            if not isinstance(arm, SerialChain):
                raise InputError(f"{arm.name}: no tip pose to turn")
            orientation = arm.pose(q)[:3, :3]
        return cls(
            offset,
            period=period,
            start=x0[:d],
            task_names=names,
            rotation=rotation,
            orientation=orientation,
        )

    def _orientation(
        self, orientation: ArrayLike | None, has_rows: bool
    ) -> tuple[FloatArray, float]:
        if not has_rows:
            return np.eye(3), 0.0
        if orientation is None:
            raise PathError("orientation: a task with orientation rows needs the start's")
        if self.planar:
            return np.eye(3), float(np.asarray(orientation, dtype=np.float64))
        R0 = np.asarray(orientation, dtype=np.float64)
        if R0.shape != (3, 3) or not np.allclose(R0 @ R0.T, np.eye(3), atol=1e-9):
            raise PathError("orientation: R₀ must be a 3×3 rotation matrix")
        return R0, 0.0

    def _cycle_arclength(self) -> float:
        nodes, weights = np.polynomial.legendre.leggauss(QUADRATURE_POINTS)
        speed = np.linalg.norm(self._dp(0.5 * (nodes + 1.0)), axis=-1)
        return float(0.5 * weights @ speed)

    @property
    def dim(self) -> int:
        return int(self.p0.shape[0])

    @property
    def task_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def speed(self) -> float:
        """``L/period`` (m/s): the speed that traverses the cycle in ``period``."""
        return self.length / self.period

    def tau(self, s: ArrayLike) -> FloatArray:
        """The cycle parameter ``τ = s/L`` of arclength parameters ``s``: ``(...)``."""
        return np.asarray(np.asarray(s, dtype=np.float64) / self.length)

    def rotation_vector(self, s: ArrayLike) -> FloatArray:
        """``r(τ)`` at ``s`` (spatial; the heading offset ``θ`` for planar): ``(..., 3 | 1)``."""
        return self._r(self.tau(s))

    def _position(self, piece: IntArray, s: FloatArray) -> FloatArray:
        return np.asarray(self.p0 + self._p(self.tau(s)))

    def _tangent(self, piece: IntArray, s: FloatArray) -> FloatArray:
        """``dp/ds = o'(τ)/L`` (not a unit vector: ``s`` is not the true arclength)."""
        return np.asarray(self._dp(self.tau(s)) / self.length)

    def _task_value(self, piece: IntArray, s: FloatArray, hold: FloatArray) -> FloatArray:
        tau = np.broadcast_to(self.tau(s), np.broadcast_shapes(np.shape(piece), np.shape(s)))
        parts = [self.p0 + self._p(tau)]
        if self.planar:
            parts.append(self.phi0 + self._r(tau))
        elif self.angular_rows:
            R = rotation_matrix(self._r(tau)) @ self.R0
            parts.append(rotation_vector(R)[..., list(self.angular_rows)])
        return np.concatenate(parts, axis=-1)

    def _task_velocity(self, piece: IntArray, s: FloatArray, speed: float, m: int) -> FloatArray:
        tau = np.broadcast_to(self.tau(s), np.broadcast_shapes(np.shape(piece), np.shape(s)))
        rate = speed / self.length  # τ̇
        parts = [self._dp(tau) * rate]
        if self.planar:
            parts.append(self._dr(tau) * rate)
        elif self.angular_rows:
            omega = np.einsum("...ij,...j->...i", left_jacobian(self._r(tau)), self._dr(tau))
            parts.append(omega[..., list(self.angular_rows)] * rate)
        out = np.concatenate(parts, axis=-1)
        if out.shape[-1] != m:
            raise PathError(f"the path commands {out.shape[-1]} task rows, the task has {m}")
        return out

    def __repr__(self) -> str:
        turns = "" if self.rotation is None else f", rotation={[str(e) for e in self.rotation]}"
        return (
            f"ExpressionPath(offset={[str(e) for e in self.offset]}{turns}, "
            f"period={self.period:g})"
        )
