"""Shared figure machinery: control styles, input checks, axis labels, saving, markers.

Figures are built on a bare :class:`matplotlib.figure.Figure` (no ``pyplot``), so no
backend is selected and no window can open; PNG and SVG are written by matplotlib's
own Agg and SVG renderers. Matplotlib is imported only when a figure is made.

Every control keeps one colour and one line style across all figures: the paper's
three keys have fixed ones (solid, dashed, dotted, so that the figures also read in
greyscale); other keys take the remaining ones in order.
"""

from __future__ import annotations

import io
import itertools
import math
import pathlib
from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from repik._validation import FloatArray
from repik.errors import InputError
from repik.files import write_file
from repik.simulation.simulate import SimulationResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from repik.manipulators.base import Manipulator
    from repik.simulation.paths import Path

DPI = 150
FLOOR = 1e-16  # log-scale floor for drifts and tracking errors that are (near) zero
GREEK = {"theta": "θ", "phi": "φ", "psi": "ψ", "alpha": "α", "beta": "β", "gamma": "γ"}
ARROW = {"arrowstyle": "-|>", "color": "black", "linewidth": 1.5, "mutation_scale": 20}
SUBSCRIPTS = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


class Style(NamedTuple):
    """How one control is drawn."""

    color: str
    linestyle: str | tuple[int, tuple[float, ...]]
    linewidth: float
    marker: str

    def line(self) -> dict[str, Any]:
        """Keyword arguments for ``Axes.plot``."""
        return {"color": self.color, "linestyle": self.linestyle, "linewidth": self.linewidth}


# Okabe–Ito colours (colour-blind safe); dotted lines drawn a little thicker.
PAPER_STYLES = {
    "pseudoinverse": Style("#0072B2", "-", 1.6, "o"),
    "optimal_repeatable": Style("#D55E00", "--", 1.8, "s"),
    "direct": Style("#009E73", (0, (1.0, 1.4)), 2.4, "^"),
}
EXTRA_STYLES = (
    Style("#CC79A7", "-.", 1.6, "D"),
    Style("#E69F00", (0, (5.0, 1.5, 1.0, 1.5, 1.0, 1.5)), 1.6, "v"),
    Style("#56B4E9", "-", 1.2, "P"),
    Style("#000000", "--", 1.2, "X"),
)


class Control(NamedTuple):
    """One entry of the ``{key: (label, SimulationResult)}`` mapping, with its style."""

    key: str
    label: str
    result: SimulationResult
    style: Style


def check_controls(controls: Mapping[str, tuple[str, SimulationResult]]) -> list[Control]:
    """The controls in order with their styles; :class:`InputError` on malformed input."""
    if not isinstance(controls, Mapping) or not controls:
        raise InputError("controls must be a non-empty mapping {key: (label, SimulationResult)}")
    styles = dict(zip(controls, control_styles(list(controls)), strict=True))
    out = []
    for key, entry in controls.items():
        if not (isinstance(entry, tuple) and len(entry) == 2):
            raise InputError(f"controls[{key!r}] must be a (label, SimulationResult) pair")
        label, result = entry
        if not isinstance(key, str) or not isinstance(label, str):
            raise InputError(f"controls[{key!r}]: the key and the label must be strings")
        if not isinstance(result, SimulationResult):
            raise InputError(
                f"controls[{key!r}][1] must be a SimulationResult, got {type(result).__name__}"
            )
        out.append(Control(key, label, result, styles[key]))
    n = {c.result.inverse.n for c in out}
    if len(n) != 1:
        raise InputError(f"controls must all drive the same arm; got joint counts {sorted(n)}")
    return out


