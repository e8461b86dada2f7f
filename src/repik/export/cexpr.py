"""C99 expressions with constant folding, and the statements that name them.

A *value* is a Python ``float`` (a constant, folded at generation time) or a string (a
C expression). :func:`mul` and :func:`add` drop exact zeros and unit factors, so a
transform entry that is exactly 0 or 1 in the model costs nothing at run time (the
same products the compiled kernels skip). :class:`Block` collects ``const double``
statements, giving each non-trivial value one name.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

Value = float | str
_LET = re.compile(r"^const double ([A-Za-z_][A-Za-z0-9_]*) = (.*);$")
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?$")


def comment(text: str) -> str:
    """``text`` safe inside a C block comment: no ``*/`` (which would end it) and no line
    breaks (each line of a generated comment starts with `` * ``)."""
    return " ".join(text.splitlines()).replace("*/", "* /")


def literal(x: float) -> str:
    """``x`` as a C double literal that reads back exactly (shortest round trip)."""
    text = repr(float(x))
    if text in ("inf", "-inf", "nan"):
        raise ValueError(f"no C literal for {text}")
    return text if any(c in text for c in ".e") else text + ".0"


def c(value: Value) -> str:
    """The C text of ``value``, parenthesised unless it is a name or a literal."""
    if isinstance(value, float):
        text = literal(value)
        return f"({text})" if text.startswith("-") else text
    return value if _NAME.match(value) else f"({value})"


def mul(a: Value, b: Value) -> Value:
    """``a b``, folded: a zero factor gives ``0.0``, a unit factor the other one."""
    if isinstance(a, float) and isinstance(b, float):
        return a * b
    if isinstance(b, float):
        a, b = b, a
    if isinstance(a, float):
        if a == 0.0:
            return 0.0
        if a == 1.0:
            return b
        if a == -1.0:
            return f"-{c(b)}"
    return f"{c(a)} * {c(b)}"


def add(*terms: Value) -> Value:
    """``Σ terms`` left to right, exact zeros dropped (``0.0`` for none)."""
    kept = [t for t in terms if not (isinstance(t, float) and t == 0.0)]
    if not kept:
        return 0.0
    if all(isinstance(t, float) for t in kept):
        total = 0.0
        for t in kept:
            total += float(t)
        return total
    return " + ".join(c(t) for t in kept)


def sub(a: Value, b: Value) -> Value:
    """``a − b``, folded."""
    if isinstance(b, float) and b == 0.0:
        return a
    if isinstance(a, float) and isinstance(b, float):
        return a - b
    if isinstance(a, float) and a == 0.0:
        return f"-{c(b)}"
    return f"{c(a)} - {c(b)}"


@dataclass
class Block:
    """Statements of one C function body; ``prefix`` names its temporaries."""

    prefix: str = "t"
    lines: list[str] = field(default_factory=list)
    count: int = 0

    def let(self, value: Value) -> Value:
        """``value`` named by a ``const double`` (a constant or a name is returned as is)."""
        if isinstance(value, float) or _NAME.match(value):
            return value
        name = f"{self.prefix}{self.count}"
        self.count += 1
        self.lines.append(f"const double {name} = {value};")
        return name

    def define(self, name: str, value: str) -> str:
        """``const double name = value;`` under a name of the caller's choosing."""
        self.lines.append(f"const double {name} = {value};")
        return name

    def put(self, line: str) -> None:
        self.lines.append(line)

    def text(self, indent: str = "    ") -> str:
        """The statements, less the ``const double`` ones nothing after them reads."""
        kept: list[str] = []
        used: set[str] = set()
        for line in reversed(self.lines):
            match = _LET.match(line)
            if match and match.group(1) not in used:
                continue
            used.update(_WORD.findall(line if not match else match.group(2)))
            kept.append(line)
        return "".join(f"{indent}{line}\n" for line in reversed(kept))
