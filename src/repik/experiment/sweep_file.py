"""Sweep files (TOML): ``repik sweep SWEEP.toml``; one base file, many overridden copies.

A sweep file holds ``base``, a design, experiment or check file (relative to the sweep
file), and either ``[grid]``, a table of value lists whose product gives the points, or
``[[point]]`` tables, one per point. Keys are dotted paths into the base document:
``margin.epsilon``, ``start.q``, ``basis[2].degree`` (list items count from 1). A key's
last part may be new (the base parser then says whether it is a key of that table); every
part before it must exist, but a missing table (``[margin]`` absent from the base) is
created.

One key is derived rather than written through: ``region.half_width = h`` (one number for
every joint, or one per joint, ≥ 0) replaces the base box ``[region] lower/upper`` by
``c ± h`` about its centre ``c = (lower + upper)/2``, so that a sweep over ``h`` grows
or shrinks the box about the same configurations.

:func:`parse_sweep` validates the whole sweep before anything runs: every key and value
is applied to the base document alone and then every point's overrides together, and each
overridden document goes through the loader of its kind (the same ``parse_*`` functions
that ``repik design``, ``run`` and ``check`` use). The first failure is one
:class:`~repik.errors.InputError` line naming the sweep file and the key.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import pathlib
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from repik.errors import InputError, RepikError
from repik.experiment.check import parse_check
from repik.experiment.design_file import parse_design_spec
from repik.experiment.fields import is_number, plain, read_toml
from repik.experiment.spec import parse_experiment
from repik.limits import MAX_SWEEP_POINTS

KINDS = ("design", "experiment", "check")
HALF_WIDTH = "region.half_width"
ID_CHARS = 12  # hex digits of a point's id
PART = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)(?:\[([0-9]+)\])?")
PARSERS: dict[str, Callable[..., Any]] = {
    "design": parse_design_spec,
    "experiment": parse_experiment,
    "check": parse_check,
}


@dataclass(frozen=True)
class SweepPoint:
    """One point: its ``overrides`` (key → value, in the sweep's order), its ``id`` (a
    hash of them) and the overridden base document ``raw``."""

    id: str
    overrides: dict[str, Any]
    raw: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: the base file's ``kind``, name and folder, the swept ``keys``
    (in order) and the ``points``."""

    source: str
    kind: str
    base: str
    folder: str
    keys: tuple[str, ...]
    points: tuple[SweepPoint, ...]


