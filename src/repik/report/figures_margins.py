"""How far each control stays from a singularity along the path (``margins_along_path``).

Three panels against the cumulative arclength ``s`` over all cycles, one line per
control, computed from the recorded joints ``q (K, n)`` with the public API:

- ``σ_min(J(q))``, the smallest singular value of the task Jacobian ``J (m × n)``, in
  the task's unit per joint unit (``m/rad`` for a position task of revolute joints);
- the rank margin the simulator checks, ``σ_min/σ_max`` of the matrix whose rank the
  inverse needs (:meth:`~repik.inverses.base.GeneralizedInverse.rank_margin`; ``J``
  itself unless the inverse says otherwise), unitless;
- the algorithmic margin ``|n_J·v|/‖v‖`` of the controls that have one
  (:meth:`~repik.inverses.base.GeneralizedInverse.algorithmic_margin`), unitless,
  ``0 … 1``.

The last two carry the singularity tolerance below which a simulation stops, as a grey
line. The axes are linear from zero, so that a margin falling towards zero shows as a
dive to the axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from repik._validation import FloatArray
from repik.report._style import Control, joint_units, mixed_unit, new_figure
from repik.report.figures_joints import cycle_marks

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from repik.manipulators.base import Manipulator


def sigma_min(arm: Manipulator, q: FloatArray) -> FloatArray:
    """``σ_min(J(q))``: ``(K, n) → (K,)``."""
    return np.asarray(np.linalg.svd(arm.jacobian(q), compute_uv=False)[..., -1])


def margins_figure(controls: Sequence[Control]) -> Figure:
    """The figure of the module for ``controls`` (one arm)."""
    first = controls[0].result
    arm = first.inverse.manipulator
    fig = new_figure(9.0, 8.0)
    axes = fig.subplots(3, 1, sharex=True)
    algorithmic = 0
    for c in controls:
        q = c.result.q
        axes[0].plot(c.result.s, sigma_min(arm, q), label=c.label, **c.style.line())
        axes[1].plot(c.result.s, c.result.inverse.rank_margin(q), **c.style.line())
        margin = c.result.inverse.algorithmic_margin(q)
        if margin is not None:
            algorithmic += 1
            axes[2].plot(c.result.s, margin, **c.style.line())
    unit = _unit(arm, joint_units(first))
    axes[0].set_ylabel(f"σ_min(J) ({unit})")
    axes[1].set_ylabel("rank margin σ_min/σ_max\n(unitless)")
    axes[2].set_ylabel("algorithmic margin\n|n_J·v|/‖v‖ (unitless)")
    tol = min(c.result.inverse.singularity_tol for c in controls)
    for ax in axes:
        ax.set_ylim(0.0, None)
        ax.grid(True, alpha=0.3)
        cycle_marks(ax, first, labels=ax is axes[0])
    for ax in axes[1:]:
        ax.axhline(tol, color="0.5", linewidth=1.0, linestyle="--", label=f"stop below {tol:g}")
        ax.legend(fontsize="x-small", loc="lower right")
    if not algorithmic:
        _empty(axes[2])
    axes[-1].set_xlabel("cumulative arclength s (m)")
    axes[0].set_xlim(0.0, max(float(c.result.s[-1]) for c in controls))
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(handles), 3))
    fig.suptitle("Distance to singularities along the path")
    return fig


def _unit(arm: Manipulator, joint_unit: Sequence[str]) -> str:
    """The unit of ``J``'s entries: task unit per joint unit, ``1`` where they agree."""
    tasks = ["m" if i < arm.position_dim else "rad" for i in range(arm.m)]
    entries = ["1" if t == j else f"{t}/{j}" for t in tasks for j in joint_unit]
    return mixed_unit(entries)


def _empty(ax: Axes) -> None:
    ax.set_ylim(0.0, 1.0)
    ax.text(
        0.5,
        0.5,
        "no control here has an algorithmic margin (none augments J)",
        transform=ax.transAxes,
        ha="center",
        va="center",
        fontsize="small",
        color="0.3",
    )
