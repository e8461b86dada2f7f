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
        """``∇²h`` as an n×n SymPy matrix, without the ``DiracDelta`` terms that vanish
        (``c(q) δ(a(q))`` with ``c = 0`` wherever ``a = 0``, as ``2 q1² δ(q1)`` in the
        Hessian of ``|q1|³``)."""
        hessian = sp.hessian(self.expr, self.symbols)
        return hessian.applyfunc(_without_null_deltas) if hessian.has(sp.DiracDelta) else hessian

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
        """``∇²h(q)``: ``(..., n) → (..., n, n)``; :class:`InputError` where the Hessian
        holds a ``DiracDelta`` that does not vanish (``|q1|``, at a kink of ``abs``). A
        Hessian that is only unbounded (``|q1|^1.5`` at ``q1 = 0``) is evaluated: inf or
        NaN there."""
        if self.hessian_expr.has(sp.DiracDelta):
            raise InputError(f"{self}: {self.not_twice_differentiable}")
        return self._fn("hessian", self.hessian_expr)(as_batch(q, "q", (self.n,)))

    @cached_property
    def not_twice_differentiable(self) -> str:
        """Why ``∇²h`` cannot be evaluated (one line: the ``DiracDelta`` terms left in
        :attr:`hessian_expr`), or ``""`` where it can."""
        deltas = sorted({str(d) for d in self.hessian_expr.atoms(sp.DiracDelta)})
        if not deltas:
            return ""
        return (
            f"not twice differentiable (its second derivatives hold {', '.join(deltas)}, "
            "from abs or sign, where its argument is 0); write a smooth expression"
        )

    def _fn(self, key: str, expr: sp.Expr | sp.Matrix) -> Callable[[FloatArray], FloatArray]:
        if key not in self._compiled:
            self._compiled[key] = lambdify_batch(expr, self.n)
        return self._compiled[key]

    def __str__(self) -> str:
        return str(self.expr)


def _without_null_deltas(entry: sp.Expr) -> sp.Expr:
    """``entry`` less each term ``c(q) δ(a)`` whose ``c`` is 0 on the zero set of ``a``,
    for ``a = a₁ q_k + a₀`` with a constant ``a₁ ≠ 0`` (``a₀`` free of ``q_k``: the zero
    set is ``q_k = −a₀/a₁``): the distribution ``c δ(a)`` is then 0. Any other delta
    stays."""
    for delta in entry.atoms(sp.DiracDelta):
        if len(delta.args) != 1:
            continue  # a derivative of δ
        slot = sp.Dummy("delta")
        linear = sp.expand(entry.subs(delta, slot))
        coefficient = sp.diff(linear, slot)
        if coefficient.has(slot):
            continue
        (argument,) = delta.args
        for joint in sorted(argument.free_symbols, key=str):
            if not argument.is_polynomial(joint) or sp.degree(argument, joint) != 1:
                continue
            a1 = sp.diff(argument, joint)
            if not (a1.is_number and a1 != 0):
                continue  # (q1 q2 is 0 on q2 = 0 too)
            root = sp.simplify(-(argument - a1 * joint) / a1)
            if sp.simplify(coefficient.subs(joint, root)) == 0:
                entry = linear.subs(slot, 0)
            break
    return entry
