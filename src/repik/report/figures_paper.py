"""The paper's figures for the PPR arm (Section IV, Figs. 2–6) plus the drift per cycle.

:func:`paper_figures` takes the controls as an ordered mapping
``{key: (label, SimulationResult)}`` (the paper's keys are ``pseudoinverse``,
``optimal_repeatable`` and ``direct``), all simulated on the same path from the same
``q₀``, and writes each figure as PNG and SVG:

- ``fig2_path``: the end-effector path in the x–y plane, corners, direction, start and
  the arm at ``q₀`` (the link from the carriage ``(d₁, d₂)`` to the tip, eq. (17));
- ``fig3_joint_space_3d``: the joint trajectories ``(d₁, d₂, θ₃)`` over all cycles with
  the stable surfaces ``h(q) = h(q₀)`` of the controls that have them
  (:mod:`repik.report._joint_space_3d`);
- ``fig4_orthogonal_views``: the projections on ``(d₁, d₂)``, ``(d₁, θ₃)``, ``(d₂, θ₃)``;
- ``fig5_theta3`` and ``fig6_joint_speed``: ``θ₃`` and ``‖q̇‖`` along the first cycle,
  against arclength, with the corners marked; Fig. 5 shades the design region
  ``θ₃ ∈ [a, b]``, Fig. 6 has a strip below, one named row per control, marking where
  its ``θ₃`` lies in it;
- ``fig7_drift_per_cycle``: ``‖q_end(k) − q₀‖`` per cycle ``k`` (log scale).
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from repik._fork import forked
from repik.errors import InputError
from repik.manipulators.planar import ppr_arm
from repik.report._joint_space_3d import joint_space_3d
from repik.report._style import (
    Control,
    by_cycle,
    check_controls,
    corner_breaks,
    draw_path,
    floor_legend,
    format_angle,
    joint_labels,
    joint_units,
    load_matplotlib,
    mixed_unit,
    new_figure,
    output_dir,
    plot_drift,
    pretty,
    save,
    start_marker,
)
from repik.simulation.simulate import SimulationResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

Region = tuple[float, float] | None
PAPER_REGION = (-math.pi / 12, math.pi / 12)


def paper_figures(
    controls: Mapping[str, tuple[str, SimulationResult]],
    out_dir: str | pathlib.Path,
    *,
    region: Region = PAPER_REGION,
    parallel: bool = False,
) -> list[pathlib.Path]:
    """Write the paper's figures (see the module) to ``out_dir``; the files, PNG then SVG each.

    With ``parallel`` (on Linux; ``repik reproduce`` sets it) a forked worker process
    draws :data:`IN_WORKER` while this one draws the others (:func:`repik._fork.forked`);
    the files are the same.

    ``region = (a, b)`` is the design interval of ``θ₃`` (rad) shaded in Figs. 5–6;
    ``None`` shades nothing. Raises :class:`~repik.errors.InputError` for empty or
    malformed ``controls``, controls of another arm than the PPR or on different
    paths or starts, a bad ``region``, or an ``out_dir`` that is not a directory.
    """
    entries = check_controls(controls)
    _check_paper(entries)
    bounds = _check_region(region)
    out = output_dir(out_dir)
    if parallel:
        load_matplotlib()  # once, before the fork: both processes share it

    def draw(names: Sequence[str]) -> dict[str, list[pathlib.Path]]:
        return {name: save(FIGURES[name](entries, bounds), out, name) for name in names}

    with forked(lambda: draw(IN_WORKER), parallel=parallel) as worker:
        files = draw([name for name in FIGURES if name not in IN_WORKER])
        files.update(worker.result())
    return [file for name in FIGURES for file in files[name]]


_PAPER_ARM = ppr_arm()


def _check_paper(controls: Sequence[Control]) -> None:
    first = controls[0].result
    for c in controls:
        arm = c.result.inverse.manipulator
        if repr(arm) != repr(_PAPER_ARM):  # Figs. 2–3 draw the paper's geometry
            raise InputError(f"paper figures need the PPR arm; controls[{c.key!r}] drives {arm}")
        same_path = np.allclose(c.result.path.corners, first.path.corners, rtol=0, atol=1e-12)
        if not same_path or not np.array_equal(c.result.q0, first.q0):
            raise InputError(f"controls[{c.key!r}] has another path or q0 than the first control")


def _check_region(region: Region) -> Region:
    if region is None:
        return None
    try:
        a, b = (float(v) for v in region)
    except (TypeError, ValueError):
        raise InputError(f"region must be None or (a, b) in rad, got {region!r}") from None
    if not (np.isfinite(a) and np.isfinite(b) and a < b):
        raise InputError(f"region must be a finite interval (a, b) with a < b, got {region!r}")
    return a, b


def _fig2(controls: Sequence[Control], region: Region) -> Figure:
    result = controls[0].result
    path = result.path
    fig = new_figure(6.4, 5.6)
    ax = fig.add_subplot()
    draw_path(ax, path)
    base, tip = result.q0[:2], result.x[0, :2]
    ax.plot(
        *np.stack([base, tip]).T,
        color="0.45",
        linewidth=5,
        solid_capstyle="round",
        label="arm at q₀: link (d₁, d₂) → tip",
        zorder=3,
    )
    ax.plot(
        *base,
        marker="s",
        markersize=11,
        color="0.3",
        linestyle="none",
        zorder=4,
        label="carriage (d₁, d₂)",
    )
    start_marker(ax, *tip, label="start (tip at q₀)")
    ax.set_aspect("equal")
    ax.margins(0.12)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Fig. 2: end-effector path (direction of travel by arrows)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center", fontsize="small", framealpha=0.9)
    return fig


def _fig4(controls: Sequence[Control], region: Region) -> Figure:
    fig = new_figure(13.0, 4.6)
    labels = joint_labels(controls[0].result)
    for index, (i, j) in enumerate(((0, 1), (0, 2), (1, 2))):
        ax = fig.add_subplot(1, 3, index + 1)
        for c in controls:
            for k, part in enumerate(by_cycle(c.result)):
                q = c.result.q[part]
                ax.plot(q[:, i], q[:, j], label=None if k else c.label, **c.style.line())
        start_marker(ax, controls[0].result.q0[i], controls[0].result.q0[j])
        ax.set_xlabel(labels[i])
        ax.set_ylabel(labels[j])
        ax.grid(True, alpha=0.3)
        if (i, j) == (0, 1):
            ax.set_aspect("equal", adjustable="datalim")
    handles, names = fig.axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=len(handles))
    fig.suptitle(
        f"Fig. 4: orthogonal views of the joint trajectories ({controls[0].result.cycles} cycles)"
    )
    return fig


def _first_cycle_plot(
    controls: Sequence[Control], values: Callable[[SimulationResult], np.ndarray]
) -> tuple[Figure, Axes]:
    fig = new_figure(8.0, 4.6)
    ax = fig.add_subplot()
    _first_cycle_lines(ax, controls, values)
    ax.set_xlabel("arclength s along the path (m), first cycle")
    return fig, ax


def _first_cycle_lines(
    ax: Axes, controls: Sequence[Control], values: Callable[[SimulationResult], np.ndarray]
) -> None:
    for c in controls:
        mask = c.result.first_cycle
        ax.plot(c.result.s_in_cycle[mask], values(c.result)[mask], label=c.label, **c.style.line())
    corner_breaks(ax, controls[0].result.path)
    ax.set_xlim(0.0, controls[0].result.path.length)
    ax.grid(True, alpha=0.3)


def _region_text(region: tuple[float, float]) -> str:
    return f"design region θ₃ ∈ [{format_angle(region[0])}, {format_angle(region[1])}]"


def _fig5(controls: Sequence[Control], region: Region) -> Figure:
    fig, ax = _first_cycle_plot(controls, lambda r: r.q[:, 2])
    if region is not None:
        ax.axhspan(*region, color="0.85", zorder=0, label=_region_text(region))
    ax.set_ylabel(joint_labels(controls[0].result)[2])
    ax.set_title(f"Fig. 5: {pretty('theta3')} along the path")
    ax.legend(fontsize="small")
    return fig


def _fig6(controls: Sequence[Control], region: Region) -> Figure:
    if region is None:
        fig, ax = _first_cycle_plot(controls, lambda r: r.joint_speed)
        strips = None
    else:
        fig = new_figure(8.0, 5.4)
        ax, strips = fig.subplots(2, 1, sharex=True, height_ratios=[5, 1 + 0.35 * len(controls)])
        _first_cycle_lines(ax, controls, lambda r: r.joint_speed)
        _region_strips(strips, controls, region)
    ax.set_ylim(0.0, None)
    unit = mixed_unit([f"{u}/s" for u in joint_units(controls[0].result)])
    ax.set_ylabel(f"joint speed ‖q̇‖ ({unit})")
    ax.set_title("Fig. 6: joint-velocity norm along the path")
    ax.legend(fontsize="small", loc="upper left")
    return fig


def _region_strips(ax: Axes, controls: Sequence[Control], region: tuple[float, float]) -> None:
    """One row per control: a bar where its ``θ₃`` lies in the design region."""
    for row, c in enumerate(controls):
        mask = c.result.first_cycle
        s, theta = c.result.s_in_cycle[mask], c.result.q[mask, 2]
        inside = (theta >= region[0]) & (theta <= region[1])
        ax.fill_between(s, row - 0.35, row + 0.35, where=inside, color=c.style.color,
                        alpha=0.7, linewidth=0)  # fmt: skip
    ax.set_yticks(range(len(controls)), labels=[c.label for c in controls], fontsize="small")
    ax.set_ylim(len(controls) - 0.5, -0.5)
    ax.set_xlim(0.0, controls[0].result.path.length)
    ax.set_xlabel("arclength s along the path (m), first cycle")
    bounds = f"[{format_angle(region[0])}, {format_angle(region[1])}]"
    ax.set_title(
        f"bars: where each control's θ₃ lies in the design region {bounds}", fontsize="small"
    )
    ax.grid(True, axis="x", alpha=0.3)
    for x in controls[0].result.path.breakpoints:
        ax.axvline(float(x), color="0.6", linewidth=0.8, linestyle=(0, (3.0, 3.0)), zorder=0)


def _fig7(controls: Sequence[Control], region: Region) -> Figure:
    fig = new_figure(6.8, 4.4)
    ax = fig.add_subplot()
    clipped = plot_drift(ax, controls)
    ax.set_title("Fig. 7: joint-space drift after each cycle")
    floor_legend(ax, clipped, loc="center right")
    return fig


IN_WORKER = ("fig3_joint_space_3d", "fig4_orthogonal_views", "fig2_path")  # about half the work
FIGURES: dict[str, Callable[[Sequence[Control], Region], Figure]] = {
    "fig2_path": _fig2,
    "fig3_joint_space_3d": joint_space_3d,
    "fig4_orthogonal_views": _fig4,
    "fig5_theta3": _fig5,
    "fig6_joint_speed": _fig6,
    "fig7_drift_per_cycle": _fig7,
}
