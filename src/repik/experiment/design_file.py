"""Design files (TOML): ``repik design DESIGN.toml``; see the README for the schema.

Sections: ``[robot]`` exactly as in experiment files; ``[objective]`` ``kind``
(``"region"``, the default: nearest over the box; ``"task"``: least excess effort on
experiments' cycles, parsed by :mod:`repik.experiment.design_task_file`); ``[region]``
``lower``/``upper`` (one bound per joint; ``kind = "box"``, the default; ``kind =
"tube"`` with the region objective: nearest over a tube around an experiment's control's
trajectory, parsed by :mod:`repik.experiment.design_tube_file`); ``[desired]``
``inverse`` (a registered name) with its options; ``[[basis]]`` families (``linear``,
``polynomial``, ``trigonometric``, ``expressions``, see :mod:`repik.design.bases`);
``[margin]`` ``epsilon``, an optional safety box ``safety_lower``/``safety_upper`` and
the proof's budget ``proof_seconds``; ``[quadrature]`` ``rule``, ``points``, ``seed``;
``[optimiser]`` ``starts``; ``[verify]`` ``start``, ``radius``, ``cycles``,
``lbc_samples``, ``baselines``, ``simulate``; ``[pde]`` ``depends_on`` (method 1's
integrability PDE under that ansatz, for ``r = 1``); ``[figures]`` ``through`` (the
configuration whose stable surface is drawn) and ``sweep`` (cost versus basis size).
Parsing validates everything and builds the arm, the region and the desired inverse.
"""

from __future__ import annotations

import os
import pathlib
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from repik._validation import FloatArray
from repik.design.bases import build_basis
from repik.design.engine import DesignResult, design_inverse
from repik.design.progress import prefixed
from repik.design.proof import PROOF_SECONDS
from repik.design.verification import VerifyOptions
from repik.errors import DesignError, InputError
from repik.experiment.design_sections import (
    optional,
    read_box,
    read_desired,
    read_epsilon,
    read_families,
    read_objective,
    read_proof_seconds,
)
from repik.experiment.design_task_file import (
    TaskDesignRun,
    TaskDesignSpec,
    parse_task_design,
    run_task_design,
)
from repik.experiment.design_tube_file import (
    TubeDesignRun,
    TubeDesignSpec,
    parse_tube_design,
    run_tube_design,
)
from repik.experiment.fields import Table, nesting_guarded, plain, read_toml
from repik.experiment.robots import read_robot
from repik.inverses.base import GeneralizedInverse
from repik.limits import (
    MAX_CYCLES,
    MAX_GAUSS_POINTS,
    MAX_OPTIMISER_STARTS,
    MAX_POINTS,
    RADIUS_MAX,
)
from repik.manipulators.base import Manipulator
from repik.region import RULES, Box

SECTIONS = (
    "robot",
    "objective",
    "region",
    "desired",
    "basis",
    "margin",
    "quadrature",
    "optimiser",
    "verify",
    "pde",
    "figures",
)


@dataclass(frozen=True, eq=False)
class DesignSpec:
    """A validated design file: the file as read (``raw``) and what it builds."""

    raw: dict[str, Any]
    manipulator: Manipulator
    region: Box
    desired: GeneralizedInverse
    families: tuple[dict[str, Any], ...]
    epsilon: float
    safety_region: Box | None
    rule: str
    points: int | None
    seed: int
    starts: int
    verify: VerifyOptions
    depends_on: tuple[str, ...] | None
    through: FloatArray
    sweep: bool
    source: str = "<dict>"
    folder: pathlib.Path | None = None
    proof_seconds: float = PROOF_SECONDS


@dataclass(frozen=True)
class SweepPoint:
    """The optimum over the first families of the basis: ``size`` functions, ``cost``."""

    label: str
    size: int
    cost: float | None
    message: str = ""


@dataclass(frozen=True, eq=False)
class DesignRun:
    """The outcome of :func:`run_design`: the design, the sweep, the PDE, timings."""

    spec: DesignSpec
    result: DesignResult
    sweep: tuple[SweepPoint, ...]
    pde: Any | None
    timings_s: dict[str, float] = field(default_factory=dict)


AnySpec = DesignSpec | TaskDesignSpec | TubeDesignSpec
AnyRun = DesignRun | TaskDesignRun | TubeDesignRun


def load_design_spec(path: str | os.PathLike[str]) -> AnySpec:
    """Read and validate the TOML design file ``path``; see the module docstring."""
    data, source, folder = read_toml(path)
    return parse_design_spec(data, source, folder=folder)


