"""Plain-text tables for the terminal: the reproduced paper table, and the summaries of
``repik run``, ``repik drift``, ``repik design`` and ``repik check``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the tables import their commands' modules when called: each is heavy
    from repik.design.certificate import MarginCertificate
    from repik.experiment import ExperimentResult
    from repik.experiment.check import CheckReport
    from repik.experiment.design_file import DesignRun
    from repik.experiment.design_task_file import TaskDesignRun
    from repik.experiment.design_tube_file import TubeDesignRun
    from repik.experiment.drift import DriftMap
    from repik.paper import PaperReproduction
    from repik.simulation.watch import LimitReport, Violation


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
    """Per-control drift, joint speed, tracking error and Lie bracket residual, effort,
    excess effort and cycle change (first and last cycle), and the joint limits each
    control met (where it stopped at one and after how many cycles), as text."""
    widths = [20, 13, 13, 13, 40]
    lines = [
        _row(["control", "LBC residual", "max ‖q̇‖", "max track err", "drift per cycle"], widths)
    ]
    blocks = result.results_dict()["controls"]
    for name, block in blocks.items():
        if block["error"] is not None:
            where = (
                "" if block["stopped_at_s"] is None else f" at s = {block['stopped_at_s']:.4g} m"
            )
            lines.append(_row([name, f"FAILED{where}"], widths))
            continue
        residual = block["lbc_residual"]
        lines.append(
            _row(
                [
                    name,
                    "undefined" if residual is None else f"{residual:.3e}",
                    f"{block['max_joint_speed']:.4g}",
                    _largest(block["max_tracking_error"]),
                    _long_drifts(block["drift"]),
                ],
                widths,
            )
        )
    lines += [
        _limits_line(r.name, r.limits, len(r.simulation.drift))
        for r in result.controls
        if r.simulation is not None and r.limits is not None and r.limits.watched
    ]
    desired = result.experiment.desired
    lines += _measures_rows(blocks, "pseudoinverse" if desired is None else desired.name)
    for failure in result.failures:
        lines.append(f"FAILED: {failure.error}")
    return "\n".join(lines)


MEASURE_WIDTHS = [20, 22, 26, 22]


def _measures_rows(blocks: dict[str, dict[str, Any]], desired: str) -> list[str]:
    """Effort, excess effort and cycle change of each control's first and last cycle."""
    lines = [
        "",
        "per cycle, the first → the last: effort ∮‖q̇‖² dt, excess ∮‖q̇ − G_d ẋ‖² dt, "
        "cycle change ‖q_k − q_{k−1}‖",
        _row(["control", "effort", f"excess vs {desired}", "cycle change"], MEASURE_WIDTHS),
    ]
    for name, block in blocks.items():
        if block["error"] is None:
            cells = [_span(block[key]) for key in ("effort", "excess_effort", "cycle_change")]
            lines.append(_row([name, *cells], MEASURE_WIDTHS))
    return lines


def _span(values: list[float | None] | None) -> str:
    """``first → last`` of per-cycle values (``—`` for none or an undefined one)."""
    if not values:
        return "—"
    shown = [_value(values[0]), _value(values[-1])]
    return shown[0] if len(values) == 1 else " → ".join(shown)


def _value(x: float | None) -> str:
    return "—" if x is None else "0" if x == 0 else f"{x:.4g}"


def _largest(values: list[float] | None) -> str:
    return "—" if not values else f"{max(values):.2e}"


