"""The ``design.json`` of a design run: :func:`design_document`, sealed by
:func:`~repik.experiment.design_store.seal` and read back by
:func:`~repik.experiment.design_store.load_design`.

Both objectives write the keys :data:`~repik.experiment.design_store.REQUIRED`, and
``design``: the design file as read (as ``results.json`` holds ``experiment`` or
``check``), from which ``repik report DIR`` designs again. A
task-aware design (``objective.kind = "task"``) writes in addition:

- ``region``: ``{"kind": "tube", "radius": (n,), "lines": [(K, n), …]}``, the tube
  around each task's optimal lift where the margin is certified;
- ``objective``: the tasks (name, experiment file, start, speed, weight, path, and the
  floor ``X*`` of the excess effort with the lift's closure and its value with one
  harmonic fewer), the harmonics and the regularisation;
- ``checks``: per task and per verification cycle the ``drift`` ``‖q_k − q₀‖``, the
  ``cycle_change`` ``‖q_k − q_{k−1}‖``, the ``excess`` ``∮‖q̇ − G_d ẋ‖² dt``, with
  ``above_floor`` ``X₁/X* − 1`` and ``left_tube_at_s``;
- ``margins``: ``observed_min`` (at ``observed_at``) over the nodes and a tube sample,
  ``proofs`` (one per box of the tube's cover), ``proof`` (their union: ``proven``
  when every box is, the smallest bound, the boxes and seconds summed) and ``certified``
  (the proven bound or ``null``), also the top-level ``margin``.

``drift`` is the largest drift over the tasks per cycle; ``baselines`` is empty and
``lbc_residual`` ``null`` (a task design runs neither).

A region-objective design on a tube (``[region] kind = "tube"``) writes the tube as its
``region`` as above, with ``centre_line``: the ``experiment`` file, the ``control``
whose one simulated cycle is the line, its ``start``, ``speed``, ``path`` and number of
``samples``; ``objective`` ``{"kind": "region"}``; ``quadrature`` ``{"rule": "tube",
"along", "points", "nodes", "seed"}`` (:meth:`~repik.design.tube.Tube.quadrature`;
``cost`` is the mean over the tube); ``margins`` as a task design's; ``checks`` the one
verification run on the experiment's task (``floor`` and ``above_floor`` ``null``).
"""

from __future__ import annotations

from typing import Any

from repik.design.engine import OptimiserReport
from repik.design.proof import MarginProof
from repik.design.tube import Tube
from repik.design.tube_check import TaskCheck, TubeCertificate
from repik.experiment.design_file import DesignRun
from repik.experiment.design_store import (
    as_list,
    finite_or_none,
    pde_summary,
    proof_summary,
    robot_table,
    seal,
)
from repik.experiment.design_task_file import TaskDesignRun
from repik.experiment.design_tube_file import TubeDesignRun
from repik.experiment.fields import plain


def design_document(run: DesignRun | TaskDesignRun | TubeDesignRun) -> dict[str, Any]:
    """The sealed ``design.json`` of a :func:`~repik.experiment.design_file.run_design`."""
    if isinstance(run, TaskDesignRun):
        return task_document(run)
    if isinstance(run, TubeDesignRun):
        return tube_document(run)
    return box_document(run)


