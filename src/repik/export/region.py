"""A design's certified region as C: ``{P}outside(q)``, the test behind status 3.

For a box, ``q`` is outside where a joint leaves its bounds widened by ``10⁻⁹`` of the
joint's width (at least 1), as :meth:`repik.region.Box.first_exit` decides. For a tube
(:class:`repik.design.tube.Tube`), ``q`` is outside where its distance
``min_k min_{s ∈ [0, 1]} max_j |q_j/ρ_j − a_kj − s d_kj|`` to the ``S`` segments
``a_k + s d_k`` of the closed centre lines (scaled by the radius ``ρ``) exceeds
``1 + 10⁻⁹``, as :meth:`~repik.design.tube.Tube.first_exit` decides, by the same
arithmetic as :meth:`~repik.design.tube.Tube.distance`: ``q/ρ`` (a division), the
scaled segments ``a_k = c_k/ρ`` and ``d_k = a_{k+1} − a_k`` as NumPy computes them
(round-trip literals in two ``static const`` tables), and per segment the minimum of
``max_j |e_j − s d_j|`` (``e = q/ρ − a_k``) over the candidates ``s = 0, 1`` and every
crossing ``s = (e_i ± e_j)/(d_i ± d_j)``, a quotient that is not finite (or has a zero
denominator) read as 0, then clipped to ``[0, 1]``. The pairs ``(i, j)`` and ``(j, i)``
give the same quotient to the bit, and ``i = j`` with the minus sign gives 0, so each
unordered pair is tried once: ``2 + n²`` candidates per segment, a fixed count.
"""

from __future__ import annotations

import numpy as np

from repik.design.tube import Tube
from repik.export.cexpr import literal
from repik.region import Box

RTOL = 1e-9  # as Box.first_exit and Tube.first_exit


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


def outside_source(region: Box | Tube, P: str) -> str:
    """The static C function ``int {P}outside(const double q[{P}N])``: 1 outside the
    region (module docstring), else 0; for a tube also ``{P}tube_distance``."""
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
    rho = ", ".join(literal(float(x)) for x in tube.radius)
    return f"""\
/* The tube: {len(tube.lines)} closed line(s), {S} segments a + s d (s in [0, 1]) in q / rho. */
static const double {P}tube_rho[{P}N] = {{{rho}}};
{_table(f"{P}tube_a", a, P)}{_table(f"{P}tube_d", d, P)}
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

/* min over the segments of min_s max_j |q_j / rho_j - a_j - s d_j| (Tube.distance) */
static double {P}tube_distance(const double q[{P}N])
{{
    double x[{P}N], e[{P}N], best = HUGE_VAL, g, t;
    int k, i, j;
    for (j = 0; j < {P}N; ++j) {{
        x[j] = q[j] / {P}tube_rho[j];
    }}
    for (k = 0; k < {S}; ++k) {{
        const double *a = {P}tube_a[k], *d = {P}tube_d[k];
        for (j = 0; j < {P}N; ++j) {{
            e[j] = x[j] - a[j];
        }}
        g = {P}tube_at(e, d, 0.0);
        t = {P}tube_at(e, d, 1.0);
        g = t < g ? t : g;
        for (i = 0; i < {P}N; ++i) {{
            for (j = i; j < {P}N; ++j) {{
                t = {P}tube_at(e, d, {P}tube_s(e[i] + e[j], d[i] + d[j]));
                g = t < g ? t : g;
                if (j > i) {{
                    t = {P}tube_at(e, d, {P}tube_s(e[i] - e[j], d[i] - d[j]));
                    g = t < g ? t : g;
                }}
            }}
        }}
        best = g < best ? g : best;
    }}
    return best;
}}

static int {P}outside(const double q[{P}N])
{{
    return {P}tube_distance(q) > {literal(1.0 + RTOL)};
}}
"""
