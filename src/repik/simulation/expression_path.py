"""Closed task trajectories written as expressions of a cycle parameter: :class:`ExpressionPath`.

The cycle runs ``τ ∈ [0, 1]`` (``τ = time/period`` at the path's own ``speed``); the
pose and twist follow :mod:`repik.simulation.cycle_path` with the ``offset``
expressions ``o(t)`` (one per position row of the task, m) and, with ``rotation``, the
rotation vector ``r(t)`` (three expressions, rad: ``R(t) = exp([r(t)]×) R₀``,
``ω = J_l(r) r'(t)/period``) or, for a planar pose task, the heading offset (one
expression). Without ``rotation`` the orientation rows are held. Derivatives are
SymPy's, exact.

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

from repik._validation import FloatArray
from repik.errors import InputError, PathError
from repik.expressions import parse_expression
from repik.manipulators.base import Manipulator
from repik.simulation.cycle_path import CyclePath, start_pose

__all__ = ["CLOSE_TOL", "ExpressionPath", "cycle_expressions"]

CLOSE_TOL = 1e-12  # |o(0)|, |o(1)|, |r(0)|, |r(1)|: the path starts at the start pose and closes
CHECK_POINTS = 1025  # points of [0, 1] where values and derivatives must be finite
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


class ExpressionPath(CyclePath):
    """A closed task trajectory of expressions in ``t``; see the module docstring.

    ``start``, ``task_names`` and ``orientation`` as for
    :class:`~repik.simulation.cycle_path.CyclePath`; :meth:`for_arm` reads all three
    from an arm at ``q0``.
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
        super().__init__(start=start, task_names=task_names, orientation=orientation)
        self.offset = cycle_expressions(offset, self.dim, "offset")
        if rotation is not None and not self.turns:
            raise PathError("rotation: the task has no orientation rows to turn")
        size = self.turn_size
        self.rotation = None if rotation is None else cycle_expressions(rotation, size, "rotation")
        self._p = _compile(self.offset)
        self._dp = _compile([sp.diff(e, T) for e in self.offset])
        rot = self.rotation or tuple(sp.Integer(0) for _ in range(size))
        self._r = _compile(rot)
        self._dr = _compile([sp.diff(e, T) for e in rot])
        self._close(period)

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
        orientation read from ``f(q0)`` (:func:`~repik.simulation.cycle_path.start_pose`)."""
        p0, names, orientation = start_pose(arm, q0)
        return cls(
            offset,
            period=period,
            start=p0,
            task_names=names,
            rotation=rotation,
            orientation=orientation,
        )

    def _offset(self, tau: FloatArray) -> FloatArray:
        return self._p(tau)

    def _offset_rate(self, tau: FloatArray) -> FloatArray:
        return self._dp(tau)

    def _turn(self, tau: FloatArray) -> FloatArray:
        return self._r(tau)

    def _turn_rate(self, tau: FloatArray) -> FloatArray:
        return self._dr(tau)

    def __repr__(self) -> str:
        turns = "" if self.rotation is None else f", rotation={[str(e) for e in self.rotation]}"
        return (
            f"ExpressionPath(offset={[str(e) for e in self.offset]}{turns}, "
            f"period={self.period:g})"
        )
