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

For the extended Jacobian (``r = 1``, ``h = n_J·∇φ``), :func:`stationarity_body` writes
``∇h`` by the formula of :mod:`repik.fast._extended`:
``∂h/∂q_k = (∇²φ n_J)_k − yᵀ (∂_k J) n_J``, ``y = (J Jᵀ)⁻¹ J ∇φ``, with
``(∂_k J) n_J = [a_k × S_v(k) + R(k) × v_k; a_k × S_w(k)]`` summed from the six-row twist
columns ``[v_j; ω_j]`` in ``O(n)`` (the ``a_k`` terms for revolute ``k`` only;
``S_v(k) = Σ_{j>k} n_j v_j``, ``S_w(k) = Σ_{j>k} n_j ω_j``, ``R(k) = Σ_{j≤k} n_j ω_j``),
``n_J`` the last column of ``Q`` of a Householder QR of ``Jᵀ``, normalised (any sign:
``G`` does not depend on it), and ``y`` by the LDLᵀ of :mod:`repik.export.linalg`.
``∇φ`` and ``∇²φ`` are printed by :func:`expression_body` into ``D``; entries that are
SymPy numbers fold into the arithmetic.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter

from repik._symbolic import joint_symbols
from repik.export.cexpr import Block, Value, add, literal, mul, sub
from repik.export.cexpr import c as c_text
from repik.export.linalg import ldlt, solve
from repik.fast.model import ChainModel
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


def expression_body(
    gradients: sp.MatrixBase, *, target: str = "V", what: str = "gradient"
) -> Block:
    """Statements that set ``{target}[r n]`` (column ``c`` at ``target + c n``) from
    ``q[n]`` for the SymPy ``gradients (n, r)`` in ``q1 … qn``; :class:`Unprintable` (its
    line naming the ``what`` entry) if any entry has no C99 form."""
    n, r = gradients.shape
    entries = [sp.sympify(gradients[i, col]) for col in range(r) for i in range(n)]
    for entry in entries:
        if entry.has(sp.zoo, sp.oo, -sp.oo, sp.nan, sp.I):
            raise Unprintable(f"its {what} entry {entry} is infinite, undefined or complex")
    printer = _Printer(n, what)
    block = Block("f")
    subexpressions, reduced = sp.cse(entries, symbols=sp.numbered_symbols("g"))
    for symbol, value in subexpressions:
        block.define(str(symbol), printer.text(value))
    for o, entry in enumerate(reduced):
        block.put(f"{target}[{o}] = {printer.text(entry)};")
    return block


