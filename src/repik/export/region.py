"""A design's certified region as C: ``{P}outside(q)``, the test behind status 3.

For a box, ``q`` is outside where a joint leaves its bounds widened by ``10⁻⁹`` of the
joint's width (at least 1), as :meth:`repik.region.Box.first_exit` decides. For a tube
(:class:`repik.design.tube.Tube`), ``q`` is outside where its distance
``min_k min_{s ∈ [0, 1]} max_j |q_j/ρ_j − a_kj − s d_kj|`` to the ``S`` segments
``a_k + s d_k`` of the closed centre lines (scaled by the radius ``ρ``) exceeds
``1 + 10⁻⁹``, as :meth:`~repik.design.tube.Tube.first_exit` decides, by the same
arithmetic as :meth:`~repik.design.tube.Tube.distance`: ``q/ρ`` (a division), the
scaled segments ``a_k = c_k/ρ`` and ``d_k = a_{k+1} − a_k`` as NumPy computes them
(round-trip literals in ``static const`` tables), and per segment the minimum of
``max_j |e_j − s d_j|`` (``e = q/ρ − a_k``) over the candidates ``s = 0, 1`` and every
crossing ``s = (e_i ± e_j)/(d_i ± d_j)``, a quotient that is not finite (or has a zero
denominator) read as 0, then clipped to ``[0, 1]``. The pairs ``(i, j)`` and ``(j, i)``
give the same quotient to the bit, and ``i = j`` with the minus sign gives 0, so each
unordered pair is tried once: ``2 + n²`` candidates per segment.

``q`` is inside as soon as one candidate of one segment gives at most
``T = 1 + 10⁻⁹`` (the minimum is then at most ``T`` too), and a segment whose distance
is certainly above ``T`` is never evaluated: the segments come in blocks of ``⌈√S⌉``
consecutive ones, each with the box ``[lo, hi]`` holding its segments (the
component-wise minimum and maximum of ``a_k`` and ``a_k + d_k``), and a block, then a
segment (``e_j`` against ``[min(0, d_j), max(0, d_j)]``), is skipped where its box is farther
than ``T + 10⁻¹² (1 + R + max_j |q_j/ρ_j|)`` from ``q/ρ`` in the max-norm, ``R`` the
largest ``|a_kj| + |d_kj|``. The distance of a segment is at least its box's, and the
computed one differs from the exact one by a few units of round-off in
``|q/ρ| + |a| + |d|``, far below the slack, so every skipped segment's computed
distance is above ``T`` and the decision is the one of the full minimum, to the bit,
where the C compiler does not contract ``e_j − s d_j`` into a fused multiply-add
(``-ffp-contract=off``, implied by gcc's ``-std=c99``; the header says so).
The worst case (every box within the slack) is the full ``S (2 + n²)`` candidates; a
point near the centre line costs the block tests and a few candidates.
"""

from __future__ import annotations

import math

import numpy as np

from repik.design.tube import Tube
from repik.export.cexpr import literal
from repik.region import Box

RTOL = 1e-9  # as Box.first_exit and Tube.first_exit
SLACK = 1e-12  # relative room of the skip tests (module docstring), ≫ the round-off


def segments(tube: Tube) -> tuple[np.ndarray, np.ndarray]:
    """The scaled starts ``a (S, n)`` and steps ``d (S, n)`` of every segment of every
    closed line, computed as :meth:`Tube.distance` computes them."""
    starts, steps = [], []
    for line in tube.lines:
        a = line / tube.radius
        b = np.roll(a, -1, axis=0)
        starts.append(a)
        steps.append(b - a)
    return np.concatenate(starts), np.concatenate(steps)


