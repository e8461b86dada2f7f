"""The terminal summary of a task-aware design (``repik design`` with ``[objective]
kind = "task"``): per task the excess effort per cycle against its floor ``X*`` and how
far above it, the drift and the cycle change per cycle, where the joints left the
tube; then the tube's certified margin and the smallest observed one. A region-objective
design on a tube (:func:`tube_design_table`): its cost on the tube, the verification
run's excess effort, drift and cycle change per cycle, and the same margin lines."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from repik.design.tube_check import TaskCheck, TubeCertificate
    from repik.experiment.design_task_file import TaskDesignRun
    from repik.experiment.design_tube_file import TubeDesignRun

HEAD = [
    "task",
    "weight",
    "excess per cycle",
    "floor X*",
    "above floor",
    "drift per cycle",
    "cycle change",
    "left tube",
]


def task_design_table(run: TaskDesignRun) -> str:
    """The task design, its checks and its certificate, as text."""
    spec, result = run.spec, run.result
    arm, margin = spec.manipulator, result.margin
    radius = np.unique(result.tube.radius)
    shown = f"{radius[0]:g}" if radius.size == 1 else np.array2string(radius, precision=4)
    lines = [
        f"{arm.name}: n = {arm.n}, m = {arm.m}, r = {arm.r}; task objective, desired "
        f"{spec.desired.name}; {result.basis.size} basis functions; {len(spec.tasks)} "
        f"task(s), {spec.harmonics} harmonics",
        f"tube: radius {shown} (rad or m) around the optimal lifts, "
        f"{len(result.tube.cover())} cover boxes; cost {result.cost:.6e}",
        "",
    ]
    weights = {task.name: task.weight for task in spec.tasks}
    rows = [HEAD] + [_check_row(check, weights[check.name]) for check in result.checks]
    widths = [max(len(row[k]) for row in rows) for k in range(len(HEAD))]
    lines += [_row(row, widths) for row in rows]
    lines += ["", *_margin_lines(margin)]
    for check in result.checks:
        if check.failure is not None:
            lines.append(
                f"WARNING: {check.name}: the design did not finish the task: {check.failure}"
            )
        if check.left_tube_at_s is not None:
            lines.append(
                f"WARNING: {check.name} leaves the tube at s = {check.left_tube_at_s:.4g} m; "
                "its margin was designed and checked only inside"
            )
    return "\n".join(lines)


def tube_design_table(run: TubeDesignRun) -> str:
    """The tube-region design, its verification run and its certificate, as text."""
    spec, result = run.spec, run.result
    arm, check = spec.manipulator, result.check
    radius = np.unique(result.tube.radius)
    shown = f"{radius[0]:g}" if radius.size == 1 else np.array2string(radius, precision=4)
    lines = [
        f"{arm.name}: n = {arm.n}, m = {arm.m}, r = {arm.r}; region objective on a tube, "
        f"desired {spec.desired.name}; {result.basis.size} basis functions",
        f"tube: radius {shown} (rad or m) around {spec.control!r} of {spec.experiment.name} "
        f"({result.tube.lines[0].shape[0]} samples), {len(result.tube.cover())} cover "
        f"boxes; cost {result.cost:.6e} (mean over {result.quadrature.size} tube nodes)",
        "",
    ]
    if check is not None:
        rows = [HEAD, _check_row(check, 1.0)]
        widths = [max(len(row[k]) for row in rows) for k in range(len(HEAD))]
        lines += [_row(row, widths) for row in rows] + [""]
    lines += _margin_lines(result.margin)
    if check is not None and check.failure is not None:
        lines.append(f"WARNING: the design did not finish {check.name}: {check.failure}")
    if check is not None and check.left_tube_at_s is not None:
        lines.append(
            f"WARNING: the design's own run leaves the tube at s = {check.left_tube_at_s:.4g} "
            "m; its margin was designed and checked only inside"
        )
    return "\n".join(lines)


def _check_row(check: TaskCheck, weight: float) -> list[str]:
    above = f"{100 * (check.excess[0] / check.floor - 1):+.3f} %" if check.floor > 0 else "—"
    left = "never" if check.left_tube_at_s is None else f"s = {check.left_tube_at_s:.4g} m"
    return [
        check.name,
        f"{weight:g}",
        _values(check.excess, "{:.6g}"),
        f"{check.floor:.6g}" if np.isfinite(check.floor) else "—",
        above,
        _values(check.drift, "{:.1e}"),
        _values(check.cycle_change, "{:.1e}"),
        left,
    ]


def _margin_lines(margin: TubeCertificate) -> list[str]:
    proofs = margin.proofs
    done = sum(p.proven for p in proofs)
    seconds = sum(p.seconds for p in proofs)
    if margin.certified is not None:
        head = (
            f"certified margin      ≥ {margin.certified:.4f} on the whole tube (proven: "
            f"{len(proofs)} cover boxes, {sum(p.boxes for p in proofs)} boxes, {seconds:.1f} s)"
        )
    elif not proofs:
        head = "certified margin      none: not proven (proofs need r = 1)"
    else:
        first = next(p for p in proofs if not p.proven)
        head = (
            f"certified margin      none: NOT PROVEN ({done} of {len(proofs)} cover boxes "
            f"proven in {seconds:.1f} s; first failure {first.status}: {first.reason}; "
            "raise [margin] proof_seconds)"
        )
    where = np.array2string(margin.observed_at, precision=4, separator=", ")
    lines = [
        head,
        f"observed_min          {margin.observed_min:.4f} at q = {where}  (nodes and "
        f"{margin.sample_size} tube points; ε = {margin.epsilon:g})",
    ]
    if not margin.meets_epsilon:
        lines.append(
            f"WARNING: the observed margin {margin.observed_min:.4f} is below "
            f"ε = {margin.epsilon:g} on the tube; lower ε or the radius"
        )
    return lines


def _values(values: Sequence[float] | np.ndarray, form: str) -> str:
    return " ".join(form.format(float(v)) for v in values)


def _row(cells: Sequence[str], widths: Sequence[int]) -> str:
    return "  ".join(f"{c:<{w}}" for c, w in zip(cells, widths, strict=True)).rstrip()
