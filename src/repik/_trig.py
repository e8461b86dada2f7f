"""An exact zero test for trigonometric-rational expressions in the joints.

:func:`trig_reduce` writes an expression as a ratio of polynomials over the rationals
in ``q_i``, ``sin q_i``, ``cos q_i`` and constant atoms, and reduces the numerator
modulo the circle relations. A zero remainder proves the expression vanishes
identically (no general simplification is needed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import sympy as sp
from sympy.simplify.fu import TR8

MAX_MULTIPLE = 64  # largest n in cos(n β) expanded for rational angle shifts

_RECIPROCAL = (
    (sp.tan, lambda a: sp.sin(a) / sp.cos(a)),
    (sp.cot, lambda a: sp.cos(a) / sp.sin(a)),
    (sp.sec, lambda a: 1 / sp.cos(a)),
    (sp.csc, lambda a: 1 / sp.sin(a)),
)


def trig_reduce(expr: sp.Expr, q: Sequence[sp.Symbol]) -> sp.Expr | None:
    """A reduced form of ``expr``: 0 only if it vanishes identically; ``None`` if not applicable.

    After expanding sums and multiples of angles, ``expr`` is a ratio of polynomials
    over ``QQ`` in ``q_i, s_i = sin q_i, c_i = cos q_i`` and constant atoms (``sin κ,
    cos κ``, roots of rationals, ``π``, ...). The numerator is reduced modulo the
    Gröbner basis ``{c_i² + s_i² − 1, cos²κ + sin²κ − 1, ρᵈ − b}`` (exact, sparse
    arithmetic), then written as sines and cosines of integer combinations of the joints.
    A nonzero remainder may still vanish through an unknown relation between constants;
    the sampling in :func:`check_symbolic` then reports "undecided". ``None`` when
    ``expr`` is not of this kind (e.g. ``sin(q1/2)``, ``log q1``).
    """
    expr = sp.sympify(expr)
    for function, rewrite in _RECIPROCAL:
        expr = expr.replace(function, rewrite)
    expr = expr.xreplace({f: sp.Rational(f) for f in expr.atoms(sp.Float)})
    expr, angle = _rational_angles(expr)
    expr = sp.expand_trig(expr)
    table: dict[sp.Expr, sp.Dummy] = {}
    relations: list[sp.Expr] = []
    angles = sorted(_constant_angles(expr), key=sp.default_sort_key)
    for x in (*q, *angle, *angles):
        c, s = sp.Dummy(f"c_{x}"), sp.Dummy(f"s_{x}")
        table.update({sp.cos(x): c, sp.sin(x): s})
        relations.append(c**2 + s**2 - 1)
    numerator, denominator = sp.fraction(sp.together(expr.xreplace(table)))
    forward, backward = _constant_atoms(numerator, relations)
    numerator = numerator.xreplace(forward)
    gens = (*table.values(), *backward, *q, *angle)  # lex order: c² leads c² + s² − 1
    if not numerator.is_polynomial(*gens):
        return None
    ring = sp.ring(gens, sp.QQ)[0]
    try:
        remainder = ring(numerator).rem([ring(r) for r in relations])
    except (ValueError, sp.polys.polyerrors.CoercionFailed):
        return None
    if remainder == 0:
        return sp.Integer(0)
    back = {**{v: k for k, v in table.items()}, **backward}
    result = sp.expand(TR8(remainder.as_expr().xreplace(back))) / denominator.xreplace(back)
    return result.xreplace(angle) if angle else result


def _rational_angles(expr: sp.Expr) -> tuple[sp.Expr, dict[sp.Dummy, sp.Rational]]:
    """Rational shifts ``ρ_j`` of trigonometric arguments as ``n_j β``, ``β = gcd(ρ)``.

    Then ``cos ρ_j`` are polynomials in ``cos β, sin β``, whose only relation over
    ``QQ`` is the circle (``e^{iβ}`` is transcendental), so the reduction stays exact.
    Skipped (empty mapping) when some ``|n_j|`` would exceed :data:`MAX_MULTIPLE`.
    """
    shifts = set()
    for f in expr.atoms(sp.sin, sp.cos):
        shift = f.args[0].as_coeff_Add()[0]
        if shift.is_Rational and shift != 0:
            shifts.add(shift)
    if not shifts:
        return expr, {}
    base = sp.Rational(math.gcd(*[r.p for r in shifts]), math.lcm(*[r.q for r in shifts]))
    if max(abs(r / base) for r in shifts) > MAX_MULTIPLE:
        return expr, {}
    beta = sp.Dummy("beta")

    def shifted(f: sp.Expr) -> sp.Expr:
        shift, rest = f.args[0].as_coeff_Add()
        return f.func(rest + shift / base * beta) if shift in shifts else f

    return expr.replace(lambda e: isinstance(e, sp.sin | sp.cos), shifted), {beta: base}


def _constant_angles(expr: sp.Expr) -> set[sp.Expr]:
    """The numeric arguments ``κ`` of ``sin κ`` and ``cos κ`` in ``expr``."""
    return {f.args[0] for f in expr.atoms(sp.sin, sp.cos) if f.args[0].is_number}


def _constant_atoms(
    expr: sp.Expr, relations: list[sp.Expr]
) -> tuple[dict[sp.Expr, sp.Expr], dict[sp.Dummy, sp.Expr]]:
    """Substitutions for the irrational constants of ``expr`` and their inverse.

    ``b^(p/d)`` (``b`` rational) becomes ``ρ^p`` with ``ρᵈ − b`` appended to
    ``relations``; any other irrational constant (``π``, ``log 2``) a free generator.
    """
    forward: dict[sp.Expr, sp.Expr] = {}
    backward: dict[sp.Dummy, sp.Expr] = {}
    root_of: dict[tuple[sp.Expr, int], sp.Dummy] = {}
    for power in expr.atoms(sp.Pow):
        base, exponent = power.as_base_exp()
        if base.is_Rational and exponent.is_Rational and not exponent.is_Integer:
            key = (base, int(exponent.q))
            if key not in root_of:
                root_of[key] = rho = sp.Dummy(f"root{key[1]}_{base}")
                backward[rho] = base ** sp.Rational(1, key[1])
                relations.append(rho ** key[1] - base)
            forward[power] = root_of[key] ** int(exponent.p)
    for atom in expr.xreplace(forward).atoms(sp.Function, sp.NumberSymbol):
        if atom.is_number:
            forward[atom] = generator = sp.Dummy(str(atom))
            backward[generator] = atom
    return forward, backward
