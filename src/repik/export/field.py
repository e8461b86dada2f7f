"""The gradient field ``V(q)`` of an augmented or designed inverse as straight-line C.

From the value tables of :func:`repik.fast.tables.product_field` (the numbers the
compiled kernels read, :mod:`repik.fast._tables` explains them): per joint ``j`` the
Legendre values ``P_0 … P_K(u_j)``, ``u_j = (q_j − c_j)/s_j``, by the three-term
recurrence, and ``cos kq_j``, ``sin kq_j`` by the angle-addition recurrence; the merged
monomials as products of those; then ``V_ci = v0_ic + Σ_e coef_e value[oidx_e]``. A
constant field (linear ``h``) is ``V₀`` alone.
"""

from __future__ import annotations

from repik.export.cexpr import Block, Value, add, literal, mul, sub
from repik.fast.tables import Field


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