def box_document(run: DesignRun) -> dict[str, Any]:
    """The sealed ``design.json`` of a region-objective design."""
    spec, result = run.spec, run.result
    margin, verification = result.margin, result.verification
    document: dict[str, Any] = {
        "design": plain(spec.raw),
        "robot": robot_table(spec.raw["robot"], spec.folder),
        "region": {"lower": as_list(spec.region.lower), "upper": as_list(spec.region.upper)},
        "desired": spec.raw.get("desired", {"inverse": "pseudoinverse"}),
        "basis": [dict(family) for family in spec.families],
        "terms": None if result.basis.terms is None else result.basis.terms.spec(),
        "labels": list(result.basis.labels),
        "coefficients": as_list(result.coefficients),
        "cost": result.cost,
        "cost_error": result.cost_error,
        "quadrature": {
            "rule": result.quadrature.rule,
            "points": result.quadrature.points,
            "nodes": result.quadrature.size,
            "seed": result.quadrature.seed,
        },
        "margin": margin.certified,
        "margins": {
            "epsilon": margin.epsilon,
            "certified": margin.certified,
            "proof": proof_summary(margin.proof),
            "observed_min": margin.observed_min,
            "observed_at": as_list(margin.observed_at),
            "sample_min": margin.sample_min,
            "sample_at": as_list(margin.sample_at),
            "sample_size": margin.sample_size,
            "node_margin": margin.node_margin,
            "meets_epsilon": margin.meets_epsilon,
            "safety_region": None
            if margin.safety_region is None
            else {
                "lower": as_list(margin.safety_region.lower),
                "upper": as_list(margin.safety_region.upper),
            },
            "safety_margin": margin.safety_margin,
            "safety_at": as_list(margin.safety_at),
        },
        "optimiser": optimiser_summary(result.optimiser),
        "baselines": {} if verification is None else dict(verification.baselines),
        "lbc_residual": None if verification is None else verification.lbc_residual,
        "lbc_worst_at": None if verification is None else as_list(verification.lbc_worst_at),
        "drift": None if verification is None else as_list(verification.drift),
        "verification": None
        if verification is None
        else {
            "path": None if verification.path is None else repr(verification.path),
            "start": as_list(verification.q0),
            "cycles": None if verification.drift is None else int(verification.drift.shape[0]),
            "desired_drift": as_list(verification.desired_drift),
            "max_distance_to_desired": verification.max_distance_to_desired,
            "path_margin": verification.path_margin,
            "left_region_at_s": verification.left_region_at_s,
            "left_region_joint": verification.left_region_joint,
            "lbc_samples": verification.lbc_samples,
            "note": verification.note,
        },
        "sweep": [
            {"label": p.label, "size": p.size, "cost": p.cost, "message": p.message}
            for p in run.sweep
        ],
        "pde": None if run.pde is None else pde_summary(run.pde),
        "timings_s": dict(run.timings_s),
    }
    return seal(document)


def tube_region(tube: Tube) -> dict[str, Any]:
    """A tube as ``design.json``'s ``region``: ``kind``, ``radius`` and its ``lines``."""
    return {
        "kind": "tube",
        "radius": as_list(tube.radius),
        "lines": [as_list(line) for line in tube.lines],
    }


def task_document(run: TaskDesignRun) -> dict[str, Any]:
    """The sealed ``design.json`` of a task-aware design (module docstring)."""
    spec, result = run.spec, run.result
    margin = result.margin
    drift = [max(values) for values in zip(*(c.drift for c in result.checks), strict=True)]
    document: dict[str, Any] = {
        "design": plain(spec.raw),
        "robot": robot_table(spec.raw["robot"], spec.folder),
        "region": tube_region(result.tube),
        "objective": {
            "kind": "task",
            "harmonics": spec.harmonics,
            "regularisation": spec.regularisation,
            "tasks": [
                {
                    "name": task.name,
                    "experiment": str(path.resolve()),
                    "start": as_list(task.q0),
                    "speed": task.speed,
                    "weight": task.weight,
                    "path": repr(task.path),
                    "period": lift.period,
                    "floor": lift.excess,
                    "floor_fewer_harmonics": lift.excess_fewer,
                    "lift_closure": lift.closure,
                }
                for task, path, lift in zip(
                    spec.tasks, spec.experiments, result.lifts, strict=True
                )
            ],
        },
        "desired": spec.desired_table,
        "basis": [dict(family) for family in spec.families],
        "terms": None if result.basis.terms is None else result.basis.terms.spec(),
        "labels": list(result.basis.labels),
        "coefficients": as_list(result.coefficients),
        "cost": result.cost,
        "cost_error": None,
        "margin": margin.certified,
        "margins": tube_margins(margin),
        "checks": [check_summary(check) for check in result.checks],
        "optimiser": optimiser_summary(result.optimiser),
        "baselines": {},
        "lbc_residual": None,
        "drift": drift,
        "timings_s": dict(run.timings_s),
    }
    return seal(document)


