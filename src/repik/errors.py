"""One error hierarchy for repik.

Every error a user can cause is a :class:`RepikError`; its message is one line that
names the offending argument and, where there is a finite set, the valid choices.
The command-line interface turns a ``RepikError`` into exit status 2 with that line.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "AlgorithmicSingularityError",
    "DesignError",
    "InputError",
    "KinematicSingularityError",
    "PathError",
    "RepikError",
    "SingularityError",
    "SymbolicError",
    "UnknownNameError",
]


class RepikError(Exception):
    """Base class of every error raised by repik on bad input or an impossible request."""


class InputError(RepikError, ValueError):
    """An argument has the wrong shape, type or value."""


class UnknownNameError(InputError, KeyError):
    """A name (of a model, an inverse, a path kind, ...) is not one of the registered ones."""

    def __init__(self, what: str, name: object, choices: Iterable[str]) -> None:
        self.what = what
        self.name = name
        self.choices = tuple(sorted(choices))
        super().__init__(f"unknown {what} {name!r}; valid choices: {', '.join(self.choices)}")

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return str(self.args[0])


class PathError(InputError):
    """A path is malformed: not closed, not through the start, degenerate, unreachable."""


class SingularityError(RepikError, ArithmeticError):
    """A configuration where the requested inverse does not exist."""

    def __init__(self, message: str, q: object = None, s: float | None = None) -> None:
        self.q = q
        self.s = s
        super().__init__(message)


class KinematicSingularityError(SingularityError):
    """``J(q)`` loses rank: no generalized inverse exists at ``q``."""


class AlgorithmicSingularityError(SingularityError):
    """``J(q)`` is regular but the augmented Jacobian ``[J; vᵀ]`` is singular (``n_J·v = 0``)."""


class DesignError(RepikError):
    """A design problem is ill-posed or its optimiser failed."""


class SymbolicError(RepikError):
    """A symbolic form is unavailable or SymPy could not carry out a step."""
