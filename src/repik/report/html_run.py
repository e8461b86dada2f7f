"""The figures of the run report (``repik run --report``), one Plotly figure each.

:func:`run_plots` returns, for an :class:`~repik.experiment.run.ExperimentResult`:

- ``arm``: the 3-D animation of every control (:mod:`repik.report.html_arm`), for arms
  with a ``skeleton``;
- ``joints``: each joint against time, one panel per joint, the region beyond its
  position limits shaded;
- ``drift``: ``‖q_end(k) − q₀‖`` per cycle ``k`` on a log axis;
- ``tracking``: the tracking error ``task_error(q, x_d)`` against time, log axis;
- ``measures``, where a control completed a cycle: effort ``∮‖q̇‖² dt``, excess effort
  and cycle change per cycle;
- ``limits``, where a control crossed a position limit: the cycle of its first crossing.

Long runs are thinned to :data:`MOST_POINTS` samples per control and line (the first
and last kept); values below ``1e-16`` are drawn at it on the log axes, as the titles say.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from repik.report._style import arm_units, mixed_unit, pretty, unit_label
from repik.report.html_arm import arm_animation, has_skeleton
from repik.report.html_plots import (
    LIMIT_FILL,
    floor_note,
    line_styles,
    log_values,
    new_plot,
    thinned,
)

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from repik.experiment.run import ExperimentResult

MOST_POINTS = 1500
PANEL_PX = 150  # height of one joint's panel


def run_plots(result: ExperimentResult) -> list[tuple[str, go.Figure]]:
    """The figures of the module, ``(name, figure)`` in page order (none when every
    control failed)."""
    sims = result.simulations
    if not sims:
        return []
    arm = result.experiment.manipulator
    styles = line_styles(list(sims))
    plots: list[tuple[str, go.Figure]] = []
    if has_skeleton(next(iter(sims.values()))):
        plots.append(("arm", arm_animation(sims, f"{arm.name}: every control, animated")))
    plots.append(("joints", _joints(result, styles)))
    plots.append(("drift", _drift(result, styles)))
    plots.append(("tracking", _tracking(result, styles)))
    measures = _measures(result, styles)
    if measures is not None:
        plots.append(("measures", measures))
    limits = _limits(result, styles)
    if limits is not None:
        plots.append(("limits", limits))
    return plots


def _joints(result: ExperimentResult, styles: dict[str, dict[str, Any]]) -> go.Figure:
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    arm = result.experiment.manipulator
    units = arm_units(arm)
    n = arm.n
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.02)
    base = new_plot("joints against time (beyond a position limit shaded)", 80 + PANEL_PX * n)
    fig.update_layout(base.layout)
    limits = arm.limits if arm.limits.has_position else None
    for key, sim in result.simulations.items():
        keep = thinned(len(sim.t), MOST_POINTS)
        for i in range(n):
            fig.add_trace(
                go.Scatter(
                    x=sim.t[keep],
                    y=sim.q[keep, i],
                    mode="lines",
                    name=key,
                    legendgroup=key,
                    showlegend=i == 0,
                    line=styles[key],
                ),
                row=i + 1,
                col=1,
            )
    for i in range(n):
        fig.update_yaxes(title_text=unit_label(arm.joint_names[i], units[i]), row=i + 1, col=1)
        if limits is None:
            continue
        low, high = float(limits.lower[i]), float(limits.upper[i])
        if not (np.isfinite(low) and np.isfinite(high)):
            continue
        values = np.concatenate([s.q[:, i] for s in result.simulations.values()])
        pad = 0.1 * max(high - low, 1e-9)
        bottom, top = min(low, float(values.min())) - pad, max(high, float(values.max())) + pad
        for a, b in ((bottom, low), (high, top)):
            fig.add_hrect(y0=a, y1=b, fillcolor=LIMIT_FILL, line_width=0, row=i + 1, col=1)
        fig.update_yaxes(range=[bottom, top], row=i + 1, col=1)
    fig.update_xaxes(title_text="time t (s)", row=n, col=1)
    return fig


def _drift(result: ExperimentResult, styles: dict[str, dict[str, Any]]) -> go.Figure:
    import plotly.graph_objects as go

    units = arm_units(result.experiment.manipulator)
    fig, clipped = new_plot("drift per cycle"), False
    for key, sim in result.simulations.items():
        values, cut = log_values(sim.drift)
        clipped |= cut
        fig.add_trace(
            go.Scatter(
                x=np.arange(1, len(values) + 1),
                y=values,
                mode="lines+markers",
                name=key,
                line=styles[key],
            )
        )
    fig.update_layout(title_text=f"drift per cycle{floor_note(clipped)}")
    fig.update_xaxes(title_text="cycle k", dtick=1)
    fig.update_yaxes(type="log", title_text=f"‖q_end(k) − q₀‖ ({mixed_unit(units)})")
    return fig


def _tracking(result: ExperimentResult, styles: dict[str, dict[str, Any]]) -> go.Figure:
    import plotly.graph_objects as go

    fig, clipped = new_plot("tracking error"), False
    for key, sim in result.simulations.items():
        keep = thinned(len(sim.t), MOST_POINTS)
        values, cut = log_values(sim.tracking_error[keep])
        clipped |= cut
        fig.add_trace(
            go.Scatter(x=sim.t[keep], y=values, mode="lines", name=key, line=styles[key])
        )
    fig.update_layout(title_text=f"tracking error{floor_note(clipped)}")
    fig.update_xaxes(title_text="time t (s)")
    fig.update_yaxes(type="log", title_text="‖f(q) − x_d‖ (task units: m, rad)")
    return fig


def _measures(result: ExperimentResult, styles: dict[str, dict[str, Any]]) -> go.Figure | None:
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    done = {r.name: r.measures for r in result.controls if r.measures is not None}
    done = {k: m for k, m in done.items() if m.effort.size}
    if not done:
        return None
    desired = next(iter(done.values())).desired
    titles = ("effort ∮‖q̇‖² dt", f"excess effort over {desired}", "cycle change ‖q_k − q_(k−1)‖")
    fig = make_subplots(rows=1, cols=3, subplot_titles=titles, horizontal_spacing=0.09)
    fig.update_layout(new_plot("per-cycle measures", 400).layout)
    for key, m in done.items():
        for col, values in enumerate((m.effort, m.excess_effort, m.cycle_change), start=1):
            shown, _ = log_values(values)
            fig.add_trace(
                go.Scatter(
                    x=np.arange(1, len(shown) + 1),
                    y=shown,
                    mode="lines+markers",
                    name=key,
                    legendgroup=key,
                    showlegend=col == 1,
                    line=styles[key],
                ),
                row=1,
                col=col,
            )
    units = mixed_unit(arm_units(result.experiment.manipulator))
    for col, label in enumerate((f"({units})²·s", f"({units})²·s", units), start=1):
        fig.update_yaxes(type="log", title_text=label, row=1, col=col)
        fig.update_xaxes(title_text="cycle k", dtick=1, row=1, col=col)
    return fig


def _limits(result: ExperimentResult, styles: dict[str, dict[str, Any]]) -> go.Figure | None:
    import plotly.graph_objects as go

    crossed = {
        r.name: r.limits.first_violation
        for r in result.controls
        if r.limits is not None and r.limits.first_violation is not None
    }
    if not crossed:
        return None
    fig = new_plot("cycles to a joint limit: the cycle of the first position-limit crossing", 300)
    for key, hit in crossed.items():
        assert hit is not None
        fig.add_trace(
            go.Bar(
                x=[hit.cycle],
                y=[key],
                orientation="h",
                name=key,
                marker={"color": styles[key]["color"]},
                hovertext=f"{pretty(hit.joint)} at its {hit.bound} limit, t = {hit.time_s:.4g} s",
            )
        )
    fig.update_xaxes(title_text="cycle of the first crossing", dtick=1)
    fig.update_yaxes(title_text="control")
    return fig