def _limits_line(name: str, report: LimitReport, cycles: int) -> str:
    """One control's limits: where it stopped at a limit, or what it crossed, and its
    smallest margin and largest speed ratio."""
    parts = []
    if report.min_position_margin is not None:
        parts.append(f"min margin to a position limit {report.min_position_margin:.3g}")
    if report.max_velocity_ratio is not None:
        parts.append(f"max |q̇|/v_max {report.max_velocity_ratio:.3g}")
    numbers = "; ".join(parts)
    first, stop = report.first_violation, report.stopped_by
    if stop is not None:
        head = (
            f"STOPPED at the {stop.bound} position limit of {stop.joint} in cycle "
            f"{stop.cycle} (t = {stop.time_s:.6g} s) after {cycles} complete cycle(s)"
        )
        if first is not None and first != stop:
            head += f"; first crossed {_crossing(first)}"
    elif first is not None:
        head = f"crossed {_crossing(first)} and ran on ({cycles} cycle(s))"
    else:
        head = f"within its limits over {cycles} cycle(s)"
    return f"limits: {name}: {head}; {numbers}"


def _crossing(violation: Violation) -> str:
    return (
        f"the {violation.bound} {violation.kind} limit of {violation.joint} in cycle "
        f"{violation.cycle} (t = {violation.time_s:.6g} s)"
    )


def _row(cells: Sequence[str], widths: Sequence[int]) -> str:
    return "".join(f"{c:<{w}} " for c, w in zip(cells, widths, strict=False)).rstrip()


def _num(value: float) -> str:
    return f"{value:.6g}" if abs(value) > 1e-9 else "0"


def _drifts(drift: np.ndarray) -> str:
    return " ".join(f"{x:.3g}" if x >= 1e-6 else f"{x:.0e}" for x in drift)


def _long_drifts(drift: list[float], most: int = 10) -> str:
    """The drifts, the first and last ``most // 2`` of more than ``most`` with ``…`` between."""
    if len(drift) <= most:
        return _drifts(np.asarray(drift))
    half = most // 2
    return f"{_drifts(np.asarray(drift[:half]))} … {_drifts(np.asarray(drift[-half:]))}"


def _certified(margin: MarginCertificate) -> str:
    proof = margin.proof
    if proof is not None and margin.certified is not None:
        boxes = f"{proof.boxes} box{'' if proof.boxes == 1 else 'es'}"
        return (
            f"certified margin      ≥ {margin.certified:.4f} on the whole region (proven: "
            f"{boxes}, {proof.seconds:.1f} s)"
        )
    if proof is None:
        return "certified margin      none: not proven"
    return f"certified margin      none: NOT PROVEN ({proof.status}: {proof.reason})"