def blocks(a: np.ndarray, d: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """The block size ``B = ⌈√S⌉`` and each block's box ``lo, hi (⌈S/B⌉, n)`` holding
    its segments' ends ``a_k`` and ``a_k + d_k``."""
    S = a.shape[0]
    size = max(1, math.isqrt(S - 1) + 1) if S > 1 else 1
    ends = np.stack([a, a + d])  # (2, S, n)
    lo = [ends[:, k : k + size].min(axis=(0, 1)) for k in range(0, S, size)]
    hi = [ends[:, k : k + size].max(axis=(0, 1)) for k in range(0, S, size)]
    return size, np.array(lo), np.array(hi)


def outside_source(region: Box | Tube, P: str) -> str:
    """The static C function ``int {P}outside(const double q[{P}N])``: 1 outside the
    region (module docstring), else 0; for a tube also its helpers and tables."""
    if isinstance(region, Tube):
        return _tube(region, P)
    n = region.n
    tests = []
    for j in range(n):
        width = float(region.upper[j] - region.lower[j])
        widen = RTOL * max(width, 1.0)
        lo, hi = float(region.lower[j]) - widen, float(region.upper[j]) + widen
        tests.append(f"q[{j}] < {literal(lo)} || q[{j}] > {literal(hi)}")
    return (
        f"static int {P}outside(const double q[{P}N])\n{{\n    return {' || '.join(tests)};\n}}\n"
    )


def _table(name: str, rows: np.ndarray, P: str) -> str:
    body = ",\n".join("    {" + ", ".join(literal(float(x)) for x in row) + "}" for row in rows)
    return f"static const double {name}[{rows.shape[0]}][{P}N] = {{\n{body}\n}};\n"


def _tube(tube: Tube, P: str) -> str:
    a, d = segments(tube)
    S = a.shape[0]
    size, lo, hi = blocks(a, d)
    reach = float(np.max(np.abs(a) + np.abs(d)))
    rho = ", ".join(literal(float(x)) for x in tube.radius)
    T = literal(1.0 + RTOL)
    return f"""\
/* The tube: {len(tube.lines)} closed line(s), {S} segments a + s d (s in [0, 1]) in q / rho,
   in {lo.shape[0]} blocks of {size} with the boxes [lo, hi] holding them. */
static const double {P}tube_rho[{P}N] = {{{rho}}};
{_table(f"{P}tube_a", a, P)}{_table(f"{P}tube_d", d, P)}{_table(f"{P}tube_lo", lo, P)}\
{_table(f"{P}tube_hi", hi, P)}
/* max_j |e_j - s d_j| */
static double {P}tube_at(const double e[{P}N], const double d[{P}N], double s)
{{
    double g = 0.0;
    int j;
    for (j = 0; j < {P}N; ++j) {{
        const double t = fabs(e[j] - s * d[j]);
        g = t > g ? t : g;
    }}
    return g;
}}

/* num / den, 0 where not finite (or den = 0), clipped to [0, 1] */
static double {P}tube_s(double num, double den)
{{
    double s;
    if (den == 0.0) {{
        return 0.0;
    }}
    s = num / den;
    if (!isfinite(s)) {{
        return 0.0;
    }}
    return s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
}}

/* max_j of the distance from x_j to [lo_j, hi_j] */
static double {P}tube_gap(const double x[{P}N], const double lo[{P}N], const double hi[{P}N])
{{
    double g = 0.0, t;
    int j;
    for (j = 0; j < {P}N; ++j) {{
        t = x[j] < lo[j] ? lo[j] - x[j] : (x[j] > hi[j] ? x[j] - hi[j] : 0.0);
        g = t > g ? t : g;
    }}
    return g;
}}

/* 1 where min_s max_j |e_j - s d_j| of one segment is at most 1 + 1e-9, over
   Tube.distance's candidates s (any one at most that decides it) */
static int {P}tube_within(const double e[{P}N], const double d[{P}N])
{{
    int i, j;
    if ({P}tube_at(e, d, 0.0) <= {T} || {P}tube_at(e, d, 1.0) <= {T}) {{
        return 1;
    }}
    for (i = 0; i < {P}N; ++i) {{
        for (j = i; j < {P}N; ++j) {{
            if ({P}tube_at(e, d, {P}tube_s(e[i] + e[j], d[i] + d[j])) <= {T}) {{
                return 1;
            }}
            if (j > i && {P}tube_at(e, d, {P}tube_s(e[i] - e[j], d[i] - d[j])) <= {T}) {{
                return 1;
            }}
        }}
    }}
    return 0;
}}

/* 1 where the distance min over the segments exceeds 1 + 1e-9 (Tube.first_exit): a
   segment within it ends the search, boxes beyond it with room to spare are skipped */
static int {P}outside(const double q[{P}N])
{{
    double x[{P}N], e[{P}N], lo[{P}N], hi[{P}N], far = 0.0;
    int b, k, j;
    for (j = 0; j < {P}N; ++j) {{
        x[j] = q[j] / {P}tube_rho[j];
        if (x[j] != x[j]) {{
            return 0; /* NaN: Python's distance is NaN, which is not above 1 + 1e-9 */
        }}
        far = fabs(x[j]) > far ? fabs(x[j]) : far;
    }}
    far = {T} + {literal(SLACK)} * ({literal(1.0 + reach)} + far);
    for (b = 0; b < {lo.shape[0]}; ++b) {{
        if (!({P}tube_gap(x, {P}tube_lo[b], {P}tube_hi[b]) <= far)) {{
            continue;
        }}
        for (k = b * {size}; k < {S} && k < (b + 1) * {size}; ++k) {{
            const double *a = {P}tube_a[k], *d = {P}tube_d[k];
            for (j = 0; j < {P}N; ++j) {{
                e[j] = x[j] - a[j];
                lo[j] = d[j] < 0.0 ? d[j] : 0.0;
                hi[j] = d[j] > 0.0 ? d[j] : 0.0;
            }}
            if ({P}tube_gap(e, lo, hi) <= far && {P}tube_within(e, d)) {{
                return 0;
            }}
        }}
    }}
    return 1;
}}
"""
