"""The linear algebra of ``P_velocity`` and ``P_margin`` as C.

:func:`ldlt` and :func:`solve` write the LDLᵀ factorisation and the SPD solve of
:mod:`repik.fast._single` (``_ldlt``, ``_solve``) as straight-line statements for a fixed
size ``M``: pivots ``d_k``, ``r_k = 1/d_k`` (NaN unless ``d_k > 0``), the unit lower factor
``U``, its inverse ``U⁻¹`` and the bound ``‖L⁻¹‖_F² = Σ_k r_k ‖U⁻¹ e_k‖²`` of the cheap
screen; then ``z = U⁻ᵀ diag(r) U⁻¹ x``. :data:`JACOBI` is the one-sided (Hestenes)
Jacobi SVD of :mod:`repik.fast._exact` (at most ``SWEEPS`` sweeps: a fixed worst-case
operation count) and the exact margins built on it.
"""

from __future__ import annotations

from dataclasses import dataclass

from repik.export.cexpr import Block, Value, add, c, literal, mul, sub

SWEEPS = 80  # as repik.fast._exact.jacobi_svd


@dataclass(frozen=True)
class Factor:
    """``r (M,)``: ``1/d``; ``inverse[(i, k)]``: ``U⁻¹_ik`` for ``i > k``; ``bound``:
    ``‖L⁻¹‖_F²``."""

    r: list[Value]
    inverse: dict[tuple[int, int], Value]
    bound: Value


def ldlt(block: Block, A: list[list[Value]]) -> Factor:
    """LDLᵀ of the symmetric ``A (M, M)`` (its lower triangle read) as statements."""
    M = len(A)
    U: dict[tuple[int, int], Value] = {}
    d: list[Value] = []
    r: list[Value] = []
    for k in range(M):
        akk = A[k][k]
        for p in range(k):
            akk = sub(akk, mul(mul(U[k, p], d[p]), U[k, p]))
        d.append(block.let(akk))
        dk = c(d[k])
        r.append(block.let(f"{dk} > 0.0 ? 1.0 / {dk} : NAN"))
        for i in range(k + 1, M):
            aik = A[i][k]
            for p in range(k):
                aik = sub(aik, mul(mul(U[i, p], d[p]), U[k, p]))
            U[i, k] = block.let(mul(block.let(aik), r[k]))
    inverse: dict[tuple[int, int], Value] = {}
    terms: list[Value] = []
    for k in range(M):
        terms.append(r[k])
        for i in range(k + 1, M):
            v = sub(0.0, U[i, k])
            for p in range(k + 1, i):
                v = sub(v, mul(U[i, p], inverse[p, k]))
            inverse[i, k] = block.let(v)
            terms.append(mul(r[i], mul(inverse[i, k], inverse[i, k])))
    return Factor(r, inverse, block.let(add(*terms)))


def solve(block: Block, factor: Factor, x: list[Value]) -> list[Value]:
    """``z = A⁻¹ x = U⁻ᵀ diag(r) U⁻¹ x`` as statements."""
    M = len(x)

    def li(i: int, k: int) -> Value:
        return 1.0 if i == k else factor.inverse[i, k]

    w = [
        block.let(mul(add(*(mul(li(i, k), x[k]) for k in range(i + 1))), factor.r[i]))
        for i in range(M)
    ]
    return [block.let(add(*(mul(li(i, k), w[i]) for i in range(k, M)))) for k in range(M)]


