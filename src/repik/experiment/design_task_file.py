"""Design files with ``[objective] kind = "task"``: a task-aware design from experiments.

The task objective (:func:`repik.design.task.design_for_task`) minimises the excess
effort ``X = ∮‖(G_r − G_d) ẋ‖² dt`` along the closed trajectory ``G_r`` drives around
each task. A task is an experiment file: its ``[robot]`` must be the design's, and its
``[start]``, ``[path]`` and ``speed`` are the task. The keys:

- ``[objective]`` ``kind = "task"``; one task as ``experiment = "file.toml"`` (relative
  to the design file) with an optional ``weight`` (default 1) and ``name`` (default the
  file's stem), or several as ``tasks``, an array of such tables
  (``[[objective.tasks]]`` or ``tasks = [{experiment = "a.toml", weight = 2.0}, …]``),
  the cost being ``Σ w_k X_k``; ``control = "name"``, a control of the (first) task's
  experiment whose inverse is ``G_d`` (exact and not affine; otherwise ``[desired]``,
  default the pseudoinverse); ``harmonics`` of the optimal lift (default 3) and
  ``regularisation`` ``μ`` (default 1e-2).
- ``[region]`` ``kind = "tube"``, ``radius``: one number or one per joint (rad, or m for
  prismatic joints), the tube around the optimal lifts where the margin is certified.
- ``[margin]`` ``epsilon``, ``proof_seconds``; ``[optimiser]`` ``starts``; ``[verify]``
  ``cycles``; ``[desired]`` and ``[[basis]]`` as for the region objective (the basis
  scaled on the tube's bounding box).
"""

from __future__ import annotations

import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from repik._validation import FloatArray
from repik.design.lift import MAX_HARMONICS
from repik.design.task import Task, TaskDesignResult, design_for_task
from repik.design.tube import tube_radius
from repik.errors import InputError
from repik.experiment.controls import NAME
from repik.experiment.design_sections import (
    optional,
    read_desired,
    read_epsilon,
    read_families,
    read_proof_seconds,
)
from repik.experiment.fields import Table, plain
from repik.experiment.spec import Experiment, load_experiment
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_CYCLES, MAX_OPTIMISER_STARTS
from repik.manipulators.base import Manipulator
from repik.region import Box
from repik.simulation.fixed import simulate_fixed
from repik.simulation.result import SimulationResult

TASK_SECTIONS = (
    "robot",
    "objective",
    "region",
    "desired",
    "basis",
    "margin",
    "optimiser",
    "verify",
)
TASK_KEYS = ("experiment", "weight", "name")
OBJECTIVE_KEYS = ("kind", "tasks", "control", "harmonics", "regularisation", *TASK_KEYS)
RADIUS_MAX = 2 * np.pi  # rad (or m): a wider tube is no neighbourhood of a path
REGULARISATION_MAX = 1e6
MATCH_TOL = 1e-9  # f and J of the experiment's arm and the design's at sample points
MATCH_SEED, MATCH_POINTS, MATCH_HALF_WIDTH = 5, 4, 0.2
FIGURE_STEPS = 400  # rk8 steps of the one cycle drawn per task


@dataclass(frozen=True, eq=False)
class TaskDesignSpec:
    """A validated task-objective design file: the file as read (``raw``), its tasks
    (``experiments``: the resolved experiment files, one per task), ``G_d`` and its table
    (``desired_table``, for ``design.json``), the tube's ``radius (n,)`` and the rest."""

    raw: dict[str, Any]
    manipulator: Manipulator
    tasks: tuple[Task, ...]
    experiments: tuple[pathlib.Path, ...]
    desired: GeneralizedInverse
    desired_table: dict[str, Any]
    radius: FloatArray
    families: tuple[dict[str, Any], ...]
    epsilon: float
    proof_seconds: float
    starts: int
    cycles: int
    harmonics: int
    regularisation: float
    source: str = "<dict>"
    folder: pathlib.Path | None = None


@dataclass(frozen=True, eq=False)
class TaskDesignRun:
    """The outcome of :func:`run_task_design`: the design, one cycle of each task driven
    by it (``runs``, rk8 at :data:`FIGURE_STEPS` steps, for the figures) and timings."""

    spec: TaskDesignSpec
    result: TaskDesignResult
    runs: tuple[SimulationResult, ...]
    timings_s: dict[str, float] = field(default_factory=dict)


