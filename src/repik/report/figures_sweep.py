"""Figures of a sweep: each headline number against each swept parameter.

One figure ``sweep_<key>`` per swept key whose values are numbers, one panel per headline
number that some point gives; every point is a marker at its value of the key (the other
keys' values varying among the markers of one x), done and kept points alike, failed
points left out. Numbers that span more than two decades, all positive, get a log axis.
"""

from __future__ import annotations

import pathlib
import re
from collections.abc import Sequence

import numpy as np

from repik.report._style import PAPER_STYLES, new_figure, output_dir, save
from repik.report.sweep_point import PointOutcome
from repik.report.sweep_summary import headline_columns

PANEL = (3.2, 2.6)  # inches per panel
MAX_PANELS = 12


def sweep_figures(
    keys: Sequence[str], rows: Sequence[PointOutcome], out_dir: str | pathlib.Path
) -> list[pathlib.Path]:
    """Write the figures of the module docstring to ``out_dir``; the files written."""
    out = output_dir(out_dir)
    good = [row for row in rows if row.status != "failed"]
    columns = [
        c for c in headline_columns(good) if any(r.headline.get(c) is not None for r in good)
    ]
    columns = columns[:MAX_PANELS]
    files: list[pathlib.Path] = []
    for key in keys:
        pairs = [(row.overrides.get(key), row) for row in good]
        if not columns or not all(_scalar(x) for x, _ in pairs) or not pairs:
            continue
        fig = new_figure(PANEL[0] * min(len(columns), 3), PANEL[1] * -(-len(columns) // 3))
        axes = fig.subplots(-(-len(columns) // 3), min(len(columns), 3), squeeze=False).ravel()
        style = PAPER_STYLES["pseudoinverse"]
        for ax, column in zip(axes, columns, strict=False):
            xy = [
                (float(x or 0), r.headline[column])
                for x, r in pairs
                if r.headline.get(column) is not None
            ]
            if not xy:
                ax.set_visible(False)
                continue
            x, y = np.array(xy, dtype=float).T
            order = np.argsort(x, kind="stable")
            ax.plot(
                x[order],
                y[order],
                color=style.color,
                marker=style.marker,
                linestyle="none",
                markersize=5,
            )
            if np.all(y > 0) and y.max() > 100 * y.min():
                ax.set_yscale("log")
            ax.set_xlabel(key)
            ax.set_title(column, fontsize=9)
            ax.grid(True, alpha=0.3)
        for ax in axes[len(columns) :]:
            ax.set_visible(False)
        fig.suptitle(f"sweep over {key} ({len(pairs)} points)", fontsize=10)
        files += save(fig, out, f"sweep_{_slug(key)}")
    return files


def _scalar(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", key).strip("_")
