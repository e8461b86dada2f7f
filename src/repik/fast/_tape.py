"""SymPy expressions in ``q1 … qn`` as a register *tape* that one compiled kernel runs.

:func:`expression_tape` turns a list of expressions (for the extended Jacobian: the
``n`` entries of ``∇φ`` and the ``n²`` of ``∇²φ``) into straight-line instructions
after common-subexpression elimination, so the kernels need no per-expression code.
Registers: ``0 … n−1`` hold ``q``, ``n … n + C − 1`` the constants, and instruction
``i`` writes register ``n + C + i``. Instruction ``i`` is ``(op, a, b)`` with ``op`` one
of :data:`OPS` applied to registers ``a`` (and ``b`` for binary ops); :data:`UNARY`
ops ignore ``b``. ``outputs[k]`` is the register of expression ``k``.

Expressions with anything else (``Piecewise``, ``DiracDelta`` from differentiating
``abs`` twice, complex constants, …) give ``None``: the caller keeps the NumPy path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from repik._symbolic import joint_symbols
from repik._validation import FloatArray

ADD, SUB, MUL, DIV, POW = 0, 1, 2, 3, 4
NEG, INV, SQRT, SIN, COS, TAN, ASIN, ACOS, ATAN = 5, 6, 7, 8, 9, 10, 11, 12, 13
SINH, COSH, TANH, EXP, LOG, ABS, SIGN = 14, 15, 16, 17, 18, 19, 20
OPS = 21
UNARY: dict[type, int] = {
    sp.sin: SIN,
    sp.cos: COS,
    sp.tan: TAN,
    sp.asin: ASIN,
    sp.acos: ACOS,
    sp.atan: ATAN,
    sp.sinh: SINH,
    sp.cosh: COSH,
    sp.tanh: TANH,
    sp.exp: EXP,
    sp.log: LOG,
    sp.Abs: ABS,
    sp.sign: SIGN,
}


@dataclass(frozen=True)
class Tape:
    """``code (K, 3)`` instructions, ``constants (C,)``, ``outputs (k,)`` registers, for
    expressions in ``n`` joints."""

    code: NDArray[np.int64]
    constants: FloatArray
    outputs: NDArray[np.int64]
    n: int

    @property
    def registers(self) -> int:
        """``n + C + K``: ``q``, the constants and one register per instruction."""
        return self.n + int(self.constants.shape[0] + self.code.shape[0])


class _Unsupported(Exception):
    pass


def expression_tape(exprs: Sequence[sp.Expr], n: int) -> Tape | None:
    """The :class:`Tape` of ``exprs`` in ``q1 … qn``; ``None`` if a node is unsupported."""
    replacements, reduced = sp.cse(list(exprs))
    builder = _Builder(n)
    try:
        for symbol, expr in replacements:
            builder.known[symbol] = builder.emit(expr)
        outputs = [builder.emit(expr) for expr in reduced]
    except _Unsupported:
        return None
    return builder.tape(outputs)


class _Builder:
    """Emits instructions for expression trees; operands are symbolic registers until
    :meth:`tape` numbers them (constants go before all instructions)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.known: dict[sp.Basic, tuple[str, int]] = {
            s: ("q", j) for j, s in enumerate(joint_symbols(n))
        }
        self.constants: dict[float, int] = {}
        self.code: list[tuple[int, tuple[str, int], tuple[str, int]]] = []

    def const(self, value: float) -> tuple[str, int]:
        if not np.isfinite(value):
            raise _Unsupported
        return ("c", self.constants.setdefault(value, len(self.constants)))

    def op(self, op: int, a: tuple[str, int], b: tuple[str, int] | None = None) -> tuple[str, int]:
        self.code.append((op, a, a if b is None else b))
        return ("t", len(self.code) - 1)

    def emit(self, e: sp.Basic) -> tuple[str, int]:
        if e in self.known:
            return self.known[e]
        if not e.free_symbols:
            try:
                return self.const(float(e))
            except TypeError:  # a complex or undefined constant
                raise _Unsupported from None
        if isinstance(e, sp.Add):
            return self._fold(ADD, e.args)
        if isinstance(e, sp.Mul):
            return self._product(e)
        if isinstance(e, sp.Pow):
            return self._power(e.base, e.exp)
        kind = UNARY.get(type(e))
        if kind is not None and len(e.args) == 1:
            return self.op(kind, self.emit(e.args[0]))
        raise _Unsupported

    def _fold(self, op: int, args: Sequence[sp.Basic]) -> tuple[str, int]:
        acc = self.emit(args[0])
        for arg in args[1:]:
            acc = self.op(op, acc, self.emit(arg))
        return acc

    def _product(self, e: sp.Mul) -> tuple[str, int]:
        """``Π num / Π den`` (factors with a negative exponent divide, as NumPy's printer
        writes them); a coefficient −1 becomes a negation."""
        coefficient, factors = e.as_coeff_mul()
        num = [f for f in factors if not (f.is_Pow and f.exp.is_negative)]
        den = [sp.Pow(f.base, -f.exp) for f in factors if f.is_Pow and f.exp.is_negative]
        value = self._fold(MUL, num) if num else self.const(1.0)
        if den:
            value = self.op(DIV, value, self._fold(MUL, den))
        if coefficient == -1:
            return self.op(NEG, value)
        if coefficient != 1:
            return self.op(MUL, self.emit(coefficient), value)
        return value

    def _power(self, base: sp.Basic, exp: sp.Basic) -> tuple[str, int]:
        b = self.emit(base)
        if exp == 2:
            return self.op(MUL, b, b)
        if exp == sp.Rational(1, 2):
            return self.op(SQRT, b)
        if exp == -sp.Rational(1, 2):
            return self.op(INV, self.op(SQRT, b))
        if exp == -1:
            return self.op(INV, b)
        if exp.is_number and exp.is_negative:
            return self.op(INV, self._power(base, -exp))
        return self.op(POW, b, self.emit(exp))

    def tape(self, outputs: list[tuple[str, int]]) -> Tape:
        C = len(self.constants)
        base = {"q": 0, "c": self.n, "t": self.n + C}

        def reg(operand: tuple[str, int]) -> int:
            return base[operand[0]] + operand[1]

        code = np.array([(op, reg(a), reg(b)) for op, a, b in self.code], dtype=np.int64).reshape(
            -1, 3
        )
        constants = np.zeros(C)
        for value, index in self.constants.items():
            constants[index] = value
        return Tape(code, constants, np.array([reg(o) for o in outputs], dtype=np.int64), self.n)
