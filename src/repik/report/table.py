"""Plain-text tables for the terminal: the reproduced paper table and a run summary."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from repik.experiment import ExperimentResult
    from repik.paper import PaperReproduction


def paper_table(repro: PaperReproduction) -> str:
    """Designs (k*, α β γ, costs) and per-control drift and joint speed, as text."""
    a, b = repro.region
    m1, d = repro.method1, repro.direct
    k = "±∞" if m1.k_star_is_infinite else f"{m1.k_star:.6g}"
    if not m1.k_star_unique:
        k += " (not unique: C(k) is constant when b − a = π)"
    lines = [
        f"PPR arm, 3 m square ({repro.orientation}) from θ = 0, θ₃ region "
        f"[{a:.6g}, {b:.6g}] rad, {repro.cycles} cycle(s)",
        "",
        _row(["design", "parameters", "cost (25)"], [34, 46, 12]),
        _row(["method 1 (optimal repeatable)", f"k* = {k}", f"{m1.cost:.6e}"], [34, 46, 12]),
        _row(
            [
                "direct method (approximate)",
                f"α = {_num(d.alpha)}, β = {_num(d.beta)}, γ = {_num(d.gamma)}"
                f"  (r ≤ {repro.r_max:g})",
                f"{d.cost:.6e}",
            ],
            [34, 46, 12],
        ),
        f"{'':34}smallest |n_J·v|/‖v‖ on the region: {d.min_singularity_margin:.4f}",
        "",
        _row(
            ["control", "cost (25)", "max ‖q̇‖", "drift ‖q_k − q_0‖ after cycle k = 1…"],
            [36, 12, 9, 40],
        ),
    ]
    for run in repro.controls.values():
        sim = run.simulation
        lines.append(
            _row(
                [run.label, f"{run.cost:.4e}", f"{sim.max_joint_speed:.4f}", _drifts(sim.drift)],
                [36, 12, 9, 40],
            )
        )
    return "\n".join(lines)


def run_table(result: ExperimentResult) -> str:
    """Per-control drift, joint speed, tracking error and Lie bracket residual, as text."""
    widths = [20, 13, 13, 13, 40]
    lines = [
        _row(["control", "LBC residual", "max ‖q̇‖", "max track err", "drift per cycle"], widths)
    ]
    for name, block in result.results_dict()["controls"].items():
        lines.append(
            _row(
                [
                    name,
                    f"{block['lbc_residual']:.3e}",
                    f"{block['max_joint_speed']:.4g}",
                    f"{block['max_tracking_error']:.2e}",
                    _drifts(np.asarray(block["drift"])),
                ],
                widths,
            )
        )
    return "\n".join(lines)


def _row(cells: Sequence[str], widths: Sequence[int]) -> str:
    return "".join(f"{c:<{w}} " for c, w in zip(cells, widths, strict=False)).rstrip()


def _num(value: float) -> str:
    return f"{value:.6g}" if abs(value) > 1e-9 else "0"


def _drifts(drift: np.ndarray) -> str:
    return " ".join(f"{x:.3g}" if x >= 1e-6 else f"{x:.0e}" for x in drift)
