"""The arm along its path (``arm_snapshots``), for spatial arms that can draw themselves.

For an arm with a 3-D position task and a ``skeleton(q) (..., n + 2, 3)`` (base, joint
origins, tip; :meth:`~repik.manipulators.spatial.SerialChain.skeleton`),
:func:`arm_snapshots_figure` draws the first control's arm at :data:`SNAPSHOTS` evenly
spaced samples of its first cycle, the desired path and the control's tip trace over
every cycle, in two views with equal scales (m):

- face-on: the path's best-fit plane seen from its normal ``n``
  (:func:`repik.report.face_on.face_on`), so that a circle is round;
- edge-on: the plane's first axis ``u₁`` against ``n``, where the path is a line and
  the arm's reach out of the plane shows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from repik.report._style import Control, by_cycle, new_figure, start_marker
from repik.report.face_on import face_on, face_on_title

if TYPE_CHECKING:
    from matplotlib.figure import Figure

SNAPSHOTS = 4
SHADES = ("0.15", "0.35", "0.55", "0.7")


def has_arm_skeleton(controls: Sequence[Control]) -> bool:
    """Whether the arm has a 3-D position task and a ``skeleton``."""
    arm = controls[0].result.inverse.manipulator
    return arm.position_dim == 3 and callable(getattr(arm, "skeleton", None))


def arm_snapshots_figure(controls: Sequence[Control], task_names: Sequence[str]) -> Figure:
    """The figure of the module."""
    first = controls[0]
    result = first.result
    arm: Any = result.inverse.manipulator
    path = result.path
    desired = path.position(np.linspace(0.0, path.length, 400))[:, :3]
    view = face_on(desired, task_names[:3])
    assert view.normal is not None  # a 3-D view
    edge = np.stack([view.axes[0], view.normal])
    edge_labels = (view.labels[0], "n: out of the plane (m)")
    cycle_one = np.flatnonzero(result.cycle_index == result.cycle_index[0])
    picks = cycle_one[np.linspace(0, len(cycle_one) - 1, SNAPSHOTS + 1).astype(int)[:-1]]
    bones = arm.skeleton(result.q[picks])  # (SNAPSHOTS, n + 2, 3)
    fig = new_figure(12.0, 5.6)
    panels = fig.subplots(1, 2)
    for ax, axes, labels, title in (
        (panels[0], view.axes, view.labels, "face-on"),
        (panels[1], edge, edge_labels, "edge-on (the plane seen from its side)"),
    ):
        flat = desired @ axes.T
        ax.plot(*flat.T, color="0.8", linewidth=6, label="desired path")
        for k, part in enumerate(by_cycle(result)):
            trace = result.x[part, :3] @ axes.T
            ax.plot(*trace.T, label=None if k else f"tip, {first.label}", **first.style.line())
        for bone, shade, sample in zip(bones, SHADES, picks, strict=False):
            xy = bone @ axes.T
            ax.plot(*xy.T, "-o", color=shade, linewidth=2.2, markersize=3.5,
                    label=f"arm at s = {result.s[sample]:.3g} m")  # fmt: skip
        base = bones[0, 0] @ axes.T
        ax.plot(*base, marker="s", color="black", markersize=8, linestyle="none", label="base")
        start_marker(ax, *(desired[0] @ axes.T))
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_title(title, fontsize="medium")
        ax.grid(True, alpha=0.3)
    handles, names = panels[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=4, fontsize="small")
    fig.suptitle(f"{arm.name} along the path" + face_on_title(view, task_names), fontsize="medium")
    return fig
