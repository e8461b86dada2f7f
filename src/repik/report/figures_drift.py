"""Figures of a drift map (``repik drift``): the drift from many starts, every control.

:func:`drift_figures` takes a :class:`~repik.experiment.drift.DriftMap` and writes, as
PNG and SVG:

- ``drift_histogram``: the first-cycle drift ``‖q_end(1) − q₀‖`` of the completed
  starts, one step histogram per control on a log axis (log-spaced bins);
- ``drift_map``: the starts over two chosen joints, coloured by their first-cycle
  drift (one panel per control, one log colour scale shared by all, in the joints'
  unit), singular starts as crosses, starts whose projection failed as grey pluses,
  the experiment's start as a star (above :data:`RASTER_POINTS` starts, the SVG holds
  the coloured starts as an image, the rest as vectors);
- ``drift_per_cycle``: the median and the 95 % quantile over the completed starts of
  ``‖q_end(k) − q₀‖`` after every cycle ``k`` of the map, per control, on a log axis
  (the band between them shaded).

Drifts below ``1e-16`` (a repeatable control's round-off, an exact zero) are drawn at
``1e-16``, and the figures say so.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from repik._validation import FloatArray
from repik.errors import InputError
from repik.report._style import (
    FLOOR,
    Style,
    arm_units,
    control_styles,
    floored,
    mixed_unit,
    new_figure,
    output_dir,
    save,
    start_marker,
    unit_label,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from repik.experiment.drift import DriftMap

BINS_PER_DECADE = 4
RASTER_POINTS = 2000  # more starts than this are drawn as an image in the SVG (small, quick)


def drift_figures(
    result: DriftMap, out_dir: str | pathlib.Path, *, joints: Sequence[int] = (0, 1)
) -> list[pathlib.Path]:
    """Write the drift-map figures (see the module) to ``out_dir``; the files written.

    ``joints`` are the two joint indices (from 0) of the map's axes. Raises
    :class:`~repik.errors.InputError` for a bad pair or an ``out_dir`` that is not a
    directory.
    """
    pair = check_joints(joints, result.experiment.manipulator.n)
    out = output_dir(out_dir)
    files = save(_histogram(result), out, "drift_histogram")
    files += save(map_figure(result, pair), out, "drift_map")
    return files + save(per_cycle_figure(result), out, "drift_per_cycle")


def check_joints(joints: Sequence[int], n: int) -> tuple[int, int]:
    """Two distinct joint indices in ``[0, n)``."""
    values = tuple(joints)
    ints = all(isinstance(j, int | np.integer) and not isinstance(j, bool) for j in values)
    if (
        len(values) != 2
        or not ints
        or len(set(values)) != 2
        or not all(0 <= j < n for j in values)
    ):
        raise InputError(f"joints must be two distinct joints of 1…{n}, got {list(values)!r}")
    return int(values[0]), int(values[1])


def _styles(result: DriftMap) -> list[Style]:
    return control_styles([c.name for c in result.controls])


def _first_cycle(result: DriftMap) -> list[FloatArray]:
    """Each control's first-cycle drift over its completed starts, floored."""
    return [floored(c.drift[c.completed, 0])[0] for c in result.controls]


def _unit(result: DriftMap) -> str:
    return mixed_unit(arm_units(result.experiment.manipulator))


def _histogram(result: DriftMap) -> Figure:
    fig = new_figure(6.4, 4.0)
    ax = fig.add_subplot()
    drifts = _first_cycle(result)
    values = np.concatenate([d for d in drifts if d.size] or [np.ones(1)])
    low, high = np.floor(np.log10(values.min())), np.ceil(np.log10(values.max()))
    edges = np.logspace(low, max(high, low + 1), int(BINS_PER_DECADE * max(high - low, 1)) + 1)
    bins = [float(edge) for edge in edges]
    for control, drift, style in zip(result.controls, drifts, _styles(result), strict=True):
        label = f"{control.name} ({drift.size} of {len(control.drift)})"
        ax.hist(
            drift,
            bins=bins,
            histtype="step",
            color=style.color,
            linewidth=1.6,
            linestyle=style.linestyle,
            label=label,
        )
    ax.set_xscale("log")
    ax.set_xlabel(f"drift after one cycle ‖q_end(1) − q₀‖ ({_unit(result)})")
    ax.set_ylabel("starts")
    ax.set_title(f"{len(result.samples)} starts, {result.mode} mode", fontsize="medium")
    clipped = any(np.any(d <= FLOOR) for d in drifts)
    title = f"values below {FLOOR:.0e} drawn at {FLOOR:.0e}" if clipped else None
    ax.legend(title=title, title_fontsize="x-small", fontsize="small")
    ax.grid(True, which="major", alpha=0.3)
    return fig