def load_sweep(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and validate the sweep file ``path``; see the module docstring."""
    data, source, folder = read_toml(path)
    return parse_sweep(data, source, folder=folder)


def parse_sweep(
    data: Mapping[str, Any], source: str = "<dict>", *, folder: str | os.PathLike[str] = "."
) -> SweepSpec:
    """Validate the sweep ``data`` (a parsed TOML document); ``base`` is relative to
    ``folder``."""
    unknown = sorted(set(data) - {"base", "grid", "point"})
    if unknown:
        raise InputError(f"{source}: unknown key {unknown[0]!r}; valid keys: base, grid, point")
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise InputError(f"{source}: base: must name a design, experiment or check file")
    base_path = pathlib.Path(folder) / base
    raw, base_source, base_folder = read_toml(base_path)
    kind = base_kind(raw, base_source)
    listed = _listed(data, source)
    keys = tuple(dict.fromkeys(key for overrides in listed for key in overrides))
    for key in keys:  # each key alone first (each value once), so a bad key is named alone
        tried: set[str] = set()
        for overrides in listed:
            if key not in overrides:
                continue
            value = json.dumps(plain(overrides[key]), sort_keys=True, default=repr)
            if value not in tried:
                tried.add(value)
                _validated(kind, raw, {key: overrides[key]}, base_source, base_folder, source)
    points: list[SweepPoint] = []
    seen: dict[str, int] = {}
    for number, overrides in enumerate(listed, start=1):
        doc = _validated(kind, raw, overrides, base_source, base_folder, source)
        ident = point_id(overrides)
        if ident in seen:
            raise InputError(f"{source}: point[{number}] repeats point[{seen[ident]}]")
        seen[ident] = number
        points.append(SweepPoint(ident, overrides, doc))
    return SweepSpec(source, kind, base_source, str(base_folder), keys, tuple(points))


def base_kind(raw: Mapping[str, Any], source: str) -> str:
    """``"design"`` (a ``[[basis]]`` or ``[objective]``), ``"check"`` (an ``[inverse]``)
    or ``"experiment"`` (``[[control]]``)."""
    if "basis" in raw or "objective" in raw:
        return "design"
    if "inverse" in raw:
        return "check"
    if "control" in raw:
        return "experiment"
    raise InputError(
        f"{source}: not a design ([[basis]]), check ([inverse]) or experiment ([[control]]) file"
    )


def point_id(overrides: Mapping[str, Any]) -> str:
    """The first :data:`ID_CHARS` hex digits of the SHA-256 of the overrides as canonical
    JSON (keys sorted), the same whatever their order."""
    text = json.dumps(plain(overrides), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:ID_CHARS]


def _listed(data: Mapping[str, Any], source: str) -> list[dict[str, Any]]:
    """Every point's overrides, from ``[grid]`` (the product, last key fastest) or
    ``[[point]]``."""
    grid, table = data.get("grid"), data.get("point")
    if (grid is None) == (table is None):
        raise InputError(f"{source}: give either [grid] or [[point]] tables, not both or none")
    if grid is not None:
        if not isinstance(grid, Mapping) or not grid:
            raise InputError(f"{source}: grid: is empty; give value lists like 'margin.epsilon'")
        for key, values in grid.items():
            if isinstance(values, Mapping):
                raise InputError(
                    f'{source}: grid.{key}: is a table; quote a dotted key: "{key}.'
                    f'{next(iter(values), "x")}" = [ … ]'
                )
            if not isinstance(values, list) or not values:
                raise InputError(f'{source}: grid."{key}": must be a non-empty list of values')
        count = 1
        for values in grid.values():
            count *= len(values)
        _bounded(count, source)
        names = list(grid)
        return [
            dict(zip(names, combo, strict=True)) for combo in itertools.product(*grid.values())
        ]
    if not isinstance(table, list) or not table or not all(isinstance(t, Mapping) for t in table):
        raise InputError(f"{source}: point: must be [[point]] tables of overrides")
    _bounded(len(table), source)
    for number, overrides in enumerate(table, start=1):
        if not overrides:
            raise InputError(f"{source}: point[{number}]: is empty; give at least one key")
        for key, value in overrides.items():
            if isinstance(value, Mapping):  # check.cycles = 1 is the table check = {cycles = 1}
                raise InputError(
                    f"{source}: point[{number}].{key}: is a table, which would replace the "
                    f'base\'s whole [{key}]; quote a dotted key: "{key}.{next(iter(value), "x")}" '
                    "= …"
                )
    return [dict(overrides) for overrides in table]


def _bounded(count: int, source: str) -> None:
    if count > MAX_SWEEP_POINTS:
        raise InputError(f"{source}: {count} points, more than {MAX_SWEEP_POINTS}")


def _validated(
    kind: str,
    raw: Mapping[str, Any],
    overrides: Mapping[str, Any],
    base_source: str,
    base_folder: pathlib.Path,
    source: str,
) -> dict[str, Any]:
    """``raw`` with ``overrides`` applied, checked by the base kind's loader."""
    named = ", ".join(f'"{key}"' for key in overrides)
    try:
        doc = apply_overrides(raw, overrides)
        PARSERS[kind](doc, base_source, folder=base_folder)
    except RepikError as exc:
        raise InputError(f"{source}: {named}: {exc}") from None
    return doc


def apply_overrides(raw: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``raw`` with each dotted key of ``overrides`` set (see the module)."""
    doc: dict[str, Any] = plain(raw)
    for key, value in overrides.items():
        if key == HALF_WIDTH:
            _half_width(doc, value)
        else:
            _set(doc, key, plain(value))
    return doc


def _set(doc: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    matches = [PART.fullmatch(part) for part in parts]
    if not all(matches):
        raise InputError(f"not a key path (parts like name or name[2], joined by dots): {key!r}")
    node: Any = doc
    for depth, match in enumerate(matches):
        assert match is not None
        name, index = match.group(1), match.group(2)
        last = depth == len(parts) - 1
        where = ".".join(parts[: depth + 1])
        if not isinstance(node, dict):
            raise InputError(f"{where}: {'.'.join(parts[:depth])} is not a table")
        if index is None:
            if last:
                node[name] = value
            else:
                node = node.setdefault(name, {})
            continue
        items = node.get(name)
        if not isinstance(items, list):
            raise InputError(f"{where}: the base file has no list {name!r} to index")
        i = int(index)
        if not 1 <= i <= len(items):
            raise InputError(f"{where}: {name} has items 1…{len(items)} (counting from 1)")
        if last:
            items[i - 1] = value
        else:
            node = items[i - 1]


def _half_width(doc: dict[str, Any], value: Any) -> None:
    region = doc.get("region")
    if not isinstance(region, dict) or region.get("kind", "box") != "box":
        raise InputError(f"{HALF_WIDTH}: needs a box [region] with lower and upper")
    lower, upper = region.get("lower"), region.get("upper")
    if not (isinstance(lower, list) and isinstance(upper, list) and len(lower) == len(upper)):
        raise InputError(f"{HALF_WIDTH}: needs a box [region] with lower and upper")
    if not all(is_number(v) for v in (*lower, *upper)):
        return  # the loader names the bad bound
    n = len(lower)
    widths = [value] * n if is_number(value) else value
    if not (isinstance(widths, list) and len(widths) == n and all(is_number(w) for w in widths)):
        raise InputError(f"{HALF_WIDTH}: must be a number or a list of {n} numbers (one a joint)")
    if any(not 0 <= float(w) < float("inf") for w in widths):
        raise InputError(f"{HALF_WIDTH}: must be finite and ≥ 0, got {value!r}")
    centre = [(float(a) + float(b)) / 2 for a, b in zip(lower, upper, strict=True)]
    region["lower"] = [c - float(w) for c, w in zip(centre, widths, strict=True)]
    region["upper"] = [c + float(w) for c, w in zip(centre, widths, strict=True)]