def control_styles(keys: Sequence[str]) -> list[Style]:
    """The style of each control key, in order: the paper's keys their fixed ones, the
    others :data:`EXTRA_STYLES` in turn (the one rule of every figure and report page)."""
    extra = iter(EXTRA_STYLES * (1 + len(keys) // len(EXTRA_STYLES)))
    return [PAPER_STYLES.get(key) or next(extra) for key in keys]


def output_dir(out_dir: str | pathlib.Path) -> pathlib.Path:
    """``out_dir`` as an existing directory (created if missing)."""
    path = pathlib.Path(out_dir)
    if path.exists() and not path.is_dir():
        raise InputError(f"out_dir {str(path)!r} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"out_dir {str(path)!r} cannot be created: {exc}") from None
    return path


def load_matplotlib() -> None:
    """Import the parts of matplotlib that drawing and saving figures use (a process
    about to fork a figure worker loads them once for both)."""
    import matplotlib.backends.backend_agg
    import matplotlib.backends.backend_svg
    import matplotlib.figure  # noqa: F401
    import mpl_toolkits.mplot3d  # noqa: F401


def new_figure(width: float, height: float) -> Figure:
    """A blank figure (inches) with constrained layout, attached to no GUI."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def save(fig: Figure, out_dir: pathlib.Path, name: str) -> list[pathlib.Path]:
    """Write ``name.png`` (``DPI``) and ``name.svg``; reproducible (no timestamps). The
    SVG keeps the layout the PNG's draw solved, and ``fig``'s layout stays fixed after."""
    import matplotlib

    png, svg = io.BytesIO(), io.BytesIO()
    fig.savefig(png, format="png", dpi=DPI, metadata={"Software": None})
    # The layout the PNG's draw placed (in inches, so the same at any dpi) is kept for
    # the SVG instead of being solved again: with no layout engine at all (not even the
    # "none" placeholder, whatever a matplotlibrc says) savefig also skips its extra
    # layout-only draw. The hash salt gives stable element ids in the SVG.
    with matplotlib.rc_context(
        {
            "svg.hashsalt": "repik",
            "figure.autolayout": False,
            "figure.constrained_layout.use": False,
        }
    ):
        fig.set_layout_engine(None)
        fig.savefig(svg, format="svg", dpi=DPI, metadata={"Date": None})
    return [
        write_file(out_dir / f"{name}.png", png.getvalue()),
        write_file(out_dir / f"{name}.svg", svg.getvalue()),
    ]


def pretty(name: str) -> str:
    """``theta3`` → ``θ₃``, ``d1`` → ``d₁``: Greek words and trailing digits as subscripts."""
    head = name.rstrip("0123456789")
    digits = name[len(head) :]
    return GREEK.get(head, head) + digits.translate(SUBSCRIPTS)


def unit_label(name: str, unit: str) -> str:
    """``"d₁ (m)"``."""
    return f"{pretty(name)} ({unit})"


def arm_units(arm: Manipulator) -> tuple[str, ...]:
    """Each joint's unit: ``m`` for prismatic joints, ``rad`` for revolute ones."""
    return tuple("m" if kind == "P" else "rad" for kind in arm.joint_kinds)


def joint_units(result: SimulationResult) -> tuple[str, ...]:
    """:func:`arm_units` of the simulated arm."""
    return arm_units(result.inverse.manipulator)


def joint_labels(result: SimulationResult) -> list[str]:
    """``["d₁ (m)", "d₂ (m)", "θ₃ (rad)"]`` from the arm's joint names and kinds."""
    names = result.inverse.manipulator.joint_names
    return [unit_label(n, u) for n, u in zip(names, joint_units(result), strict=True)]


def start_marker(ax: Any, *point: float, label: str = "start q₀") -> None:
    """A black star with a white edge at ``point`` (2-D or 3-D axes), drawn whole even
    on the axes' edge."""
    ax.scatter(
        *point,
        marker="*",
        s=110,
        color="black",
        edgecolor="white",
        linewidth=0.6,
        zorder=5,
        label=label,
        clip_on=False,
    )


def mixed_unit(units: Sequence[str]) -> str:
    """The unit of a norm over quantities with ``units``: one, or an honest mixture."""
    distinct = sorted(set(units), key=list(units).index)
    return distinct[0] if len(distinct) == 1 else "mixed " + ", ".join(distinct)


def format_angle(value: float) -> str:
    """``-0.2618`` → ``−π/12``: a small multiple of π when it is one, else 3 digits."""
    ratio = Fraction(value / math.pi).limit_denominator(48)
    if ratio and abs(float(ratio) * math.pi - value) <= 1e-9 * max(1.0, abs(value)):
        sign = "−" if ratio < 0 else ""
        top = "" if abs(ratio.numerator) == 1 else str(abs(ratio.numerator))
        return f"{sign}{top}π" + ("" if ratio.denominator == 1 else f"/{ratio.denominator}")
    return f"{value:.3g}".replace("-", "−")


def mark_breaks(
    ax: Axes, positions: FloatArray, labels: Sequence[str], title: str | None = None
) -> None:
    """Vertical lines at ``positions`` named on a top axis (``labels``, one each)."""
    for x in positions:
        ax.axvline(float(x), color="0.6", linewidth=0.8, linestyle=(0, (3.0, 3.0)), zorder=0)
    top = ax.secondary_xaxis("top")
    top.set_xticks([float(x) for x in positions], labels=list(labels))
    top.tick_params(length=0, pad=2)
    if title:
        top.set_xlabel(title)


def corner_breaks(ax: Axes, path: Path) -> None:
    """Mark the corners of one cycle of ``path`` (x = arclength in the cycle)."""
    mark_breaks(ax, path.breakpoints, path.corner_labels, "corner")


def by_cycle(result: SimulationResult) -> list[slice]:
    """The sample ranges of each cycle; drawn one line each, retraced closed loops keep
    their dash pattern (one line over all cycles shifts the dashes and looks solid)."""
    starts = np.flatnonzero(np.diff(result.cycle_index)) + 1
    edges = [0, *starts.tolist(), len(result.s)]
    return [slice(a, b) for a, b in itertools.pairwise(edges)]


def floored(values: FloatArray) -> tuple[FloatArray, bool]:
    """``values`` clipped below at ``FLOOR`` for a log axis, and whether any was clipped."""
    return np.maximum(values, FLOOR), bool(np.any(values < FLOOR))


def plot_drift(ax: Axes, controls: Sequence[Control]) -> bool:
    """Drift ``‖q_end(k) − q₀‖`` per cycle ``k`` on a log axis; whether any was floored."""
    from matplotlib.ticker import MaxNLocator

    clipped, smallest = False, np.inf
    for c in controls:
        drift, low = floored(c.result.drift)  # empty for a run stopped in its first cycle
        clipped, smallest = clipped or low, min(smallest, float(drift.min(initial=np.inf)))
        k = np.arange(1, len(drift) + 1)
        ax.plot(k, drift, marker=c.style.marker, markersize=5, label=c.label, **c.style.line())
    ax.set_yscale("log")
    ax.set_ylim(smallest / 10 if np.isfinite(smallest) else FLOOR, None)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("cycle k")
    unit = mixed_unit(joint_units(controls[0].result))
    ax.set_ylabel(f"‖q_end(k) − q₀‖ ({unit})")
    ax.grid(True, which="major", alpha=0.3)
    if clipped:
        ax.axhline(FLOOR, color="0.5", linewidth=0.8)
    return clipped


def floor_legend(ax: Axes, clipped: bool, **kwargs: Any) -> None:
    """The legend, titled with the log-axis floor when values were clipped to it."""
    title = f"values below {FLOOR:.0e} drawn at {FLOOR:.0e}" if clipped else None
    ax.legend(title=title, title_fontsize="x-small", fontsize="small", **kwargs)


def draw_path(ax: Axes, path: Path, label: str = "end-effector path", **line: Any) -> None:
    """``path`` in its first two coordinates: the curve, arrows along it, named corners."""
    s = np.union1d(np.linspace(0.0, path.length, 400), path.breakpoints)
    xy = path.position(s)[:, :2]
    style: dict[str, Any] = {"color": "black", "linewidth": 2, **line}
    ax.plot(xy[:, 0], xy[:, 1], label=label, **style)
    size = 0.06 * float(np.ptp(xy, axis=0).max())
    for piece in range(path.n_pieces):
        mid = 0.5 * (path.breakpoints[piece] + path.breakpoints[piece + 1])
        p, d = path.position(mid, piece=piece)[:2], path.tangent(mid, piece=piece)[:2]
        ax.annotate("", xy=tuple(p + size * d), xytext=tuple(p - size * d), arrowprops=ARROW)
    corners, center = path.corners[:-1, :2], xy.mean(axis=0)
    ax.plot(corners[:, 0], corners[:, 1], "o", color="black", markersize=5)
    for point, name in zip(corners, path.corner_labels[:-1], strict=True):
        away = (point - center) / max(float(np.linalg.norm(point - center)), 1e-12)
        ax.annotate(
            name,
            tuple(point),
            xytext=tuple(14 * away),
            textcoords="offset points",
            ha="center",
            va="center",
            fontsize="large",
            fontweight="bold",
        )
