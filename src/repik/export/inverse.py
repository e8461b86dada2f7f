"""``P_velocity`` and ``P_margin`` of one :class:`~repik.export.plan.Plan` as C.

The arithmetic of :mod:`repik.fast._single`, unrolled for the plan's ``n``, ``m``, ``r``:
``A = J B + λ² I`` (``B = W⁻¹ Jᵀ``), its LDLᵀ (:func:`repik.export.linalg.ldlt`), the
kinematic bound ``κ² = λ_min(W) / ((‖J‖_F² + m λ²) ‖L⁻¹‖_F²)``; for gradients the
unit ``V̂``, ``P V̂ = V̂ − B A⁻¹ J V̂``, ``Γ = V̂ᵀ P V̂`` and its bound ``α² = 1/‖L_Γ⁻¹‖_F²``.
Where the cheap screen of :mod:`repik.fast._engine` passes (``κ² ≥ floor`` and
``α² ≥ floor + SLACK ε / κ²``, ``floor = max(10⁻¹², tol²)``) the configuration is regular;
elsewhere the exact margins decide, as in Python: status 1 if ``σ_min/σ_max`` of ``J``
is below ``tol`` (or not finite), else 2 if the algorithmic margin is. Then
``q̇ = B A⁻¹ ẋ`` (the posture task solves with ``ẋ − k J (q_rest − q)`` and adds
``k (q_rest − q)``), plus ``P V̂ c`` with ``Γ c = −V̂ᵀ q₀``; a non-finite ``q̇`` is status
1, and a design's ``q`` outside its box or tube (``{P}outside``,
:mod:`repik.export.region`) status 3, ``q̇`` still written. On status 1 or 2 ``q̇`` is NaN.
The extended Jacobian is the same arithmetic with ``V = ∇h`` (``r = 1``) from the twist
columns ``T`` (:func:`repik.export.field.stationarity_body`).
"""

from __future__ import annotations

from repik.export.cexpr import Block, Value, add, literal, mul, sub
from repik.export.linalg import ldlt, solve
from repik.export.plan import Plan

CANDIDATE = 1e-12  # as repik.fast._engine
SLACK = 1e3
EPS = 2.220446049250313e-16


def velocity_source(plan: Plan, P: str) -> str:
    """The C function ``{P}velocity`` (``P`` the prefix with its underscore)."""
    n, m, r = plan.model.n, plan.model.m, plan.r
    b = Block("v")
    J = [[f"J[{i * n + j}]" for j in range(n)] for i in range(m)]
    Bm = _times_winv(b, plan, [[J[k][j] for k in range(m)] for j in range(n)])
    d2 = plan.damping * plan.damping
    A = [
        [
            b.let(add(add(*(mul(J[i][j], Bm[j][k]) for j in range(n))), d2 if i == k else 0.0))
            if k <= i
            else 0.0
            for k in range(m)
        ]
        for i in range(m)
    ]
    frob = b.let(add(*(mul(J[i][j], J[i][j]) for i in range(m) for j in range(n))))
    factor = ldlt(b, A)
    kin2 = b.let(f"{literal(plan.lam_w)} / (({add(frob, float(m * d2))}) * {_c(factor.bound)})")
    floor = max(CANDIDATE, plan.tol * plan.tol)
    screen = f"{kin2} >= {literal(floor)}"
    vh: list[list[Value]] = []
    PV: list[list[Value]] = []
    gamma = None
    if r:
        for col in range(r):
            v = [f"V[{col * n + j}]" for j in range(n)]
            norm = b.let(f"sqrt({add(*(mul(x, x) for x in v))})")
            inv = b.let(f"{norm} > 0.0 ? 1.0 / {norm} : NAN")
            vh.append([b.let(mul(x, inv)) for x in v])
            for j in range(n):
                b.put(f"Vh[{col * n + j}] = {vh[col][j]};")
            xv = [b.let(add(*(mul(J[i][j], vh[col][j]) for j in range(n)))) for i in range(m)]
            y = solve(b, factor, xv)
            PV.append(
                [
                    b.let(sub(vh[col][j], add(*(mul(J[i][j], y[i]) for i in range(m)))))
                    for j in range(n)
                ]
            )
        G = [
            [
                b.let(add(*(mul(vh[c][j], PV[d][j]) for j in range(n)))) if d <= c else 0.0
                for d in range(r)
            ]
            for c in range(r)
        ]
        gamma = ldlt(b, G)
        alg2 = b.let(f"1.0 / {_c(gamma.bound)}")
        screen += f" && {alg2} >= {literal(floor)} + {literal(SLACK * EPS)} / {kin2}"
    tol = literal(plan.tol)
    b.put(f"if (!({screen})) {{")
    b.put("    double kin, alg;")
    b.put(f"    {P}margins(J, {'Vh' if r else '0'}, &kin, &alg);")
    b.put(f"    status = !(kin >= {tol}) ? 1 : (!(alg >= {tol}) ? 2 : 0);")
    b.put("    if (status != 0) {")
    b.put(f"        for (j = 0; j < {P}N; ++j) {{ qdot[j] = NAN; }}")
    b.put("        return status;")
    b.put("    }")
    b.put("}")
    x: list[Value] = [f"xdot[{i}]" for i in range(m)]
    if plan.gain > 0.0:
        assert plan.rest is not None
        e = [b.let(f"{literal(float(plan.rest[j]))} - q[{j}]") for j in range(n)]
        k = plan.gain
        x = [
            b.let(sub(x[i], mul(k, add(*(mul(J[i][j], e[j]) for j in range(n))))))
            for i in range(m)
        ]
    z = solve(b, factor, x)
    t = [b.let(add(*(mul(J[i][j], z[i]) for i in range(m)))) for j in range(n)]
    out = [row[0] for row in _times_winv(b, plan, [[v] for v in t])]
    if gamma is not None:
        s = [b.let(sub(0.0, add(*(mul(vh[c][j], out[j]) for j in range(n))))) for c in range(r)]
        cc = solve(b, gamma, s)
        out = [b.let(add(out[j], *(mul(PV[c][j], cc[c]) for c in range(r)))) for j in range(n)]
    if plan.gain > 0.0:
        out = [b.let(add(out[j], mul(plan.gain, e[j]))) for j in range(n)]
    for j in range(n):
        b.put(f"qdot[{j}] = {_c(out[j])};")
    b.put(f"for (j = 0; j < {P}N; ++j) {{")
    b.put("    if (!isfinite(qdot[j])) {")
    b.put(f"        for (j = 0; j < {P}N; ++j) {{ qdot[j] = NAN; }}")
    b.put("        return 1;")
    b.put("    }")
    b.put("}")
    if plan.region is not None:
        b.put(f"if ({P}outside(q)) {{")
        b.put("    return 3;")
        b.put("}")
    head = [
        f"int {P}velocity(const double q[{P}N], const double xdot[{P}M], double qdot[{P}N])",
        "{",
        f"    double p[3], R[9], J[{P}M * {P}N]{_twists(plan, P)};",
    ]
    if r:
        head.append(f"    double V[{P}R * {P}N], Vh[{P}R * {P}N];")
    head += ["    int status = 0, j;", f"    {chain_call(plan, P)};"]
    if r:
        head.append(f"    {field_call(plan, P)};")
    return "\n".join(head) + "\n" + b.text() + "    return status;\n}\n"


