"""The direct method for ``r > 1`` redundant degrees: ``V = B(q) A`` with ``A`` N×r.

The cost ``C(A) = Σ_p w_p ‖(VᵀN_J)⁻¹VᵀG_d‖²_F`` and its gradient are in
:class:`~repik.design.span.GradientSpan`; it depends only on the column span of
``A``, so the optimiser fixes the gauge by ``AᵀA = I`` (``r(r+1)/2`` equalities). The
margin constraint is ``σ·g_p(A) ≥ ε`` at the nodes with the smooth

    g_p(A) = det(M_p)/√det(V_pᵀV_p),   M_p = V_pᵀN_J,

the product of the cosines of the principal angles between ``span V`` and the null
space; as each cosine is at most 1, ``|g_p| ≥ ε`` implies that the smallest principal
cosine ``σ_min(N_Jᵀ Q)`` (``Q`` orthonormal, ``span Q = span V``; the certified margin)
is ``≥ ε``, a conservative form of the margin (exact for ``r = 1``); its exact gradient is in
:func:`_margin_values`. Constraints enter by cutting planes (the lowest-margin nodes
first), as for ``r = 1``. :func:`solve_subspace` returns the best design as a
:class:`SubspaceSolution`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize

from repik._validation import FloatArray
from repik.design.optimise import FEASIBILITY_TOL
from repik.design.progress import Watch, silent
from repik.design.span import GradientSpan
from repik.errors import DesignError

SLSQP_OPTIONS = {"maxiter": 500, "ftol": 1e-13}
BFGS_OPTIONS = {"maxiter": 5000, "gtol": 1e-10}
PENALTY_MARGIN = 1e-3  # the penalty aims this far (relatively) above ε
PENALTY_WEIGHTS = (1e2, 1e4, 1e6, 1e8, 1e10)
MAX_ACTIVE_NODES = 64
MAX_ROUNDS = 8


def least_squares_subspace(span: GradientSpan) -> FloatArray:
    """``argmin_A Σ_p w_p ‖B_p A − T_p‖²_F``, ``T_p = (I − JᵀG_dᵀ) N_J``: ``(N, r)``.

    ``T_p`` spans the null space of ``G_dᵀ`` (``G_dᵀT_p = 0``, so ``W = 0``: the control
    would equal ``G_d`` if ``V`` could match it), the natural start.
    """
    from repik.design.span import null_space_basis_for

    nodes = span.nodes
    J = span.manipulator._jacobian(nodes)
    N_J = null_space_basis_for(span.manipulator, span.region, nodes)
    G_d = span.desired(nodes)
    T = N_J - np.swapaxes(J, -1, -2) @ (np.swapaxes(G_d, -1, -2) @ N_J)
    sw = np.sqrt(span.weights)[:, None, None]
    lhs = (sw * span.B).reshape(-1, span.size)
    rhs = (sw * T).reshape(-1, span.r)
    A, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return np.asarray(A)


def _margin_values(
    span: GradientSpan, A: FloatArray, sign: int, eps: float
) -> tuple[FloatArray, FloatArray]:
    """``σ g_p(A) − ε`` at the constraint points ``(Q,)`` and its gradient in ``A``, ``(P, N·r)``.

    With ``M = AᵀNbᵀ`` (``Nb = N_JᵀB``), ``dM = dAᵀNbᵀ`` gives
    ``d log|det M| = ⟨Nbᵀ M⁻¹, dA⟩`` and ``d log det(VᵀV) = 2⟨BᵀV(VᵀV)⁻¹, dA⟩``.
    """
    Nb, B = span.C_Nb, span.C_B
    M = np.swapaxes(Nb @ A, -1, -2)  # (P, r, r)
    V = B @ A  # (P, n, r)
    gram = np.swapaxes(V, -1, -2) @ V
    g = np.linalg.det(M) / np.sqrt(np.linalg.det(gram))
    d_logdet_M = np.swapaxes(Nb, -1, -2) @ np.linalg.inv(M)  # (P, N, r)
    d_logdet_gram = 2 * np.swapaxes(B, -1, -2) @ V @ np.linalg.inv(gram)
    dg = g[:, None, None] * (d_logdet_M - 0.5 * d_logdet_gram)
    return sign * g - eps, sign * dg.reshape(dg.shape[0], -1)


@dataclass(frozen=True)
class SubspaceSolution:
    """The best feasible design found by :func:`solve_subspace`.

    ``coefficients``: ``A (N, r)`` with orthonormal columns (``AᵀA = I``), the cheapest
    converged run; ``sign``: the orientation ``σ = ±1`` of ``det(VᵀN_J)`` on the
    region; ``message`` and ``iterations``: the optimiser's for that run (BFGS where
    the margin was inactive, else SLSQP or the quadratic penalty); ``starts_tried``:
    the starts run; ``starts_converged``: those that ended feasible and converged.
    """

    coefficients: FloatArray
    sign: int
    message: str
    iterations: int
    starts_tried: int
    starts_converged: int


def solve_subspace(
    span: GradientSpan, epsilon: float, starts: int, watch: Watch | None = None
) -> SubspaceSolution:
    """The best ``A (N, r)`` with orthonormal columns from ``starts`` starts, with
    ``σ g_p(A) ≥ ε`` at the constraint points (see :class:`SubspaceSolution`); progress
    goes to ``watch``. Raises :class:`DesignError` when no start converges to a
    feasible design."""
    watch = watch or silent()
    N, r = span.size, span.r
    fit = least_squares_subspace(span)
    rng = np.random.default_rng(0)
    candidates = [fit] + [
        fit + 0.3 * np.linalg.norm(fit) / np.sqrt(N * r) * rng.standard_normal((N, r))
        for _ in range(starts - 1)
    ]
    runs: list[tuple[float, FloatArray, int, Any]] = []
    feasible_any = False
    for k, A0 in enumerate(candidates, 1):
        watch.stage(f"optimising from start {k} of {len(candidates)}")
        free = minimise_unconstrained(span, orthonormal_basis(A0), watch)
        Q = orthonormal_basis(free.x.reshape(N, r))
        sign = 1 if np.sum(np.sign(_margin_values(span, Q, 1, 0.0)[0])) >= 0 else -1
        if _margin_values(span, Q, sign, epsilon)[0].min() >= -FEASIBILITY_TOL:
            feasible_any = True
            # BFGS stops on "precision loss" at round-off level: a converged optimum.
            free.success = free.success or free.status == 2
            runs.append((span.cost(Q), Q, sign, free))
            continue
        run = _solve(span, Q, sign, epsilon, watch)
        if run is None or not run[3].success:
            run = _penalty(span, Q, sign, epsilon, watch) or run
        if run is not None:
            feasible_any = True
            runs.append(run)
    good = [run for run in runs if run[3].success]
    if not good:
        if feasible_any:
            raise DesignError(f"the optimiser did not converge from any of {starts} starts")
        raise DesignError(
            f"no feasible singularity-free design from {starts} starts with epsilon = "
            f"{epsilon:g}; lower epsilon or change the basis"
        )
    _, A, sign, result = min(good, key=lambda run: run[0])
    return SubspaceSolution(
        A, sign, str(result.message), int(result.nit), len(candidates), len(good)
    )


def minimise_unconstrained(span: GradientSpan, A0: FloatArray, watch: Watch | None = None) -> Any:
    """BFGS on ``C(A)`` alone: the gauge ``A → AR`` needs no constraint for a quasi-Newton
    method (the gradient is orthogonal to the orbit)."""
    watch = watch or silent()
    objective, scale = scaled_objective(span, A0, watch)
    N, r = A0.shape
    hook = watch.callback(scale, lambda x: x.reshape(N, r))
    return minimize(
        objective, A0.ravel(), jac=True, method="BFGS", options=BFGS_OPTIONS, callback=hook
    )


def scaled_objective(
    span: GradientSpan, A0: FloatArray, watch: Watch | None = None
) -> tuple[Callable[[FloatArray], tuple[float, FloatArray]], float]:
    """``C(A)/C(A0)`` and its gradient on the flattened ``A`` (the ``r > 1`` form of the
    cost, :meth:`~repik.design.span.GradientSpan.subspace_cost`, for every ``r``);
    ``1e30`` where ``C`` is undefined (a node where ``VᵀN_J`` is singular), which line
    searches back off from; and the divisor ``C(A0)`` (1 where it is not positive and
    finite). Each cost evaluated is counted by ``watch``."""
    N, r = A0.shape
    c0 = span.subspace_cost(A0)
    scale = c0 if np.isfinite(c0) and c0 > 0 else 1.0
    watch = watch or silent()

    def objective(x: FloatArray) -> tuple[float, FloatArray]:
        with np.errstate(divide="ignore", invalid="ignore"):
            try:
                value, grad = span.subspace_cost_and_gradient(x.reshape(N, r))
            except np.linalg.LinAlgError:
                return 1e30, np.zeros_like(x)
        watch.seen(float(value))
        if not np.isfinite(value):
            return 1e30, np.zeros_like(x)
        return value / scale, grad.ravel() / scale

    return objective, scale


def _solve(
    span: GradientSpan, A0: FloatArray, sign: int, eps: float, watch: Watch
) -> tuple[float, FloatArray, int, Any] | None:
    N, r = span.size, span.r
    objective, scale = scaled_objective(span, A0, watch)
    hook = watch.callback(scale, lambda x: x.reshape(N, r))
    upper = np.triu_indices(r)

    def orthonormal(x: FloatArray) -> FloatArray:
        A = x.reshape(N, r)
        return np.asarray((A.T @ A - np.eye(r))[upper])

    def orthonormal_jac(x: FloatArray) -> FloatArray:
        A = x.reshape(N, r)
        rows = []
        for i, j in zip(*upper, strict=True):
            d = np.zeros((N, r))
            d[:, i] += A[:, j]
            d[:, j] += A[:, i]
            rows.append(d.ravel())
        return np.array(rows)

    values = _margin_values(span, A0, sign, eps)[0]
    active = np.sort(np.argsort(values)[:MAX_ACTIVE_NODES])
    x0 = A0.ravel()
    result = None
    for _ in range(MAX_ROUNDS):
        idx = active

        def margin(x: FloatArray, idx: Any = idx) -> FloatArray:
            return np.asarray(_margin_values(span, x.reshape(N, r), sign, eps)[0][idx])

        def margin_jac(x: FloatArray, idx: Any = idx) -> FloatArray:
            return np.asarray(_margin_values(span, x.reshape(N, r), sign, eps)[1][idx])

        constraints = [
            {"type": "eq", "fun": orthonormal, "jac": orthonormal_jac},
            {"type": "ineq", "fun": margin, "jac": margin_jac},
        ]
        result = minimize(
            objective,
            x0,
            jac=True,
            method="SLSQP",
            constraints=constraints,
            options=SLSQP_OPTIONS,
            callback=hook,
        )
        A = result.x.reshape(N, r)
        with np.errstate(invalid="ignore", divide="ignore"):
            values = _margin_values(span, A, sign, eps)[0]
        values = np.where(np.isfinite(values), values, -np.inf)
        violated = np.setdiff1d(np.flatnonzero(values < -FEASIBILITY_TOL), active)
        if violated.size == 0:
            break
        worst = violated[np.argsort(values[violated])[:MAX_ACTIVE_NODES]]
        active, x0 = np.union1d(active, worst), result.x
    assert result is not None
    A = result.x.reshape(N, r)
    if values.min() < -FEASIBILITY_TOL:
        return None
    Q = orthonormal_basis(A)  # same span and orientation, exactly orthonormal
    return span.cost(Q), Q, sign, result


def orthonormal_basis(A: FloatArray) -> FloatArray:
    """``Q = A R⁻¹`` from ``A = QR`` with ``det R > 0``: the span and the sign of
    ``det(VᵀN_J)`` are kept."""
    Q, R = np.linalg.qr(A)
    if np.linalg.det(R) < 0:
        Q[:, -1] *= -1
    return np.asarray(Q)


def _penalty(
    span: GradientSpan, A0: FloatArray, sign: int, eps: float, watch: Watch
) -> tuple[float, FloatArray, int, Any] | None:
    """Quadratic-penalty fallback when SLSQP fails: BFGS on ``C/C₀ + μ Σ max(0, ε̃ − σg)²``
    over every constraint point, ``μ = 10², 10⁴, …, 10¹⁰``, with ``ε̃`` slightly above ε so
    the penalised optimum is feasible; ``None`` if it is not in the end."""
    N, r = A0.shape
    cost, _ = scaled_objective(span, A0, watch)  # penalised: iterations not reported
    target = eps * (1 + PENALTY_MARGIN) + PENALTY_MARGIN
    x = A0.ravel()
    result = None
    for mu in PENALTY_WEIGHTS:

        def objective(x: FloatArray, mu: float = mu) -> tuple[float, FloatArray]:
            value, grad = cost(x)
            with np.errstate(all="ignore"):
                g, dg = _margin_values(span, x.reshape(N, r), sign, target)
            short = np.minimum(g, 0.0)
            if not np.all(np.isfinite(short)):
                return 1e30, np.zeros_like(x)
            return value + mu * float(short @ short), grad + 2 * mu * (short @ dg)

        result = minimize(objective, x, jac=True, method="BFGS", options=BFGS_OPTIONS)
        x = result.x
    assert result is not None
    Q = orthonormal_basis(x.reshape(N, r))
    if _margin_values(span, Q, sign, eps)[0].min() < -FEASIBILITY_TOL:
        return None
    result.success = True
    result.message = "converged (quadratic penalty on the margin)"
    return span.cost(Q), Q, sign, result
