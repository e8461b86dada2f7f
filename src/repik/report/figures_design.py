"""Figures of a design (``repik design``), as PNG and SVG.

- ``design_cost_vs_size``: the optimal cost (in its unit, :func:`cost_unit`) over
  nested prefixes of the basis (each family in turn, polynomial and trigonometric
  families one degree at a time), with the baselines (best constant gradient, locked
  joints) as horizontal lines;
- for 3-joint arms, ``design_stable_surface``: the stable surface ``h̃(q) = h̃(q₀)``
  through the file's ``[figures] through`` configuration, in the region, with the
  verification trajectory when there is one;
- for 3-joint arms, ``design_margin_map``: the certified quantity, the algorithmic
  margin ``|n_J·v|/‖v‖``, over the region's last two free joints (the others at the
  ``through`` configuration), with the point where the certificate found it smallest
  as a star, the axes padded so that it is never on their edge;
  for one free joint, the margin along it.

A task-aware design draws the figures of :mod:`repik.report.figures_task` instead; a
region-objective design on a tube draws none.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.ticker import MaxNLocator, ScalarFormatter

from repik.errors import InputError
from repik.report._joint_space_3d import draw_surface
from repik.report._level_set import level_set
from repik.report._style import (
    arm_units,
    new_figure,
    output_dir,
    pretty,
    save,
    start_marker,
    unit_label,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from repik.experiment.design_file import DesignRun
    from repik.experiment.design_task_file import TaskDesignRun
    from repik.experiment.design_tube_file import TubeDesignRun
    from repik.manipulators.base import Manipulator

GRID = 60
SUPERSCRIPTS = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")
MARGIN_LABEL = "algorithmic margin |n_J·v|/‖v‖ (unitless, 0 … 1)"


def design_figures(
    run: DesignRun | TaskDesignRun | TubeDesignRun, out_dir: str | pathlib.Path
) -> list[pathlib.Path]:
    """Write the figures of the module docstring to ``out_dir``; the files written (a
    task-aware design's: :func:`~repik.report.figures_task.task_design_figures`; none for
    a region-objective design on a tube)."""
    from repik.experiment.design_task_file import TaskDesignRun
    from repik.experiment.design_tube_file import TubeDesignRun

    if isinstance(run, TaskDesignRun):
        from repik.report.figures_task import task_design_figures

        return task_design_figures(run, out_dir)
    if isinstance(run, TubeDesignRun):
        return []  # a tube-region design draws no figure yet: design.json holds it all
    out = output_dir(out_dir)
    files: list[pathlib.Path] = []
    if run.sweep:
        files += save(cost_vs_size_figure(run), out, "design_cost_vs_size")
    if run.spec.manipulator.n == 3:
        surface = _stable_surface(run)
        if surface is not None:
            files += save(surface, out, "design_stable_surface")
        files += save(margin_map_figure(run), out, "design_margin_map")
    return files


def cost_vs_size_figure(run: DesignRun) -> Figure:
    """``design_cost_vs_size`` (module docstring)."""
    fig = new_figure(6.4, 4.2)
    ax = fig.add_subplot()
    points = [p for p in run.sweep if p.cost is not None]
    sizes = [p.size for p in points]
    costs = [float(p.cost) for p in points if p.cost is not None]
    ax.plot(sizes, costs, "o-", color="#1f77b4", label="optimal repeatable inverse in the span")
    for p in points:
        short = p.label.removeprefix("+ ").replace("polynomial ", "poly ")
        ax.annotate(
            short,
            (p.size, p.cost or 0.0),
            textcoords="offset points",
            xytext=(0, 8),
            fontsize=7,
            rotation=60,
            ha="left",
            va="bottom",
        )
    baselines = {} if run.result.verification is None else run.result.verification.baselines
    styles = iter(["--", ":", "-.", (0, (1, 4)), (0, (6, 2, 1, 2, 1, 2))])
    top = 10 * max(costs) if costs else np.inf  # far-off baselines would flatten the curve
    finite = {k: v for k, v in baselines.items() if v is not None and v <= top}
    for name, cost in sorted(finite.items(), key=lambda item: item[1])[:5]:
        ax.axhline(cost, color="0.45", linestyle=next(styles), linewidth=1, label=name)
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.margins(x=0.15, y=0.3)
    ax.set_xlabel("basis size N (functions h_i)")
    ax.set_ylabel(
        f"cost ∫‖G_r − G_d‖²_F dq\n({cost_unit(run.spec.manipulator, run.spec.region.free)})"
    )
    ax.set_title(f"{run.spec.manipulator.name}: cost versus basis size")
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, which="both", alpha=0.3)
    return fig


def _stable_surface(run: DesignRun) -> Figure | None:
    result, spec = run.result, run.spec
    lower, upper = spec.region.lower.copy(), spec.region.upper.copy()
    fixed = upper <= lower
    lower[fixed] -= 0.5
    upper[fixed] += 0.5
    functions = result.inverse.stable_surface_functions()
    try:
        surface = level_set(functions[0], spec.through, lower, upper, grid=GRID // 2)
    except InputError:
        return None
    fig = new_figure(6.4, 5.2)
    ax: Any = fig.add_subplot(projection="3d", computed_zorder=False)
    draw_surface(ax, surface.points, "#1f77b4")
    names = _axis_labels(spec.manipulator)
    v = result.verification
    if v is not None and v.trajectory is not None:
        ax.plot(
            *v.trajectory.T,
            color="#d62728",
            linewidth=1.5,
            zorder=3,
            label="verification cycle (on the surface)",
        )
    ax.scatter(*spec.through, color="k", s=20, zorder=4, label="through q₀")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.tick_params(labelsize=7)
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_zlabel(names[2])
    ax.set_xlim(lower[0], upper[0])
    ax.set_ylim(lower[1], upper[1])
    ax.set_zlim(lower[2], upper[2])
    ax.set_title("stable surface h̃(q) = h̃(q₀) of the designed inverse")
    ax.legend(fontsize=7, loc="upper left")
    return fig


def margin_map_figure(run: DesignRun) -> Figure:
    """``design_margin_map`` (module docstring)."""
    result, spec = run.result, run.spec
    region, inverse = spec.region, result.inverse
    free = region.free
    at = result.margin.observed_at  # the slice goes through the smallest observed margin
    fig = new_figure(6.4, 4.6)
    ax = fig.add_subplot()
    names = _axis_labels(spec.manipulator)
    units = arm_units(spec.manipulator)
    eps = result.margin.epsilon
    if len(free) == 1:
        (j,) = free
        q = np.tile(at, (GRID * 4, 1))
        q[:, j] = np.linspace(region.lower[j], region.upper[j], GRID * 4)
        ax.plot(q[:, j], inverse.algorithmic_margin(q), color="#1f77b4")
        ax.axhline(eps, color="#d62728", linestyle="--", label=f"required ε = {eps:g}")
        ax.set_xlabel(names[j])
        ax.set_ylabel(MARGIN_LABEL)
        ax.legend(fontsize=8)
    else:
        i, j = free[-2], free[-1]
        a = np.linspace(region.lower[i], region.upper[i], GRID)
        b = np.linspace(region.lower[j], region.upper[j], GRID)
        A, Bm = np.meshgrid(a, b, indexing="ij")
        q = np.tile(at, (GRID * GRID, 1))
        q[:, i], q[:, j] = A.ravel(), Bm.ravel()
        margin = inverse.algorithmic_margin(q).reshape(GRID, GRID)
        mesh = ax.pcolormesh(A, Bm, margin, shading="auto", cmap="viridis")
        bar = fig.colorbar(mesh, ax=ax, label=MARGIN_LABEL, pad=0.02)
        bar.formatter = ScalarFormatter(useOffset=False)
        bar.update_ticks()
        start_marker(ax, at[i], at[j], label="smallest observed margin")
        for setter, values in ((ax.set_xlim, a), (ax.set_ylim, b)):  # the star never on an edge
            pad = 0.06 * float(values[-1] - values[0] or 1.0)
            setter(float(values[0]) - pad, float(values[-1]) + pad)
        others = [k for k in range(len(at)) if k not in (i, j)]
        shown = ", ".join(
            f"{pretty(spec.manipulator.joint_names[k])} = {at[k]:.4g} {units[k]}" for k in others
        )
        ax.set_xlabel(names[i] + (f"\nslice at {shown}" if others else ""))
        ax.set_ylabel(names[j])
        # below the axes, so that the marker (often at a corner) is never covered
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2 if others else -0.12))
    ax.set_title(
        f"margin of the design: observed min {result.margin.observed_min:.4f} (ε = {eps:g})"
    )
    return fig


def cost_unit(arm: Manipulator, free: Sequence[int]) -> str:
    """The unit of ``∫‖G‖²_F dq`` over the ``free`` joints, ``"G² in rad²/m², dq in rad³"``:
    ``G``'s entries are joint units per task unit (``1`` where they agree), squared;
    ``dq`` has the free joints' units."""
    joints = arm_units(arm)
    tasks = ["m" if i < arm.position_dim else "rad" for i in range(arm.m)]
    entries = ["1" if j == t else f"{j}²/{t}²" for j in joints for t in tasks]
    squared = " or ".join(dict.fromkeys(entries))
    powers = {u: sum(joints[k] == u for k in free) for u in dict.fromkeys(joints[k] for k in free)}
    volume = "·".join(
        u + ("" if p == 1 else str(p).translate(SUPERSCRIPTS)) for u, p in powers.items()
    )
    return f"G² in {squared}, dq in {volume or '1'}"


def _axis_labels(arm: Manipulator) -> list[str]:
    """``"θ₃ (rad)"`` for each joint."""
    pairs = zip(arm.joint_names, arm_units(arm), strict=True)
    return [unit_label(name, unit) for name, unit in pairs]
