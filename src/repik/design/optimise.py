"""SLSQP runs over the coefficients ``a`` of a span for ``r = 1``: starts, runs, the best.

The problem is that of :class:`~repik.design.span.SpanConstraints`: minimise the cost
(16), ``C(a) = Σ_p w_p aᵀA_p a/(b_p·a)²``, on one sign branch ``σ = ±1`` subject to the
normalisation, the norm bounds and the margin cones ``σ(b_p·a) ≥ ε‖B_p a‖``.
:func:`starting_points` gives deterministic starts (the least-squares fit of ``v`` to
the null direction of ``G_dᵀ`` and seeded perturbations of it), :func:`solve_slsqp`
runs SLSQP from one of them with the margins imposed by cutting planes, and
:func:`best_run` picks the cheapest feasible :class:`Run` or raises a
:class:`~repik.errors.DesignError` saying why there is none. A run counts as feasible
when its largest constraint violation is at most :data:`FEASIBILITY_TOL`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeResult, minimize

from repik._validation import FloatArray
from repik.design.progress import Watch, silent
from repik.design.span import GradientSpan, SpanConstraints
from repik.errors import DesignError
from repik.inverses.nullspace import null_vector

FEASIBILITY_TOL = 1e-7
SLSQP_OPTIONS = {"maxiter": 500, "ftol": 1e-14}
SLSQP_LINESEARCH = 8  # SLSQP's exit mode "Positive directional derivative for linesearch"
LINESEARCH_RESTARTS = 2
ROUNDOFF = 1e-10  # relative cost change below which a restart counts as no progress
MAX_ACTIVE_NODES = 256  # margin constraints handed to SLSQP at once (cutting planes)
MAX_ROUNDS = 8


@dataclass(frozen=True)
class Run:
    """One optimiser run: coefficients, sign branch, cost, feasibility, SciPy's result."""

    a: FloatArray
    sign: int
    cost: float
    feasible: bool
    result: OptimizeResult


def starting_points(
    cons: SpanConstraints, count: int, spread: float = 0.5
) -> list[tuple[FloatArray, int]]:
    """Least-squares fit of ``v`` to ``n_J − Jᵀw_d`` (the null direction of ``G_dᵀ``) and
    seeded perturbations of it (relative size ``spread``), each on its own sign branch
    (and the other under ``fixed``)."""
    span = cons.span
    fit = _least_squares_direction(span)
    rng = np.random.default_rng(0)
    scale = np.linalg.norm(fit)
    candidates = [fit] + [
        fit + spread * scale * rng.standard_normal(span.size) / np.sqrt(span.size)
        for _ in range(count - 1)
    ]
    starts = []
    for a in candidates:
        x0 = cons.start(a)
        sign = 1 if span.weights @ (span.b @ cons.embed(x0)) >= 0 else -1
        starts.append((x0, sign))
        if not cons.unit_norm:
            starts.append((x0, -sign))
    return starts


def _least_squares_direction(span: GradientSpan) -> FloatArray:
    """``argmin_a Σ_p w_p ‖B_p a − t_p‖²`` with ``t_p = n_J − Jᵀw_d``, ``w_d = G_dᵀn_J``.

    ``t_p`` spans the null space of ``G_dᵀ`` (so ``w = 0`` there) with ``n_J·t_p = 1``.
    """
    nodes = span.nodes
    J = span.manipulator._jacobian(nodes)
    G_d = span.desired(nodes)
    n_J = null_vector(J)
    w_d = np.einsum("pnm,pn->pm", G_d, n_J)
    t = n_J - np.einsum("pmn,pm->pn", J, w_d)
    sw = np.sqrt(span.weights)[:, None, None]
    A = (sw * span.B).reshape(-1, span.size)
    a, *_ = np.linalg.lstsq(A, (sw[..., 0] * t).ravel(), rcond=None)
    return np.asarray(a)


def solve_slsqp(
    cons: SpanConstraints, sign: int, x0: FloatArray, watch: Watch | None = None
) -> Run:
    """SLSQP from ``x0`` on the branch ``sign``, margins imposed by cutting planes; each
    cost evaluated and each iteration (at ``A = embed(x)``, ``(N, 1)``) is counted by
    ``watch``."""
    span = cons.span
    free = cons.free
    c0 = span.cost(cons.embed(x0))
    scale = c0 if np.isfinite(c0) and c0 > 0 else 1.0
    watch = watch or silent()

    def objective(x: FloatArray) -> tuple[float, FloatArray]:
        with np.errstate(divide="ignore", invalid="ignore"):
            value, grad = span.cost_and_gradient(cons.embed(x))
        watch.seen(float(value))
        if not np.isfinite(value):
            return 1e30, np.zeros_like(x)
        return value / scale, grad[free] / scale

    # Cutting planes: margins at the lowest-margin nodes first, then at any violated one.
    values = cons.margin_values(cons.embed(x0), sign)
    active = np.sort(np.argsort(values)[:MAX_ACTIVE_NODES])
    for _ in range(MAX_ROUNDS):
        options = {
            "constraints": cons.slsqp(sign, active),
            "options": SLSQP_OPTIONS,
            "callback": watch.callback(scale, lambda x: cons.embed(x)[:, None]),
        }
        result = minimize(objective, x0, jac=True, method="SLSQP", **options)
        for _ in range(LINESEARCH_RESTARTS):
            if result.status != SLSQP_LINESEARCH:
                break
            # "Positive directional derivative": the line search met round-off, usually at
            # the optimum with a stale quasi-Newton matrix. Restart from there; where the
            # restart cannot lower the cost beyond round-off, keep the point as stalled
            # (best_run falls back on such points only when no start converged).
            again = minimize(objective, result.x, jac=True, method="SLSQP", **options)
            progress = result.fun - again.fun > ROUNDOFF * abs(result.fun)
            if again.status == SLSQP_LINESEARCH and not progress:
                result.stalled = True
                break
            result = again
        a = cons.embed(result.x)
        values = cons.margin_values(a, sign) / np.linalg.norm(a)
        violated = np.setdiff1d(np.flatnonzero(values < -FEASIBILITY_TOL), active)
        if violated.size == 0:
            break
        worst = violated[np.argsort(values[violated])[:MAX_ACTIVE_NODES]]
        active, x0 = np.union1d(active, worst), result.x
    feasible = cons.violation(a, sign) <= FEASIBILITY_TOL
    return Run(a, sign, span.cost(a), feasible, result)


def best_run(runs: list[Run], cons: SpanConstraints) -> Run:
    """The cheapest feasible converged run (or, where none converged, the cheapest that
    stalled at round-off); :class:`DesignError` saying why if none."""
    good = [run for run in runs if run.feasible and run.result.success and np.isfinite(run.cost)]
    if not good:  # converged to round-off only (see solve_slsqp): the optimiser can do no more
        good = [r for r in runs if r.feasible and r.result.get("stalled") and np.isfinite(r.cost)]
    if good:
        return min(good, key=lambda run: run.cost)
    if any(run.feasible for run in runs):
        message = next(str(run.result.message) for run in runs if run.feasible)
        raise DesignError(
            f"the optimiser did not converge from any of {len(runs)} starts: {message}"
        )
    best_margin = max(float((run.sign * cons.span.margins(run.a)).min()) for run in runs)
    raise DesignError(
        f"no feasible singularity-free design from {len(runs)} starts: best node margin "
        f"{best_margin:.3g} < {cons.margin:g} (the margin imposed at the nodes); lower ε, "
        "loosen the norm bounds or change the basis"
    )
