"""Scalar functions ``h(q)`` of the joints with exact gradients and Hessians.

The direct method (eq. (12)) augments the Jacobian with ``v = ∇h``; the level sets
of ``h`` are then the stable surfaces of the repeatable inverse. A
:class:`ScalarFunction` is always backed by a SymPy expression in ``q1 … qn`` (a
constant gradient ``v`` is the linear function ``h = v·q``), from which the value,
gradient and Hessian are compiled for batches.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import joint_symbols, lambdify_batch, nice_constant
from repik._validation import FloatArray, as_batch, as_vector
from repik.errors import InputError
from repik.expressions import check_finite_real, parse_expression


@dataclass(frozen=True)
class ScalarFunction:
    """``h(q)`` as a SymPy expression in ``q1 … qn`` with compiled numeric forms."""

    expr: sp.Expr
    n: int
    _compiled: dict[str, Callable[[FloatArray], FloatArray]] = field(
        default_factory=dict, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if isinstance(self.expr, str):  # text goes through the safe grammar, never sympify
            expr = parse_expression(self.expr, self.n)
        else:
            try:
                expr = sp.sympify(self.expr, strict=True)
            except sp.SympifyError:
                raise InputError(f"h must be a SymPy expression, got {self.expr!r}") from None
        if not isinstance(expr, sp.Expr) or isinstance(expr, sp.MatrixBase):
            raise InputError(f"h must be a scalar expression, got {self.expr!r}")
        check_finite_real(expr, "h")
        unknown = expr.free_symbols - set(joint_symbols(self.n))
        if unknown:
            names = ", ".join(sorted(str(s) for s in unknown))
            raise InputError(
                f"h uses unknown symbol(s) {names}; valid: q1..q{self.n} (real symbols)"
            )
        object.__setattr__(self, "expr", expr)

    @classmethod
    def linear(cls, gradient: ArrayLike) -> ScalarFunction:
        """``h = v·q`` for a constant gradient ``v`` (shape ``(n,)``)."""
        v = as_vector(gradient, "gradient")
        if not np.any(v):
            raise InputError("gradient must not be the zero vector")
        q = joint_symbols(v.shape[0])
        expr = sum((nice_constant(float(c)) * s for c, s in zip(v, q, strict=True)), sp.Integer(0))
        return cls(expr, v.shape[0])

    @classmethod
    def combination(
        cls, coefficients: Sequence[float], functions: Sequence[ScalarFunction]
    ) -> ScalarFunction:
        """``h = Σ a_i h_i`` (the span of gradients of the direct method)."""
        if len(coefficients) != len(functions) or not functions:
            raise InputError("coefficients and functions must be non-empty and equally long")
        n = functions[0].n
        expr = sum(
            (sp.Float(float(a)) * f.expr for a, f in zip(coefficients, functions, strict=True)),
            sp.Integer(0),
        )
        return cls(expr, n)

    @cached_property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        return joint_symbols(self.n)

    @cached_property
    def gradient_expr(self) -> sp.Matrix:
        """``∇h`` as an n×1 SymPy matrix."""
        return sp.Matrix([sp.diff(self.expr, s) for s in self.symbols])

    @cached_property
    def hessian_expr(self) -> sp.Matrix:
        """``∇²h`` as an n×n SymPy matrix."""
        return sp.hessian(self.expr, self.symbols)

    @cached_property
    def is_linear(self) -> bool:
        """Whether the gradient is constant (the Hessian vanishes identically)."""
        return all(entry == 0 for entry in self.hessian_expr)

    def value(self, q: ArrayLike) -> FloatArray:
        """``h(q)``: ``(..., n) → (...)``."""
        return self._fn("value", self.expr)(as_batch(q, "q", (self.n,)))

    def gradient(self, q: ArrayLike) -> FloatArray:
        """``∇h(q)``: ``(..., n) → (..., n)``."""
        g = self._fn("gradient", self.gradient_expr)(as_batch(q, "q", (self.n,)))
        return g[..., 0]

    def hessian(self, q: ArrayLike) -> FloatArray:
        """``∇²h(q)``: ``(..., n) → (..., n, n)``; :class:`InputError` where ``h`` is not
        twice differentiable as written (``abs``: its Hessian holds a ``DiracDelta``)."""
        if self.hessian_expr.has(sp.DiracDelta):
            raise InputError(f"{self}: {self.not_twice_differentiable}")
        return self._fn("hessian", self.hessian_expr)(as_batch(q, "q", (self.n,)))

    @cached_property
    def not_twice_differentiable(self) -> str:
        """Why ``∇²h`` cannot be evaluated (one line), or ``""`` where it can."""
        deltas = sorted({str(d) for d in self.hessian_expr.atoms(sp.DiracDelta)})
        if not deltas:
            return ""
        return (
            f"not twice differentiable (its second derivatives hold {', '.join(deltas)}, "
            "from abs or sign); write a smooth expression"
        )

    def _fn(self, key: str, expr: sp.Expr | sp.Matrix) -> Callable[[FloatArray], FloatArray]:
        if key not in self._compiled:
            self._compiled[key] = lambdify_batch(expr, self.n)
        return self._compiled[key]

    def __str__(self) -> str:
        return str(self.expr)