def parse_task_design(
    root: Table, arm: Manipulator, folder: pathlib.Path | None
) -> TaskDesignSpec:
    """The task objective of the design file ``root`` for the design's ``arm`` (module
    docstring); experiment files are relative to ``folder`` (``None``: the cwd)."""
    root.only(TASK_SECTIONS, " for a task objective")
    objective = root.table("objective")
    objective.only(OBJECTIVE_KEYS, " for a task objective")
    entries = _task_tables(objective)
    experiments = [read_experiment(table, arm, folder) for table in entries]
    tasks = _tasks(entries, experiments)
    desired, desired_table = _desired(root, objective, experiments[0], arm)
    region = root.table("region")
    if region.choice("kind", ("box", "tube"), "box") != "tube":
        raise region.error(
            "kind", 'a task objective is certified on a tube: give kind = "tube" and radius'
        )
    region.only(("kind", "radius"), " for a tube")
    radius = read_tube_radius(region, arm)
    starts = np.array([task.q0 for task in tasks])
    reach = np.maximum(radius, 1.0)  # a basis-check box only: the tube's comes later
    families = read_families(root, arm, Box(starts.min(0) - reach, starts.max(0) + reach))
    margin = optional(root, "margin")
    margin.only(("epsilon", "proof_seconds"), " for a task objective")
    optimiser = optional(root, "optimiser")
    optimiser.only(("starts",))
    verify = optional(root, "verify")
    verify.only(("cycles",), " for a task objective")
    return TaskDesignSpec(
        plain(root.data),
        arm,
        tasks,
        tuple(path for path, _ in experiments),
        desired,
        desired_table,
        radius,
        families,
        read_epsilon(margin),
        read_proof_seconds(margin),
        optimiser.integer("starts", 2, minimum=1, maximum=MAX_OPTIMISER_STARTS),
        verify.integer("cycles", 3, minimum=1, maximum=MAX_CYCLES),
        objective.integer("harmonics", 3, minimum=1, maximum=MAX_HARMONICS),
        objective.number("regularisation", 1e-2, positive=True, within=(0, REGULARISATION_MAX)),
        root.source,
        folder,
    )


def _task_tables(objective: Table) -> list[Table]:
    """``[objective]`` itself (one task) or each table of its ``tasks``."""
    if "tasks" not in objective:
        return [objective]
    alone = [key for key in TASK_KEYS if key in objective]
    if alone:
        raise objective.error(
            alone[0],
            "give experiment, weight and name per task inside tasks, or one task "
            "without tasks, not both",
        )
    tables = objective.tables("tasks")
    for i, table in enumerate(tables, 1):
        table.label = f"[objective].tasks[{i}]"
        table.only(TASK_KEYS, " of a task")
    return tables


def read_experiment(
    table: Table, arm: Manipulator, folder: pathlib.Path | None
) -> tuple[pathlib.Path, Experiment]:
    """The task's experiment file, read and checked to be for ``arm``."""
    file = pathlib.Path(table.text("experiment"))
    path = file if folder is None or file.is_absolute() else folder / file
    try:  # its own errors name its file and key; say which key of the design named it
        experiment = load_experiment(path)
    except InputError as exc:
        raise table.error("experiment", str(exc)) from None
    given = experiment.manipulator
    if (given.n, given.m) != (arm.n, arm.m) or not _same_arm(arm, given, experiment.q0):
        raise table.error(
            "experiment",
            f"its robot ({given.name}, n = {given.n}, m = {given.m}) is not the design's "
            f"[robot] ({arm.name}, n = {arm.n}, m = {arm.m}): f(q) or J(q) differ",
        )
    return path, experiment


def _same_arm(arm: Manipulator, given: Manipulator, q0: FloatArray) -> bool:
    """``f`` and ``J`` of both arms agree at ``q0`` and nearby points."""
    rng = np.random.default_rng(MATCH_SEED)
    offsets = rng.uniform(-MATCH_HALF_WIDTH, MATCH_HALF_WIDTH, (MATCH_POINTS, arm.n))
    q = np.concatenate([q0[None], q0 + offsets])
    return bool(
        np.allclose(arm.fk(q), given.fk(q), atol=MATCH_TOL)
        and np.allclose(arm.jacobian(q), given.jacobian(q), atol=MATCH_TOL)
    )


