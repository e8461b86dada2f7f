"""A sweep's summary: one row per point, as ``sweep.json`` and ``sweep.csv``.

Each row holds the point's ``id``, its ``status`` (``done``, ``kept``, ``failed``), the
value of every swept key (``null``/blank where the point does not set it), the headline
numbers of :func:`~repik.report.sweep_point.headline` (``null``/blank where they do not
apply), ``seconds`` and the one-line ``error`` of a failed point. In the CSV a list value
is written as JSON text.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from typing import Any

from repik.experiment.sweep_file import SweepSpec
from repik.report.sweep_point import PointOutcome

FORMAT = "repik-sweep"


def headline_columns(rows: Sequence[PointOutcome]) -> list[str]:
    """The headline numbers' names in the order the points first give them."""
    return list(dict.fromkeys(name for row in rows for name in row.headline))


def summary_document(spec: SweepSpec, rows: Sequence[PointOutcome]) -> dict[str, Any]:
    """``sweep.json``: the base, the swept keys, the columns and the rows."""
    columns = headline_columns(rows)
    return {
        "format": FORMAT,
        "base": spec.base,
        "kind": spec.kind,
        "keys": list(spec.keys),
        "headline": columns,
        "counts": {s: sum(r.status == s for r in rows) for s in ("done", "kept", "failed")},
        "points": [
            {
                "id": row.id,
                "status": row.status,
                "overrides": {key: row.overrides.get(key) for key in spec.keys},
                **{name: row.headline.get(name) for name in columns},
                "seconds": row.seconds,
                "error": row.error,
            }
            for row in rows
        ],
    }


def summary_csv(spec: SweepSpec, rows: Sequence[PointOutcome]) -> str:
    """``sweep.csv``: a header, then one line per point."""
    columns = headline_columns(rows)
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(["id", "status", *spec.keys, *columns, "seconds", "error"])
    for row in rows:
        values = [row.overrides.get(key) for key in spec.keys]
        numbers = [row.headline.get(name) for name in columns]
        writer.writerow(
            [
                row.id,
                row.status,
                *map(_cell, values),
                *map(_cell, numbers),
                _cell(row.seconds),
                row.error or "",
            ]
        )
    return text.getvalue()


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)
