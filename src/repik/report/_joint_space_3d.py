"""The paper's Fig. 3: PPR joint trajectories ``(d₁, d₂, θ₃)`` with the stable surfaces.

Drawn in one box, the bounding box of all trajectories and of the self-motion fibre
``f(q) = f(q₀)`` (the helix ``(x₀ − cos θ₃, y₀ − sin θ₃, θ₃)``, eq. (17)) over their
``θ₃`` range, padded by 5 %:

- the stable surface ``h(q) = h(q₀)`` of every control whose inverse knows its
  ``stable_surface_functions()``, translucent in the control's colour
  (:func:`repik.report._level_set.level_set`);
- every cycle of every control as its own line (retraced loops keep their dashes);
- the fibre with the end of each cycle marked: a non-repeatable control steps along
  it from cycle to cycle, a repeatable one comes back to ``q₀``.

Depth sorting is off (``computed_zorder = False``) so that the lines are always drawn
over the surfaces instead of vanishing behind them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from repik._validation import FloatArray
from repik.errors import InputError
from repik.report._level_set import level_set
from repik.report._style import Control, by_cycle, joint_labels, new_figure, start_marker
from repik.simulation.simulate import SimulationResult

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.figure import Figure

SURFACE_ALPHA = 0.22


def joint_space_3d(controls: Sequence[Control], region: object = None) -> Figure:
    """Fig. 3 (see the module); ``region`` is not used (the signature of the paper figures)."""
    fig = new_figure(7.6, 6.8)
    ax: Any = fig.add_subplot(projection="3d")
    ax.computed_zorder = False
    lower, upper = _box(controls)
    proxies = _surfaces(ax, controls, lower, upper)
    for c in controls:
        for k, part in enumerate(by_cycle(c.result)):
            ax.plot(*c.result.q[part].T, label=None if k else c.label, zorder=3, **c.style.line())
    _fibre(ax, controls, lower[2], upper[2])
    start_marker(ax, *controls[0].result.q0)
    for set_label, set_limits, label, low, high in zip(
        (ax.set_xlabel, ax.set_ylabel, ax.set_zlabel),
        (ax.set_xlim, ax.set_ylim, ax.set_zlim),
        joint_labels(controls[0].result),
        lower,
        upper,
        strict=True,
    ):
        set_label(label)
        set_limits(low, high)
    ax.view_init(elev=20, azim=-58)
    ax.set_box_aspect(None, zoom=1.08)
    cycles = controls[0].result.cycles
    ax.set_title(f"Fig. 3: joint trajectories over {cycles} cycles and stable surfaces")
    handles, _ = ax.get_legend_handles_labels()
    fig.legend(handles=handles + proxies, loc="outside lower center", fontsize="small", ncol=2)
    return fig


def _box(controls: Sequence[Control]) -> tuple[FloatArray, FloatArray]:
    q = np.concatenate([c.result.q for c in controls])
    q = np.concatenate([q, _fibre_points(controls[0].result, q[:, 2].min(), q[:, 2].max())])
    pad = 0.05 * np.maximum(np.ptp(q, axis=0), 1.0)
    return q.min(axis=0) - pad, q.max(axis=0) + pad


def _surfaces(
    ax: Any, controls: Sequence[Control], lower: FloatArray, upper: FloatArray
) -> list[Artist]:
    """Draw each control's stable surfaces; their legend proxies."""
    from matplotlib.patches import Patch

    proxies: list[Artist] = []
    for c in controls:
        for h in c.result.inverse.stable_surface_functions() or ():
            try:
                points = level_set(h, c.result.q0, lower, upper).points
            except InputError:  # q0 on a singular leaf of h (e.g. method 1 with k* = ±∞)
                continue
            draw_surface(ax, points, c.style.color)
            label = f"stable surface h = h(q₀): {c.label}"
            proxies.append(Patch(color=c.style.color, alpha=0.3, label=label))
    return proxies


def draw_surface(ax: Any, points: FloatArray, color: str) -> None:
    """Quads of the mesh ``points: (G, G, 3)`` whose four corners are all on the surface."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    corners = [points[:-1, :-1], points[:-1, 1:], points[1:, 1:], points[1:, :-1]]
    quads = np.stack(corners, axis=-2).reshape(-1, 4, 3)
    quads = quads[np.all(np.isfinite(quads), axis=(-2, -1))]
    surface = Poly3DCollection(
        list(quads), facecolor=color, alpha=SURFACE_ALPHA, edgecolor="none", zorder=1
    )
    ax.add_collection3d(surface)


def _fibre_points(result: SimulationResult, low: float, high: float) -> FloatArray:
    theta = np.linspace(low, high, 600)
    x0, y0 = result.x[0, :2]
    return np.stack([x0 - np.cos(theta), y0 - np.sin(theta), theta], axis=-1)


def _fibre(ax: Any, controls: Sequence[Control], low: float, high: float) -> None:
    """The self-motion fibre through ``q₀`` and each control's ends of cycles on it."""
    ax.plot(
        *_fibre_points(controls[0].result, low, high).T,
        color="0.35",
        linewidth=0.9,
        linestyle="-.",
        zorder=2,
        label="fibre f(q) = f(q₀) (markers: ends of cycles)",
    )
    for c in controls:
        ends = c.result.end_of_cycle.T
        ax.scatter(*ends, color=c.style.color, marker=c.style.marker, s=22, zorder=4)
