"""The tool path in 3-D with the tool's orientation frames along it (``tool_path_3d``).

For spatial arms whose task has orientation rows, :func:`tool_path_figure` draws, in
true 3-D proportions, the commanded tip positions of the first cycle, each control's
tip trace over every cycle, and the tool frame ``(x, y, z)`` of the first control at
:data:`FRAMES` evenly spaced samples of its first cycle (red, green, blue arrows of
length :data:`AXIS_SHARE` of the path's extent), from the arm's pose ``T(q)`` at
those samples. It draws what the simulations carry (``q``, ``x``, ``x_desired``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from repik.report._style import Control, by_cycle, new_figure, start_marker, unit_label

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FRAMES = 12
AXIS_SHARE = 0.12
AXIS_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")


def has_tool_frames(controls: Sequence[Control]) -> bool:
    """Whether the arm has a 3-D position task with orientation rows and a pose."""
    arm = controls[0].result.inverse.manipulator
    return arm.position_dim == 3 and arm.m > 3 and callable(getattr(arm, "pose", None))


def tool_path_figure(controls: Sequence[Control], task_names: Sequence[str]) -> Figure:
    """The figure of the module docstring."""
    first = controls[0].result
    arm: Any = first.inverse.manipulator
    fig = new_figure(6.6, 6.0)
    ax: Any = fig.add_subplot(projection="3d")
    cycle_one = first.cycle_index == first.cycle_index[0]
    desired = first.x_desired[cycle_one, :3]
    ax.plot(*desired.T, color="0.75", linewidth=6, label="commanded path")
    for c in controls:
        for k, part in enumerate(by_cycle(c.result)):
            label = None if k else f"{c.label} (all cycles)"
            ax.plot(*c.result.x[part, :3].T, label=label, **c.style.line())
    extent = float(np.ptp(desired, axis=0).max()) or 1.0
    picks = np.linspace(0, int(np.count_nonzero(cycle_one)) - 1, FRAMES).astype(int)
    poses = arm.pose(first.q[cycle_one][picks])
    for axis, colour in enumerate(AXIS_COLOURS):
        direction = poses[:, :3, axis] * AXIS_SHARE * extent
        ax.quiver(*poses[:, :3, 3].T, *direction.T, color=colour, linewidth=1.2)
    start_marker(ax, *desired[0])
    low, high = desired.min(axis=0), desired.max(axis=0)
    centre, half = (low + high) / 2, (1 + 2 * AXIS_SHARE) * extent / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)  # equal scales: the path as it is
    ax.set_box_aspect((1, 1, 1))
    for setter, name in zip(
        (ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), task_names[:3], strict=True
    ):
        setter(unit_label(name, "m"))
    ax.set_title(
        f"Tool path in 3-D, tool frames (x red, y green, z blue) of {controls[0].label}, cycle 1",
        fontsize="medium",
    )
    ax.legend(fontsize="x-small", loc="upper left")
    return fig
