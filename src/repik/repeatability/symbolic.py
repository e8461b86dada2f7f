"""Exact (SymPy) repeatability tests: the Lie bracket and integrability conditions.

Three conditions, each a set of expressions in ``q1 … qn`` that vanish identically
iff the inverse is repeatable:

- ``"bracket"`` (any ``r``): for the columns ``d_i`` of ``symbolic_distribution()``
  (n×m, spanning ``span(G)``), ``[d_i, d_j]`` (eq. (4)) lies in ``span(D)``: every
  ``(m+1)``-minor of ``[D | [d_i, d_j]]`` vanishes (for ``r = 1`` one determinant).
- ``"integrability"`` (``r = 1``): ``ω ∧ dω = 0`` for ``ω = n_G·dq`` (eq. (7)); its
  coefficients are, for every triple ``a < b < c``,
  ``n_a(∂_b n_c − ∂_c n_b) + n_b(∂_c n_a − ∂_a n_c) + n_c(∂_a n_b − ∂_b n_a)``.
- ``"curl"`` (``n = 3``, ``r = 1``): ``n_G · (∇ × n_G)`` (eq. (8)).

Verdicts (:func:`check_symbolic`). An expression is *identically zero* when
:func:`trig_reduce` proves it (an exact canonical form for rational functions of
``q_i, sin q_i, cos q_i`` with algebraic or rational-angle constants) or, for other
expressions, :func:`~repik._symbolic.simplify_expr` returns 0. Otherwise it is
evaluated at random configurations, normalised by a Hadamard-type bound (so the
value is scale-free and at most ``√2``), and a value above ``tol`` is a
counterexample; if none is found the verdict is *undecided*, never a claim of zero.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Literal, cast

import numpy as np
import sympy as sp

from repik._symbolic import lambdify_batch, simplify_expr
from repik._trig import trig_reduce
from repik._validation import FloatArray, count, positive
from repik.errors import InputError, UnknownNameError
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_POINTS
from repik.region import Box

Test = Literal["integrability", "bracket", "curl"]
Status = Literal["identically zero", "not zero", "undecided"]
SIMPLIFY_MAX_OPS = 400  # above this, an expression trig_reduce cannot read is reported as is


def lie_bracket(u: sp.Matrix, v: sp.Matrix, q: Sequence[sp.Symbol]) -> sp.Matrix:
    """``[u, v] = (∂v/∂q) u − (∂u/∂q) v`` (eq. (4)) for n×1 fields ``u, v`` in ``q``."""
    _check_field(u, q, "u")
    _check_field(v, q, "v")
    x = sp.Matrix(list(q))
    return v.jacobian(x) * u - u.jacobian(x) * v


def curl_condition(n_G: sp.Matrix, q: Sequence[sp.Symbol]) -> sp.Expr:
    """``n_G · (∇ × n_G)`` (eq. (8)) for a 3×1 field ``n_G`` in ``q = (q1, q2, q3)``."""
    if len(q) != 3:
        raise InputError(f"curl_condition needs n = 3 joints, got n = {len(q)}; use integrability")
    _check_field(n_G, q, "n_G")
    d = n_G.jacobian(sp.Matrix(list(q)))  # d[i, j] = ∂n_i/∂q_j
    curl = sp.Matrix([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
    return sp.expand((n_G.T * curl)[0, 0])


def integrability_expressions(
    n_G: sp.Matrix, q: Sequence[sp.Symbol]
) -> dict[tuple[int, int, int], sp.Expr]:
    """The coefficients of ``ω ∧ dω`` for ``ω = n_G·dq`` (eq. (7)), keyed by 0-based ``(a, b, c)``.

    ``n_G`` is n×1 in ``q``; for ``n < 3`` the mapping is empty (``ω ∧ dω = 0``).
    """
    _check_field(n_G, q, "n_G")
    x = sp.Matrix(list(q))
    d = n_G.jacobian(x)  # d[i, j] = ∂n_i/∂q_j
    out: dict[tuple[int, int, int], sp.Expr] = {}
    for a, b, c in combinations(range(len(q)), 3):
        out[(a, b, c)] = sp.expand(
            n_G[a] * (d[c, b] - d[b, c])
            + n_G[b] * (d[a, c] - d[c, a])
            + n_G[c] * (d[b, a] - d[a, b])
        )
    return out


def bracket_residuals(inverse: GeneralizedInverse) -> dict[tuple[int, int], tuple[sp.Expr, ...]]:
    """For each 0-based pair ``i < j`` of columns of ``D = symbolic_distribution()`` (n×m),
    the ``(m+1)``-minors of ``[D | [d_i, d_j]]`` (all rows choices): zero iff the bracket
    lies in ``span(D)`` (for ``r = 1`` a single determinant)."""
    D = inverse.symbolic_distribution()
    q = inverse.manipulator.symbols
    n, m = D.shape
    out: dict[tuple[int, int], tuple[sp.Expr, ...]] = {}
    for i, j in combinations(range(m), 2):
        M = D.row_join(lie_bracket(D[:, i], D[:, j], q))
        out[(i, j)] = tuple(
            M.extract(list(rows), list(range(m + 1))).det(method="berkowitz")
            for rows in combinations(range(n), m + 1)
        )
    return out


@dataclass(frozen=True)
class SymbolicReport:
    """Outcome of :func:`check_symbolic`.

    ``expressions`` (simplified) are labelled by ``labels``; ``repeatable`` is ``True``
    for "identically zero", ``False`` for "not zero" and ``None`` for "undecided".
    ``counterexample`` (shape ``(n,)``) is the sampled configuration with the largest
    normalised value ``value``; ``samples`` counts the configurations evaluated.
    """

    inverse: str
    test: Test
    labels: tuple[str, ...]
    expressions: tuple[sp.Expr, ...]
    status: Status
    repeatable: bool | None
    counterexample: FloatArray | None = field(compare=False)
    value: float | None
    samples: int
    tol: float

    @property
    def verdict(self) -> str:
        where = ""
        if self.counterexample is not None:
            point = np.array2string(self.counterexample, precision=6)
            where = f" at q = {point} (normalised value {self.value:.3e})"
        return f"{self.inverse}: {self.test} condition {self.status}{where}"


@dataclass(frozen=True)
class _Condition:
    labels: tuple[str, ...]
    expressions: tuple[sp.Expr, ...]
    scales: tuple[sp.Expr, ...]  # |expression| ≤ √2 · scale


def check_symbolic(
    inverse: GeneralizedInverse,
    test: str = "integrability",
    samples: int = 64,
    seed: int = 0,
    tol: float = 1e-9,
    region: Box | None = None,
) -> SymbolicReport:
    """Decide repeatability of ``inverse`` exactly by the condition ``test``.

    ``test``: ``"integrability"`` (``r = 1``, eq. (7)), ``"bracket"`` (eq. (4)) or
    ``"curl"`` (``n = 3``, eq. (8)). If the expressions are not identically zero,
    ``samples`` configurations drawn uniformly from ``region`` (default
    ``[−π, π]ⁿ``) with ``seed`` are searched for a normalised value above ``tol``.
    """
    if not isinstance(test, str) or test not in _TESTS:
        raise UnknownNameError("symbolic test", test, _TESTS)
    if not isinstance(inverse, GeneralizedInverse):
        raise InputError(f"inverse must be a GeneralizedInverse, got {type(inverse).__name__}")
    samples = count(samples, "samples", maximum=MAX_POINTS)
    seed = count(seed, "seed", 0)
    tol = positive(tol, "tol")
    n = inverse.n
    if region is not None and not isinstance(region, Box):
        raise InputError(f"region must be a repik.Box, got {type(region).__name__}")
    if region is not None and region.n != n:
        raise InputError(f"region has {region.n} joints, the arm has {n}")
    condition = _TESTS[test](inverse)
    q = inverse.manipulator.symbols
    simplified = tuple(_simplified(e, q) for e in condition.expressions)

    def report(
        status: Status, point: FloatArray | None, value: float | None, count: int
    ) -> SymbolicReport:
        repeatable = {"identically zero": True, "not zero": False, "undecided": None}[status]
        return SymbolicReport(
            repr(inverse),
            cast(Test, test),
            condition.labels,
            simplified,
            status,
            repeatable,
            point,
            value,
            count,
            tol,
        )

    if all(e == 0 for e in simplified):
        return report("identically zero", None, None, 0)
    box = region or Box(np.full(n, -np.pi), np.full(n, np.pi))
    points = box.sample(count(samples, "samples", maximum=MAX_POINTS), seed)
    live = [k for k, e in enumerate(simplified) if e != 0]
    values = _normalised_values(condition, live, points, n)
    finite = np.isfinite(values)
    if not finite.any():
        return report("undecided", None, None, 0)
    best = int(np.argmax(np.where(finite, values, -1.0)))
    value = float(values[best])
    if value > tol:
        return report("not zero", points[best].copy(), value, int(finite.sum()))
    return report("undecided", None, value, int(finite.sum()))


def _normalised_values(
    condition: _Condition, live: list[int], points: FloatArray, n: int
) -> FloatArray:
    """``max_k |e_k|/scale_k`` over the live expressions at each point (NaN where undefined)."""
    exprs = [condition.expressions[k] for k in live] + [condition.scales[k] for k in live]
    raw = lambdify_batch(sp.Matrix(exprs), n)(points)[..., 0]
    e, scale = np.abs(raw[:, : len(live)]), raw[:, len(live) :]
    with np.errstate(divide="ignore", invalid="ignore"):
        # A zero bound forces a zero expression (Hadamard), so 0/0 counts as 0.
        ratio = np.where(
            scale > 0, e / np.where(scale > 0, scale, 1.0), np.where(e == 0, 0.0, np.nan)
        )
    ratio[~np.isfinite(ratio)] = -1.0
    best = ratio.max(axis=1)
    return np.where(best < 0, np.nan, best)


def _null_field(inverse: GeneralizedInverse, test: str) -> tuple[sp.Matrix, sp.Expr]:
    """``n_G`` (n×1) and the bound ``‖n_G‖ ‖∂n_G/∂q‖_F`` of its integrability coefficients."""
    if inverse.manipulator.r != 1:
        r = inverse.manipulator.r
        raise InputError(f"test {test!r} needs r = 1, got r = {r}; use test 'bracket'")
    n_G = inverse.symbolic_null_vector()
    return n_G, _norm(n_G) * _norm(n_G.jacobian(sp.Matrix(inverse.manipulator.symbols)))


def _integrability(inverse: GeneralizedInverse) -> _Condition:
    n_G, scale = _null_field(inverse, "integrability")
    exprs = integrability_expressions(n_G, inverse.manipulator.symbols)
    labels = tuple(f"triple (q{a + 1}, q{b + 1}, q{c + 1})" for a, b, c in exprs)
    return _Condition(labels, tuple(exprs.values()), (scale,) * len(exprs))


def _curl(inverse: GeneralizedInverse) -> _Condition:
    if inverse.n != 3:
        n = inverse.n
        raise InputError(f"test 'curl' needs n = 3 joints, got n = {n}; use 'integrability'")
    n_G, scale = _null_field(inverse, "curl")
    expr = curl_condition(n_G, inverse.manipulator.symbols)
    return _Condition(("n_G · curl n_G",), (expr,), (scale,))


def _bracket(inverse: GeneralizedInverse) -> _Condition:
    D = inverse.symbolic_distribution()
    x = sp.Matrix(inverse.manipulator.symbols)
    columns = [D[:, k] for k in range(D.shape[1])]
    volume = sp.Mul(*[_norm(d) for d in columns])
    labels: list[str] = []
    exprs: list[sp.Expr] = []
    scales: list[sp.Expr] = []
    for (i, j), minors in bracket_residuals(inverse).items():
        di, dj = columns[i], columns[j]
        bound = volume * (_norm(dj.jacobian(x)) * _norm(di) + _norm(di.jacobian(x)) * _norm(dj))
        for k, minor in enumerate(minors):
            labels.append(f"[d{i + 1}, d{j + 1}] minor {k + 1}")
            exprs.append(minor)
            scales.append(bound)
    return _Condition(tuple(labels), tuple(exprs), tuple(scales))


_TESTS: Mapping[str, Callable[[GeneralizedInverse], _Condition]] = {
    "integrability": _integrability,
    "bracket": _bracket,
    "curl": _curl,
}


def _norm(matrix: sp.Matrix) -> sp.Expr:
    """Frobenius norm ``√(Σ a²)`` (real entries)."""
    return sp.sqrt(sum((entry**2 for entry in matrix), sp.Integer(0)))


def _check_field(u: object, q: Sequence[sp.Symbol], name: str) -> None:
    if not isinstance(u, sp.MatrixBase) or u.shape != (len(q), 1):
        shape = getattr(u, "shape", type(u).__name__)
        raise InputError(f"{name} must be a {len(q)}×1 SymPy matrix, got {shape}")


def _simplified(expr: sp.Expr, q: Sequence[sp.Symbol]) -> sp.Expr:
    """0 if ``expr`` is identically zero, else a simplified equivalent (see module docstring)."""
    reduced = trig_reduce(expr, q)
    if reduced is not None:
        return reduced
    return simplify_expr(expr) if sp.count_ops(expr) <= SIMPLIFY_MAX_OPS else expr
