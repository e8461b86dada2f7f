"""The figures of the check report (``repik check --report``).

:func:`check_plots` returns, for a :class:`~repik.experiment.check.CheckReport`:

- ``residuals``: ``log₁₀`` of the largest Lie bracket residual at each kept sample point;
- ``residual_map``, where the check computed one (3-joint arms): the residual over the
  region's last one or two free joints, ``log₁₀``;
- ``drift``: ``‖q_end(k) − q₀‖`` per cycle on the check's small circle (log axis).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from repik.report._style import FLOOR, arm_units, mixed_unit, unit_label
from repik.report.html_plots import floor_note, line_styles, log_values, new_plot

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from repik.experiment.check import CheckReport


def check_plots(report: CheckReport) -> list[tuple[str, go.Figure]]:
    """The figures of the module, ``(name, figure)`` in page order."""
    plots = [("residuals", _histogram(report))]
    if report.residual_map is not None:
        plots.append(("residual_map", _map(report)))
    if report.drift.simulation is not None:
        plots.append(("drift", _drift(report)))
    return plots


def residual_log(report: CheckReport) -> np.ndarray:
    """``log₁₀`` of each kept point's largest residual (floored at ``1e-16``)."""
    values = report.bracket.per_point
    return np.log10(np.maximum(values[np.isfinite(values)], FLOOR))


def _histogram(report: CheckReport) -> go.Figure:
    import plotly.graph_objects as go

    colour = line_styles([report.spec.name])[report.spec.name]["color"]
    fig = new_plot(f"Lie bracket residual at {report.bracket.evaluated} sample point(s)")
    fig.add_trace(
        go.Histogram(x=residual_log(report), name=report.spec.name, marker={"color": colour})
    )
    b = report.bracket.thresholds
    for x, text in (
        (b.repeatable_below, "repeatable below"),
        (b.not_repeatable_above, "not above"),
    ):
        fig.add_vline(x=float(np.log10(x)), line_dash="dash", annotation_text=text)
    fig.update_xaxes(title_text=f"log₁₀ largest bracket residual (below {FLOOR:.0e} at it)")
    fig.update_yaxes(title_text="sample points")
    return fig


def _map(report: CheckReport) -> go.Figure:
    import plotly.graph_objects as go

    grid = report.residual_map
    assert grid is not None
    arm = report.spec.manipulator
    units = arm_units(arm)
    labels = [unit_label(arm.joint_names[j], units[j]) for j in grid.joints]
    fig = new_plot("largest bracket residual over the region (log₁₀)", 480)
    values = np.log10(np.maximum(grid.residual, FLOOR))
    if len(grid.joints) == 1:
        fig.add_trace(go.Scatter(x=grid.axes[0], y=values, mode="lines", name="residual"))
        fig.update_yaxes(title_text="log₁₀ residual")
    else:
        fig.add_trace(
            go.Heatmap(
                x=grid.axes[0],
                y=grid.axes[1],
                z=values.T,
                colorscale="Viridis",
                colorbar={"title": {"text": "log₁₀"}},
            )
        )
        fig.update_yaxes(title_text=labels[1])
    fig.update_xaxes(title_text=labels[0])
    return fig


def _drift(report: CheckReport) -> go.Figure:
    import plotly.graph_objects as go

    sim = report.drift.simulation
    assert sim is not None
    values, clipped = log_values(sim.drift)
    unit = mixed_unit(arm_units(report.spec.manipulator))
    fig = new_plot(
        f"drift per cycle on a circle of radius {report.spec.radius:g} m" + floor_note(clipped)
    )
    line = line_styles([report.spec.name])[report.spec.name]
    fig.add_trace(
        go.Scatter(
            x=np.arange(1, len(values) + 1),
            y=values,
            mode="lines+markers",
            name=report.spec.name,
            line=line,
        )
    )
    fig.update_xaxes(title_text="cycle k", dtick=1)
    fig.update_yaxes(type="log", title_text=f"‖q_end(k) − q₀‖ ({unit})")
    return fig
