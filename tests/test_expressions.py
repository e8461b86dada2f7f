"""The safe expression grammar: what it accepts, what it refuses, and that it never evaluates."""

from __future__ import annotations

import pytest
import sympy as sp

from repik._symbolic import joint_symbols
from repik.errors import InputError
from repik.expressions import parse_expression

q1, q2, q3 = joint_symbols(3)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("q1 + q2 + q3", q1 + q2 + q3),
        ("2*sin(q1)**2 - q3/pi", 2 * sp.sin(q1) ** 2 - q3 / sp.pi),
        ("-(q1 - 0.5) * exp(q2)", -(q1 - sp.Rational(1, 2)) * sp.exp(q2)),
        ("sqrt(q1**2 + 1) + log(2 + cos(q3))", sp.sqrt(q1**2 + 1) + sp.log(2 + sp.cos(q3))),
        ("  +q2  ", q2),
        ("e**q1 + abs(q2)", sp.E**q1 + sp.Abs(q2)),
    ],
)
def test_accepts_the_grammar(text: str, expected: sp.Expr) -> None:
    assert sp.simplify(parse_expression(text, 3) - expected) == 0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("__import__('os').system('true')", "function call is not allowed"),
        ("q1.real", "syntax 'Attribute'"),
        ("q4", "name 'q4'"),
        ("x + 1", "name 'x'"),
        ("q1 if q2 else q3", "syntax 'IfExp'"),
        ("[q1]", "syntax 'List'"),
        ("lambda: 1", "syntax 'Lambda'"),
        ("q1 % 2", "syntax 'BinOp'"),
        ("2 ** 1000", "exponent 1000"),
        ("sin(q1, q2)", "other than one argument"),
        ("'text'", "constant 'text'"),
        ("True", "constant True"),
        ("q1 +", "cannot parse"),
        ("q" + "1+" * 1500 + "1", "longer than"),
    ],
)
def test_refuses_everything_else(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        parse_expression(text, 3)


def test_message_lists_valid_choices() -> None:
    with pytest.raises(InputError, match=r"valid: numbers, q1\.\.q3, pi, e, .*sin, cos"):
        parse_expression("foo(q1)", 3)


def test_not_a_string() -> None:
    with pytest.raises(InputError, match="must be a string"):
        parse_expression(3, 3)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "text", ["1/0", "q1/0", "log(0)", "sqrt(-1)*q1", "1e400*q1", "q1**sqrt(-1)", "q1**(1/0)"]
)
def test_refuses_infinite_or_complex_values(text: str) -> None:
    with pytest.raises(InputError):
        parse_expression(text, 3)


def test_refuses_astronomical_powers() -> None:
    with pytest.raises(InputError, match="power"):
        parse_expression("((2**64)**64)**64", 3)


def test_scalar_function_text_goes_through_the_parser(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from repik.scalar import ScalarFunction

    marker = tmp_path / "pwned"
    with pytest.raises(InputError):
        ScalarFunction(f"__import__('pathlib').Path('{marker}').touch()", 3)
    assert not marker.exists()
    assert ScalarFunction("q1 + q2", 3).expr == q1 + q2
