"""The gradient field ``V(q)`` of an augmented or designed inverse as straight-line C.

From the value tables of :func:`repik.fast.tables.product_field` (the numbers the
compiled kernels read, :mod:`repik.fast._tables` explains them): per joint ``j`` the
Legendre values ``P_0 … P_K(u_j)``, ``u_j = (q_j − c_j)/s_j``, by the three-term
recurrence, and ``cos kq_j``, ``sin kq_j`` by the angle-addition recurrence; the merged
monomials as products of those; then ``V_ci = v0_ic + Σ_e coef_e value[oidx_e]``. A
constant field (linear ``h``) is ``V₀`` alone.

For an augmented inverse with nonlinear ``h``, :func:`expression_body` prints the SymPy
gradients ``∇h₁ … ∇h_r`` with :class:`sympy.printing.c.C99CodePrinter` after
:func:`sympy.cse`: one ``const double`` per common subexpression, then the entries of
``V``. Only ``<math.h>`` functions appear (no ``M_PI``-style macros, which C99 lacks:
constants are printed as round-trip literals); an expression the printer cannot print,
or one that is infinite, undefined or complex as written, raises :class:`Unprintable`.
Where ``∇h`` is not finite at run time (``sqrt`` at or below 0, say) ``V`` holds inf
or NaN and ``P_velocity`` reports the algorithmic singularity that repik's
``algorithmic_margin`` (0 there) reports.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter

from repik._symbolic import joint_symbols
from repik.export.cexpr import Block, Value, add, literal, mul, sub
from repik.export.cexpr import c as c_text
from repik.fast.tables import Field


class Unprintable(ValueError):
    """A gradient that has no C99 form (one line: what and why)."""


def field_body(field: Field) -> Block:
    """Statements that set ``V[r n]`` (column ``c`` at ``V + c n``) from ``q[n]``."""
    n, r = field.v0.shape
    block = Block("f")
    values: dict[int, Value] = {}
    tables = field.tables
    if field.coef.shape[0]:
        assert field.center is not None and field.scale is not None
        for j in range(n):
            lmax, kmax = int(tables["lmax"][j]), int(tables["kmax"][j])
            ft = int(tables["toff"][j])
            if lmax >= 0:
                values[ft] = 1.0
            if lmax >= 1:
                inv = 1.0 / float(field.scale[j])
                u = f"(q[{j}] - {literal(float(field.center[j]))}) * {literal(inv)}"
                values[ft + 1] = block.let(u)
            for k in range(1, lmax):
                a, b = (2 * k + 1) / (k + 1), k / (k + 1)
                term = mul(mul(a, values[ft + 1]), values[ft + k])
                values[ft + k + 1] = block.let(sub(term, mul(b, values[ft + k - 1])))
            if kmax == 0:
                continue
            cs = ft + lmax + 1
            values[cs] = block.let(f"cos(q[{j}])")
            values[cs + kmax] = block.let(f"sin(q[{j}])")
            cj, sj = values[cs], values[cs + kmax]
            for k in range(1, kmax):
                ck, sk = values[cs + k - 1], values[cs + kmax + k - 1]
                values[cs + k] = block.let(sub(mul(ck, cj), mul(sk, sj)))
                values[cs + kmax + k] = block.let(add(mul(sk, cj), mul(ck, sj)))
        mptr, mslot = tables["mptr"], tables["mslot"]
        for k in range(field.nmon):
            a, b = int(mptr[k]), int(mptr[k + 1])
            value = values[int(mslot[a])]
            for f in range(a + 1, b):
                value = mul(value, values[int(mslot[f])])
            values[field.ntab + k] = block.let(value)
    optr = tables.get("optr")
    oidx = tables.get("oidx")
    for c in range(r):
        for i in range(n):
            o = c * n + i
            terms: list[Value] = [float(field.v0[i, c])]
            if optr is not None and oidx is not None:
                for e in range(int(optr[o]), int(optr[o + 1])):
                    terms.append(mul(float(field.coef[e]), values[int(oidx[e])]))
            total = add(*terms)
            block.put(f"V[{o}] = {literal(total) if isinstance(total, float) else total};")
    return block


def expression_body(gradients: sp.MatrixBase) -> Block:
    """Statements that set ``V[r n]`` (column ``c`` at ``V + c n``) from ``q[n]`` for the
    SymPy ``gradients (n, r)`` in ``q1 … qn``; :class:`Unprintable` if any entry has no
    C99 form."""
    n, r = gradients.shape
    entries = [sp.sympify(gradients[i, col]) for col in range(r) for i in range(n)]
    for entry in entries:
        if entry.has(sp.zoo, sp.oo, -sp.oo, sp.nan, sp.I):
            raise Unprintable(f"its gradient entry {entry} is infinite, undefined or complex")
    printer = _Printer(n)
    block = Block("f")
    subexpressions, reduced = sp.cse(entries, symbols=sp.numbered_symbols("g"))
    for symbol, value in subexpressions:
        block.define(str(symbol), printer.text(value))
    for o, entry in enumerate(reduced):
        block.put(f"V[{o}] = {printer.text(entry)};")
    return block


class _Printer(C99CodePrinter):  # type: ignore[misc]
    """SymPy's C99 printer with ``q_j`` as ``q[j − 1]``, constants as literals, and no
    ``math.h`` macros (``M_PI`` and the like are not C99); strict: unknown functions raise."""

    def __init__(self, n: int) -> None:
        super().__init__({"strict": True})
        self.math_macros: dict[sp.Expr, str] = {}
        self.joints = {s: f"q[{j}]" for j, s in enumerate(joint_symbols(n))}

    def text(self, expr: sp.Expr) -> str:
        """``expr`` as one line of C (a constant as a round-trip literal)."""
        if expr.is_number:
            try:
                return c_text(float(expr))
            except (TypeError, ValueError):
                raise Unprintable(
                    f"its gradient entry {expr} is not a finite real number"
                ) from None
        try:
            printed = self.doprint(expr)
        except NotImplementedError as exc:
            what = str(exc).splitlines()[0]
            raise Unprintable(f"SymPy's C99 printer cannot print {expr} ({what})") from None
        return " ".join(str(printed).split())

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self.joints.get(expr) or str(super()._print_Symbol(expr))

    def _print_NumberSymbol(self, expr: sp.Expr) -> str:
        return c_text(float(expr))

    _print_Pi = _print_NumberSymbol
    _print_Exp1 = _print_NumberSymbol
    _print_EulerGamma = _print_NumberSymbol
    _print_GoldenRatio = _print_NumberSymbol
    _print_Catalan = _print_NumberSymbol