def margin_source(plan: Plan, P: str) -> str:
    """The C function ``{P}margin``: ``min(σ_min/σ_max, algorithmic margin)`` as
    :meth:`repik.inverses.GeneralizedInverse.margin` (−1 where ``J`` is not finite)."""
    lines = [
        f"double {P}margin(const double q[{P}N])",
        "{",
        f"    double p[3], R[9], J[{P}M * {P}N]{_twists(plan, P)}, kin, alg;",
    ]
    if plan.r:
        lines += [
            f"    double V[{P}R * {P}N];",
            "    int c, j;",
            f"    {chain_call(plan, P)};",
            f"    {field_call(plan, P)};",
            f"    for (c = 0; c < {P}R; ++c) {{",
            "        double norm = 0.0;",
            f"        for (j = 0; j < {P}N; ++j) {{ norm += V[c * {P}N + j] * V[c * {P}N + j]; }}",
            "        norm = sqrt(norm);",
            f"        for (j = 0; j < {P}N; ++j) {{",
            f"            V[c * {P}N + j] = norm > 0.0 ? V[c * {P}N + j] / norm : NAN;",
            "        }",
            "    }",
            f"    {P}margins(J, V, &kin, &alg);",
        ]
    else:
        lines += [f"    {chain_call(plan, P)};", f"    {P}margins(J, 0, &kin, &alg);"]
    lines += ["    return kin < alg ? kin : alg;", "}"]
    return "\n".join(lines) + "\n"


def chain_call(plan: Plan, P: str) -> str:
    """The call of ``{P}chain`` (with the twist columns ``T`` where the plan needs them)."""
    return f"{P}chain(q, p, R, J{', T' if plan.twists else ''})"


def field_call(plan: Plan, P: str) -> str:
    """The call of ``{P}field`` (``V(q)``, or the extended Jacobian's ``∇h(q, T)``)."""
    return f"{P}field(q, {'T, ' if plan.twists else ''}V)"


def _twists(plan: Plan, P: str) -> str:
    return f", T[6 * {P}N]" if plan.twists else ""


def _times_winv(b: Block, plan: Plan, X: list[list[Value]]) -> list[list[Value]]:
    """``W⁻¹ X`` for ``X (n, k)`` (``X`` itself when ``W = I``)."""
    if plan.winv is None:
        return X
    n, k = len(X), len(X[0])
    W = plan.winv
    return [
        [b.let(add(*(mul(float(W[j, p]), X[p][c]) for p in range(n)))) for c in range(k)]
        for j in range(n)
    ]


def _c(value: Value) -> str:
    return literal(value) if isinstance(value, float) else value