def map_figure(result: DriftMap, pair: tuple[int, int]) -> Figure:
    """``drift_map`` (module docstring) over the joints ``pair``."""
    from matplotlib.colors import LogNorm

    i, j = pair
    arm = result.experiment.manipulator
    units = arm_units(arm)
    k = len(result.controls)
    fig = new_figure(4.2 * k + 1.2, 4.2)
    where = np.where(result.valid[:, None], result.starts, result.samples)
    drifts = _first_cycle(result)
    values = np.concatenate([d for d in drifts if d.size] or [np.ones(1)])
    low, high = float(values.min()), float(values.max())
    norm = LogNorm(vmin=low, vmax=high if high > low else 10 * low)  # one scale for all
    points = None
    axes = []
    for index, control in enumerate(result.controls):
        ax = fig.add_subplot(1, k, index + 1)
        axes.append(ax)
        done = control.completed
        drift = floored(np.where(done, control.drift[:, 0], 1.0))[0]
        points = ax.scatter(
            where[done, i],
            where[done, j],
            c=drift[done],
            s=14,
            cmap="viridis",
            norm=norm,
            label="sampled start (colour: its drift)",
            rasterized=bool(np.count_nonzero(done) > RASTER_POINTS),
        )
        if control.singular.any():
            ax.scatter(
                where[control.singular, i],
                where[control.singular, j],
                marker="x",
                color="black",
                s=22,
                label="singular",
            )
        failed = ~result.valid
        if failed.any():
            ax.scatter(
                where[failed, i],
                where[failed, j],
                marker="+",
                color="0.6",
                s=22,
                label="not projected",
            )
        start_marker(
            ax,
            float(result.experiment.q0[i]),
            float(result.experiment.q0[j]),
            label="the experiment's start q₀",
        )
        ax.set_xlabel(unit_label(arm.joint_names[i], units[i]))
        ax.set_ylabel(unit_label(arm.joint_names[j], units[j]))
        ax.set_title(control.name, fontsize="medium")
        ax.legend(fontsize="x-small", loc="best")
    if points is not None:
        label = f"drift after one cycle ‖q_end(1) − q₀‖ ({_unit(result)})"
        if any(np.any(d <= FLOOR) for d in drifts):
            label += f"; below {FLOOR:.0e} drawn at {FLOOR:.0e}"
        fig.colorbar(points, ax=axes, label=label)
    return fig


def per_cycle_figure(result: DriftMap) -> Figure:
    """``drift_per_cycle`` (module docstring)."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    fig = new_figure(6.4, 4.4)
    ax = fig.add_subplot()
    cycles = np.arange(1, result.cycles + 1)
    clipped, handles = False, []
    for control, style in zip(result.controls, _styles(result), strict=True):
        drift = control.drift[control.completed]
        if not drift.size:
            continue
        median, low = floored(np.median(drift, axis=0))
        q95, high = floored(np.quantile(drift, 0.95, axis=0))
        clipped |= low or high
        line: dict[str, Any] = {"color": style.color, "linestyle": style.linestyle}
        ax.fill_between(cycles, median, q95, color=style.color, alpha=0.15, linewidth=0)
        ax.plot(cycles, q95, linewidth=0.9, **line)
        (median_line,) = ax.plot(cycles, median, marker="o", linewidth=1.8, **line)
        median_line.set_label(f"{control.name} ({len(drift)} of {len(control.drift)} starts)")
        handles.append(median_line)
    handles += [
        Line2D([], [], color="0.3", marker="o", linewidth=1.8, label="median over the starts"),
        Line2D([], [], color="0.3", linewidth=0.9, label="95 % of the starts below"),
    ]
    ax.set_yscale("log")
    ax.set_xlabel("cycle k")
    ax.set_ylabel(f"drift ‖q_end(k) − q₀‖ ({_unit(result)})")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlim(0.8, result.cycles + 0.2)
    ax.set_title(f"drift after each of the {result.cycles} cycles, {result.mode} mode",
                 fontsize="medium")  # fmt: skip
    title = f"values below {FLOOR:.0e} drawn at {FLOOR:.0e}" if clipped else None
    ax.legend(handles=handles, title=title, title_fontsize="x-small", fontsize="x-small")
    ax.grid(True, which="major", alpha=0.3)
    return fig
