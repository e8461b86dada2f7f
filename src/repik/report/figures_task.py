"""Figures of a task-aware design (``repik design`` with ``[objective] kind = "task"``),
as PNG and SVG.

- ``design_task_joints`` (one per task, ``design_task_joints_<task>`` when there are
  several): over one cycle, each joint of the optimal lift ``c(t)`` (the tube's centre
  line) with the tube's band ``c_j(t) ± ρ_j``, and the joints ``q(t)`` of the designed
  inverse's own run; a last panel gives the run's tube distance
  ``min_s max_j |q_j − c_j(s)|/ρ_j`` (inside the tube while ≤ 1);
- ``design_task_excess``: each task's excess effort ``∮‖q̇ − G_d ẋ‖² dt`` per
  verification cycle against its floor ``X*`` (no closing control does better).
"""

from __future__ import annotations

import pathlib
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.ticker import MaxNLocator, ScalarFormatter

from repik.report._style import (
    arm_units,
    control_styles,
    new_figure,
    output_dir,
    save,
    unit_label,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from repik.design.lift import Lift
    from repik.design.tube import Tube
    from repik.experiment.design_task_file import TaskDesignRun
    from repik.manipulators.base import Manipulator
    from repik.simulation.result import SimulationResult

LIFT, RUN, BAND = "#0072B2", "#D55E00", "#56B4E9"


def task_design_figures(run: TaskDesignRun, out_dir: str | pathlib.Path) -> list[pathlib.Path]:
    """Write the figures of the module docstring to ``out_dir``; the files written."""
    out = output_dir(out_dir)
    result = run.result
    files: list[pathlib.Path] = []
    several = len(run.spec.tasks) > 1
    for task, lift, simulation in zip(run.spec.tasks, result.lifts, run.runs, strict=True):
        name = f"design_task_joints_{task.name}" if several else "design_task_joints"
        figure = _joints(run.spec.manipulator, task.name, lift, simulation, result.tube)
        files += save(figure, out, name)
    files += save(_excess(run), out, "design_task_excess")
    return files


def _joints(
    arm: Manipulator, name: str, lift: Lift, simulation: SimulationResult, tube: Tube
) -> Figure:
    n = arm.n
    fig = new_figure(6.4, 1.25 * (n + 1) + 0.6)
    axes = fig.subplots(n + 1, 1, sharex=True)
    order = np.argsort(lift.t)
    t, c = lift.t[order], lift.q[order]
    rho = tube.radius
    labels = [unit_label(j, u) for j, u in zip(arm.joint_names, arm_units(arm), strict=True)]
    names = ("tube c(t) ± ρ", "optimal closed lift c(t) (tube centre)", "designed inverse's run")
    for j, ax in enumerate(axes[:n]):
        band, centre, own = names if j == 0 else ("_", "_", "_")  # labels on one panel
        ax.fill_between(
            t, c[:, j] - rho[j], c[:, j] + rho[j], color=BAND, alpha=0.35, lw=0, label=band
        )
        ax.plot(t, c[:, j], color=LIFT, linewidth=1.4, label=centre)
        ax.plot(
            simulation.t, simulation.q[:, j], color=RUN, linewidth=1.0, linestyle="--", label=own
        )
        ax.set_ylabel(labels[j], fontsize=7)
        ax.tick_params(labelsize=7)
        ax.yaxis.set_major_locator(MaxNLocator(3))
    distance = tube.distance(simulation.q)
    last = axes[n]
    last.plot(simulation.t, distance, color=RUN, linewidth=1.0)
    last.axhline(1.0, color="0.3", linestyle=":", linewidth=1)
    last.set_ylim(0, max(1.1, 1.05 * float(distance.max())))
    last.set_ylabel("tube distance\n(unitless, 1 = wall)", fontsize=7)
    last.set_xlabel("time t over one cycle (s)")
    last.tick_params(labelsize=7)
    axes[0].legend(
        fontsize=7,
        loc="lower center",
        bbox_to_anchor=(0.5, 1.02),
        ncol=3,
    )
    fig.suptitle(f"{name}: joints over one cycle, in the tube of the design", fontsize=9)
    return fig


def _excess(run: TaskDesignRun) -> Figure:
    fig = new_figure(6.4, 4.0)
    ax = fig.add_subplot()
    checks = run.result.checks
    for check, style in zip(checks, control_styles([c.name for c in checks]), strict=True):
        cycles = np.arange(1, check.excess.shape[0] + 1)
        above = 100 * (float(check.excess[0]) / check.floor - 1) if check.floor > 0 else 0.0
        ax.plot(
            cycles,
            check.excess,
            marker=style.marker,
            color=style.color,
            label=f"{check.name}: designed inverse ({above:+.3f} % above the floor in cycle 1)",
        )
        ax.axhline(check.floor, color=style.color, linestyle=":", label=f"{check.name}: floor X*")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.margins(y=0.5)
    ax.set_xlabel("cycle")
    ax.yaxis.set_major_formatter(ScalarFormatter(useOffset=False))
    ax.set_ylabel("excess effort ∫‖q̇ − G_d ẋ‖² dt per cycle (rad²/s)")
    ax.set_title("excess effort per cycle against the floor of any closing control")
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, alpha=0.3)
    return fig
