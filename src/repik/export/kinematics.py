"""Forward kinematics and the geometric Jacobian as straight-line C, from the model arrays.

The statements follow :mod:`repik.fast._kinematics` on the z-aligned chain of
:func:`repik.fast.model.chain_model` (``geo (n+1, 12)``, ``prismatic (n,)``, ``rows (m,)``):
``F_j = T_{j−1} O_j``, world axis ``a_j`` its third column and origin ``o_j`` its
translation, ``T_j = F_j Rz(q_j)`` (columns 0, 1 turned by ``cos q_j, sin q_j``) or
``T_j = F_j Tz(q_j)`` (``p += q_j a_j``); the tip ``T = T_{n−1} O_n`` with position ``p``;
column ``j`` of ``J`` is ``[a_j × (p − o_j); a_j]`` (revolute) or ``[a_j; 0]``
(prismatic), rows ``rows`` of it. The model's numbers are printed as literals, and
entries that are exactly 0 or 1 fold away (:mod:`repik.export.cexpr`).
"""

from __future__ import annotations

from repik.export.cexpr import Block, Value, add, literal, mul, sub
from repik.fast.model import ChainModel


def chain_body(model: ChainModel, *, rotation: bool, twists: bool = False) -> Block:
    """Statements that set ``p[3]`` (tip position, m), ``J[m n]`` (row-major, task rows of
    ``[v; ω]``), with ``rotation`` ``R[9]`` (tip rotation, row-major) and, with
    ``twists``, ``T[6 n]``: all six rows of each column, ``T[6 j + i]`` (``[v_j; ω_j]``,
    as the compiled kernels hold ``J``), from ``q[n]``."""
    n = model.n
    block = Block("k")
    T: list[list[Value]] = [[1.0 if r == k else 0.0 for k in range(4)] for r in range(3)]
    axes: list[list[Value]] = []
    origins: list[list[Value]] = []
    for j in range(n + 1):
        g = [[float(model.geo[j, 4 * r + k]) for k in range(4)] for r in range(3)]
        Fm = [[_entry(block, T, g, r, k) for k in range(4)] for r in range(3)]
        if j == n:
            T = Fm
            break
        axes.append([Fm[r][2] for r in range(3)])
        origins.append([Fm[r][3] for r in range(3)])
        if model.prismatic[j] == 1:
            T = [
                [*Fm[r][:3], block.let(add(Fm[r][3], mul(f"q[{j}]", Fm[r][2])))] for r in range(3)
            ]
            continue
        sj, cj = block.define(f"s{j}", f"sin(q[{j}])"), block.define(f"c{j}", f"cos(q[{j}])")
        T = [
            [
                block.let(add(mul(cj, Fm[r][0]), mul(sj, Fm[r][1]))),
                block.let(sub(mul(cj, Fm[r][1]), mul(sj, Fm[r][0]))),
                Fm[r][2],
                Fm[r][3],
            ]
            for r in range(3)
        ]
    p = [T[r][3] for r in range(3)]
    for r in range(3):
        block.put(f"p[{r}] = {_text(p[r])};")
    if rotation:
        for r in range(3):
            for k in range(3):
                block.put(f"R[{3 * r + k}] = {_text(T[r][k])};")
    for j in range(n):
        column = _twist(block, axes[j], origins[j], p, model.prismatic[j] == 1)
        for i, row in enumerate(model.rows):
            block.put(f"J[{i * n + j}] = {_text(column[int(row)])};")
        if twists:
            for i in range(6):
                block.put(f"T[{6 * j + i}] = {_text(column[i])};")
    return block


def _entry(block: Block, T: list[list[Value]], g: list[list[float]], r: int, k: int) -> Value:
    """Entry ``(r, k)`` of ``T O`` (3×4 transforms, the fourth row ``[0 0 0 1]``)."""
    terms = [mul(T[r][i], g[i][k]) for i in range(3)]
    if k == 3:
        terms.append(T[r][3])
    return block.let(add(*terms))


def _twist(
    block: Block, a: list[Value], o: list[Value], p: list[Value], prismatic: bool
) -> list[Value]:
    """``[a × (p − o); a]`` (revolute) or ``[a; 0]`` (prismatic)."""
    if prismatic:
        return [*a, 0.0, 0.0, 0.0]
    d = [block.let(sub(p[r], o[r])) for r in range(3)]
    v = [
        block.let(sub(mul(a[1], d[2]), mul(a[2], d[1]))),
        block.let(sub(mul(a[2], d[0]), mul(a[0], d[2]))),
        block.let(sub(mul(a[0], d[1]), mul(a[1], d[0]))),
    ]
    return [*v, *a]


def _text(value: Value) -> str:
    return literal(value) if isinstance(value, float) else value
