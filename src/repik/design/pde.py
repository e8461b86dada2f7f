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
"""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import reduce
from itertools import combinations
from typing import Any, Literal

import sympy as sp
from sympy.core.function import AppliedUndef

from repik._symbolic import generalized_cross
from repik._trig import trig_reduce
from repik.errors import InputError, SymbolicError, UnknownNameError
from repik.inverses.base import GeneralizedInverse
from repik.manipulators.base import Manipulator

Status = Literal["solved", "cannot", "trivially integrable", "inconsistent"]
MAX_JACOBIAN_OPS = 3000  # above this the exact derivation is refused (it would not end)
MAX_SOLVE_OPS = 4000  # equations larger than this are not handed to SymPy's solvers
ODE_HINTS = ("1st_linear", "Bernoulli", "separable", "almost_linear")
ODE_HINTS_QUADRATURE = tuple(f"{h}_Integral" for h in ODE_HINTS)


@dataclass(frozen=True)
class PdeResult:
    """The integrability condition (7)/(8) for ``w(t)``, ``t = variables``.

    ``unknowns`` are the free ``w_i(t)`` (SymPy applied functions; symbols when
    ``t`` is empty); ``w`` (m×1) is ``w`` with the ``fixed`` entries put in; ``n_G``
    (n×1) is eq. (6) with ``n_J = c/√N``. ``equations`` (each ``= 0``) are the distinct
    nonzero reduced coefficients (module docstring); ``separated`` says whether the
    split over the other joints was made. ``text`` shows one equation per line.
    """

    manipulator: str
    desired: str
    variables: tuple[sp.Symbol, ...]
    unknowns: tuple[sp.Expr, ...]
    w: sp.Matrix
    n_G: sp.Matrix
    equations: tuple[sp.Expr, ...]
    separated: bool
    text: str
    _arm: Manipulator = field(repr=False, compare=False)
    _ring: _Ring = field(repr=False, compare=False)
    _polys: tuple[Any, ...] = field(repr=False, compare=False)


@dataclass(frozen=True)
class PdeSolution:
    """What :func:`solve_pde` found: ``status``, ``solutions`` (``Eq`` or dicts of
    ``Eq``, free constants ``C1 …``), the SymPy ``method`` and a plain ``message``."""

    status: Status
    solutions: tuple[Any, ...]
    method: str
    message: str


class _Ring:
    """``QQ[ρ, cos q, sin q, constants, q_prismatic, jets, ∂ρ]`` with the reduction relations."""

    def __init__(
        self,
        q: Sequence[sp.Symbol],
        kinds: Sequence[str],
        exprs: Sequence[sp.Expr],
        t: Sequence[sp.Symbol],
        N: sp.Expr | None = None,
        constants: Sequence[sp.Symbol] = (),
    ) -> None:
        self.q, self.t = tuple(q), tuple(t)
        self.rho, self.N_expr = sp.Dummy("rho"), N
        self.cs = {
            x: (sp.Dummy(f"c{x}"), sp.Dummy(f"s{x}"))
            for x, k in zip(q, kinds, strict=True)
            if k == "R"
        }
        table = {sp.cos(x): c for x, (c, s) in self.cs.items()}
        self.table = {**table, **{sp.sin(x): s for x, (c, s) in self.cs.items()}}
        prepared = [self._prepare(e) for e in exprs]
        self.jets = sorted(
            {a for e in prepared for a in e.atoms(AppliedUndef, sp.Derivative)} | set(constants),
            key=lambda a: (isinstance(a, sp.Derivative), sp.default_sort_key(a)),
        )
        self.jet_gens = {j: sp.Dummy(f"j{k}") for k, j in enumerate(self.jets)}
        number = N is not None and N.is_number
        self.rho_number = sp.sqrt(N) if number else None
        consts, relations = _constants(
            [e.xreplace(self.jet_gens) for e in prepared], self.rho_number
        )
        self.consts = consts
        self.forward = {v: k for k, v in consts.items() if not v.is_Pow}
        self.roots = {(v.base, v.exp.q): k for k, v in consts.items() if v.is_Pow}
        other = sorted(
            {s for e in prepared for s in e.free_symbols}
            - set(q)
            - {self.rho}
            - set(self.table.values())
            - set(consts),
            key=sp.default_sort_key,
        )
        self.drho = [sp.Dummy(f"drho{k}") for k in range(len(q))]
        cs = [g for pair in self.cs.values() for g in pair]
        gens = [
            self.rho,
            *cs[0::2],
            *cs[1::2],
            *consts,
            *(x for x in q if x not in self.cs),
            *self.jet_gens.values(),
            *other,
            *self.drho,
        ]
        self.R, *_ = sp.ring(gens, sp.QQ)
        self.g = dict(zip(gens, self.R.gens, strict=True))
        self.relations = [self.R(c**2 + s**2 - 1) for c, s in self.cs.values()]
        self.relations += [self.R(r) for r in relations]
        self.N = self.reduce(self.to_poly(N)) if N is not None else None
        if self.N is not None:
            self.relations.insert(0, self.g[self.rho] ** 2 - self.N)

    def _prepare(self, expr: sp.Expr) -> sp.Expr:
        expr = sp.sympify(expr)
        expr = expr.xreplace({f: sp.Rational(f) for f in expr.atoms(sp.Float)})
        return sp.expand_trig(expr).xreplace(self.table)

    def fraction(self, expr: sp.Expr) -> tuple[Any, Any]:
        """``expr`` as ``(numerator, denominator)`` ring elements; SymbolicError if impossible."""
        prepared = self._prepare(expr)
        if self.rho_number is not None:
            prepared = prepared.replace(self._is_rho, lambda e: self.rho ** (2 * e.exp))
        elif self.N_expr is not None:
            prepared = prepared.replace(_is_root, self._root)
        prepared = prepared.xreplace(self.jet_gens).xreplace(self.forward)
        prepared = prepared.replace(_is_constant_root, self._constant_root)
        num, den = sp.fraction(sp.together(prepared))
        try:
            return self.R(num), self.R(den)
        except (ValueError, sp.polys.polyerrors.CoercionFailed):
            raise SymbolicError(f"cannot write {expr} as a trigonometric polynomial") from None

    def _is_rho(self, e: sp.Expr) -> bool:
        return bool(e.is_Pow and e.base == self.N_expr and e.exp.is_Rational and e.exp.q == 2)

    def _constant_root(self, power: sp.Pow) -> sp.Expr:
        base, e = power.as_base_exp()
        key = (base, e.q)
        if key not in self.roots:
            raise SymbolicError(f"constant {power} was not seen when the ring was built")
        return self.roots[key] ** e.p

    def to_poly(self, expr: sp.Expr) -> Any:
        num, den = self.fraction(expr)
        if den != 1:
            raise SymbolicError(f"expected a trigonometric polynomial, got {expr}")
        return num

    def _root(self, power: sp.Pow) -> sp.Expr:
        """``√B → ρ`` when ``B = κN`` (κ a positive rational); other roots are refused."""
        base, e = power.as_base_exp()
        num, den = sp.fraction(sp.together(base))
        assert self.N is not None
        b_num, b_den = self.R(num).rem(self.relations[1:]), self.R(den).rem(self.relations[1:])
        for kappa in (b_num.LC / self.N.LC,) if b_num else ():
            if kappa > 0 and (b_num - b_den * self.N * kappa).rem(self.relations[1:]) == 0:
                return sp.sqrt(sp.Rational(kappa.numerator, kappa.denominator)) ** (
                    2 * e
                ) * self.rho ** (2 * e)
        raise SymbolicError(f"cannot relate √({base}) to √N = √({self.N_expr})")

    def reduce(self, p: Any) -> Any:
        return p.rem(self.relations)

    def d(self, p: Any, k: int) -> Any:
        """``∂p/∂q_k`` (``∂ρ/∂q_k`` is the generator ``drho_k``)."""
        x = self.q[k]
        out = p.diff(self.g[self.rho]) * self.g[self.drho[k]]
        if x in self.cs:
            c, s = (self.g[v] for v in self.cs[x])
            out += p.diff(s) * c - p.diff(c) * s
        elif x in self.g:
            out += p.diff(self.g[x])
        for jet, gen in self.jet_gens.items():
            if isinstance(jet, AppliedUndef) and x in jet.args:
                out += p.diff(self.g[gen]) * self.g[self.jet_gens[jet.diff(x)]]
        return out

    def to_expr(self, p: Any) -> sp.Expr:
        back: dict[sp.Expr, sp.Expr] = {g: j for j, g in self.jet_gens.items()}
        back.update({v: k for k, v in self.table.items()})
        if self.N_expr is not None:
            back[self.rho] = sp.sqrt(self.N_expr)
        back.update(self.consts)
        return sp.sympify(p.as_expr()).xreplace(back)


def _is_root(e: sp.Expr) -> bool:
    return bool(e.is_Pow and not e.base.is_number and e.exp.is_Rational and e.exp.q == 2)


def _is_constant_root(e: sp.Expr) -> bool:
    return bool(e.is_Pow and e.base.is_Rational and e.exp.is_Rational and not e.exp.is_Integer)


def _constants(
    exprs: Sequence[sp.Expr], skip: sp.Expr | None
) -> tuple[dict[sp.Dummy, sp.Expr], list[sp.Expr]]:
    """Generators for the irrational constants and their relations (``ρᵈ = b``, circles)."""
    consts: dict[sp.Dummy, sp.Expr] = {}
    relations: list[sp.Expr] = []
    for power in sorted({p for e in exprs for p in e.atoms(sp.Pow)}, key=sp.default_sort_key):
        b, x = power.as_base_exp()
        if b.is_Rational and x.is_Rational and not x.is_Integer:
            root = b ** sp.Rational(1, x.q)
            if root != skip and root not in consts.values():
                consts[gen := sp.Dummy(f"root_{b}_{x.q}")] = root
                relations.append(gen**x.q - b)
    atoms = {a for e in exprs for a in e.atoms(sp.Function, sp.NumberSymbol) if a.is_number}
    for atom in sorted(atoms, key=sp.default_sort_key):
        consts[sp.Dummy(str(atom))] = atom
    return consts, relations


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
    base = _Ring(q, manipulator.joint_kinds, [*J, *c], ())  # no ρ yet: computes N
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
    ring = _Ring(q, manipulator.joint_kinds, [*J, *c, *w_d, *w, *jets], t, N, symbols)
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


def _condition(ring: _Ring, nG: sp.Matrix) -> tuple[tuple[Any, ...], bool]:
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
        F = 2 * rho * _drop(E, drho) + sum((dN[k] * E.diff(drho[k]) for k in range(n)), ring.R(0))
        remainders.append(ring.reduce(F))
    y_gens, separated = _split_generators(ring)
    polys: set[Any] = set()
    for F in remainders:
        for part in _split(F, y_gens, ring) if separated else [F]:
            if part:
                polys.add(_normalise(part, ring))
    return tuple(sorted(polys, key=lambda p: (len(p), str(p)))), separated


def _drop(p: Any, gens: Sequence[Any]) -> Any:
    """``p`` with the generators ``gens`` set to zero."""
    R = p.ring
    idx = {R.gens.index(g) for g in gens}
    return R({mon: co for mon, co in p.items() if all(mon[i] == 0 for i in idx)})


def _split_generators(ring: _Ring) -> tuple[list[Any], bool]:
    """The ring generators of the joints outside the ansatz (``ρ`` among them where valid)."""
    y = [x for x in ring.q if x not in ring.t]
    gens = [ring.g[v] for x in y for v in (ring.cs.get(x) or (x,)) if v in ring.g]
    assert ring.N_expr is not None
    support = ring.N_expr.free_symbols
    if not support:
        return gens, True
    if support & set(ring.t):
        return gens, not (support & set(y))
    if _is_square(ring.N_expr, ring.q):
        return gens, False
    return [ring.g[ring.rho], *gens], True


def _is_square(N: sp.Expr, q: Sequence[sp.Symbol]) -> bool:
    """Whether ``N`` may be a square of a rational function (tangent half-angle test)."""
    u = {x: sp.Dummy(f"u{x}") for x in q}
    half = {sp.cos(x): (1 - u[x] ** 2) / (1 + u[x] ** 2) for x in q}
    half.update({sp.sin(x): 2 * u[x] / (1 + u[x] ** 2) for x in q})
    num, den = sp.fraction(sp.together(sp.expand_trig(N).xreplace(half)))
    for part in (num, den):
        constant, factors = sp.factor_list(part)
        if any(k % 2 for _, k in factors) or (part is num and constant < 0):
            return False
    return True


def _split(p: Any, y_gens: Sequence[Any], ring: _Ring) -> list[Any]:
    """Coefficients of ``p`` at each monomial in ``y_gens``."""
    R = p.ring
    idx = [R.gens.index(g) for g in y_gens]
    groups: dict[tuple[int, ...], dict[tuple[int, ...], Any]] = {}
    for mon, co in p.items():
        key = tuple(mon[i] for i in idx)
        rest = tuple(0 if i in idx else e for i, e in enumerate(mon))
        groups.setdefault(key, {})[rest] = co
    return [R(terms) for terms in groups.values()]


def _normalise(p: Any, ring: _Ring) -> Any:
    """``p`` divided by the gcd of its coefficients in the jets, reduced and made monic."""
    jets = [ring.g[g] for g in ring.jet_gens.values()]
    groups = _split(p, jets, ring) if jets else [p]
    g = reduce(lambda a, b: a.gcd(b), groups)
    return ring.reduce(p.exquo(g)).monic() if g != 0 else p.monic()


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
    arm, ring, t = result._arm, result._ring, set(result.variables)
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
        values = _jet_values(ring, subs)
    except SymbolicError:  # other constants or functions than the ring's: reduce in SymPy
        return all(_residual_vanishes(e.subs(subs).doit(), arm) for e in result.equations)
    return all(ring.reduce(_evaluate(p, values, ring)) == 0 for p in result._polys)


def _residual_vanishes(residual: sp.Expr, arm: Manipulator) -> bool:
    reduced = _reduced(sp.fraction(sp.together(residual))[0], arm.symbols)
    if reduced is None:
        raise SymbolicError(f"satisfies: cannot reduce the residual {residual}")
    return bool(reduced == 0)


def _jet_values(ring: _Ring, w: Mapping[sp.Expr, sp.Expr]) -> tuple[dict[Any, Any], Any]:
    """Numerators of the jets of ``w`` over one denominator ``2N b²`` (``ρ``-free)."""
    fractions = {u: ring.fraction(value) for u, value in w.items()}
    rho = ring.g[ring.rho]
    for u, (num, den) in fractions.items():
        den = ring.reduce(den)
        conj = _drop(den, [rho]) - (den - _drop(den, [rho]))  # p − qρ for den = p + qρ
        fractions[u] = ring.reduce(num * conj), ring.reduce(den * conj)
    b = reduce(lambda x, y: x.lcm(y), [den for _, den in fractions.values()])
    assert ring.N is not None
    two_N = 2 * ring.N
    values: dict[Any, Any] = {}
    for u, (num, den) in fractions.items():
        a = num * b.exquo(den)
        values[ring.g[ring.jet_gens[u]]] = a * two_N * b
        for k, x in enumerate(ring.q):
            if isinstance(u, AppliedUndef) and x in u.args:
                da, drho = ring.d(a, k), ring.g[ring.drho[k]]
                A0, Ak = _drop(da, [drho]), da.diff(drho)
                db = ring.d(b, k)
                value = two_N * (A0 * b - a * db) + rho * Ak * ring.d(ring.N, k) * b
                values[ring.g[ring.jet_gens[u.diff(x)]]] = value
    return values, two_N * b**2


def _evaluate(p: Any, jets: tuple[dict[Any, Any], Any], ring: _Ring) -> Any:
    """``p`` at the jet values, times the denominator to the largest jet degree of ``p``."""
    values, den = jets
    R = p.ring
    index = {R.gens.index(g): v for g, v in values.items()}
    degree = max(sum(mon[i] for i in index) for mon in p)
    out = R(0)
    for mon, co in p.items():
        rest = R({tuple(0 if i in index else e for i, e in enumerate(mon)): co})
        d = sum(mon[i] for i in index)
        for i, e in ((i, mon[i]) for i in index if mon[i]):
            rest *= index[i] ** e
        out += rest * den ** (degree - d)
    return out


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
    eqs, u, relations = _eliminate(eqs, u, result._arm)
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
    for attempt in (_by_substitution, _by_quadrature):
        found = attempt(result, eq, u, x)
        if found is not None:
            solution, method, note = found
            message = "; ".join(m for m in (f"1 equation for {free}" if free else "", note) if m)
            return PdeSolution("solved", (*relations, solution), method, message)
    return _cannot(
        f"dsolve found no usable hint for {sp.sstr(eq)} = 0 in any of {', '.join(map(str, u))}",
        "classify_ode",
    )


def _eliminate(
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
            sp.fraction(g)[0] for g in substituted if _reduced(sp.fraction(g)[0], arm.symbols) != 0
        ]


_X = sp.Dummy("x")


def _jet_dummies(expr: sp.Expr) -> dict[sp.Expr, sp.Dummy]:
    return {f: sp.Dummy() for f in expr.atoms(sp.Derivative, AppliedUndef)}


def _reduced(expr: sp.Expr, q: Sequence[sp.Symbol]) -> sp.Expr | None:
    """:func:`trig_reduce` with the unknown functions and their derivatives as symbols."""
    dummies = _jet_dummies(expr)
    plain = expr.xreplace(dummies)
    others = sorted(plain.free_symbols - set(q), key=sp.default_sort_key)  # constants: generators
    reduced = trig_reduce(plain, (*q, *others))
    return (
        None
        if reduced is None
        else sp.expand(reduced.xreplace({v: k for k, v in dummies.items()}))
    )


def _explicit(expr: sp.Expr, x: sp.Symbol) -> bool:
    """Whether ``expr`` depends on ``x`` other than through the unknown functions."""
    return x in expr.xreplace(_jet_dummies(expr)).free_symbols


def _by_substitution(
    result: PdeResult, eq: sp.Expr, u: list[sp.Expr], x: sp.Symbol
) -> tuple[sp.Eq, str, str] | None:
    """Method 1's route: unknowns ``N = (n_G)_R`` where rows ``R`` of ``Jᵀ`` are constant."""
    arm = result._arm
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
        new = _reduced(sp.fraction(new)[0], arm.symbols)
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


def _by_quadrature(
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
