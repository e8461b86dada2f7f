"""The optimal closed lift of a cyclic task: the least excess effort any closing control needs.

Every control that tracks the task exactly moves the joints as
``q̇ = G_d(q) ẋ + N_J(q) u(t)``: the desired inverse's velocity plus a null-space
velocity ``u (r,)`` (``N_J`` the orthonormal null-space basis: the unit ``n_J`` for
``r = 1``, the Löwdin basis smooth around the start for ``r > 1``; see
:func:`~repik.inverses.nullspace.null_space_basis`). Its excess effort over one cycle of
period ``T`` is ``X = ∮‖q̇ − G_d ẋ‖² dt = ∫₀ᵀ ‖u‖² dt``. :func:`optimal_lift` minimises
``X`` over ``u`` as a Fourier series of ``harmonics`` harmonics,

    u(t) = c₀ + Σ_k c_{2k−1} cos(2πkt/T) + c_{2k} sin(2πkt/T)   (one series per row of u),

subject to closing the cycle, ``N_J(q₀)ᵀ(q(T) − q₀) = 0`` (``r`` equations: the task
closes by itself, so ``q(T)`` lies on the self-motion manifold through ``q₀``, on
which these are local coordinates). ``X = cᵀQc`` is exact (``Q`` is diagonal:
``T`` for the constant, ``T/2`` for each harmonic), so only the constraint needs the
ODE: SLSQP with its Jacobian by forward differences of ``q(T)`` (``rtol = 1e-11``).

The result, ``X*``, is the least excess found among closed lifts whose ``u`` has
``harmonics`` harmonics: a local optimum of SLSQP, so an upper bound of the least excess
of any closing control, not a proven lower one (more harmonics can only lower it; the
:class:`Lift` reports the optimum with one harmonic fewer, whose change estimates the
truncation). It is called the *floor* below in that sense: the best closing motion
found for the task. Its joint path ``c(t)`` is what a task-aware design makes its own
(:mod:`repik.design.task`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

from repik._validation import FloatArray, as_vector, count, positive
from repik.design.progress import Watch, silent
from repik.errors import DesignError, InputError
from repik.inverses.base import GeneralizedInverse
from repik.inverses.nullspace import null_space_basis
from repik.simulation.paths import Path

RTOL, ATOL = 1e-11, 1e-12  # the lift's ODE: far below the excess being optimised
CLOSURE_TOL = 1e-10  # rad: the closed lift returns to q₀ to this in N_J(q₀) coordinates
END_TOL = 1e-8  # rad: and to this in all joints (N_J(q₀) coordinates are only local)
FD_STEP = 1e-6  # forward-difference step of the closure Jacobian in the coefficients
FTOL, FTOL_RELATIVE = 1e-14, 1e-9  # SLSQP stops at a change below max(FTOL, rel · X)
MAX_HARMONICS = 16
NODES_PER_PIECE = 128  # Gauss–Legendre nodes in time per piece of the path


@dataclass(frozen=True)
class Lift:
    """The optimal closed lift of one cycle.

    ``t (P,)``, ``weights (P,)``: Gauss–Legendre nodes and weights in time over the cycle
    (per piece of the path); ``q (P, n)``, ``qdot (P, n)``, ``xdot (P, m)``: the lift's
    joints, joint velocity and task velocity there; ``coefficients (2·harmonics + 1, r)``
    the Fourier coefficients of ``u``; ``excess`` ``X* = ∫‖u‖² dt``; ``excess_fewer`` the
    same optimum with one harmonic fewer (its change bounds the truncation);
    ``closure`` ``‖q(T) − q₀‖``; ``period`` ``T`` (s).
    """

    t: FloatArray
    weights: FloatArray
    q: FloatArray
    qdot: FloatArray
    xdot: FloatArray
    coefficients: FloatArray
    excess: float
    excess_fewer: float | None
    closure: float
    period: float


class _Cycle:
    """``q̇ = G_d ẋ + N_J u(t)`` around one cycle of ``path`` at ``speed``."""

    def __init__(
        self, desired: GeneralizedInverse, path: Path, q0: FloatArray, speed: float
    ) -> None:
        self.desired, self.path, self.q0, self.speed = desired, path, q0, speed
        self.arm = desired.manipulator
        self.period = path.length / speed
        J0 = self.arm._jacobian(q0[None])
        # r > 1: the Löwdin basis anchored at the start, smooth along the cycle
        self.reference = null_space_basis(J0)[0] if self.arm.r > 1 else None
        self.N0 = null_space_basis(J0, self.reference)[0]

    def null_basis(self, q: FloatArray) -> FloatArray:
        return null_space_basis(self.arm._jacobian(q), self.reference)

    def xdot(self, piece: int, t: FloatArray) -> FloatArray:
        """``ẋ_d`` at times ``t (P,)`` of one piece: ``(P, m)``."""
        s = np.asarray(self.speed * t, dtype=np.float64)
        return self.path.task_velocity(s, self.speed, self.arm.m, np.full(s.shape, piece))

    def velocity(self, piece: int, t: FloatArray, q: FloatArray, c: FloatArray) -> FloatArray:
        """``q̇`` at times ``t (P,)``, joints ``q (P, n)`` and coefficients ``c (P, 2H + 1, r)``
        (or one ``(2H + 1, r)`` for all): ``(P, n)``."""
        xd = self.xdot(piece, t)
        F = fourier(t, self.period, (c.shape[-2] - 1) // 2)
        u = F @ c if c.ndim == 2 else np.einsum("pk,pkr->pr", F, c)
        with np.errstate(all="ignore"):
            base = np.einsum("pnm,pm->pn", self.desired._evaluate(q), xd)
            return np.asarray(base + np.einsum("pnr,pr->pn", self.null_basis(q), u))

    def run(self, C: FloatArray, times: list[FloatArray] | None = None) -> list[FloatArray]:
        """Integrate one cycle for each coefficient set ``C (B, 2H + 1, r)`` at once (one
        stacked ODE); per piece, the states ``(k, B, n)`` at ``times`` (default: the end)."""
        batch, n = C.shape[0], self.arm.n
        q = np.tile(self.q0, batch)
        out = []
        breaks = self.path.breakpoints / self.speed
        for piece in range(self.path.n_pieces):
            a, b = float(breaks[piece]), float(breaks[piece + 1])

            def rhs(t: float, y: FloatArray, k: int = piece) -> FloatArray:
                return self.velocity(k, np.full(batch, t), y.reshape(batch, n), C).ravel()

            t_eval = None if times is None else times[piece]
            sol = solve_ivp(rhs, (a, b), q, method="DOP853", rtol=RTOL, atol=ATOL, t_eval=t_eval)
            if sol.status != 0 or not np.all(np.isfinite(sol.y)):
                raise DesignError(
                    f"the optimal lift met a singularity or failed to integrate at t = "
                    f"{float(sol.t[-1]):.4g} s: {sol.message}"
                )
            q = sol.y[:, -1]
            states = sol.y.T if times is not None else q[None]
            out.append(states.reshape(-1, batch, n))
        return out

    def closures(self, C: FloatArray) -> FloatArray:
        """``N_J(q₀)ᵀ(q(T) − q₀)`` for each ``C (B, 2H + 1, r)``: ``(B, r)``."""
        end = self.run(C)[-1][-1]
        return np.asarray((end - self.q0) @ self.N0)


def fourier(t: FloatArray, period: float, harmonics: int) -> FloatArray:
    """``[1, cos ωt, sin ωt, …, cos Hωt, sin Hωt]`` with ``ω = 2π/T``: ``(P,) → (P, 2H + 1)``."""
    w = 2 * np.pi * np.asarray(t)[:, None] / period
    k = np.arange(1, harmonics + 1)
    columns = np.empty((w.shape[0], 2 * harmonics + 1))
    columns[:, 0] = 1.0
    columns[:, 1::2] = np.cos(k * w)
    columns[:, 2::2] = np.sin(k * w)
    return columns


def optimal_lift(
    desired: GeneralizedInverse,
    path: Path,
    q0: ArrayLike,
    speed: float,
    *,
    harmonics: int = 3,
    progress: Callable[[str], None] | None = None,
) -> Lift:
    """The closed lift of least excess effort over ``desired`` (module docstring).

    ``desired`` must be an exact inverse of an arm with ``r ≥ 1`` redundant degrees;
    ``f(q0)`` must be the path's start. Raises :class:`~repik.errors.DesignError` when
    no closing ``u`` is found. ``progress`` hears each SLSQP solve and, every few
    seconds, its iteration and excess ``cᵀQc``.
    """
    watch = silent() if progress is None else Watch(progress)
    if not desired.exact or desired.affine:
        raise InputError(
            f"the desired inverse {desired.name!r} is not an exact inverse without a bias"
            " term; a lift is measured from an exact G_d"
        )
    H = count(harmonics, "harmonics", 1, MAX_HARMONICS)
    cycle = _Cycle(desired, path, as_vector(q0, "q0", desired.n), positive(speed, "speed"))
    r = desired.manipulator.r
    fewer = None
    c = np.zeros((1, r))
    for h in (H - 1, H) if H > 1 else (H,):
        grown = np.zeros((2 * h + 1, r))
        grown[: c.shape[0]] = c
        watch.stage(f"the optimal closed lift with {h} harmonic(s)")
        c = _solve(cycle, grown, watch)
        if h < H:
            fewer = _excess(cycle, c)
    return _sample(cycle, c, fewer)


def _excess(cycle: _Cycle, c: FloatArray) -> float:
    """``∫‖u‖² dt = cᵀQc``, ``Q = diag(T, T/2, …)``."""
    q = np.full(c.shape[0], cycle.period / 2)
    q[0] = cycle.period
    return float(np.sum(q[:, None] * c**2))


def _solve(cycle: _Cycle, c0: FloatArray, watch: Watch) -> FloatArray:
    """The least ``cᵀQc`` with the cycle closed, from ``c0``: SLSQP, forward-difference
    closure Jacobian; each iteration is counted by ``watch``."""
    shape = c0.shape
    weights = np.full(shape[0], cycle.period / 2)
    weights[0] = cycle.period
    Q = np.repeat(weights, shape[1])
    cache: dict[bytes, tuple[FloatArray, FloatArray]] = {}
    # Relative to the warm start's excess: an absolute goal far below the excess is below
    # the noise of the differenced Jacobian, and SLSQP then wanders to its iteration limit.
    ftol = max(FTOL, FTOL_RELATIVE * float(Q @ c0.ravel() ** 2))

    def closure_and_jacobian(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        key = x.tobytes()
        if key not in cache:  # q(T) at x and at x + h e_i, in one stacked integration
            X = np.concatenate([x[None], x + FD_STEP * np.eye(x.size)])
            g = cycle.closures(X.reshape(-1, *shape)).reshape(X.shape[0], -1)
            cache.clear()
            cache[key] = (g[0], ((g[1:] - g[0]) / FD_STEP).T)
        return cache[key]

    result = minimize(
        lambda x: (float(Q @ x**2), 2 * Q * x),
        c0.ravel(),
        jac=True,
        method="SLSQP",
        constraints=[
            {
                "type": "eq",
                "fun": lambda x: closure_and_jacobian(x)[0],
                "jac": lambda x: closure_and_jacobian(x)[1],
            }
        ],
        options={"ftol": ftol, "maxiter": 50},
        callback=watch.callback(1.0, lambda x: x.reshape(shape)),
    )
    c = np.asarray(result.x).reshape(shape)
    residual = float(np.max(np.abs(cycle.closures(c[None]))))
    if residual > CLOSURE_TOL:
        raise DesignError(
            f"the optimal lift does not close: |N_J(q0)ᵀ(q(T) − q0)| = {residual:.2e} after "
            f"SLSQP ({result.message})"
        )
    return c


def _sample(cycle: _Cycle, c: FloatArray, fewer: float | None) -> Lift:
    """The lift at Gauss–Legendre nodes in time, per piece."""
    x, w = np.polynomial.legendre.leggauss(NODES_PER_PIECE)
    breaks = cycle.path.breakpoints / cycle.speed
    times, weights = [], []
    for piece in range(cycle.path.n_pieces):
        a, b = float(breaks[piece]), float(breaks[piece + 1])
        times.append(a + (b - a) * (x + 1) / 2)
        weights.append(w * (b - a) / 2)
    states = [k[:, 0] for k in cycle.run(c[None], times)]
    q = np.concatenate(states)
    qdot = np.concatenate(
        [cycle.velocity(k, t, s, c) for k, (t, s) in enumerate(zip(times, states, strict=True))]
    )
    xdot = np.concatenate([cycle.xdot(k, t) for k, t in enumerate(times)])
    end = cycle.run(c[None])[-1][-1, 0]
    closure = float(np.linalg.norm(end - cycle.q0))
    if closure > END_TOL:  # closed in N_J(q₀) coordinates, but on another branch
        raise DesignError(
            f"the optimal lift ends at ‖q(T) − q0‖ = {closure:.2e}, away from the start on "
            "another branch of the self-motion manifold"
        )
    return Lift(
        t=np.concatenate(times),
        weights=np.concatenate(weights),
        q=q,
        qdot=qdot,
        xdot=xdot,
        coefficients=c,
        excess=_excess(cycle, c),
        excess_fewer=fewer,
        closure=closure,
        period=cycle.period,
    )