@nesting_guarded
def parse_design_spec(
    data: Mapping[str, Any],
    source: str = "<dict>",
    *,
    folder: str | os.PathLike[str] | None = None,
) -> AnySpec:
    """Validate the design ``data`` (a parsed TOML document) and build its objects: a
    :class:`DesignSpec` for the region objective (the default), a
    :class:`~repik.experiment.design_task_file.TaskDesignSpec` for ``[objective] kind =
    "task"``, a :class:`~repik.experiment.design_tube_file.TubeDesignSpec` for the
    region objective on ``[region] kind = "tube"``."""
    root = Table(data, "", source)
    root.only(SECTIONS)
    where = None if folder is None else pathlib.Path(folder)
    arm = read_robot(root.table("robot"), where)
    kind, objective = read_objective(root)
    if kind == "task":
        return parse_task_design(root, arm, where)
    objective.only(("kind",), " for the region objective")
    region_table = root.table("region")
    if region_table.choice("kind", ("box", "tube"), "box") == "tube":
        return parse_tube_design(root, arm, where)
    region = read_box(region_table, arm, "lower", "upper", ("kind",))
    desired = read_desired(
        root.table("desired") if "desired" in root else None, arm, region.center
    )
    families = read_families(root, arm, region)
    margin = optional(root, "margin")
    margin.only(("epsilon", "safety_lower", "safety_upper", "proof_seconds"))
    epsilon = read_epsilon(margin)
    safety = None
    if "safety_lower" in margin or "safety_upper" in margin:
        safety = read_box(margin, arm, "safety_lower", "safety_upper")
        if np.any(safety.lower > region.lower) or np.any(safety.upper < region.upper):
            raise margin.error("safety_lower", "the safety box must contain [region]")
    quad = optional(root, "quadrature")
    quad.only(("rule", "points", "seed"))
    rule = quad.choice("rule", ("auto", *RULES), "auto")
    points = quad.integer("points", minimum=1, maximum=MAX_POINTS) if "points" in quad else None
    if points is not None and region.rule_for(rule) == "gauss-legendre":
        with quad.building("points"):
            region.check_tensor(points)  # refused by counting, before any node is built
        if points > MAX_GAUSS_POINTS:
            raise quad.error(
                "points", f"at most {MAX_GAUSS_POINTS} Gauss–Legendre nodes per joint"
            )
    seed = quad.integer("seed", 0)
    opt = optional(root, "optimiser")
    opt.only(("starts",))
    starts = opt.integer("starts", 2, minimum=1, maximum=MAX_OPTIMISER_STARTS)
    verify = _verify(root, arm, region, source)
    depends_on = _pde(root, arm)
    figures = optional(root, "figures")
    figures.only(("through", "sweep"))
    through = (
        figures.vector("through", arm.n, f"joint values of {arm.name}")
        if "through" in figures
        else (verify.start if verify.start is not None else region.center)
    )
    sweep = figures.get("sweep", True)
    if not isinstance(sweep, bool):
        raise figures.error("sweep", "must be true or false")
    return DesignSpec(
        plain(data),
        arm,
        region,
        desired,
        families,
        epsilon,
        safety,
        rule,
        points,
        seed,
        starts,
        verify,
        depends_on,
        np.asarray(through, dtype=float),
        sweep,
        source,
        where,
        read_proof_seconds(margin),
    )


def _verify(root: Table, arm: Manipulator, region: Box, source: str) -> VerifyOptions:
    table = optional(root, "verify")
    table.only(("start", "radius", "cycles", "lbc_samples", "baselines", "simulate"))
    start = (
        table.vector("start", arm.n, f"joint values of {arm.name}") if "start" in table else None
    )
    if start is not None and not (np.all(start >= region.lower) and np.all(start <= region.upper)):
        raise table.error("start", "must lie in [region]")
    flags = {}
    for key in ("baselines", "simulate"):
        value = table.get(key, True)
        if not isinstance(value, bool):
            raise table.error(key, "must be true or false")
        flags[key] = value
    return VerifyOptions(
        start=start,
        radius=(
            table.number("radius", positive=True, within=(0, RADIUS_MAX))
            if "radius" in table
            else None
        ),
        cycles=table.integer("cycles", 3, minimum=1, maximum=MAX_CYCLES),
        lbc_samples=table.integer("lbc_samples", 128, minimum=1, maximum=MAX_POINTS),
        baselines=flags["baselines"],
        simulate=flags["simulate"],
    )


