"""The exact polynomial ring behind :mod:`repik.design.pde` and its jet machinery.

:class:`JetRing` is ``QQ[ρ, cos q_i, sin q_i, constants, prismatic q_i, jets, ∂ρ/∂q_k]``
with the relations ``cos² + sin² = 1``, ``ρ² = N`` (``N = det(JJᵀ)``) and those of the
irrational constants; it turns SymPy expressions into ring elements, differentiates
them (``∂ρ/∂q_k`` a generator, ``∂w_i`` through the jets ``∂w_i/∂t_k``) and reduces
them to a canonical remainder (module docstring of :mod:`repik.design.pde`). Also here:
the helpers of the derivation (:func:`drop`, :func:`split`, :func:`normalise`, and
:func:`is_square`: whether ``ρ`` is rational), the jets of a candidate ``w`` over one
denominator for :func:`~repik.design.pde.satisfies` (:func:`jet_values`,
:func:`evaluate`), and :func:`trig_reduce_jets`, the SymPy-side reduction with the jets
as symbols.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import reduce
from typing import Any

import sympy as sp
from sympy.core.function import AppliedUndef

from repik._trig import trig_reduce
from repik.errors import SymbolicError


class JetRing:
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


def drop(p: Any, gens: Sequence[Any]) -> Any:
    """``p`` with the generators ``gens`` set to zero."""
    R = p.ring
    idx = {R.gens.index(g) for g in gens}
    return R({mon: co for mon, co in p.items() if all(mon[i] == 0 for i in idx)})


def is_square(N: sp.Expr, q: Sequence[sp.Symbol]) -> bool:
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


def split(p: Any, y_gens: Sequence[Any], ring: JetRing) -> list[Any]:
    """Coefficients of ``p`` at each monomial in ``y_gens``."""
    R = p.ring
    idx = [R.gens.index(g) for g in y_gens]
    groups: dict[tuple[int, ...], dict[tuple[int, ...], Any]] = {}
    for mon, co in p.items():
        key = tuple(mon[i] for i in idx)
        rest = tuple(0 if i in idx else e for i, e in enumerate(mon))
        groups.setdefault(key, {})[rest] = co
    return [R(terms) for terms in groups.values()]


def normalise(p: Any, ring: JetRing) -> Any:
    """``p`` divided by the gcd of its coefficients in the jets, reduced and made monic."""
    jets = [ring.g[g] for g in ring.jet_gens.values()]
    groups = split(p, jets, ring) if jets else [p]
    g = reduce(lambda a, b: a.gcd(b), groups)
    return ring.reduce(p.exquo(g)).monic() if g != 0 else p.monic()


def jet_values(ring: JetRing, w: Mapping[sp.Expr, sp.Expr]) -> tuple[dict[Any, Any], Any]:
    """Numerators of the jets of ``w`` over one denominator ``2N b²`` (``ρ``-free)."""
    fractions = {u: ring.fraction(value) for u, value in w.items()}
    rho = ring.g[ring.rho]
    for u, (num, den) in fractions.items():
        den = ring.reduce(den)
        conj = drop(den, [rho]) - (den - drop(den, [rho]))  # p − qρ for den = p + qρ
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
                A0, Ak = drop(da, [drho]), da.diff(drho)
                db = ring.d(b, k)
                value = two_N * (A0 * b - a * db) + rho * Ak * ring.d(ring.N, k) * b
                values[ring.g[ring.jet_gens[u.diff(x)]]] = value
    return values, two_N * b**2


def evaluate(p: Any, jets: tuple[dict[Any, Any], Any], ring: JetRing) -> Any:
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


def jet_dummies(expr: sp.Expr) -> dict[sp.Expr, sp.Dummy]:
    return {f: sp.Dummy() for f in expr.atoms(sp.Derivative, AppliedUndef)}


def trig_reduce_jets(expr: sp.Expr, q: Sequence[sp.Symbol]) -> sp.Expr | None:
    """:func:`trig_reduce` with the unknown functions and their derivatives as symbols."""
    dummies = jet_dummies(expr)
    plain = expr.xreplace(dummies)
    others = sorted(plain.free_symbols - set(q), key=sp.default_sort_key)  # constants: generators
    reduced = trig_reduce(plain, (*q, *others))
    return (
        None
        if reduced is None
        else sp.expand(reduced.xreplace({v: k for k, v in dummies.items()}))
    )