def tube_document(run: TubeDesignRun) -> dict[str, Any]:
    """The sealed ``design.json`` of a region-objective design on a tube (module
    docstring)."""
    spec, result = run.spec, run.result
    check, task, quad = result.check, spec.task, result.quadrature
    document: dict[str, Any] = {
        "design": plain(spec.raw),
        "robot": robot_table(spec.raw["robot"], spec.folder),
        "region": {
            **tube_region(result.tube),
            "centre_line": {
                "experiment": str(spec.experiment.resolve()),
                "control": spec.control,
                "start": as_list(task.q0),
                "speed": task.speed,
                "path": repr(task.path),
                "samples": int(result.tube.lines[0].shape[0]),
            },
        },
        "objective": {"kind": "region"},
        "desired": spec.desired_table,
        "basis": [dict(family) for family in spec.families],
        "terms": None if result.basis.terms is None else result.basis.terms.spec(),
        "labels": list(result.basis.labels),
        "coefficients": as_list(result.coefficients),
        "cost": result.cost,
        "cost_error": None,
        "quadrature": {
            "rule": quad.rule,
            "along": spec.along,
            "points": quad.points,
            "nodes": quad.size,
            "seed": quad.seed,
        },
        "margin": result.margin.certified,
        "margins": tube_margins(result.margin),
        "checks": [] if check is None else [check_summary(check)],
        "optimiser": optimiser_summary(result.optimiser),
        "baselines": {},
        "lbc_residual": None,
        "drift": None if check is None else as_list(check.drift),
        "timings_s": dict(run.timings_s),
    }
    return seal(document)


def tube_margins(margin: TubeCertificate) -> dict[str, Any]:
    """A tube's certificate as JSON: the proofs' union and each proof, the observed
    minimum."""
    return {
        "epsilon": margin.epsilon,
        "certified": margin.certified,
        "proof": union_summary(margin.proofs),
        "proofs": [proof_summary(p) for p in margin.proofs],
        "observed_min": margin.observed_min,
        "observed_at": as_list(margin.observed_at),
        "sample_size": margin.sample_size,
        "meets_epsilon": margin.meets_epsilon,
    }


def optimiser_summary(report: OptimiserReport) -> dict[str, Any]:
    """How the optimiser went, as JSON."""
    return {
        "message": report.message,
        "iterations": report.iterations,
        "starts_tried": report.starts_tried,
        "starts_converged": report.starts_converged,
        "seconds": report.seconds,
    }


def check_summary(check: TaskCheck) -> dict[str, Any]:
    """One task's verification as JSON (per-cycle lists; ``above_floor`` of cycle 1)."""
    return {
        "name": check.name,
        "drift": as_list(check.drift),
        "cycle_change": as_list(check.cycle_change),
        "excess": as_list(check.excess),
        "floor": finite_or_none(check.floor),
        "above_floor": (
            finite_or_none(float(check.excess[0] / check.floor - 1)) if check.floor > 0 else None
        ),
        "left_tube_at_s": check.left_tube_at_s,
        "failure": check.failure,
    }


def union_summary(proofs: tuple[MarginProof, ...]) -> dict[str, Any] | None:
    """The proofs of a cover read as one (:func:`proof_summary`'s keys): ``proven`` when
    every box is, else the first other status and its reason; the smallest bound; the
    boxes and seconds summed; ``None`` when there is no proof (``r > 1``)."""
    if not proofs:
        return None
    failed = [p for p in proofs if not p.proven]
    bounds = [b for b in (finite_or_none(p.bound) for p in proofs) if b is not None]
    return {
        "status": failed[0].status if failed else "proven",
        "bound": min(bounds) if bounds and not failed else None,
        "boxes": sum(p.boxes for p in proofs),
        "cover_boxes": len(proofs),
        "proven_cover_boxes": len(proofs) - len(failed),
        "method": proofs[0].method,
        "seconds": sum(p.seconds for p in proofs),
        "reason": failed[0].reason if failed else "",
    }
