"""Design files with the region objective on a tube: ``[region] kind = "tube"``.

The design is :func:`repik.design.tube_design.design_on_tube`: nearest to ``G_d`` on
average over a tube around one control's trajectory instead of over a box. The keys:

- ``[region]`` ``kind = "tube"``, ``radius`` (one number or one per joint, rad or m,
  at most 2π), ``experiment = "file.toml"`` (relative to the design file; its
  ``[robot]`` must be the design's) and ``control = "name"``, one of its controls: whose
  trajectory. The **centre line** is that control simulated once around the
  experiment's path from its ``[start]`` by the experiment's own ``[integrator]`` (a
  repeatable control's closed path), sampled where that simulation samples it (each
  step of a fixed-step method; the dense output, 200 points per path piece, of an
  adaptive one), its last sample, back at the start, dropped. The trajectory must close:
  a control whose joints end the cycle more than :data:`CLOSURE_TOL` tube radii from
  the start (``max_j |q_j(T) − q_j(0)|/ρ_j``) is refused (name a repeatable control).
- ``[quadrature]`` ``along`` (centre points, default 64), ``points`` (Sobol offsets per
  centre point, default 16, rounded up to a power of two) and ``seed`` (default 0): the
  rule of :meth:`~repik.design.tube.Tube.quadrature`.
- ``[objective]`` only ``kind = "region"``; ``[desired]``, ``[[basis]]`` (scaled on the
  tube's bounding box), ``[margin]`` ``epsilon`` and ``proof_seconds``, ``[optimiser]``
  ``starts``; ``[verify]`` ``cycles``: the design is driven that many cycles around the
  experiment's path from its start, and "left the design region" means farther than
  ``radius`` from the centre line.
"""

from __future__ import annotations

import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from repik.design.task import Task
from repik.design.tube import Tube
from repik.design.tube_design import TubeDesignResult, design_on_tube
from repik.errors import RepikError
from repik.experiment.design_sections import (
    optional,
    read_desired,
    read_epsilon,
    read_families,
    read_proof_seconds,
)
from repik.experiment.design_task_file import read_experiment, read_tube_radius
from repik.experiment.fields import Table, plain
from repik.experiment.run import simulate_control
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_CYCLES, MAX_OPTIMISER_STARTS, MAX_POINTS
from repik.manipulators.base import Manipulator

TUBE_SECTIONS = (
    "robot",
    "objective",
    "region",
    "desired",
    "basis",
    "margin",
    "quadrature",
    "optimiser",
    "verify",
)
TUBE_KEYS = ("kind", "radius", "experiment", "control")
TUBE_QUADRATURE_KEYS = ("along", "points", "seed")
CLOSURE_TOL = 1e-3  # tube radii: the most a centre line's cycle may miss its start by


@dataclass(frozen=True, eq=False)
class TubeDesignSpec:
    """A validated tube-region design file: the file as read (``raw``), the ``tube``
    around ``control``'s trajectory of ``experiment`` (resolved) and ``task`` (that
    experiment's path, start and speed, for the verification), ``G_d`` and its table
    (``desired_table``, for ``design.json``), and the rest."""

    raw: dict[str, Any]
    manipulator: Manipulator
    tube: Tube
    experiment: pathlib.Path
    control: str
    task: Task
    desired: GeneralizedInverse
    desired_table: dict[str, Any]
    families: tuple[dict[str, Any], ...]
    epsilon: float
    proof_seconds: float
    along: int
    points: int
    seed: int
    starts: int
    cycles: int
    source: str = "<dict>"
    folder: pathlib.Path | None = None


@dataclass(frozen=True, eq=False)
class TubeDesignRun:
    """The outcome of :func:`run_tube_design`: the design and timings."""

    spec: TubeDesignSpec
    result: TubeDesignResult
    timings_s: dict[str, float] = field(default_factory=dict)


def parse_tube_design(
    root: Table, arm: Manipulator, folder: pathlib.Path | None
) -> TubeDesignSpec:
    """The tube-region design file ``root`` for the design's ``arm`` (module docstring);
    the experiment file is relative to ``folder`` (``None``: the cwd)."""
    root.only(TUBE_SECTIONS, " for a tube region")
    region = root.table("region")
    region.only(TUBE_KEYS, " for a tube")
    radius = read_tube_radius(region, arm)
    path, experiment = read_experiment(region, arm, folder)
    name = region.text("control")
    with region.building("control"):
        control = experiment.control(name)
    try:
        run = simulate_control(experiment.with_cycles(1), control)
    except RepikError as exc:
        message = f"{name!r} of {path.name} fails on its path: {exc}"
        raise region.error("control", message) from None
    if run.end_of_cycle.shape[0] < 1:
        raise region.error(
            "control", f"{name!r} of {path.name} stops before completing a cycle (a joint limit)"
        )
    gap = float(np.max(np.abs(run.end_of_cycle[0] - experiment.q0) / radius))
    if gap > CLOSURE_TOL:
        raise region.error(
            "control",
            f"{name!r} of {path.name} does not close: after one cycle its joints are "
            f"{gap:.3g} tube radii from the start (at most {CLOSURE_TOL:g}); the centre "
            "line must be a closed trajectory: name a repeatable control",
        )
    tube = Tube.around([run.q[:-1]], radius)
    given = root.table("desired") if "desired" in root else None
    desired = read_desired(given, arm, experiment.q0)
    families = read_families(root, arm, tube.bounding_box())
    margin = optional(root, "margin")
    margin.only(("epsilon", "proof_seconds"), " for a tube region")
    quad = optional(root, "quadrature")
    quad.only(TUBE_QUADRATURE_KEYS, " for a tube region")
    optimiser = optional(root, "optimiser")
    optimiser.only(("starts",))
    verify = optional(root, "verify")
    verify.only(("cycles",), " for a tube region")
    return TubeDesignSpec(
        plain(root.data),
        arm,
        tube,
        path,
        name,
        Task(experiment.path, experiment.q0, experiment.speed, name=path.stem),
        desired,
        plain(given.data) if given else {"inverse": "pseudoinverse"},
        families,
        read_epsilon(margin),
        read_proof_seconds(margin),
        quad.integer("along", 64, minimum=1, maximum=MAX_POINTS),
        quad.integer("points", 16, minimum=1, maximum=MAX_POINTS),
        quad.integer("seed", 0),
        optimiser.integer("starts", 2, minimum=1, maximum=MAX_OPTIMISER_STARTS),
        verify.integer("cycles", 3, minimum=1, maximum=MAX_CYCLES),
        root.source,
        folder,
    )


def run_tube_design(
    spec: TubeDesignSpec,
    progress: Callable[[str], None] | None = None,
    *,
    force_large: bool = False,
) -> TubeDesignRun:
    """Design on the tube (:func:`~repik.design.tube_design.design_on_tube`), verified on
    the experiment's task."""
    began = time.perf_counter()
    result = design_on_tube(
        spec.manipulator,
        list(spec.families),
        spec.tube,
        desired=spec.desired,
        epsilon=spec.epsilon,
        along=spec.along,
        points=spec.points,
        seed=spec.seed,
        starts=spec.starts,
        task=spec.task,
        cycles=spec.cycles,
        proof_seconds=spec.proof_seconds,
        progress=progress,
        force_large=force_large,
    )
    return TubeDesignRun(spec, result, {"design": time.perf_counter() - began})