def _tasks(
    tables: list[Table], experiments: list[tuple[pathlib.Path, Experiment]]
) -> tuple[Task, ...]:
    """One :class:`Task` per table, with unique names."""
    tasks: list[Task] = []
    for table, (path, experiment) in zip(tables, experiments, strict=True):
        name = table.text("name", path.stem)
        if not NAME.fullmatch(name):
            raise table.error("name", f"must be 1–64 letters, digits or _ . + -, got {name!r}")
        if any(task.name == name for task in tasks):
            raise table.error("name", f"duplicate task name {name!r}: give each task a name")
        weight = table.number("weight", 1.0, positive=True)
        tasks.append(Task(experiment.path, experiment.q0, experiment.speed, weight, name))
    return tuple(tasks)


def _desired(
    root: Table, objective: Table, first: tuple[pathlib.Path, Experiment], arm: Manipulator
) -> tuple[GeneralizedInverse, dict[str, Any]]:
    """``G_d``: the ``control`` of the first task's experiment, or ``[desired]``."""
    if "control" not in objective:
        given = root.table("desired") if "desired" in root else None
        inverse = read_desired(given, arm, first[1].q0)
        return inverse, plain(given.data) if given else {"inverse": "pseudoinverse"}
    if "desired" in root:
        raise objective.error("control", "give control or a [desired] section, not both")
    name = objective.text("control")
    path, experiment = first
    with objective.building("control"):
        control = experiment.control(name)
    inverse = control.inverse
    if inverse.affine or not inverse.exact:
        what = "an affine control q̇ = G ẋ + b(q)" if inverse.affine else "not an exact inverse"
        raise objective.error(
            "control",
            f"{name!r} ({inverse.name}) of {path.name} is {what}; the excess effort is "
            "measured from an exact G_d (pseudoinverse, weighted, augmented, extended "
            "Jacobian or a design)",
        )
    index = [c.name for c in experiment.controls].index(name)
    table = {
        key: value
        for key, value in plain(experiment.raw["control"][index]).items()
        if key not in ("name", "feedback")
    }
    if isinstance(table.get("file"), str):  # a design.json: relative to the experiment
        table["file"] = str((path.parent / table["file"]).resolve())
    return inverse, table


def read_tube_radius(region: Table, arm: Manipulator) -> FloatArray:
    """``radius``: one number or one per joint, each in ``(0, 2π]`` (rad or m)."""
    values = region.numbers("radius")
    with region.building("radius"):
        radius = tube_radius(values, arm.n)
    if np.any(radius > RADIUS_MAX):
        raise region.error("radius", f"must be at most 2π = {RADIUS_MAX:.4g}, got {values}")
    return radius


def run_task_design(
    spec: TaskDesignSpec, progress: Callable[[str], None] | None = None
) -> TaskDesignRun:
    """Design (:func:`~repik.design.task.design_for_task`) and drive each task one cycle
    with the result, for the figures."""
    say = progress or (lambda message: None)
    began = time.perf_counter()
    result = design_for_task(
        spec.manipulator,
        list(spec.families),
        list(spec.tasks),
        desired=spec.desired,
        radius=spec.radius,
        epsilon=spec.epsilon,
        regularisation=spec.regularisation,
        harmonics=spec.harmonics,
        starts=spec.starts,
        cycles=spec.cycles,
        proof_seconds=spec.proof_seconds,
        progress=say,
    )
    timings = {"design": time.perf_counter() - began}
    began = time.perf_counter()
    runs = tuple(
        simulate_fixed(
            result.inverse,
            task.path,
            task.q0,
            speed=task.speed,
            method="rk8",
            steps_per_cycle=FIGURE_STEPS,
            stop_at_limit=False,
        )
        for task in spec.tasks
    )
    timings["figure_runs"] = time.perf_counter() - began
    return TaskDesignRun(spec, result, runs, timings)