def _pde(root: Table, arm: Manipulator) -> tuple[str, ...] | None:
    if "pde" not in root:
        return None
    table = root.table("pde")
    table.only(("depends_on",))
    value = table.get("depends_on")
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise table.error("depends_on", f"must be a list of joint names (q1..q{arm.n})")
    if arm.r != 1:
        raise table.error(None, f"method 1's PDE needs r = 1; {arm.name} has r = {arm.r}")
    return tuple(value)


def run_design(
    spec: AnySpec,
    progress: Callable[[str], None] | None = None,
    *,
    force_large: bool = False,
) -> AnyRun:
    """Design, sweep the basis size (if asked) and derive the PDE (if asked);
    ``force_large`` designs even beyond the free memory (see :func:`design_inverse`).
    A task objective runs :func:`~repik.experiment.design_task_file.run_task_design`, a
    tube region :func:`~repik.experiment.design_tube_file.run_tube_design`."""
    if isinstance(spec, TaskDesignSpec):
        return run_task_design(spec, progress)
    if isinstance(spec, TubeDesignSpec):
        return run_tube_design(spec, progress, force_large=force_large)
    say = progress or (lambda message: None)
    timings: dict[str, float] = {}
    began = time.perf_counter()
    result = design_inverse(
        spec.manipulator,
        list(spec.families),
        spec.region,
        desired=spec.desired,
        epsilon=spec.epsilon,
        safety_region=spec.safety_region,
        rule=spec.rule,
        points=spec.points,
        seed=spec.seed,
        starts=spec.starts,
        verify=spec.verify,
        progress=say,
        force_large=force_large,
        proof_seconds=spec.proof_seconds,
    )
    timings["design"] = time.perf_counter() - began
    sweep: tuple[SweepPoint, ...] = ()
    if spec.sweep:
        began = time.perf_counter()
        sweep = _sweep(spec, result, say, force_large)
        timings["sweep"] = time.perf_counter() - began
    pde = None
    if spec.depends_on is not None:
        began = time.perf_counter()
        say(f"deriving method 1's PDE for w({', '.join(spec.depends_on)})")
        from repik.design.pde import integrability_pde, solve_pde

        derived = integrability_pde(spec.manipulator, spec.depends_on, desired=spec.desired)
        pde = (derived, solve_pde(derived))
        timings["pde"] = time.perf_counter() - began
    return DesignRun(spec, result, sweep, pde, timings)


def sweep_families(families: tuple[dict[str, Any], ...]) -> list[tuple[str, list[dict[str, Any]]]]:
    """Nested prefixes of the basis for the cost-versus-size sweep: each family in turn,
    polynomial and trigonometric families one degree (order) at a time."""
    out: list[tuple[str, list[dict[str, Any]]]] = []
    done: list[dict[str, Any]] = []
    for family in families:
        kind = family.get("kind")
        if kind == "polynomial":
            low = int(family.get("min_degree", 2))
            for degree in range(low, int(family["degree"]) + 1):
                step = {**family, "degree": degree}
                out.append((f"+ polynomial ≤ {degree}", [*done, step]))
        elif kind == "trigonometric":
            for order in range(1, int(family["order"]) + 1):
                step = {**family, "order": order}
                out.append((f"+ trigonometric ≤ {order}", [*done, step]))
        else:
            out.append((f"+ {kind}", [*done, family]))
        done.append(family)
    return out


def _sweep(
    spec: DesignSpec, final: DesignResult, say: Callable[[str], None], force_large: bool
) -> tuple[SweepPoint, ...]:
    points = []
    prefixes = sweep_families(spec.families)
    for index, (label, families) in enumerate(prefixes):
        if index == len(prefixes) - 1:
            points.append(SweepPoint(label, final.basis.size, final.cost))
            continue
        basis = build_basis(
            families, spec.manipulator.n, region=spec.region, manipulator=spec.manipulator
        )
        say(f"sweep: {label} ({basis.size} functions)")
        try:
            result = design_inverse(
                spec.manipulator,
                basis,
                spec.region,
                desired=spec.desired,
                epsilon=spec.epsilon,
                rule=spec.rule,
                points=spec.points,
                seed=spec.seed,
                starts=spec.starts,
                verify=None,
                force_large=force_large,
                progress=prefixed(say, f"sweep {label}: "),
            )
            points.append(SweepPoint(label, basis.size, result.cost))
        except (DesignError, InputError) as exc:
            points.append(SweepPoint(label, basis.size, None, str(exc)))
    return tuple(points)
