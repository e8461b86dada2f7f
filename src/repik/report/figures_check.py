"""Figures of a repeatability check (``repik check``), as PNG and SVG.

:func:`check_figures` takes a :class:`~repik.experiment.check.CheckReport` and writes

- ``check_residual_histogram``: the Lie bracket residual (the largest over the pairs
  of columns) at the sample points that were evaluated, on a log axis with
  log-spaced bins, and the verdict's two thresholds;
- for 3-joint arms, ``check_residual_map``: the residual over the region's last two
  free joints (the other joint at the check's start), log colour scale, singular cells
  left blank, with the start and the sample's worst point (projected); for one free
  joint, the residual along it;
- ``check_drift_per_cycle``: ``‖q_end(k) − q₀‖`` per cycle on the default circle,
  unless the simulation stopped at a singularity.

Residuals and drifts below ``1e-16`` (round-off, exact zeros) are drawn at ``1e-16``,
and the figures say so.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from repik.report._style import (
    FLOOR,
    arm_units,
    check_controls,
    floor_legend,
    floored,
    format_angle,
    new_figure,
    output_dir,
    plot_drift,
    pretty,
    save,
    start_marker,
    unit_label,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from repik.experiment.check import CheckReport, ResidualMap
    from repik.repeatability.lie_bracket import Thresholds

BINS_PER_DECADE = 4
TOL_LINE: dict[str, Any] = {"color": "#D55E00", "linestyle": "--", "linewidth": 1.2}
REPEATABLE_LINE: dict[str, Any] = {"color": "#009E73", "linestyle": ":", "linewidth": 1.4}
RESIDUAL_LABEL = "Lie bracket residual (uncancelled share, unitless)"


def check_figures(report: CheckReport, out_dir: str | pathlib.Path) -> list[pathlib.Path]:
    """Write the figures of the module docstring to ``out_dir``; the files written."""
    out = output_dir(out_dir)
    files: list[pathlib.Path] = []
    if report.bracket.evaluated:
        files += save(_histogram(report), out, "check_residual_histogram")
    if report.residual_map is not None:
        files += save(_map(report, report.residual_map), out, "check_residual_map")
    if report.drift.simulation is not None:
        files += save(_drift(report), out, "check_drift_per_cycle")
    return files


def _histogram(report: CheckReport) -> Figure:
    b = report.bracket
    fig = new_figure(6.4, 4.0)
    ax = fig.add_subplot()
    values, clipped = floored(b.per_point[b.kept])
    low, high = np.floor(np.log10(values.min())), np.ceil(np.log10(values.max()))
    high = max(high, low + 1)
    edges = np.logspace(low, high, int(BINS_PER_DECADE * (high - low)) + 1)
    label = f"{b.evaluated} of {b.points.shape[0]} points"
    if b.singular or b.undefined:
        label += f" ({b.singular} singular, {b.undefined} undefined left out)"
    ax.hist(values, bins=[float(e) for e in edges], color="#0072B2", alpha=0.8, label=label)
    _thresholds(ax.axvline, b.thresholds, f" ({b.derivatives})")
    ax.set_xscale("log")
    ax.set_xlabel(f"{RESIDUAL_LABEL}, largest over the pairs")
    ax.set_ylabel("sample points")
    ax.set_title(report.verdict.split(" (")[0], fontsize="medium")
    ax.grid(True, which="major", alpha=0.3)
    floor_legend(ax, clipped, loc="best")
    return fig


def _map(report: CheckReport, grid: ResidualMap) -> Figure:
    spec, b, arm = report.spec, report.bracket, report.spec.manipulator
    labels = [
        unit_label(name, unit) for name, unit in zip(arm.joint_names, _units(report), strict=True)
    ]
    shown, axes, residual = grid.joints, grid.axes, grid.residual
    mesh = np.meshgrid(*axes, indexing="ij")
    fig = new_figure(6.4, 4.6)
    ax = fig.add_subplot()
    if len(shown) == 1:
        _line(ax, axes[0], residual, b.thresholds)
        ax.set_xlabel(labels[shown[0]])
    else:
        i, j = shown
        _colour_map(fig, ax, mesh, floored(residual)[0])
        start_marker(ax, float(spec.start[i]), float(spec.start[j]))
        for k in b.worst(1):
            label = f"worst sample point ({b.per_point[k]:.2e}, projected)"
            ax.scatter(
                b.points[k, i],
                b.points[k, j],
                marker="X",
                s=90,
                color="#D55E00",
                edgecolor="white",
                zorder=6,
                label=label,
            )
        ax.set_xlabel(labels[i])
        ax.set_ylabel(labels[j])
    ax.set_title(_map_title(report, shown), fontsize="medium")
    clipped = bool(np.any(residual[np.isfinite(residual)] < FLOOR))
    floor_legend(ax, clipped, loc="best" if len(shown) == 1 else "upper right")
    return fig


def _units(report: CheckReport) -> tuple[str, ...]:
    return arm_units(report.spec.manipulator)


def _map_title(report: CheckReport, shown: tuple[int, ...]) -> str:
    spec, units = report.spec, _units(report)
    names = [pretty(name) for name in spec.manipulator.joint_names]
    fixed = [
        f"{names[j]} = {_value(spec.start[j], units[j])}"
        for j in range(len(names))
        if j not in shown
    ]
    return f"Lie bracket residual of {spec.name}" + (f" at {', '.join(fixed)}" if fixed else "")


def _colour_map(fig: Figure, ax: Axes, mesh: Sequence[np.ndarray], values: np.ndarray) -> None:
    from matplotlib.colors import LogNorm

    finite = values[np.isfinite(values)]
    low = float(finite.min()) if finite.size else FLOOR
    high = float(finite.max()) if finite.size else FLOOR
    high = high if high > low else 10 * low  # a constant residual still needs a range
    shown = np.ma.masked_invalid(values)  # singular cells stay blank
    image = ax.pcolormesh(
        mesh[0], mesh[1], shown, shading="auto", cmap="viridis", norm=LogNorm(vmin=low, vmax=high)
    )
    fig.colorbar(image, ax=ax, label=RESIDUAL_LABEL)


def _line(ax: Axes, x: np.ndarray, residual: np.ndarray, thresholds: Thresholds) -> None:
    ax.plot(x, floored(residual)[0], color="#0072B2", label="residual")
    _thresholds(ax.axhline, thresholds, "")
    ax.set_yscale("log")
    ax.set_ylabel(RESIDUAL_LABEL)
    ax.grid(True, which="major", alpha=0.3)


def _thresholds(line: Callable[..., Any], thresholds: Thresholds, note: str) -> None:
    """The two verdict thresholds; between them the test is undecided."""
    line(
        thresholds.repeatable_below,
        **REPEATABLE_LINE,
        label=f"repeatable below {thresholds.repeatable_below:.0e}{note}",
    )
    line(
        thresholds.not_repeatable_above,
        **TOL_LINE,
        label=f"not repeatable above {thresholds.not_repeatable_above:.0e}",
    )


def _value(value: float, unit: str) -> str:
    return f"{format_angle(float(value))} rad" if unit == "rad" else f"{float(value):.3g} m"


def _drift(report: CheckReport) -> Figure:
    sim = report.drift.simulation
    assert sim is not None
    fig = new_figure(6.4, 4.0)
    ax = fig.add_subplot()
    clipped = plot_drift(ax, check_controls({report.spec.name: (report.spec.name, sim)}))
    ax.set_title(
        f"drift per cycle on a {report.spec.radius:g} m circle (DOP853, rtol = atol = 1e-12)",
        fontsize="medium",
    )
    floor_legend(ax, clipped, loc="best")
    return fig
