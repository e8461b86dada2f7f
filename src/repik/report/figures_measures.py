"""The per-cycle measures of a run's controls as one figure (``measures_per_cycle``).

Three panels against the cycle ``k``, one line per control
(:func:`repik.simulation.measures.cycle_measures`):

- effort ``∮‖q̇‖² dt`` on a linear axis (the controls differ by a few per cent);
- excess effort ``∮‖q̇ − G_d(q)ẋ‖² dt`` against the desired inverse, on a log axis;
- cycle change ``‖q_k − q_{k−1}‖`` on a log axis, the drift of each cycle alone: a
  control that settles onto a limit cycle falls here while its drift stays put.

Values below ``1e-16`` (the desired inverse's own excess, a repeatable control's
round-off) are drawn at ``1e-16``, and the panel says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from repik.inverses.base import GeneralizedInverse
from repik.report._style import Control, floor_legend, floored, joint_units, mixed_unit, new_figure
from repik.simulation.measures import CycleMeasures, cycle_measures

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


def measures_figure(
    controls: Sequence[Control], desired: GeneralizedInverse | None = None
) -> Figure | None:
    """The figure of the module for ``controls`` against ``desired`` (the pseudoinverse
    when ``None``); ``None`` where no control completed a cycle."""
    measured = [(c, cycle_measures(c.result, desired)) for c in controls]
    measured = [(c, m) for c, m in measured if len(m.effort)]
    if not measured:
        return None
    unit = mixed_unit(joint_units(controls[0].result))
    name = measured[0][1].desired
    fig = new_figure(13.5, 4.4)
    panels = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    _panel(panels[0], measured, "effort", f"∮‖q̇‖² dt ({unit}²/s)", log=False)
    _panel(panels[1], measured, "excess_effort", f"∮‖q̇ − G_d ẋ‖² dt ({unit}²/s)", log=True)
    _panel(panels[2], measured, "cycle_change", f"‖q_k − q_(k−1)‖ ({unit})", log=True)
    panels[0].set_title("Effort per cycle")
    panels[1].set_title(f"Excess effort over G_d = {name}")
    panels[2].set_title("Change over each cycle")
    return fig


def _panel(
    ax: Axes, measured: list[tuple[Control, CycleMeasures]], key: str, label: str, *, log: bool
) -> None:
    from matplotlib.ticker import MaxNLocator

    clipped = False
    for c, m in measured:
        values = np.asarray(getattr(m, key))
        if log:
            values, low = floored(values)
            clipped |= low
        k = np.arange(1, len(values) + 1)
        ax.plot(k, values, marker=c.style.marker, markersize=4, label=c.label, **c.style.line())
    if log:
        ax.set_yscale("log")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("cycle k")
    ax.set_ylabel(label)
    ax.grid(True, alpha=0.3)
    floor_legend(ax, clipped)
