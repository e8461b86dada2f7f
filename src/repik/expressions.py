"""A safe parser for joint-space expressions written in experiment and design files.

The grammar is a whitelist over Python's own ``ast``: numbers, the joint symbols
``q1 … qn``, the constants ``pi`` and ``e``, ``+ − * / **``, unary ``±``, parentheses
and calls of the functions in :data:`FUNCTIONS`. Nothing is evaluated: the tree is
translated node by node into SymPy, so ``eval`` and ``sympify`` never see the text.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping

import sympy as sp

from repik._symbolic import joint_symbols
from repik.errors import InputError

FUNCTIONS: dict[str, sp.Function] = {
    "sin": sp.sin,
    "cos": sp.cos,
    "tan": sp.tan,
    "asin": sp.asin,
    "acos": sp.acos,
    "atan": sp.atan,
    "sinh": sp.sinh,
    "cosh": sp.cosh,
    "tanh": sp.tanh,
    "exp": sp.exp,
    "log": sp.log,
    "sqrt": sp.sqrt,
    "abs": sp.Abs,
}
CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "e": sp.E}
MAX_LENGTH = 2000
MAX_DEPTH = 100  # nested operations: far beyond any formula, well within Python's stack
_BINARY = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)
_JOINT = re.compile(r"q([1-9][0-9]*)$")


def parse_expression(
    text: str, n: int, *, variables: Mapping[str, sp.Symbol] | None = None
) -> sp.Expr:
    """SymPy expression for ``text`` in the joints ``q1 … qn``; :class:`InputError` if unsafe.

    ``variables`` replaces the joints by other named symbols (a path's parameter ``t``:
    ``{"t": t}``, with ``n = 0``).
    """
    if not isinstance(text, str):
        raise InputError(f"expression must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise InputError(f"expression is longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise InputError(f"cannot parse expression {text!r}: {exc.msg}") from None
    except (RecursionError, MemoryError):  # the parser's own stack
        raise InputError(f"expression {_short(text)}: nested too deeply") from None
    if _depth(tree.body) > MAX_DEPTH:
        raise InputError(
            f"expression {_short(text)}: nested deeper than {MAX_DEPTH} levels of operations"
        )
    expr = _Translator(n, text, variables).visit(tree.body)
    check_finite_real(expr, f"expression {text!r}")
    return expr


def _depth(node: ast.AST) -> int:
    """The depth of the tree under ``node``, without recursion."""
    deepest, stack = 0, [(node, 1)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(item))
    return deepest


def _short(text: str) -> str:
    return repr(text) if len(text) <= 60 else repr(text[:40] + "…")


def check_finite_real(expr: sp.Expr, what: str) -> None:
    """Refuse expressions with infinities, NaN or imaginary constants (``1/0``, ``sqrt(-1)``)."""
    if expr.has(sp.zoo, sp.oo, -sp.oo, sp.nan, sp.I):
        raise InputError(f"{what}: evaluates to an infinite, undefined or complex value")


class _Translator:
    def __init__(self, n: int, text: str, variables: Mapping[str, sp.Symbol] | None) -> None:
        self.q = joint_symbols(n) if variables is None else ()
        self.variables = dict(variables or {})
        self.text = text

    def fail(self, what: str) -> InputError:
        names = ", ".join(self.variables) if self.variables else f"q1..q{len(self.q)}"
        valid = f"numbers, {names}, pi, e, + - * / **, {', '.join(FUNCTIONS)}"
        return InputError(f"expression {self.text!r}: {what} is not allowed; valid: {valid}")

    def visit(self, node: ast.AST) -> sp.Expr:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                raise self.fail(f"constant {node.value!r}")
            return (
                sp.nsimplify(node.value, rational=True)
                if isinstance(node.value, float)
                else sp.Integer(node.value)
            )
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.UAdd | ast.USub):
            operand = self.visit(node.operand)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return self.binary(node)
        if isinstance(node, ast.Call):
            return self.call(node)
        raise self.fail(f"syntax '{type(node).__name__}'")

    def name(self, identifier: str) -> sp.Expr:
        if identifier in CONSTANTS:
            return CONSTANTS[identifier]
        if identifier in self.variables:
            return self.variables[identifier]
        match = _JOINT.match(identifier)
        if match and int(match.group(1)) <= len(self.q):
            return self.q[int(match.group(1)) - 1]
        raise self.fail(f"name {identifier!r}")

    def binary(self, node: ast.BinOp) -> sp.Expr:
        left, right = self.visit(node.left), self.visit(node.right)
        if isinstance(node.op, ast.Add):
            return left + right
        if isinstance(node.op, ast.Sub):
            return left - right
        if isinstance(node.op, ast.Mult):
            return left * right
        if isinstance(node.op, ast.Div):
            return left / right
        if right.is_number and not (right.is_real and right.is_finite):
            raise self.fail(f"exponent {right}")
        if right.is_number and abs(float(right)) > 64:
            raise self.fail(f"exponent {right}")
        if left.is_number and right.is_number and left != 0:
            magnitude = abs(float(right)) * abs(float(sp.log(abs(left), 2)))
            if magnitude > 1024:  # e.g. ((2**64)**64)**64: an astronomically large number
                raise self.fail(f"power {left}**{right}")
        return left**right

    def call(self, node: ast.Call) -> sp.Expr:
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            raise self.fail("this function call")
        if node.keywords or len(node.args) != 1:
            raise self.fail(f"{node.func.id}() with other than one argument")
        result: sp.Expr = FUNCTIONS[node.func.id](self.visit(node.args[0]))
        return result
