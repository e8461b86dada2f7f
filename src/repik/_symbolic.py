"""SymPy helpers shared by the models, the inverses and the analysis.

Joint symbols are always ``q1 … qn`` (real), whatever the joints are called, so that
expressions in experiment files and in code read the same.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction
from functools import cache

import numpy as np
import sympy as sp

from repik._validation import FloatArray


@cache
def joint_symbols(n: int) -> tuple[sp.Symbol, ...]:
    """The real symbols ``q1 … qn``."""
    return tuple(sp.symbols(f"q1:{n + 1}", real=True))


def lambdify_batch(expr: sp.Matrix | sp.Expr, n: int) -> Callable[[FloatArray], FloatArray]:
    """Compile ``expr`` (scalar or matrix in ``q1 … qn``) to ``q: (..., n) → (..., *shape)``.

    Constant entries are broadcast to the batch shape, so the result always has the
    full batch shape (plain ``lambdify`` returns scalars for them).
    """
    matrix = expr if isinstance(expr, sp.MatrixBase) else sp.Matrix([[expr]])
    shape = matrix.shape
    scalar = not isinstance(expr, sp.MatrixBase)
    entries = list(matrix)
    compiled = sp.lambdify(joint_symbols(n), entries, modules="numpy", cse=True)

    def evaluate(q: FloatArray) -> FloatArray:
        q = np.asarray(q, dtype=np.float64)
        values = compiled(*np.moveaxis(q, -1, 0))
        batch = q.shape[:-1]
        out = np.empty((*batch, len(entries)), dtype=np.float64)
        for index, value in enumerate(values):
            out[..., index] = np.broadcast_to(np.asarray(value, dtype=np.float64), batch)
        return out.reshape(batch) if scalar else out.reshape(*batch, *shape)

    return evaluate


def generalized_cross(columns: sp.Matrix) -> sp.Matrix:
    """The vector ``c`` (n×1) with ``c_k`` the cofactors of an appended row of ``[Aᵀ; cᵀ]``.

    For an ``n×(n−1)`` matrix ``A``, ``c`` is orthogonal to every column of ``A``,
    nonzero iff ``A`` has full rank, and ``det([Aᵀ; cᵀ]) = ‖c‖² ≥ 0``: the sign
    convention used for ``n_J`` throughout repik.
    """
    rows = columns.T
    m, n = rows.shape
    if n != m + 1:
        raise ValueError(f"generalized cross product needs an (n-1)×n matrix, got {rows.shape}")
    return sp.Matrix(
        [(-1) ** (m + k) * rows[:, [j for j in range(n) if j != k]].det() for k in range(n)]
    )


def simplify_expr(expr: sp.Expr) -> sp.Expr:
    """A robust simplification for trigonometric-rational expressions in the joints."""
    expr = sp.together(sp.expand_trig(sp.sympify(expr)))
    numerator, denominator = sp.fraction(expr)
    numerator = sp.trigsimp(sp.expand(numerator))
    if numerator != 0:
        numerator = sp.simplify(numerator)
    return sp.simplify(numerator / denominator) if numerator != 0 else sp.Integer(0)


def nice_constant(value: float) -> sp.Expr:
    """``value`` as ``p/q`` or ``(p/q)·π`` (``q ≤ 1000``) when it is one to 1e-13, else a Float."""
    for scale, factor in ((1.0, sp.Integer(1)), (np.pi, sp.pi)):
        ratio = Fraction(value / scale).limit_denominator(1000)
        if abs(float(ratio) * scale - value) <= 1e-13 * max(1.0, abs(value)):
            return sp.Rational(ratio.numerator, ratio.denominator) * factor
    return sp.Float(value)
