"""The tables of :mod:`benchmarks.peers`: one :class:`Row` per task and control, printed
as markdown (the head-to-head section of ``benchmarks/README.md`` pastes them), and the
ratios and targets of issue 14."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.peer_designs import PROOF_SECONDS

PROOF_NOTE = f"{PROOF_SECONDS:g} s proof budget (design_for_task's default is 60 s)"


@dataclass(frozen=True)
class Row:
    """One pair: per-cycle arrays from the start, quantiles ``(median, p95)`` at cycle K
    over the map's completed starts, and the step time (s) with how it was timed."""

    task: str
    control: str
    drift: np.ndarray  # (K,) rad
    change: np.ndarray  # (K,) rad
    excess: np.ndarray  # (K,) rad²/s
    speed: float  # rad/s, max |q̇ᵢ|
    track: float  # m (and rad), max tracking error
    limit: str  # the first cycle beyond a position and a speed limit, "—" for none
    step: float  # s
    timing: str  # "compiled", "numpy" or "pink"
    steps: int  # per cycle, from the start
    error: float | None  # rad: ‖q_K(h) − q_K(h/2)‖ from the start, step doubling
    map_drift: tuple[float, float] | None = None
    map_change: tuple[float, float] | None = None
    map_excess: tuple[float, float] | None = None
    map_done: str = "—"  # completed / drawn starts
    map_error: float | None = None  # step-doubling estimate at cycle K, largest
    map_limit: str = "—"  # starts beyond a position limit within K cycles


def design_note(info: dict[str, Any]) -> str:
    proven = f"{info['proven']} of {info['proofs']} cover boxes proven"
    bound = "" if info["certified"] is None else f", certified ≥ {info['certified']:.3f}"
    return (
        f"task-design: floor X* = {info['floor']:.4f} (the optimal closed lift), observed "
        f"margin {info['observed_margin']:.3f} on the tube, {proven} in its "
        f"{PROOF_NOTE}{bound}; designed in {info['seconds']:.0f} s (cached)"
    )


def fmt(value: float | None, spec: str = ".2e") -> str:
    return "—" if value is None or not math.isfinite(value) else format(value, spec)


def step_label(row: Row) -> str:
    return f"{row.step * 1e6:.3g} µs {row.timing}"


def start_table(rows: Sequence[Row], cycles: int) -> str:
    """From the start: one markdown row per control."""
    k = f"c{cycles}"
    lines = [
        f"| control | drift c1 | drift {k} | change {k} | excess c1 | excess {k} | "
        "max abs q̇ᵢ | track | limit | steps | integration error | step |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.control} | {fmt(r.drift[0])} | {fmt(r.drift[-1])} | {fmt(r.change[-1])} "
            f"| {fmt(r.excess[0], '.4g')} | {fmt(r.excess[-1], '.4g')} | {r.speed:.3f} "
            f"| {fmt(r.track)} | {r.limit} | {r.steps} | {fmt(r.error, '.1e')} | {step_label(r)} |"
        )
    return "\n".join(lines)


def map_table(rows: Sequence[Row], cycles: int) -> str:
    """From the drift-map starts: median and p95 at the last cycle."""
    k = f"c{cycles}"
    lines = [
        f"| control | starts done | drift {k} median | p95 | change {k} median | p95 "
        f"| excess {k} median | p95 | beyond a position limit | integration error |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r.map_drift is None or r.map_change is None or r.map_excess is None:
            continue
        lines.append(
            f"| {r.control} | {r.map_done} | {fmt(r.map_drift[0])} | {fmt(r.map_drift[1])} "
            f"| {fmt(r.map_change[0])} | {fmt(r.map_change[1])} "
            f"| {fmt(r.map_excess[0], '.4g')} | {fmt(r.map_excess[1], '.4g')} "
            f"| {r.map_limit} | {fmt(r.map_error, '.1e')} |"
        )
    return "\n".join(lines)


def ratios(rows: Sequence[Row]) -> list[str]:
    """The comparisons the issue asks for, where both sides ran."""
    by = {r.control: r for r in rows}
    out = []
    design = by.get("task-design")
    if design is not None:
        for peer in ("posture-10", "posture-100", "posture-1000", "box-design", "pink"):
            if peer in by:
                ratio = design.excess[-1] / by[peer].excess[-1]
                out.append(f"task-design excess / {peer}'s: {ratio:.3f}")
        out.append(f"task-design largest cycle change: {np.max(design.change):.1e} rad")
    for name in ("task-design", "box-design"):
        if name in by and "pinv" in by and by["pinv"].timing == by[name].timing:
            out.append(f"{name} step / pinv step: {by[name].step / by['pinv'].step:.2f}")
    return out


def targets(rows: Sequence[Row]) -> list[str]:
    """Issue 14's targets on the circle, each with its numbers and whether it is met."""
    by = {r.control: r for r in rows}
    design, out = by.get("task-design"), []
    if design is None:
        return out
    x = design.excess[-1]
    met = lambda ok: "met" if ok else "NOT met"  # noqa: E731
    out.append(f"task-design excess {x:.4f} ≤ 0.032: {met(x <= 0.032)}")
    for peer in ("posture-10", "posture-100", "posture-1000"):
        if peer in by:
            other = by[peer].excess[-1]
            out.append(f"task-design excess {x:.4f} < {peer}'s {other:.4f}: {met(x < other)}")
    change = float(np.max(design.change))
    out.append(f"task-design drift per cycle {change:.1e} ≤ 1e-9 rad: {met(change <= 1e-9)}")
    pinv = by.get("pinv")
    for name in ("task-design", "box-design"):
        if pinv is not None and name in by and by[name].timing == pinv.timing == "compiled":
            ratio = by[name].step / pinv.step
            out.append(f"{name} compiled step {ratio:.2f}× pinv's ≤ 2×: {met(ratio <= 2)}")
    return out
