""":func:`solve_pde`: SymPy's solvers on the equations of method 1's integrability PDE.

The front door tries, by the shape of the ansatz, constant ``w`` (``sp.solve``), one
joint (ODEs: the routes of :mod:`repik.design._ode`) or two joints and one unknown
(``pdsolve``, its answer checked at sample points), and returns a :class:`PdeSolution`
that says plainly when SymPy cannot solve the equations.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import sympy as sp
from sympy.core.function import AppliedUndef

from repik.design._ode import by_quadrature, by_substitution, eliminate

if TYPE_CHECKING:
    from repik.design.pde_result import PdeResult

Status = Literal["solved", "cannot", "trivially integrable", "inconsistent"]
MAX_SOLVE_OPS = 4000  # equations larger than this are not handed to SymPy's solvers


@dataclass(frozen=True)
class PdeSolution:
    """What :func:`solve_pde` found: ``status``, ``solutions`` (``Eq`` or dicts of
    ``Eq``, free constants ``C1 …``), the SymPy ``method`` and a plain ``message``."""

    status: Status
    solutions: tuple[Any, ...]
    method: str
    message: str


def solve_pde(result: PdeResult) -> PdeSolution:
    """Try to solve the equations of ``result`` with SymPy; say plainly when it cannot.

    In order: no equation (every ``w`` of the ansatz is repeatable); an equation free of
    ``w`` (no ``w`` of the ansatz is repeatable); constant ``w`` (``sp.solve``); one
    joint (ODEs): algebraic equations solved first, then one equation by the
    substitution ``N_R = (n_G)_R`` where rows ``R`` of ``Jᵀ`` are constant (method 1, as in
    :func:`~repik.design.method1.derive_class`), else ``dsolve`` for each unknown in
    turn with the others free (quadrature hints only, so nothing hangs); two joints and
    one unknown: ``pdsolve`` where ``classify_pde`` finds a hint; else ``"cannot"``.
    """
    eqs, u, t = list(result.equations), list(result.unknowns), result.variables
    where = f"w({', '.join(map(str, t))})" if t else "constant w"
    if not eqs:
        return PdeSolution(
            "trivially integrable",
            (),
            "none",
            f"ω ∧ dω vanishes identically: every {where} gives a repeatable inverse",
        )
    if any(not e.has(*u) for e in eqs):
        return PdeSolution(
            "inconsistent",
            (),
            "reduction",
            f"a coefficient of ω ∧ dω is nonzero and free of w: no {where} "
            "gives a repeatable inverse",
        )
    if not result.separated:
        return _cannot(
            "the condition must hold for all the other joints, but √det(JJᵀ) "
            f"mixes them with {list(t)}; repik cannot separate it (choose an ansatz "
            "that contains all or none of the joints det(JJᵀ) depends on)"
        )
    if not t:
        return _solve_algebraic(eqs, u)
    if len(t) == 1:
        return _solve_ode(result, eqs, u, t[0])
    if len(t) == 2:
        return _solve_pde2(eqs, u)
    return _cannot(
        f"w depends on {len(t)} joints; SymPy's pdsolve handles one first-order "
        "PDE in two variables"
    )


def _cannot(message: str, method: str = "none") -> PdeSolution:
    return PdeSolution("cannot", (), method, message)


def _too_large(eqs: Sequence[sp.Expr]) -> PdeSolution | None:
    ops = sum(sp.count_ops(e) for e in eqs)
    if ops <= MAX_SOLVE_OPS:
        return None
    return _cannot(
        f"the equations have {ops} operations, more than {MAX_SOLVE_OPS}; they are "
        "not handed to SymPy's solvers, which would not end"
    )


def _solve_algebraic(eqs: list[sp.Expr], u: list[sp.Expr]) -> PdeSolution:
    if (large := _too_large(eqs)) is not None:
        return large
    solutions = sp.solve(eqs, u, dict=True)
    if not solutions:
        return PdeSolution(
            "inconsistent",
            (),
            "sp.solve",
            f"sp.solve: no constant w satisfies the {len(eqs)} equations",
        )
    found = tuple(tuple(sp.Eq(k, v) for k, v in s.items()) for s in solutions)
    return PdeSolution(
        "solved",
        found,
        "sp.solve",
        f"{len(found)} family(ies) of constant w from {len(eqs)} algebraic equations",
    )


def _solve_ode(
    result: PdeResult, eqs: list[sp.Expr], u: list[sp.Expr], x: sp.Symbol
) -> PdeSolution:
    eqs, u, relations = eliminate(eqs, u, result.arm)
    if any(not e.has(*u) for e in eqs) if u else eqs:
        return PdeSolution(
            "inconsistent",
            tuple(relations),
            "sp.solve + substitution",
            "after solving the algebraic equations a nonzero coefficient free "
            "of w remains: no such w is repeatable",
        )
    if not eqs:
        rest = f"; {', '.join(map(str, u))} free" if u else ""
        return PdeSolution(
            "solved", tuple(relations), "sp.solve", f"the equations are algebraic in w{rest}"
        )
    if len(eqs) > 1:
        return _cannot(
            f"{len(eqs)} first-order ODEs for {len(u)} unknown function(s) "
            f"{', '.join(map(str, u))} remain; dsolve solves one equation for one "
            "unknown, or linear systems, and these are neither"
        )
    if (large := _too_large(eqs)) is not None:
        return large
    (eq,) = eqs
    free = f"{len(u)} unknown functions, solved for one with the others free" if len(u) > 1 else ""
    for attempt in (by_substitution, by_quadrature):
        found = attempt(result, eq, u, x)
        if found is not None:
            solution, method, note = found
            message = "; ".join(m for m in (f"1 equation for {free}" if free else "", note) if m)
            return PdeSolution("solved", (*relations, solution), method, message)
    return _cannot(
        f"dsolve found no usable hint for {sp.sstr(eq)} = 0 in any of {', '.join(map(str, u))}",
        "classify_ode",
    )


def _solve_pde2(eqs: list[sp.Expr], u: list[sp.Expr]) -> PdeSolution:
    if len(eqs) > 1 or len(u) > 1:
        return _cannot(
            f"underdetermined or a system: {len(eqs)} equation(s) for {len(u)} unknown "
            f"functions of two joints; SymPy's pdsolve solves one first-order PDE "
            "for one unknown — fix the others with fixed=… or give an ansatz"
        )
    if (large := _too_large(eqs)) is not None:
        return large
    (eq,), (f,) = eqs, u
    hints = sp.classify_pde(eq, f)
    if not hints:
        return _cannot(
            f"classify_pde finds no hint for {sp.sstr(eq)} = 0 (pdsolve solves "
            "linear first-order PDEs only)",
            "classify_pde",
        )
    method = f"pdsolve ({hints[0]})"
    solved = sp.pdsolve(eq, f, hint=hints[0])
    bad = _residual_at_samples(eq, solved, f)
    if bad is not None:
        return _cannot(
            f"pdsolve returned {sp.sstr(solved)}, which does not satisfy the "
            f"equation (residual {bad:.3g} at a sample point, with the arbitrary "
            "function set to sin); SymPy cannot solve this PDE correctly",
            method,
        )
    return PdeSolution(
        "solved",
        (solved,),
        method,
        "checked at sample points; F is an arbitrary function of the characteristic variable",
    )


def _residual_at_samples(eq: sp.Expr, solved: sp.Eq, f: sp.Expr) -> float | None:
    """The largest ``|residual|`` of ``solved`` at 8 seeded points if above ``1e-8``, else None."""
    rhs = solved.rhs
    for g in rhs.atoms(AppliedUndef) - {f}:
        rhs = rhs.replace(g.func, sp.sin)
    residual = eq.subs(f, rhs).doit()
    rng = random.Random(0)
    worst = 0.0
    variables = sorted(residual.free_symbols, key=sp.default_sort_key)
    for _ in range(8):
        point = {x: rng.uniform(-1.4, 1.4) for x in variables}
        value = complex(residual.evalf(subs=point))
        worst = max(worst, abs(value))
    return worst if not worst <= 1e-8 else None
