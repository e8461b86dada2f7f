"""Figures of a cyclic run of any arm (``repik run``), all cycles, all controls overlaid.

:func:`run_figures` takes the controls as an ordered mapping
``{key: (label, SimulationResult)}`` of simulations of the same arm and writes, as PNG
and SVG:

- ``joints_along_path``: every joint and its velocity against the cumulative arclength
  over all cycles, with the position and speed limits shaded
  (:mod:`repik.report.figures_joints`);
- ``drift_per_cycle``: ``‖q_end(k) − q₀‖`` per cycle ``k`` (log scale), and beside it
  each joint's ``|q_end,i − q₀,i|`` after the last cycle, one bar per control (which
  joints drift);
- ``tracking_error``: ``‖f(q) − x_d‖`` along the path (log scale);
- ``task_space_path``: the desired path and the end-effector traces, a planar path in
  its own two coordinates and a 3-D path face-on, in its best-fit plane
  (:mod:`repik.report.face_on`: a tilted circle is drawn round);
- ``limits_margin``, where the arm has position limits: each control's smallest
  distance to a position limit, ``minᵢ min(qᵢ − lowerᵢ, upperᵢ − qᵢ)``, over each
  cycle (the one a control stopped in included), against the cycle, with the joint
  nearest its limit named in the last cycle; negative beyond a limit;
- ``margins_along_path``: ``σ_min(J)``, the rank margin and the algorithmic margin
  along the path (:mod:`repik.report.figures_margins`);
- ``arm_snapshots``, for spatial arms: the arm at a few points of the first cycle with
  the path, face-on and edge-on (:mod:`repik.report.figures_snapshots`);
- ``measures_per_cycle``, where a control completed a cycle: effort, excess effort
  against the desired inverse and cycle change per cycle
  (:mod:`repik.report.figures_measures`);
- ``tool_path_3d``, for spatial arms whose task has orientation rows: the path in 3-D
  with the tool's frames along it (:mod:`repik.report.figures_tool_path`).

Values that are zero or below ``1e-16`` (the repeatable drifts, the exact start) are
drawn at ``1e-16`` on the log axes, and the figures say so.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.report._style import (
    FLOOR,
    Control,
    by_cycle,
    check_controls,
    draw_path,
    floor_legend,
    floored,
    joint_units,
    mixed_unit,
    new_figure,
    output_dir,
    plot_drift,
    pretty,
    save,
)
from repik.report.face_on import PlaneView, face_on, face_on_title
from repik.report.figures_joints import cycle_marks, joints_figure
from repik.report.figures_margins import margins_figure
from repik.report.figures_measures import measures_figure
from repik.report.figures_snapshots import arm_snapshots_figure, has_arm_skeleton
from repik.report.figures_tool_path import has_tool_frames, tool_path_figure
from repik.simulation.paths import IntArray, Path
from repik.simulation.simulate import SimulationResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from repik.experiment.run import ExperimentResult


def experiment_figures(
    result: ExperimentResult, out_dir: str | pathlib.Path
) -> list[pathlib.Path]:
    """:func:`run_figures` of every control of an experiment's ``result`` that ran, with
    its arm's joint and task names and its desired inverse; none when every control
    failed (``results.json`` alone then says how)."""
    controls = {name: (name, run) for name, run in result.simulations.items()}
    if not controls:
        return []
    arm = result.experiment.manipulator
    return run_figures(
        controls,
        out_dir,
        joint_names=arm.joint_names,
        task_names=arm.task_names,
        desired=result.experiment.desired,
    )


def run_figures(
    controls: Mapping[str, tuple[str, SimulationResult]],
    out_dir: str | pathlib.Path,
    *,
    joint_names: Sequence[str],
    task_names: Sequence[str],
    desired: GeneralizedInverse | None = None,
) -> list[pathlib.Path]:
    """Write the run figures (see the module) to ``out_dir``; the files, PNG then SVG each.

    ``joint_names`` (``n``) and ``task_names`` (``m``) label the axes; ``desired`` is the
    ``G_d`` of the excess effort (the pseudoinverse when ``None``). Raises
    :class:`~repik.errors.InputError` for empty or malformed ``controls``, names of the
    wrong length, or an ``out_dir`` that is not a directory.
    """
    entries = check_controls(controls)
    names = RunNames(*_check_names(entries[0].result, joint_names, task_names))
    out = output_dir(out_dir)
    files: list[pathlib.Path] = []
    for name, draw in FIGURES.items():
        files += save(draw(entries, names), out, name)
    if entries[0].result.inverse.manipulator.limits.has_position:
        files += save(_limits_margin(entries, names), out, "limits_margin")
    measures = measures_figure(entries, desired)
    if measures is not None:
        files += save(measures, out, "measures_per_cycle")
    files += save(margins_figure(entries), out, "margins_along_path")
    if has_arm_skeleton(entries):
        files += save(arm_snapshots_figure(entries, names.tasks), out, "arm_snapshots")
    if has_tool_frames(entries):
        files += save(tool_path_figure(entries, names.tasks), out, "tool_path_3d")
    return files


class RunNames(NamedTuple):
    """The joint (``n``) and task (``m``) names that label the axes."""

    joints: tuple[str, ...]
    tasks: tuple[str, ...]


def _check_names(
    result: SimulationResult, joint_names: Sequence[str], task_names: Sequence[str]
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    arm = result.inverse.manipulator
    checked = []
    for what, names, size in (
        ("joint_names", joint_names, arm.n),
        ("task_names", task_names, arm.m),
    ):
        if isinstance(names, str) or not all(isinstance(s, str) for s in names):
            raise InputError(f"{what} must be a sequence of strings, got {names!r}")
        if len(names) != size:
            raise InputError(f"{what} must have {size} entries for {arm.name}, got {len(names)}")
        checked.append(tuple(names))
    return checked[0], checked[1]


def _task_units(result: SimulationResult) -> tuple[str, ...]:
    arm = result.inverse.manipulator
    return tuple("m" if i < arm.position_dim else "rad" for i in range(arm.m))


def _drift(controls: Sequence[Control], names: RunNames) -> Figure:
    fig = new_figure(12.0, 4.6)
    ax, bars = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    clipped = plot_drift(ax, controls)
    ax.set_title("Joint-space drift after each cycle")
    floor_legend(ax, clipped)
    _joint_drift(bars, controls, names)
    return fig


def _joint_drift(ax: Axes, controls: Sequence[Control], names: RunNames) -> None:
    """Grouped bars: ``|q_end,i − q₀,i|`` after the last cycle, per joint and control."""
    n, k = len(names.joints), len(controls)
    width = 0.8 / k
    clipped, top = False, FLOOR
    for j, c in enumerate(controls):
        if not len(c.result.end_of_cycle):  # stopped at a limit in its first cycle
            continue
        gap, low = floored(np.abs(c.result.end_of_cycle[-1] - c.result.q0))
        clipped, top = clipped or low, max(top, float(gap.max()))
        x = np.arange(n) + (j - (k - 1) / 2) * width
        ax.bar(x, gap, width, label=c.label, color=c.style.color, bottom=FLOOR)
    ax.set_yscale("log")
    ax.set_ylim(FLOOR, top * 1e4)  # headroom for the legend above the bars
    ax.set_xticks(np.arange(n), labels=[pretty(name) for name in names.joints])
    unit = mixed_unit(joint_units(controls[0].result))
    ax.set_ylabel(f"|q_end − q₀| per joint ({unit})")
    cycles = sorted({c.result.cycles for c in controls})
    last = str(cycles[0]) if len(cycles) == 1 else "the last complete cycle"
    ax.set_title(f"Drift of each joint after {'cycle ' * (len(cycles) == 1)}{last}")
    ax.grid(True, axis="y", alpha=0.3)
    floor_legend(ax, clipped, loc="upper center", ncol=min(k, 4))


def cycle_margins(result: SimulationResult) -> tuple[FloatArray, NDArray[np.intp]]:
    """The smallest distance to a position limit over each cycle of ``result`` (every
    cycle it has samples of), ``(k,)``, and the joint where it is smallest, ``(k,)``."""
    margin = result.inverse.manipulator.limits.position_margin(result.q)
    cycles = int(result.cycle_index[-1]) + 1
    smallest, joint = np.empty(cycles), np.empty(cycles, dtype=np.intp)
    for k in range(cycles):
        block = margin[result.cycle_index == k]
        flat = int(np.argmin(block))
        smallest[k], joint[k] = block.flat[flat], flat % block.shape[1]
    return smallest, joint


def _limits_margin(controls: Sequence[Control], names: RunNames) -> Figure:
    fig = new_figure(7.5, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    for c in controls:
        smallest, joint = cycle_margins(c.result)
        k = np.arange(1, len(smallest) + 1)
        label = f"{c.label} (nearest: {pretty(names.joints[joint[-1]])})"
        ax.plot(k, smallest, marker=c.style.marker, markersize=4, label=label, **c.style.line())
    from matplotlib.ticker import MaxNLocator

    ax.axhline(0.0, color="0.3", linewidth=1.0)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("cycle k")
    unit = mixed_unit(joint_units(controls[0].result))
    ax.set_ylabel(f"min over the cycle of the margin to a limit ({unit})")
    ax.set_title("Margin to the nearest joint position limit, cycle by cycle")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return fig


def _tracking(controls: Sequence[Control], names: RunNames) -> Figure:
    fig = new_figure(9.0, 4.4)
    ax = fig.add_subplot()
    clipped = False
    for c in controls:
        error, low = floored(c.result.tracking_error)
        clipped |= low
        ax.plot(c.result.s, error, label=c.label, **c.style.line())
    ax.set_yscale("log")
    cycle_marks(ax, controls[0].result, labels=True)
    ax.set_xlim(0.0, max(float(c.result.s[-1]) for c in controls))
    unit = mixed_unit(_task_units(controls[0].result))
    ax.set_ylabel(f"‖f(q) − x_d‖ ({unit})")
    ax.set_xlabel("cumulative arclength s (m)")
    ax.set_title(f"End-effector tracking error ({', '.join(names.tasks)})")
    ax.grid(True, alpha=0.3)
    floor_legend(ax, clipped, loc="lower right")
    return fig


def _task_path(controls: Sequence[Control], names: RunNames) -> Figure:
    first = controls[0].result
    path = first.path
    view = face_on(path.position(np.linspace(0.0, path.length, 400)), names.tasks[: path.dim])
    fig = new_figure(6.6, 5.8)
    ax = fig.add_subplot()
    draw_path(ax, _Projection(path, view), label="desired path", color="0.8", linewidth=7)
    for c in controls:
        for k, part in enumerate(by_cycle(c.result)):
            xy = view.project(c.result.x[part, : path.dim])
            label = None if k else f"{c.label} (all cycles)"
            ax.plot(xy[:, 0], xy[:, 1], label=label, **c.style.line())
    x0, y0 = view.project(first.x_desired[0, : path.dim])
    ax.scatter(x0, y0, marker="*", s=110, color="black", zorder=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.1)
    ax.set_xlabel(view.labels[0])
    ax.set_ylabel(view.labels[1])
    ax.set_title("Path in task space" + face_on_title(view, names.tasks), fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best", framealpha=0.9)
    return fig


class _Projection(Path):
    """``path`` seen in a :class:`PlaneView`, for :func:`draw_path` (which draws the
    first two coordinates)."""

    def __init__(self, path: Path, view: PlaneView) -> None:
        self.path, self.view = path, view
        self.breakpoints, self.corner_labels = path.breakpoints, path.corner_labels

    @property
    def dim(self) -> int:
        return 2

    def _position(self, piece: IntArray, s: FloatArray) -> FloatArray:
        return self.view.project(self.path.position(s, piece))

    def _tangent(self, piece: IntArray, s: FloatArray) -> FloatArray:
        return self.view.project(self.path.tangent(s, piece))


FIGURES: dict[str, Callable[[Sequence[Control], RunNames], Figure]] = {
    "joints_along_path": lambda controls, names: joints_figure(controls, names.joints),
    "drift_per_cycle": _drift,
    "tracking_error": _tracking,
    "task_space_path": _task_path,
}
