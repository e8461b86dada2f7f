"""The figures of the design report (``repik design --report``).

:func:`design_plots` returns, for a :class:`~repik.experiment.design_file.DesignRun`:

- ``cost``: the optimal cost against the basis size (the sweep), with the baselines;
- ``baselines``: the baselines' costs and the design's, as a table;
- ``certificate``: the margin certificate (required ε, observed minimum and where,
  the proven bound where there is one), as a table;
- for 3-joint arms, ``margin_map``: the algorithmic margin ``|n_J·v|/‖v‖`` over the
  region's last two free joints through the smallest observed margin, and
  ``stable_surface``: the level set ``h̃(q) = h̃(q₀)`` through ``[figures] through``
  (:func:`repik.report._level_set.level_set`).

A task-aware or tube design shows its headline table and file only (no figure).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from repik.errors import InputError
from repik.report._level_set import level_set
from repik.report._style import arm_units, unit_label
from repik.report.html_plots import new_plot

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from repik.experiment.design_file import AnyRun, DesignRun

GRID = 60
MARGIN = "algorithmic margin |n_J·v|/‖v‖ (unitless, 0 … 1)"


def design_plots(run: AnyRun) -> list[tuple[str, go.Figure]]:
    """The figures of the module, ``(name, figure)`` in page order."""
    from repik.experiment.design_file import DesignRun

    if not isinstance(run, DesignRun):
        return []
    plots = []
    if run.sweep:
        plots.append(("cost", _cost(run)))
    plots += [("baselines", _baselines(run)), ("certificate", _certificate(run))]
    if run.spec.manipulator.n == 3 and len(run.spec.region.free) >= 2:
        plots.append(("margin_map", margin_map(run)))
        surface = _surface(run)
        if surface is not None:
            plots.append(("stable_surface", surface))
    return plots


def _cost(run: DesignRun) -> go.Figure:
    import plotly.graph_objects as go

    from repik.report.figures_design import cost_unit

    points = [p for p in run.sweep if p.cost is not None]
    fig = new_plot("cost against basis size")
    fig.add_trace(
        go.Scatter(
            x=[p.size for p in points],
            y=[p.cost for p in points],
            mode="lines+markers",
            name="optimum in the span",
            text=[p.label for p in points],
        )
    )
    for name, cost in _baseline_costs(run).items():
        if cost is not None:
            fig.add_hline(y=cost, line_dash="dot", annotation_text=name)
    fig.update_xaxes(title_text="basis size N (functions h_i)", dtick=1)
    unit = cost_unit(run.spec.manipulator, run.spec.region.free)
    fig.update_yaxes(type="log", title_text=f"cost ∫‖G_r − G_d‖²_F dq ({unit})")
    return fig


def _baseline_costs(run: DesignRun) -> dict[str, float | None]:
    v = run.result.verification
    return {} if v is None else dict(v.baselines)


def _table(title: str, rows: list[tuple[str, str]]) -> go.Figure:
    import plotly.graph_objects as go

    fig = new_plot(title, 80 + 30 * max(len(rows), 1))
    fig.add_trace(
        go.Table(
            header={"values": ["", "value"]},
            cells={"values": [[r[0] for r in rows], [r[1] for r in rows]]},
        )
    )
    return fig


def _baselines(run: DesignRun) -> go.Figure:
    rows = [("the design", f"{run.result.cost:.6g}")]
    rows += [(k, "singular" if v is None else f"{v:.6g}") for k, v in _baseline_costs(run).items()]
    return _table("cost of the design and of the baselines", rows)


def _certificate(run: DesignRun) -> go.Figure:
    m = run.result.margin
    rows = [
        ("required ε", f"{m.epsilon:g}"),
        ("observed minimum", f"{m.observed_min:.6g}"),
        ("observed at q", ", ".join(f"{v:.4g}" for v in m.observed_at)),
        ("proven lower bound", "none" if m.certified is None else f"{m.certified:.6g}"),
        ("meets ε", str(m.meets_epsilon)),
    ]
    return _table("margin certificate", rows)


def margin_map(run: DesignRun) -> go.Figure:
    """The margin over the region's last two free joints (the others at the smallest
    observed margin's point): a heatmap of ``algorithmic_margin`` on a ``GRID²`` grid."""
    import plotly.graph_objects as go

    region, inverse, at = run.spec.region, run.result.inverse, run.result.margin.observed_at
    i, j = region.free[-2], region.free[-1]
    a = np.linspace(region.lower[i], region.upper[i], GRID)
    b = np.linspace(region.lower[j], region.upper[j], GRID)
    A, B = np.meshgrid(a, b, indexing="ij")
    q = np.tile(at, (GRID * GRID, 1))
    q[:, i], q[:, j] = A.ravel(), B.ravel()
    margin = inverse.algorithmic_margin(q).reshape(GRID, GRID)
    arm = run.spec.manipulator
    units = arm_units(arm)
    fig = new_plot("margin of the design over the region", 480)
    fig.add_trace(
        go.Heatmap(
            x=a,
            y=b,
            z=margin.T,
            colorscale="Viridis",
            colorbar={"title": {"text": "margin"}},
            name=MARGIN,
        )
    )
    fig.add_trace(
        go.Scatter(
            x=[at[i]],
            y=[at[j]],
            mode="markers",
            name="smallest observed",
            marker={"symbol": "star", "size": 14, "color": "black"},
        )
    )
    fig.update_xaxes(title_text=unit_label(arm.joint_names[i], units[i]))
    fig.update_yaxes(title_text=unit_label(arm.joint_names[j], units[j]))
    return fig


def _surface(run: DesignRun) -> go.Figure | None:
    import plotly.graph_objects as go

    spec = run.spec
    lower, upper = spec.region.lower.copy(), spec.region.upper.copy()
    fixed = upper <= lower
    lower[fixed] -= 0.5
    upper[fixed] += 0.5
    try:
        points = level_set(
            run.result.inverse.stable_surface_functions()[0],
            spec.through,
            lower,
            upper,
            grid=GRID // 2,
        ).points
    except InputError:
        return None
    arm = spec.manipulator
    labels: list[Any] = [
        unit_label(n, u) for n, u in zip(arm.joint_names, arm_units(arm), strict=True)
    ]
    fig = new_plot("stable surface h̃(q) = h̃(q₀) of the designed inverse", 560)
    fig.add_trace(
        go.Surface(
            x=points[..., 0],
            y=points[..., 1],
            z=points[..., 2],
            showscale=False,
            opacity=0.8,
            name="stable surface",
        )
    )
    fig.update_layout(
        scene={
            "xaxis": {"title": {"text": labels[0]}},
            "yaxis": {"title": {"text": labels[1]}},
            "zaxis": {"title": {"text": labels[2]}},
        }
    )
    return fig