def stationarity_body(model: ChainModel, derivatives: sp.MatrixBase) -> str:
    """Statements that set ``V[n] = ∇h`` of the extended Jacobian (module docstring) from
    ``q[n]`` and the twist columns ``T[6 n]`` (:func:`repik.export.kinematics.chain_body`
    with ``twists``), for the SymPy ``derivatives (n, n + 1) = [∇φ  ∇²φ]``; they write the
    scratch ``D[n (n + 1)]``. :class:`Unprintable` if an entry has no C99 form."""
    n, m = model.n, model.m
    printed = expression_body(derivatives, target="D", what="objective derivative")
    d: list[Value] = []
    for col in range(n + 1):
        for i in range(n):
            entry = sp.sympify(derivatives[i, col])
            d.append(float(entry) if entry.is_number else f"D[{col * n + i}]")
    b = Block("e")
    rows = [int(row) for row in model.rows]
    J = [[f"T[{6 * j + rows[i]}]" for j in range(n)] for i in range(m)]
    H: list[list[Value]] = [list(row) for row in J]  # columns of Jᵀ, then Householder vectors
    betas: list[Value] = []
    for col in range(m):  # Householder QR of Jᵀ, as repik.fast._extended
        norm = b.let(f"sqrt({add(*(mul(H[col][i], H[col][i]) for i in range(col, n)))})")
        x0 = b.let(H[col][col])
        alpha = b.let(f"{c_text(x0)} >= 0.0 ? -{c_text(norm)} : {c_text(norm)}")
        H[col][col] = b.let(sub(x0, alpha))
        vv = b.let(add(*(mul(H[col][i], H[col][i]) for i in range(col, n))))
        betas.append(b.let(f"{c_text(vv)} > 0.0 ? 2.0 / {c_text(vv)} : 0.0"))
        for other in range(col + 1, m):
            dot = add(*(mul(H[col][i], H[other][i]) for i in range(col, n)))
            t = b.let(mul(b.let(dot), betas[col]))
            for i in range(col, n):
                H[other][i] = b.let(sub(H[other][i], mul(t, H[col][i])))
    z: list[Value] = [1.0 if i == n - 1 else 0.0 for i in range(n)]  # n_J = H_0 … H_{m−1} e_n
    for col in range(m - 1, -1, -1):
        t = b.let(mul(b.let(add(*(mul(H[col][i], z[i]) for i in range(col, n)))), betas[col]))
        for i in range(col, n):
            z[i] = b.let(sub(z[i], mul(t, H[col][i])))
    inv = b.let(f"1.0 / sqrt({add(*(mul(x, x) for x in z))})")
    z = [b.let(mul(x, inv)) for x in z]
    A = [[_gram(b, J[i], J[k]) if k <= i else 0.0 for k in range(m)] for i in range(m)]
    factor = ldlt(b, A)  # of J Jᵀ
    y = solve(b, factor, [b.let(add(*(mul(J[i][j], d[j]) for j in range(n)))) for i in range(m)])
    y6: list[Value] = [0.0] * 6  # y in the twist rows
    for i, row in enumerate(rows):
        y6[row] = y[i]
    V: list[Value] = [
        add(*(mul(z[a], d[n + a * n + k]) for a in range(n))) for k in range(n)
    ]  # ∇²φ n_J
    column: list[list[Value]] = [[f"T[{6 * j + i}]" for i in range(6)] for j in range(n)]
    sv: list[Value] = [0.0, 0.0, 0.0]  # S_v(k), S_w(k): the columns after k
    sw: list[Value] = [0.0, 0.0, 0.0]
    for k in range(n - 1, -1, -1):
        if model.prismatic[k] == 0:
            a = column[k][3:]
            V[k] = sub(V[k], add(_dot(y6[:3], _cross(a, sv)), _dot(y6[3:], _cross(a, sw))))
        sv = [b.let(add(sv[i], mul(z[k], column[k][i]))) for i in range(3)]
        sw = [b.let(add(sw[i], mul(z[k], column[k][3 + i]))) for i in range(3)]
    R: list[Value] = [0.0, 0.0, 0.0]  # R(k): the ω columns up to and including k
    for k in range(n):
        R = [b.let(add(R[i], mul(z[k], column[k][3 + i]))) for i in range(3)]
        V[k] = sub(V[k], _dot(y6[:3], _cross(R, column[k][:3])))
    for k in range(n):
        entry = V[k]
        b.put(f"V[{k}] = {literal(entry) if isinstance(entry, float) else entry};")
    return printed.text() + b.text()


def _gram(b: Block, u: list[str], v: list[str]) -> Value:
    return b.let(add(*(mul(x, y) for x, y in zip(u, v, strict=True))))


def _cross(a: list[Value], b: list[Value]) -> list[Value]:
    return [
        sub(mul(a[1], b[2]), mul(a[2], b[1])),
        sub(mul(a[2], b[0]), mul(a[0], b[2])),
        sub(mul(a[0], b[1]), mul(a[1], b[0])),
    ]


def _dot(a: list[Value], b: list[Value]) -> Value:
    return add(*(mul(x, y) for x, y in zip(a, b, strict=True)))


class _Printer(C99CodePrinter):  # type: ignore[misc]
    """SymPy's C99 printer with ``q_j`` as ``q[j − 1]``, constants as literals, and no
    ``math.h`` macros (``M_PI`` and the like are not C99); strict: unknown functions raise."""

    def __init__(self, n: int, what: str = "gradient") -> None:
        super().__init__({"strict": True})
        self.what = what
        self.math_macros: dict[sp.Expr, str] = {}
        self.joints = {s: f"q[{j}]" for j, s in enumerate(joint_symbols(n))}

    def text(self, expr: sp.Expr) -> str:
        """``expr`` as one line of C (a constant as a round-trip literal)."""
        if expr.is_number:
            try:
                return c_text(float(expr))
            except (TypeError, ValueError):
                raise Unprintable(
                    f"its {self.what} entry {expr} is not a finite real number"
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
