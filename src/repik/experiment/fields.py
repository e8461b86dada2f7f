"""Reading the tables of an experiment file key by key, with errors that name the key.

A :class:`Table` wraps one TOML table (``[robot]``, ``control[2]``, the root) and
reads typed values from it. Every failure is an :class:`ExperimentError` whose one
line names the source, the full key (``[path].kind``, ``control[2].weights``) and,
where there is a finite set, the valid choices. Errors raised by the constructors
behind a key are re-raised with that key in front (:meth:`Table.building`).
"""

from __future__ import annotations

import functools
import math
import os
import pathlib
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar, cast

import numpy as np

from repik._validation import FloatArray
from repik.errors import InputError
from repik.files import FileReadError, read_input

__all__ = ["ExperimentError", "Table"]


class ExperimentError(InputError):
    """A bad experiment file or spec: one line ``source: key: what is wrong``."""

    def __init__(self, message: str, *, key: str | None = None, source: str | None = None) -> None:
        self.key = key
        self.source = source
        text = ": ".join(part for part in (source, key, message) if part)
        super().__init__(" ".join(text.splitlines()))


Parse = TypeVar("Parse", bound=Callable[..., Any])


def nesting_guarded(parse: Parse) -> Parse:
    """``parse(data, source, …)`` with a :class:`RecursionError` (a document nested deeper
    than Python's stack, which only a dict built in Python can be) turned into one line
    naming ``source``."""

    @functools.wraps(parse)
    def guarded(data: Any, source: str = "<dict>", *args: Any, **kwargs: Any) -> Any:
        try:
            return parse(data, source, *args, **kwargs)
        except RecursionError:
            raise ExperimentError("the document is nested too deeply", source=source) from None

    return cast(Parse, guarded)


class Table:
    """One table of the file, labelled ``[path]`` or ``control[2]`` (``""`` for the root)."""

    def __init__(self, data: object, label: str, source: str) -> None:
        self.label = label
        self.source = source
        if not isinstance(data, Mapping):
            raise self.error(None, f"must be a table, got {describe(data)}")
        self.data: Mapping[str, Any] = data

    # --- structure -------------------------------------------------------------------

    def key(self, name: str | None) -> str:
        """The full name of key ``name`` (the table's own label for ``None``)."""
        if name is None:
            return self.label
        return f"{self.label}.{name}" if self.label else f"[{name}]"

    def error(self, name: str | None, message: str) -> ExperimentError:
        return ExperimentError(message, key=self.key(name) or None, source=self.source)

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def only(self, allowed: Sequence[str], context: str = "") -> None:
        """Reject any key outside ``allowed``, listing the valid ones."""
        unknown = sorted(str(name) for name in self.data if name not in allowed)
        if unknown:
            what = "section" if not self.label else "key"
            valid = ", ".join(sorted(allowed))
            raise self.error(unknown[0], f"unknown {what}{context}; valid {what}s: {valid}")

    def table(self, name: str) -> Table:
        """The sub-table ``name`` (required)."""
        return Table(self.get(name), self.key(name), self.source)

    def tables(self, name: str) -> list[Table]:
        """The non-empty array of tables ``name``, labelled ``name[1]``, ``name[2]``, …"""
        key = f"[[{name}]]" if not self.label else self.key(name)
        value = self.data.get(name, [])
        if not isinstance(value, list):
            got = f"a single [{name}] table" if isinstance(value, Mapping) else describe(value)
            message = f"must be an array of tables written [[{name}]], got {got}"
            raise ExperimentError(message, key=key, source=self.source)
        if not value:
            message = f"at least one [[{name}]] table is required"
            raise ExperimentError(message, key=key, source=self.source)
        return [Table(item, f"{name}[{i}]", self.source) for i, item in enumerate(value, 1)]

    @contextmanager
    def building(self, name: str | None) -> Iterator[None]:
        """Re-raise an :class:`InputError` from the block with key ``name`` in front."""
        try:
            yield
        except ExperimentError:
            raise
        except InputError as exc:
            raise self.error(name, str(exc)) from exc

    # --- values ----------------------------------------------------------------------

    def get(self, name: str, default: Any = None) -> Any:
        """The raw value of ``name``; a missing key is an error unless ``default`` is given."""
        if name in self.data:
            return self.data[name]
        if default is None:
            raise self.error(name, "missing required " + ("key" if self.label else "section"))
        return default

    def text(self, name: str, default: str | None = None) -> str:
        value = self.get(name, default)
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {describe(value)}")
        return value

    def choice(self, name: str, choices: Sequence[str], default: str | None = None) -> str:
        value = self.get(name, default)
        if not isinstance(value, str) or value not in choices:
            shown = repr(value) if isinstance(value, str) else describe(value)
            raise self.error(name, f"unknown value {shown}; valid choices: {', '.join(choices)}")
        return value

    def number(
        self,
        name: str,
        default: float | None = None,
        *,
        positive: bool = False,
        within: tuple[float, float] | None = None,
    ) -> float:
        value = self.get(name, default)
        if not is_number(value) or not _finite(value) or (positive and value <= 0):
            kind = "a positive finite number" if positive else "a finite number"
            raise self.error(name, f"must be {kind}, got {describe(value)}")
        if within is not None and not within[0] <= value <= within[1]:
            raise self.error(
                name, f"must be in [{within[0]:g}, {within[1]:g}], got {describe(value)}"
            )
        return float(value)

    def integer(
        self,
        name: str,
        default: int | None = None,
        *,
        minimum: int = 0,
        maximum: int | None = None,
    ) -> int:
        value = self.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(name, f"must be an integer ≥ {minimum}, got {describe(value)}")
        if maximum is not None and value > maximum:
            raise self.error(name, f"must be at most {maximum}, got {describe(value)}")
        return value

    def numbers(self, name: str) -> FloatArray:
        """A number or (nested, rectangular) lists of finite numbers, as float64."""
        value = self.get(name)
        array = as_array(value)
        if array is None:
            raise self.error(name, f"must be numbers or lists of numbers, got {describe(value)}")
        if not np.all(np.isfinite(array)):
            raise self.error(name, "must be finite (no nan or inf)")
        return array

    def vector(self, name: str, size: int, what: str) -> FloatArray:
        """A list of ``size`` finite numbers; ``what`` says what they are, for the message."""
        array = self.numbers(name)
        if array.shape != (size,):
            got = f"{len(array)}" if array.ndim == 1 else f"shape {array.shape}"
            raise self.error(name, f"must be a list of {size} numbers ({what}), got {got}")
        return array

    def points(self, name: str, dim: int) -> FloatArray:
        """A non-empty list of points with ``dim`` coordinates each: ``(k, dim)``."""
        array = as_array(self.get(name))
        coordinates = {2: "[x, y]", 3: "[x, y, z]"}.get(dim, f"[{dim} coordinates]")
        if array is None or array.ndim != 2 or array.shape[1] != dim:
            raise self.error(name, f"must be a non-empty list of {coordinates} points (m)")
        if not np.all(np.isfinite(array)):
            raise self.error(name, "must be finite (no nan or inf)")
        return array