def design_table(run: DesignRun | TaskDesignRun | TubeDesignRun) -> str:
    """The design, its certificate and verification, the sweep and the PDE, as text
    (a task-aware design's: :func:`~repik.report.table_task.task_design_table`)."""
    from repik.experiment.design_task_file import TaskDesignRun
    from repik.experiment.design_tube_file import TubeDesignRun
    from repik.report.table_task import task_design_table, tube_design_table

    if isinstance(run, TaskDesignRun):
        return task_design_table(run)
    if isinstance(run, TubeDesignRun):
        return tube_design_table(run)
    spec, result = run.spec, run.result
    arm, margin, v = spec.manipulator, result.margin, result.verification
    where = np.array2string(margin.observed_at, precision=4, separator=", ")
    lines = [
        f"{arm.name}: n = {arm.n}, m = {arm.m}, r = {arm.r}; desired {spec.desired.name}; "
        f"{result.basis.size} basis functions; {result.quadrature.size} nodes "
        f"({result.quadrature.rule})",
        "",
        f"cost ∫‖G_r − G_d‖²   {result.cost:.6e}  (± {result.cost_error:.1e}, half resolution)",
        _certified(margin),
        f"observed_min          {margin.observed_min:.4f} at q = {where}  "
        f"({margin.sample_size} points, vertices, faces, local minimisation; ε = "
        f"{margin.epsilon:g}; nodes {margin.node_margin:.4f})",
    ]
    if not margin.meets_epsilon:
        lines.append(
            f"WARNING: the observed margin {margin.observed_min:.4f} is below "
            f"ε = {margin.epsilon:g} "
            "between the constraint points (after re-optimising with them); raise the "
            "quadrature points or lower ε"
        )
    if margin.safety_margin is not None:
        lines.append(f"safety-region margin  {margin.safety_margin:.4f} (sampled, not proven)")
    if v is not None:
        lines.append(f"Lie bracket residual  {v.lbc_residual:.2e}  ({v.lbc_samples} points)")
        if v.drift is not None:
            lines.append(
                f"drift per cycle       {_drifts(v.drift)}  (desired, cycle 1: "
                f"{_drifts(v.desired_drift if v.desired_drift is not None else np.zeros(0))})"
            )
            lines.append(f"max ‖q − q_desired‖   {v.max_distance_to_desired:.4g} over cycle 1")
            lines.append(f"margin along the path {v.path_margin:.4f}  ({v.path!r})")
        if v.left_region_at_s is not None:
            lines.append(
                f"WARNING: the verification path leaves the region at s = "
                f"{v.left_region_at_s:.4g} m ({v.left_region_joint}); the design's margin "
                "(proven or observed) holds only inside"
            )
        if v.note:
            lines.append(v.note)
        if v.baselines:
            lines += ["", _row(["baseline", "cost"], [34, 12])]
            for name, cost in v.baselines.items():
                shown = "singular in the region" if cost is None else f"{cost:.6e}"
                lines.append(_row([name, shown], [34, 12]))
    if run.sweep:
        lines += ["", _row(["basis", "size", "cost"], [34, 6, 12])]
        for point in run.sweep:
            shown = "failed: " + point.message if point.cost is None else f"{point.cost:.6e}"
            lines.append(_row([point.label, str(point.size), shown], [34, 6, 12]))
    if run.pde is not None:
        derived, solution = run.pde
        lines += ["", "method 1's integrability PDE (7):", str(getattr(derived, "text", derived))]
        lines.append(
            f"SymPy: {getattr(solution, 'status', '')}: {getattr(solution, 'message', '')}"
        )
        for item in getattr(solution, "solutions", ()):
            lines.append(f"  {item}")
    return "\n".join(lines)


def drift_table(result: DriftMap) -> str:
    """Per-control completed and singular counts and first-cycle drift quantiles, the
    median drift after every cycle when there are several (ten at most: the first and
    last five), a note where the drift is below the integration error, how many
    starts cross a position limit and in which cycle, and the median effort, excess
    effort and cycle change, as text."""
    from repik.experiment.drift import BELOW_ERROR

    widths = [20, 10, 9, 13, 11, 11]
    head = ["control", "completed", "singular", "median drift", "q95", "max"]
    lines = [
        f"drift ‖q_end(1) − q₀‖ after the first cycle, {result.mode} mode",
        _row(head, widths),
    ]
    blocks = result.results_dict()["controls"]
    for name, block in blocks.items():
        cells = [name, str(block["completed"]), str(block["singular"])]
        cells += [_first(block[key]) for key in ("median", "q95", "max")]
        lines.append(_row(cells, widths))
    if result.cycles > 1:
        lines.append(f"median drift ‖q_end(k) − q₀‖ after each cycle k = 1 … {result.cycles}")
        for name, block in blocks.items():
            median = block["median"]
            shown = "—" if median is None else " ".join(f"{x:.3e}" for x in _cut(median))
            lines.append(_row([name, shown], [20, 60]))
    for name, block in blocks.items():
        error = block["integration_error"]
        if block["below_integration_error"]:
            lines.append(
                f"{name}: its median drift is within {BELOW_ERROR:g}× the integration error "
                f"(step doubling on {error['starts_checked']} starts: at most "
                f"{error['max'][-1]:.1e} after cycle {result.cycles}): {result.method} at "
                f"{result.steps_per_cycle} steps per cycle does not resolve it (more steps "
                "do, unless both are at round-off)"
            )
        reach = block["cycles_to_limit"]
        if reach is not None:
            integrated = block["completed"] + block["singular"]
            lines.append(
                f"{name}: {reach['reached']} of {integrated} start(s) cross a position limit "
                f"within {result.cycles} cycle(s)"
                + (
                    ""
                    if not reach["reached"]
                    else f"; cycles to the limit: min {reach['min']:g}, median "
                    f"{reach['median']:g}, q95 {reach['q95']:g}"
                )
            )
        if block["singular"]:
            kinds = ", ".join(f"{k} {n}" for k, n in block["singular_by_kind"].items() if n)
            lines.append(
                f"{name}: {block['singular']} singular start(s) ({kinds}); the first: "
                f"{block['first_singularity']}"
            )
    lines += _drift_measures(blocks, result.cycles)
    failed = int((~result.valid).sum())
    if result.mode == "project" and failed:
        lines.append(f"{failed} start(s) did not project onto the path's start and were left out")
    return "\n".join(lines)