JACOBI = """\
/* One-sided Jacobi SVD of A (p x k, column-major, column j at A + j p), in place:
   afterwards column j is sigma_j u_j. At most {sweeps} sweeps. */
static void {P}jacobi(double *A, int p, int k)
{{
    int sweep, i, j, row;
    for (sweep = 0; sweep < {sweeps}; ++sweep) {{
        int rotated = 0;
        for (i = 0; i < k - 1; ++i) {{
            for (j = i + 1; j < k; ++j) {{
                double alpha = 0.0, beta = 0.0, gamma = 0.0, zeta, t, cs, sn;
                for (row = 0; row < p; ++row) {{
                    alpha += A[i * p + row] * A[i * p + row];
                    beta += A[j * p + row] * A[j * p + row];
                    gamma += A[i * p + row] * A[j * p + row];
                }}
                if (gamma == 0.0 || fabs(gamma) <= {EPS} * sqrt(alpha * beta)) {{
                    continue;
                }}
                rotated = 1;
                zeta = (beta - alpha) / (2.0 * gamma);
                t = 1.0 / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                t = zeta < 0.0 ? -t : t;
                cs = 1.0 / sqrt(1.0 + t * t);
                sn = cs * t;
                for (row = 0; row < p; ++row) {{
                    const double a = A[i * p + row], b = A[j * p + row];
                    A[i * p + row] = cs * a - sn * b;
                    A[j * p + row] = sn * a + cs * b;
                }}
            }}
        }}
        if (!rotated) {{
            break;
        }}
    }}
}}

/* The norm of column j of A (p rows, column-major). */
static double {P}column_norm(const double *A, int p, int j)
{{
    double total = 0.0;
    int row;
    for (row = 0; row < p; ++row) {{
        total += A[j * p + row] * A[j * p + row];
    }}
    return sqrt(total);
}}

/* repik's margins at J (m x n, row-major): *kin = sigma_min/sigma_max of J{damped_note},
   and with unit gradients Vh (n x r, column-major; r = {r}) *alg = sigma_min(P Vh),
   P Vh = Vh - U (U^T Vh), U the left singular vectors of J^T. -1 if J is not finite;
   *alg = 0 if Vh is not finite (a vanishing gradient). */
static void {P}margins(const double J[{P}M * {P}N], const double *Vh, double *kin, double *alg)
{{
    enum {{ ROWS = {P}N + {extra} }};
    double A[ROWS * {P}M], s[{P}M], top = 0.0, low = HUGE_VAL;
    int i, j;
    *alg = HUGE_VAL;
    for (i = 0; i < {P}M; ++i) {{
        for (j = 0; j < ROWS; ++j) {{
            A[i * ROWS + j] = j < {P}N ? J[i * {P}N + j] : (j - {P}N == i ? {lam} : 0.0);
            if (!isfinite(A[i * ROWS + j])) {{
                *kin = -1.0;
                return;
            }}
        }}
    }}
    {P}jacobi(A, ROWS, {P}M);
    for (i = 0; i < {P}M; ++i) {{
        s[i] = {P}column_norm(A, ROWS, i);
        top = s[i] > top ? s[i] : top;
        low = s[i] < low ? s[i] : low;
    }}
    *kin = top > 0.0 ? low / top : 0.0;
    if (Vh == 0 || {r} == 0) {{
        return;
    }}
    {{
        double PV[{P}N * ({r} + 1)];
        int col;
        for (col = 0; col < {r}; ++col) {{
            for (j = 0; j < {P}N; ++j) {{
                if (!isfinite(Vh[col * {P}N + j])) {{
                    *alg = 0.0;
                    return;
                }}
                PV[col * {P}N + j] = Vh[col * {P}N + j];
            }}
            for (i = 0; i < {P}M; ++i) {{
                double dot = 0.0;
                const double inv = s[i] > 0.0 ? 1.0 / s[i] : 0.0;
                for (j = 0; j < {P}N; ++j) {{
                    dot += A[i * ROWS + j] * inv * Vh[col * {P}N + j];
                }}
                for (j = 0; j < {P}N; ++j) {{
                    PV[col * {P}N + j] -= A[i * ROWS + j] * inv * dot;
                }}
            }}
        }}
        {P}jacobi(PV, {P}N, {r});
        for (col = 0; col < {r}; ++col) {{
            const double sigma = {P}column_norm(PV, {P}N, col);
            *alg = sigma < *alg ? sigma : *alg;
        }}
    }}
}}
"""


def jacobi_source(prefix: str, r: int, damping: float) -> str:
    """:data:`JACOBI` for an inverse with ``r`` gradients (0: none) and damping ``λ``
    (the margins of ``J_λ = [J  λI]`` when ``λ > 0``)."""
    extra = "P_M" if damping > 0.0 else "0"
    return JACOBI.format(
        P=prefix,
        sweeps=SWEEPS,
        EPS=literal(2.220446049250313e-16),
        r=r,
        extra=extra.replace("P_", prefix),
        lam=literal(damping),
        damped_note=" (of J_lambda = [J lambda I] when damped)" if damping > 0.0 else "",
    )