def _finite(value: float) -> bool:
    """Finite as a float64 (an ``int`` beyond its range, e.g. 10⁴⁰⁰, is not)."""
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def is_number(value: object) -> bool:
    """An ``int`` or ``float`` but not a ``bool``."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def as_array(value: object) -> FloatArray | None:
    """A number or rectangular nested lists of numbers as float64; ``None`` otherwise."""
    if not _numeric(value):
        return None
    try:
        return np.array(value, dtype=np.float64)
    except ValueError:  # ragged lists
        return None


def _numeric(value: object) -> bool:
    if isinstance(value, list | tuple):
        return all(_numeric(item) for item in value)
    return is_number(value)


def describe(value: object) -> str:
    """A short description of a bad value for a message: its repr, or its type when long."""
    text = repr(value)
    return text if len(text) <= 60 else f"a {type(value).__name__} ({text[:40]}…)"


def read_toml(path: str | os.PathLike[str]) -> tuple[dict[str, Any], str, pathlib.Path]:
    """The parsed TOML file ``path``, its name and its folder; one-line errors."""
    source = os.fspath(path)
    try:
        data = tomllib.loads(read_input(source, "TOML").decode("utf-8"))
    except FileReadError as exc:
        raise ExperimentError(exc.reason, source=source) from None
    except RecursionError:
        raise ExperimentError("invalid TOML: nested too deeply", source=source) from None
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentError(f"invalid TOML: {exc}", source=source) from None
    except UnicodeDecodeError:
        raise ExperimentError("invalid TOML: the file is not UTF-8 text", source=source) from None
    return data, source, pathlib.Path(source).parent


def plain(value: Any) -> Any:
    """A deep copy with mappings as ``dict`` and sequences as ``list`` (JSON-ready)."""
    if isinstance(value, Mapping):
        return {str(key): plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [plain(item) for item in value]
    return value
