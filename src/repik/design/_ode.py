"""The one-joint routes of :func:`~repik.design.pde_solve.solve_pde` (``w = w(x)``: ODEs).

:func:`eliminate` solves the equations without derivatives for an unknown they contain
linearly and substitutes; :func:`by_substitution` is method 1's route (the unknowns
``N = (n_G)_R`` where rows ``R`` of ``Jᵀ`` are constant, as in
:func:`~repik.design.method1.derive_class`); :func:`by_quadrature` asks ``dsolve`` for
each unknown in turn with quadrature hints only, so nothing hangs.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations
from typing import TYPE_CHECKING

import sympy as sp

from repik.design._jets import jet_dummies, trig_reduce_jets

if TYPE_CHECKING:
    from repik.design.pde_result import PdeResult
    from repik.manipulators.base import Manipulator

ODE_HINTS = ("1st_linear", "Bernoulli", "separable", "almost_linear")
ODE_HINTS_QUADRATURE = tuple(f"{h}_Integral" for h in ODE_HINTS)


def eliminate(
    eqs: list[sp.Expr], u: list[sp.Expr], arm: Manipulator
) -> tuple[list[sp.Expr], list[sp.Expr], list[sp.Eq]]:
    """Solve equations without derivatives for an unknown they contain linearly, substitute."""
    relations: list[sp.Eq] = []
    eqs, u = list(eqs), list(u)
    while True:
        pick = next(
            (
                (e, f)
                for e in eqs
                if not e.has(sp.Derivative)
                for f in u
                if e.has(f) and sp.Poly(e.subs(f, _X), _X).degree() == 1
            ),
            None,
        )
        if pick is None:
            return eqs, u, relations
        e, f = pick
        value = sp.solve(e.subs(f, _X), _X)[0]
        relations = [sp.Eq(r.lhs, r.rhs.subs(f, value)) for r in relations]
        relations.append(sp.Eq(f, value))
        u.remove(f)
        substituted = [sp.together(g.subs(f, value).doit()) for g in eqs if g is not e]
        eqs = [
            sp.fraction(g)[0]
            for g in substituted
            if trig_reduce_jets(sp.fraction(g)[0], arm.symbols) != 0
        ]


_X = sp.Dummy("x")


def _explicit(expr: sp.Expr, x: sp.Symbol) -> bool:
    """Whether ``expr`` depends on ``x`` other than through the unknown functions."""
    return x in expr.xreplace(jet_dummies(expr)).free_symbols


def by_substitution(
    result: PdeResult, eq: sp.Expr, u: list[sp.Expr], x: sp.Symbol
) -> tuple[sp.Eq, str, str] | None:
    """Method 1's route: unknowns ``N = (n_G)_R`` where rows ``R`` of ``Jᵀ`` are constant."""
    arm = result.arm
    cols = [i for i in range(arm.m) if result.w[i] in u]
    JT = arm.symbolic().J.T
    for rows in combinations(range(arm.n), len(cols)):
        M = JT.extract(list(rows), cols)
        if M.free_symbols or M.det() == 0:
            continue
        N = [sp.Function(f"n{r + 1}")(x) for r in rows]
        offset = sp.Matrix([result.n_G[r] for r in rows]) - M * sp.Matrix(u)
        w_new = M.inv() * (sp.Matrix(N) - offset)
        new = sp.together(eq.subs(dict(zip(u, w_new, strict=True))).doit())
        new = trig_reduce_jets(sp.fraction(new)[0], arm.symbols)
        new = None if new is None else sp.factor_terms(new)
        if new is None or new.free_symbols & set(arm.symbols) - {x} or _explicit(new, x):
            continue
        for k, f in enumerate(N):
            solved = _dsolve(new, f, ODE_HINTS)
            if solved is None:
                continue
            back = dict(zip(N, (result.n_G[r] for r in rows), strict=True))
            relation = sp.Eq(solved.lhs.subs(back), solved.rhs.subs(back))
            w_k = sp.expand(sp.solve(relation, u[k])[0])
            note = (
                f"with n = (n_G)_{{{', '.join(str(r + 1) for r in rows)}}} the condition is "
                f"{sp.sstr(new)} = 0, solved by {sp.sstr(solved)}"
            )
            return sp.Eq(u[k], w_k), "substitution n = (n_G)_R + dsolve", note
    return None


def by_quadrature(
    result: PdeResult, eq: sp.Expr, u: list[sp.Expr], x: sp.Symbol
) -> tuple[sp.Eq, str, str] | None:
    for f in u:
        if not eq.has(f.diff(x)):
            continue
        solved = _dsolve(eq, f, ODE_HINTS_QUADRATURE)
        if solved is not None:
            others = [str(g) for g in u if g != f]
            note = "the integrals are left unevaluated (SymPy's integration may not end)" + (
                f"; {', '.join(others)} free" if others else ""
            )
            return solved, "dsolve (quadrature)", note
    return None


def _dsolve(eq: sp.Expr, f: sp.Expr, hints: Sequence[str]) -> sp.Eq | None:
    """``dsolve`` with the first of ``hints`` that matches (one explicit solution).

    Each hint is asked for by name: SymPy then classifies for that hint only, which
    is fast, where a full ``classify_ode`` tries every method (seconds on eq. (8)).
    """
    for hint in hints:
        try:
            solved = sp.dsolve(eq, f, hint=hint)
        except (ValueError, NotImplementedError):
            continue
        if isinstance(solved, sp.Eq) and solved.lhs == f:
            return solved
    return None
