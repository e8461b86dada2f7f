"""Shared pieces of the report's Plotly figures: each control's colour and dash (the rule of
:func:`repik.report._style.control_styles`, so a control looks the same on every page and
in every PNG/SVG figure), the common layout, and log-axis values.

Plotly is imported only when a figure is made.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from repik._validation import FloatArray
from repik.report._style import FLOOR, control_styles

if TYPE_CHECKING:
    import plotly.graph_objects as go

HEIGHT = 420  # px of a plain plot; the width follows the window
FONT = "system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif"
DASHES = {"-": "solid", "--": "dash", "-.": "dashdot"}
LIMIT_FILL = "rgba(120, 120, 120, 0.18)"  # beyond a joint limit
PATH_COLOUR = "rgba(150, 150, 150, 0.6)"  # the desired path


def line_styles(keys: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Each control's Plotly ``line`` (colour, dash, width) by key, in order."""
    out = {}
    for key, style in zip(keys, control_styles(list(keys)), strict=True):
        dash = DASHES.get(style.linestyle, "dot") if isinstance(style.linestyle, str) else "dot"
        out[key] = {"color": style.color, "dash": dash, "width": style.linewidth + 0.4}
    return out


def new_plot(title: str, height: int = HEIGHT) -> go.Figure:
    """An empty figure with the report's layout: titled, autosized to its box, legend on top."""
    import plotly.graph_objects as go

    fig = go.Figure()
    fig.update_layout(
        title={"text": title, "x": 0.01, "xanchor": "left"},
        height=height,
        autosize=True,
        margin={"l": 60, "r": 20, "t": 60, "b": 50},
        font={"family": FONT, "size": 13},
        template="plotly_white",
        legend={"orientation": "h", "yanchor": "bottom", "y": 1.0, "x": 1.0, "xanchor": "right"},
        hovermode="closest",
    )
    return fig


def log_values(values: FloatArray) -> tuple[list[float], bool]:
    """``values`` clipped below at :data:`~repik.report._style.FLOOR` for a log axis, as a
    list (NaN as ``None``, drawn as a gap), and whether any was clipped."""
    array = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(array)
    clipped = bool(np.any(array[finite] < FLOOR))
    shown = np.where(finite, np.maximum(array, FLOOR), np.nan)
    return [float(v) if np.isfinite(v) else None for v in shown.ravel()], clipped  # type: ignore[misc]


def floor_note(clipped: bool) -> str:
    """A title suffix saying that values below the floor are drawn at it."""
    return f" (values below {FLOOR:.0e} drawn at {FLOOR:.0e})" if clipped else ""


def thinned(count: int, most: int) -> np.ndarray:
    """At most ``most`` evenly spread indices of ``range(count)``, the first and last kept."""
    if count <= most:
        return np.arange(count)
    return np.unique(np.linspace(0, count - 1, most).round().astype(np.intp))
