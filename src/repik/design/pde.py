"""Method 1 beyond the example: the integrability PDE (7)/(8) for ``w`` under an ansatz.

For an ``r = 1`` arm every inverse is ``G = G_d + n_J wᵀ`` (eq. (5), ``G_d = J⁺`` by
default) and a null vector of ``Gᵀ`` is ``n_G = Jᵀ(w_d + w) − n_J`` with
``w_d = G_dᵀn_J`` (eq. (6); eq. (19) for the PPR arm). ``G`` is repeatable iff
``ω = n_G·dq`` is integrable, ``ω ∧ dω = 0`` (eq. (7); ``n_G·(∇×n_G) = 0`` for ``n = 3``,
eq. (8)). With ``w = w(t)``, ``t`` the joints of the ansatz, this is a first-order PDE
system for the ``m`` functions ``w_i(t)`` (an ODE system for one joint).

Exactness. ``n_J = c/ρ`` with ``c`` the generalized cross product of the rows of ``J``
and ``ρ = √N``, ``N = c·c = det(JJᵀ)``. The condition is computed for
``ρD·n_G`` (``D`` the common denominator of ``w_d``; a nonzero factor scales ``ω ∧ dω``
by its square) as a polynomial in ``cos q_i, sin q_i``, prismatic ``q_i``, ``ρ`` and the
jets ``w_i, ∂w_i/∂t_k`` over ``QQ``, with ``∂ρ = ∂N/(2ρ)`` cleared by a factor ``2ρ``,
and reduced modulo ``cos² + sin² = 1`` and ``ρ² = N`` (a Gröbner basis, so the
remainder is canonical: zero iff the condition vanishes identically). The condition
must hold for every value of the joints ``y`` outside the ansatz, so the remainder
is split into the coefficients of its monomials in ``cos y, sin y, y`` (independent
functions after the reduction), with ``ρ`` one of them when ``N`` depends on ``y``
only and is not a square; if ``N`` depends on ``t`` and ``y`` both, no split is made.
Each coefficient is divided by the gcd of its jet coefficients and made monic.

Here: the derivation (:func:`integrability_pde`) and the exact check of a candidate
``w`` (:func:`satisfies`). The ring and its reduction are in :mod:`repik.design._jets`;
:class:`PdeResult`, re-exported here, is in :mod:`repik.design.pde_result`, and
:func:`solve_pde` and :class:`PdeSolution`, re-exported too, are in
:mod:`repik.design.pde_solve`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import reduce
from itertools import combinations
from typing import Any

import sympy as sp

from repik._symbolic import generalized_cross
from repik._trig import trig_reduce
from repik.design._jets import (
    JetRing,
    drop,
    evaluate,
    is_square,
    jet_values,
    normalise,
    split,
    trig_reduce_jets,
)
from repik.design.pde_result import PdeResult
from repik.design.pde_solve import PdeSolution, solve_pde
from repik.errors import InputError, SymbolicError, UnknownNameError
from repik.inverses.base import GeneralizedInverse
from repik.manipulators.base import Manipulator

__all__ = ["PdeResult", "PdeSolution", "integrability_pde", "satisfies", "solve_pde"]

MAX_JACOBIAN_OPS = 3000  # above this the exact derivation is refused (it would not end)


def integrability_pde(
    manipulator: Manipulator,
    depends_on: Sequence[str | int] | str = (),
    *,
    desired: GeneralizedInverse | None = None,
    fixed: Mapping[str | int, sp.Expr | str | float] | None = None,
) -> PdeResult:
    """The condition (7)/(8) on ``w(t)`` for ``G = G_d + n_J wᵀ`` (see the module docstring).

    ``depends_on``: the joints ``t`` that ``w`` may depend on, as ``"q1" … "qn"``, the
    arm's joint names or 0-based indices (empty: ``w`` constant). ``desired``: ``G_d``
    with a symbolic form (default: the pseudoinverse, ``w_d = 0``). ``fixed``: chosen
    entries of ``w`` (``{"w2": 0}`` or ``{1: 0}``), expressions in ``t``.
    """
    if not isinstance(manipulator, Manipulator):
        raise InputError(
            f"manipulator must be a repik Manipulator, got {type(manipulator).__name__}"
        )
    if manipulator.r != 1:
        raise InputError(f"integrability_pde needs r = n − m = 1, got r = {manipulator.r}")
    m = manipulator.m
    q = manipulator.symbols
    t = _variables(manipulator, depends_on)
    kin = manipulator.symbolic()
    J = kin.J.applyfunc(sp.expand)
    if sp.count_ops(J) > MAX_JACOBIAN_OPS:
        raise SymbolicError(
            f"{manipulator.name}: J has {sp.count_ops(J)} operations, more than "
            f"{MAX_JACOBIAN_OPS}; the exact derivation would not end"
        )
    w_fixed = _fixed(fixed, m, t)
    c = generalized_cross(J.T).applyfunc(sp.expand)
    base = JetRing(q, manipulator.joint_kinds, [*J, *c], ())  # no ρ yet: computes N
    N = trig_reduce(
        base.to_expr(base.reduce(sum((base.to_poly(x) ** 2 for x in c), base.R(0)))), q
    )
    assert N is not None
    rho = sp.sqrt(N)
    w_d = _w_d(desired, manipulator, c / rho)
    unknowns = tuple(
        (sp.Function(f"w{i + 1}")(*t) if t else sp.Symbol(f"w{i + 1}", real=True))
        for i in range(m)
        if i not in w_fixed
    )
    free = iter(unknowns)
    w = sp.Matrix([w_fixed[i] if i in w_fixed else next(free) for i in range(m)])
    n_G = J.T * (w_d + w) - c / rho  # eq. (6)
    jets = [*unknowns, *(u.diff(x) for u in unknowns if t for x in t)]
    symbols = [] if t else unknowns
    ring = JetRing(q, manipulator.joint_kinds, [*J, *c, *w_d, *w, *jets], t, N, symbols)
    polys, separated = _condition(ring, J.T * (w_d + w) * rho - c)
    equations = tuple(ring.to_expr(p) for p in polys)
    label = "pseudoinverse" if desired is None else repr(desired)
    text = "\n".join(f"{sp.sstr(e)} = 0" for e in equations) or "0 = 0 (no condition)"
    return PdeResult(
        manipulator.name,
        label,
        t,
        unknowns,
        w,
        n_G,
        equations,
        separated,
        text,
        manipulator,
        ring,
        polys,
    )


def _condition(ring: JetRing, nG: sp.Matrix) -> tuple[tuple[Any, ...], bool]:
    """The reduced, split, normalised coefficients of ``ω ∧ dω`` for ``ρD n_G``."""
    fractions = [ring.fraction(e) for e in nG]
    D = reduce(lambda a, b: a.lcm(b), [den for _, den in fractions])
    vec = [num * D.exquo(den) for num, den in fractions]
    n = len(vec)
    d = [[ring.d(v, k) for k in range(n)] for v in vec]
    assert ring.N is not None
    dN = [ring.d(ring.N, k) for k in range(n)]
    rho, drho = ring.g[ring.rho], [ring.g[g] for g in ring.drho]
    remainders = []
    for a, b, c in combinations(range(n), 3):
        E = (
            vec[a] * (d[c][b] - d[b][c])
            + vec[b] * (d[a][c] - d[c][a])
            + vec[c] * (d[b][a] - d[a][b])
        )
        F = 2 * rho * drop(E, drho) + sum((dN[k] * E.diff(drho[k]) for k in range(n)), ring.R(0))
        remainders.append(ring.reduce(F))
    y_gens, separated = _split_generators(ring)
    polys: set[Any] = set()
    for F in remainders:
        for part in split(F, y_gens, ring) if separated else [F]:
            if part:
                polys.add(normalise(part, ring))
    return tuple(sorted(polys, key=lambda p: (len(p), str(p)))), separated


def _split_generators(ring: JetRing) -> tuple[list[Any], bool]:
    """The ring generators of the joints outside the ansatz (``ρ`` among them where valid)."""
    y = [x for x in ring.q if x not in ring.t]
    gens = [ring.g[v] for x in y for v in (ring.cs.get(x) or (x,)) if v in ring.g]
    assert ring.N_expr is not None
    support = ring.N_expr.free_symbols
    if not support:
        return gens, True
    if support & set(ring.t):
        return gens, not (support & set(y))
    if is_square(ring.N_expr, ring.q):
        return gens, False
    return [ring.g[ring.rho], *gens], True


def _variables(arm: Manipulator, depends_on: Sequence[str | int] | str) -> tuple[sp.Symbol, ...]:
    items = [depends_on] if isinstance(depends_on, str | int) else list(depends_on)
    q, names = arm.symbols, {str(s): k for k, s in enumerate(arm.symbols)}
    names.update({name: k for k, name in enumerate(arm.joint_names)})
    out: list[int] = []
    for item in items:
        if isinstance(item, bool) or not isinstance(item, str | int):
            raise InputError(f"depends_on: expected joint names or indices, got {item!r}")
        if isinstance(item, int):
            if not 0 <= item < arm.n:
                raise InputError(f"depends_on: index {item} out of range 0 … {arm.n - 1}")
            k = item
        elif item in names:
            k = names[item]
        else:
            raise UnknownNameError("joint in depends_on", item, names)
        if k in out:
            raise InputError(f"depends_on: joint {q[k]} given twice")
        out.append(k)
    return tuple(q[k] for k in sorted(out))


def _fixed(
    fixed: Mapping[str | int, Any] | None, m: int, t: Sequence[sp.Symbol]
) -> dict[int, sp.Expr]:
    out: dict[int, sp.Expr] = {}
    names = {f"w{i + 1}": i for i in range(m)}
    for key, value in (fixed or {}).items():
        i = names.get(key) if isinstance(key, str) else key if isinstance(key, int) else None
        if i is None or isinstance(key, bool) or not 0 <= i < m:
            raise UnknownNameError("entry of w in fixed", key, names)
        try:
            expr = sp.sympify(
                value, locals={str(x): x for x in t}, strict=isinstance(value, float)
            )
        except (sp.SympifyError, TypeError):
            raise InputError(f"fixed[{key!r}]: not an expression: {value!r}") from None
        if not expr.free_symbols <= set(t):
            raise InputError(f"fixed[{key!r}] = {expr} may depend on {list(t)} only")
        out[i] = expr
    if len(out) == m:
        raise InputError(f"fixed: all {m} entries of w are fixed; leave at least one unknown")
    return out


def _w_d(desired: GeneralizedInverse | None, arm: Manipulator, n_J: sp.Matrix) -> sp.Matrix:
    """``w_d = G_dᵀ n_J`` (m×1; zero for the pseudoinverse)."""
    if desired is None:
        return sp.zeros(arm.m, 1)
    if not isinstance(desired, GeneralizedInverse):
        raise InputError(f"desired must be a GeneralizedInverse, got {type(desired).__name__}")
    if desired.manipulator is not arm and (
        (desired.n, desired.m) != (arm.n, arm.m)
        or (desired.manipulator.symbolic().J - arm.symbolic().J).applyfunc(sp.expand)
        != sp.zeros(arm.m, arm.n)
    ):
        raise InputError(f"desired: {desired!r} is an inverse of another arm than {arm.name}")
    try:
        G_d = desired.symbolic()
    except SymbolicError as error:
        raise SymbolicError(
            f"desired: {desired!r} has no symbolic form ({error}); "
            "integrability_pde needs G_d as a SymPy matrix"
        ) from None
    return (G_d.T * n_J).applyfunc(sp.cancel)


def satisfies(result: PdeResult, w: sp.Matrix | Sequence[sp.Expr]) -> bool:
    """Whether ``w`` (m entries, SymPy in ``result.variables``) solves every equation exactly.

    The jets of ``w`` are put into the equations' polynomials over a common denominator
    and the numerator is reduced as in the derivation (module docstring): ``True`` is a
    proof, ``False`` a nonzero canonical remainder. ``√`` of a multiple of ``det(JJᵀ)``
    is allowed in ``w``.
    """
    arm, ring, t = result.arm, result.ring, set(result.variables)
    w = sp.Matrix(list(w))
    if w.shape != (arm.m, 1):
        raise InputError(f"w must have {arm.m} entries, got {w.shape[0]}")
    if w.free_symbols & set(arm.symbols) - t:
        raise InputError(f"w may depend on {sorted(map(str, t))} only (the ansatz of result)")
    free = [i for i in range(arm.m) if result.w[i] in result.unknowns]
    if any(sp.simplify(result.w[i] - w[i]) != 0 for i in range(arm.m) if i not in free):
        return False
    subs = {result.w[i]: w[i] for i in free}
    try:
        values = jet_values(ring, subs)
    except SymbolicError:  # other constants or functions than the ring's: reduce in SymPy
        return all(_residual_vanishes(e.subs(subs).doit(), arm) for e in result.equations)
    return all(ring.reduce(evaluate(p, values, ring)) == 0 for p in result.polynomials)


def _residual_vanishes(residual: sp.Expr, arm: Manipulator) -> bool:
    reduced = trig_reduce_jets(sp.fraction(sp.together(residual))[0], arm.symbols)
    if reduced is None:
        raise SymbolicError(f"satisfies: cannot reduce the residual {residual}")
    return bool(reduced == 0)
