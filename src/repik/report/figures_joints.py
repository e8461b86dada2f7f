"""Every joint and its speed along the path (``joints_along_path``), all cycles, all controls.

One row per joint ``i``, against the cumulative arclength ``s`` over all cycles (the cycle
boundaries marked):

- left, the joint ``qᵢ`` (rad or m), with its position limits as grey bands beyond
  ``lowerᵢ`` and ``upperᵢ`` where the arm has them;
- right, the joint velocity ``q̇ᵢ`` (rad/s or m/s) the simulation recorded, with the
  speed limit as grey bands beyond ``±v_max,i`` where the arm has one.

A limit is drawn inside the panel when it lies within :data:`NEAR` times the span of
the curves from them (so that the motion stays readable); a farther one is named in the
panel's corner instead, with its distance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from repik._validation import FloatArray
from repik.report._style import Control, joint_units, new_figure, pretty, unit_label
from repik.simulation.simulate import SimulationResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

MAX_CYCLE_LABELS = 12
NEAR = 1.0
BAND: dict[str, Any] = {"color": "0.55", "alpha": 0.35, "linewidth": 0, "zorder": 0}
LIMIT_GID = "limit band"


def cycle_marks(ax: Axes, result: SimulationResult, labels: bool) -> None:
    """Lines at the cycle boundaries; with ``labels``, cycle numbers above the axes."""
    length, cycles = result.path.length, int(result.cycle_index[-1]) + 1  # a cut-short one too
    for k in range(1, cycles):
        ax.axvline(k * length, color="0.6", linewidth=0.8, linestyle=(0, (3.0, 3.0)), zorder=0)
    if labels:
        step = math.ceil(cycles / MAX_CYCLE_LABELS)
        shown = list(range(0, cycles, step))
        top = ax.secondary_xaxis("top")
        top.set_xticks([(k + 0.5) * length for k in shown], labels=[str(k + 1) for k in shown])
        top.tick_params(length=0, pad=2)
        top.set_xlabel("cycle")


def joints_figure(controls: Sequence[Control], joint_names: Sequence[str]) -> Figure:
    """The figure of the module for ``controls`` (one arm) with ``joint_names`` (``n``)."""
    first = controls[0].result
    limits = first.inverse.manipulator.limits
    n = len(joint_names)
    speed = limits.velocity if limits.velocity is not None else np.full(n, np.inf)
    fig = new_figure(12.0, min(1.9 * n + 1.6, 16.0))
    grid = fig.subplots(n, 2, sharex=True, squeeze=False)
    units = joint_units(first)
    for i, (name, unit) in enumerate(zip(joint_names, units, strict=True)):
        left, right = grid[i]
        for c in controls:
            left.plot(c.result.s, c.result.q[:, i], label=c.label, **c.style.line())
            right.plot(c.result.s, c.result.joint_velocity[:, i], **c.style.line())
        lower, upper = float(limits.lower[i]), float(limits.upper[i])
        limit_bands(left, [c.result.q[:, i] for c in controls], lower, upper, unit)
        limit_bands(right, [c.result.joint_velocity[:, i] for c in controls],
                    -float(speed[i]), float(speed[i]), f"{unit}/s")  # fmt: skip
        left.set_ylabel(unit_label(name, unit))
        right.set_ylabel(f"d{pretty(name)}/dt ({unit}/s)")
        for ax in (left, right):
            cycle_marks(ax, first, labels=i == 0)
            ax.grid(True, alpha=0.3)
    for ax in grid[-1]:
        ax.set_xlabel("cumulative arclength s (m)")
    grid[0, 0].set_xlim(0.0, max(float(c.result.s[-1]) for c in controls))
    left = "limits shaded" if limits.has_position else "the arm has no position limits"
    right = "speed limits shaded" if limits.velocity is not None else "the arm has no speed limits"
    grid[0, 0].set_title(f"joint position ({left})", fontsize="medium")
    grid[0, 1].set_title(f"joint velocity ({right})", fontsize="medium")
    handles, labels = grid[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(handles), 3))
    fig.suptitle("Joint coordinates and velocities along the path")
    return fig


def limit_bands(
    ax: Axes, curves: Sequence[FloatArray], lower: float, upper: float, unit: str
) -> None:
    """Grey bands beyond the finite bounds ``lower``/``upper`` that lie near ``curves``;
    farther ones named in a note in the headroom left for it, with their distance."""
    values = np.concatenate([np.asarray(v, dtype=np.float64) for v in curves])
    low, high = float(values.min()), float(values.max())
    reach = NEAR * max(high - low, 1e-3 * max(abs(low), abs(high), 1.0))
    gaps = {"lower": low - lower, "upper": upper - high}  # inf where unbounded
    bounds = {"lower": lower, "upper": upper}
    shown = [k for k, gap in gaps.items() if np.isfinite(bounds[k]) and gap <= reach]
    far = [k for k, gap in gaps.items() if np.isfinite(bounds[k]) and gap > reach]
    view_low = min([low] + [bounds[k] for k in shown])
    view_high = max([high] + [bounds[k] for k in shown])
    span = view_high - view_low or 1.0
    pad_low = pad_high = 0.08 * span
    if far:  # headroom for the note, on the side without a band
        if "upper" in shown:
            pad_low = 0.3 * span
        else:
            pad_high = 0.3 * span
    view_low, view_high = view_low - pad_low, view_high + pad_high
    for k in shown:
        edge = view_high if k == "upper" else view_low
        ax.axhspan(min(bounds[k], edge), max(bounds[k], edge), gid=LIMIT_GID, **BAND)
        ax.axhline(bounds[k], color="0.35", linewidth=0.9, zorder=1, gid=LIMIT_GID)
    ax.set_ylim(view_low, view_high)
    if far:
        nearest = min(gaps[k] for k in far)
        if len(far) == 2:
            what = f"limits {_num(lower)} … {_num(upper)} {unit}"
        else:
            what = f"{far[0]} limit {_num(bounds[far[0]])} {unit}"
        top = "upper" not in shown
        ax.text(
            0.01,
            0.97 if top else 0.03,
            f"{what}, off the panel: {_num(nearest)} {unit} away",
            transform=ax.transAxes,
            fontsize="x-small",
            va="top" if top else "bottom",
            color="0.3",
        )


def _num(value: float) -> str:
    return f"{value:.3g}".replace("-", "−")