def _drift_measures(blocks: dict[str, dict[str, Any]], cycles: int) -> list[str]:
    """The medians over the starts of the effort, excess effort and cycle change, after
    the first and the last cycle."""
    what = "cycle 1" if cycles == 1 else f"cycle 1 → cycle {cycles}"
    lines = [
        f"median over the completed starts, {what}",
        _row(["control", "effort", "excess effort", "cycle change"], MEASURE_WIDTHS),
    ]
    for name, block in blocks.items():
        cells = [
            _span(block[key]["median"]) for key in ("effort", "excess_effort", "cycle_change")
        ]
        lines.append(_row([name, *cells], MEASURE_WIDTHS))
    return lines


def _cut(values: list[float], most: int = 10) -> list[float]:
    """At most ``most`` values: the first and last halves of a longer list."""
    return values if len(values) <= most else values[: most // 2] + values[-most // 2 :]


def _first(values: list[float] | None) -> str:
    return "—" if values is None else f"{values[0]:.3e}"


def check_table(report: CheckReport) -> str:
    """The report as text: residual statistics, worst points, drift per cycle."""
    from repik.experiment.check import METHOD, RTOL, SPEED, format_q

    spec, b, arm = report.spec, report.bracket, report.spec.manipulator
    box = ", ".join(
        f"{name} ∈ [{lo:.4g}, {hi:.4g}]"
        for name, lo, hi in zip(arm.joint_names, spec.region.lower, spec.region.upper, strict=True)
    )
    left_out = f"{b.singular} singular and {b.undefined} undefined left out"
    lines = [
        f"{arm.name} (n = {arm.n}, m = {arm.m}, r = {arm.r}): inverse {spec.name!r} "
        f"({spec.inverse.name}) over {box}",
        "",
        f"Lie bracket residual at {b.points.shape[0]} Sobol points ({b.evaluated} evaluated, "
        f"{left_out}; {b.derivatives} derivatives; repeatable ≤ "
        f"{b.thresholds.repeatable_below:.0e}, not ≥ {b.thresholds.not_repeatable_above:.0e})",
    ]
    if b.evaluated:
        stats = [("median", 0.5), ("90 %", 0.9), ("99 %", 0.99), ("max", 1.0)]
        lines.append("  " + "   ".join(f"{k} {b.quantile(v):.3e}" for k, v in stats))
        lines.append("  worst points:")
        for k in b.worst():
            lines.append(f"    q = {format_q(b.points[k])}   residual {b.per_point[k]:.3e}")
    lines += [f"  verdict: {report.verdict}", ""]
    sim, start = report.drift.simulation, format_q(spec.start)
    lines.append(
        f"drift on a {spec.radius:g} m circle from q = {start} ({spec.cycles} cycle(s), "
        f"{METHOD}, rtol = atol = {RTOL:g}, {SPEED:g} m/s)"
    )
    if sim is None:
        lines.append(f"  no drift: the simulation stopped: {report.drift.error}")
    else:
        drifts = " ".join(f"{d:.3e}" for d in sim.drift)
        lines.append(f"  drift ‖q_k − q₀‖ per cycle   {drifts}")
        lines.append(f"  max ‖q̇‖ (cycle 1)           {sim.max_joint_speed:.4g}")
    return "\n".join(lines)
