"""The figures of the drift report (``repik drift --report``).

:func:`drift_plots` returns, for a :class:`~repik.experiment.drift.DriftMap`:

- ``histogram``: ``log₁₀`` of the first-cycle drift ``‖q_end(1) − q₀‖`` of the completed
  starts, one histogram per control;
- ``map``: the starts over the first two joints, one panel per control, coloured by
  ``log₁₀`` of their first-cycle drift; hovering shows a start's joints and drift;
- ``start``: clicking a start in the map draws its stored joint-space trajectory, the
  end of every cycle ``q_end(k)`` (:data:`CLICK_SCRIPT`), where the map holds them in
  memory (not for a ``drift.zarr`` store);
- ``per_cycle``: the median and the 95 % quantile of the drift after each cycle.

Drifts below ``1e-16`` are drawn at it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from repik.report._style import FLOOR, arm_units, mixed_unit, unit_label
from repik.report.html_plots import floor_note, line_styles, log_values, new_plot

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from repik.experiment.drift import DriftMap

CLICK_SCRIPT = """
(function () {
  const map = document.getElementById('plot-map');
  const detail = document.getElementById('plot-start');
  if (!map || !detail) return;
  map.on('plotly_click', function (event) {
    const point = event.points[0];
    const ends = point.customdata.slice(1);  // [start index, q_end(1) … q_end(K) per joint]
    const traces = ends.map(function (values, i) {
      return {x: values.map(function (v, k) { return k + 1; }), y: values,
              mode: 'lines+markers', name: 'joint ' + (i + 1)};
    });
    Plotly.react(detail, traces, Object.assign({}, detail.layout, {title: {
      text: point.data.name + ', start ' + point.customdata[0] + ': q_end(k) per cycle'}}))
      .catch(function () {});
  });
})();
"""


def drift_plots(result: DriftMap) -> list[tuple[str, go.Figure]]:
    """The figures of the module, ``(name, figure)`` in page order."""
    styles = line_styles([c.name for c in result.controls])
    unit = mixed_unit(arm_units(result.experiment.manipulator))
    plots = [("histogram", _histogram(result, styles, unit)), ("map", _map(result, unit))]
    if result.store is None:
        plots.append(("start", _detail()))
    plots.append(("per_cycle", _per_cycle(result, styles, unit)))
    return plots


def first_cycle_log(result: DriftMap) -> list[np.ndarray]:
    """Each control's ``log₁₀`` first-cycle drift over its completed starts (floored)."""
    return [np.log10(np.maximum(c.drift[c.completed, 0], FLOOR)) for c in result.controls]


def _histogram(result: DriftMap, styles: dict[str, Any], unit: str) -> go.Figure:
    import plotly.graph_objects as go

    fig = new_plot("first-cycle drift of the starts")
    for control, values in zip(result.controls, first_cycle_log(result), strict=True):
        fig.add_trace(
            go.Histogram(
                x=values,
                name=control.name,
                opacity=0.6,
                marker={"color": styles[control.name]["color"]},
            )
        )
    fig.update_layout(barmode="overlay")
    fig.update_xaxes(title_text=f"log₁₀ ‖q_end(1) − q₀‖ ({unit}; below {FLOOR:.0e} at it)")
    fig.update_yaxes(title_text="starts")
    return fig


def _map(result: DriftMap, unit: str) -> go.Figure:
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    arm = result.experiment.manipulator
    units = arm_units(arm)
    names = [c.name for c in result.controls]
    fig = make_subplots(rows=1, cols=len(names), subplot_titles=names, shared_yaxes=True)
    fig.update_layout(new_plot("the starts, coloured by their first-cycle drift", 460).layout)
    logs = [
        np.log10(np.maximum(np.nan_to_num(c.drift[:, 0], nan=np.inf), FLOOR))
        for c in result.controls
    ]
    finite = np.concatenate([v[np.isfinite(v)] for v in logs] or [np.zeros(1)])
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    for col, (control, values) in enumerate(zip(result.controls, logs, strict=True), start=1):
        ends = control.end_of_cycle  # (N, K, n), or (0, K, n) for a store
        custom = [[k, *(ends[k].T.tolist() if len(ends) else [])] for k in range(len(values))]
        fig.add_trace(
            go.Scatter(
                x=result.starts[:, 0],
                y=result.starts[:, 1],
                mode="markers",
                name=control.name,
                customdata=custom,
                showlegend=False,
                marker={
                    "color": np.where(np.isfinite(values), values, high),
                    "size": 7,
                    "colorscale": "Viridis",
                    "cmin": low,
                    "cmax": high,
                    "showscale": col == 1,
                    "colorbar": {"title": {"text": "log₁₀ drift"}},
                },
                text=[
                    f"drift {10**v:.3e} {unit}" if np.isfinite(v) else "stopped" for v in values
                ],
                hovertemplate="start %{customdata[0]}<br>%{x:.4f}, %{y:.4f}<br>%{text}"
                "<extra></extra>",
            ),
            row=1,
            col=col,
        )
        fig.update_xaxes(title_text=unit_label(arm.joint_names[0], units[0]), row=1, col=col)
    fig.update_yaxes(title_text=unit_label(arm.joint_names[1], units[1]), row=1, col=1)
    return fig


def _detail() -> go.Figure:
    fig = new_plot("click a start in the map: the end of each of its cycles, q_end(k)", 360)
    fig.update_xaxes(title_text="cycle k")
    fig.update_yaxes(title_text="joint value (rad or m)")
    return fig


def _per_cycle(result: DriftMap, styles: dict[str, Any], unit: str) -> go.Figure:
    import plotly.graph_objects as go

    fig, clipped = new_plot("drift per cycle over the starts: median and 95 % quantile"), False
    for control in result.controls:
        done = control.drift[control.completed]
        if not len(done):
            continue
        cycles = np.arange(1, done.shape[1] + 1)
        for level, dash in ((50, "solid"), (95, "dot")):
            values, cut = log_values(np.percentile(done, level, axis=0))
            clipped |= cut
            line = {**styles[control.name], "dash": dash}
            fig.add_trace(
                go.Scatter(
                    x=cycles,
                    y=values,
                    mode="lines+markers",
                    line=line,
                    name=f"{control.name} ({level} %)",
                )
            )
    fig.update_layout(title_text=f"drift per cycle over the starts{floor_note(clipped)}")
    fig.update_xaxes(title_text="cycle k", dtick=1)
    fig.update_yaxes(type="log", title_text=f"‖q_end(k) − q₀‖ ({unit})")
    return fig
