"""Check files (TOML): ``repik check CHECK.toml``, the repeatability report of any inverse.

Sections: ``[robot]`` exactly as in experiment files; ``[region]`` ``lower``/``upper``
(one bound per joint); ``[inverse]`` one control-like table, ``inverse`` (one of
:data:`~repik.experiment.inverse_keys.PARAMETERS`) with its keys (``weights``; ``h`` or
``gradient``; a design's ``file``, relative to the check file) and an optional
``name``; optional ``[check]`` with ``samples`` (Lie bracket points, default 512),
``seed`` (0), ``start`` (in the region; default its centre), ``radius`` (m, 0.05) and
``cycles`` (3) of the cyclic path, :func:`~repik.design.verification.verification_circle`.

:func:`run_check` computes

1. the Lie bracket residual (eq. (4), :func:`bracket_residuals`) at the first
   ``samples`` scrambled Sobol points of the region, the largest over the pairs
   ``[g_i, g_j]`` at each point; points where ``G`` is singular (margin below its
   ``singularity_tol``) or the residual is not finite are counted and left out;
2. the drift per cycle on the circle through ``start`` (adaptive DOP853, ``rtol = atol
   = 1e-12``, 1 m/s), and the largest joint speed; a singularity on the way is
   reported as its message instead of a drift;
3. for 3-joint arms, the residual over a grid of the region's last two free joints
   (the others at ``start``), the :class:`ResidualMap` its figure draws.

:func:`check_bytes` estimates the memory of all three before any is computed, and
:func:`run_check` refuses a check beyond the free memory unless ``force_large``.
"""

from __future__ import annotations

import os
import pathlib
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik._version import __version__
from repik.design.verification import verification_circle
from repik.errors import SingularityError
from repik.experiment.controls import NAME
from repik.experiment.design_sections import read_box
from repik.experiment.fields import Table, nesting_guarded, plain, read_toml
from repik.experiment.inverse_keys import AFFINE, AFFINE_REFUSAL, PARAMETERS, inverse_parameters
from repik.experiment.robots import read_robot
from repik.inverses.base import GeneralizedInverse
from repik.inverses.registry import make_inverse
from repik.limits import MAX_CYCLES, RADIUS_MAX, require_memory
from repik.manipulators.base import Manipulator
from repik.region import Box
from repik.repeatability.lie_bracket import (
    Thresholds,
    bracket_residuals,
    has_analytic_derivative,
    thresholds_for,
    verdict_word,
)
from repik.simulation.budget import FLOAT, adaptive_bytes
from repik.simulation.paths import Circle
from repik.simulation.simulate import SAMPLES_PER_SEGMENT, SimulationResult, simulate

SECTIONS = ("robot", "region", "inverse", "check")
CHECK_KEYS = ("samples", "seed", "start", "radius", "cycles")
MAX_SAMPLES = 2**20
CHUNK = 4096  # points per bracket evaluation (bounds the (k, n, m, n) derivative array)
WORST = 5
MAP_GRID = 60  # points per axis of the residual map of a 3-joint arm
METHOD, RTOL, ATOL, SPEED = "DOP853", 1e-12, 1e-12, 1.0


@dataclass(frozen=True, eq=False)
class CheckSpec:
    """A validated check file: the file as read (``raw``) and what it builds."""

    raw: dict[str, Any]
    manipulator: Manipulator
    region: Box
    inverse: GeneralizedInverse
    name: str
    samples: int
    seed: int
    start: FloatArray  # (n,)
    radius: float  # m
    cycles: int
    source: str = "<dict>"


@dataclass(frozen=True, eq=False)
class BracketCheck:
    """The Lie bracket residuals at ``points: (k, n)``; ``residuals: (k, p)`` for the
    ``pairs`` of columns of ``G``, NaN where the point was left out (``kept`` false:
    singular, its ``margins`` below ``singularity_tol``, or a residual not finite)."""

    points: FloatArray
    margins: FloatArray  # (k,)
    kept: NDArray[np.bool_]  # (k,)
    residuals: FloatArray
    pairs: tuple[tuple[int, int], ...]
    singular: int
    undefined: int
    thresholds: Thresholds
    derivatives: str

    @property
    def per_point(self) -> FloatArray:
        """The largest residual over the pairs at each point, NaN where left out: ``(k,)``."""
        if not self.pairs:
            return np.where(self.kept, 0.0, np.nan)
        return np.asarray(self.residuals.max(axis=-1))

    @property
    def evaluated(self) -> int:
        """How many points were kept."""
        return int(np.count_nonzero(self.kept))

    def quantile(self, level: float) -> float | None:
        """The ``level`` quantile of the kept points' residuals (``None`` if none was kept)."""
        kept = self.per_point[np.isfinite(self.per_point)]
        return float(np.quantile(kept, level)) if kept.size else None

    @property
    def repeatable(self) -> bool | None:
        """The verdict on the largest residual by ``thresholds``: ``True``, ``False``, or
        ``None`` (undecided, or no point could be evaluated)."""
        top = self.quantile(1.0)
        return None if top is None else self.thresholds.classify(top)

    def worst(self, count: int = WORST) -> list[int]:
        """Indices of the ``count`` points with the largest residuals, largest first."""
        values = np.where(np.isfinite(self.per_point), self.per_point, -np.inf)
        order = np.argsort(-values, kind="stable")[:count]
        return [int(k) for k in order if np.isfinite(self.per_point[k])]


@dataclass(frozen=True, eq=False)
class DriftCheck:
    """The cyclic path from ``start`` and its simulation, or the singularity's message."""

    path: Circle
    simulation: SimulationResult | None
    error: str | None


@dataclass(frozen=True, eq=False)
class ResidualMap:
    """The largest Lie bracket residual over a grid of the region's last one or two free
    ``joints`` (the others at the check's start): ``axes[i]`` the values of
    ``joints[i]``, ``residual`` of shape ``(len(axes[0]), …)`` indexed like
    ``meshgrid(*axes, indexing="ij")``, NaN where the point was left out."""

    joints: tuple[int, ...]
    axes: tuple[FloatArray, ...]
    residual: FloatArray


@dataclass(frozen=True, eq=False)
class CheckReport:
    """The outcome of :func:`run_check`; ``residual_map`` for 3-joint arms with a free
    joint, else ``None``."""

    spec: CheckSpec
    bracket: BracketCheck
    drift: DriftCheck
    timings_s: dict[str, float] = field(default_factory=dict)
    residual_map: ResidualMap | None = None

    @property
    def verdict(self) -> str:
        """One line: repeatable or not, against which tolerance, with which derivatives."""
        b, top = self.bracket, self.bracket.quantile(1.0)
        if top is None:
            return f"{self.spec.name}: undetermined (every sample point is singular)"
        where = format_q(b.points[b.worst(1)[0]])
        return (
            f"{self.spec.name}: {verdict_word(b.repeatable)} (max bracket residual {top:.3e}; "
            f"repeatable ≤ {b.thresholds.repeatable_below:.0e}, not ≥ "
            f"{b.thresholds.not_repeatable_above:.0e}; {b.derivatives} derivatives; worst at "
            f"q = {where})"
        )

    def results_dict(self) -> dict[str, Any]:
        """The ``results.json`` content: plain JSON types, finite numbers or ``null``."""
        spec, arm, b = self.spec, self.spec.manipulator, self.bracket
        return {
            "repik_version": __version__,
            "check": plain(spec.raw),
            "robot": {"name": arm.name, "n": arm.n, "m": arm.m, "joints": list(arm.joint_names)},
            "inverse": {"name": spec.name, "kind": spec.inverse.name},
            "region": {"lower": spec.region.lower.tolist(), "upper": spec.region.upper.tolist()},
            "lie_bracket": {
                "samples": int(b.points.shape[0]),
                "seed": spec.seed,
                "sampling": "sobol",
                "evaluated": b.evaluated,
                "singular": b.singular,
                "undefined": b.undefined,
                "median": b.quantile(0.5),
                "q90": b.quantile(0.9),
                "q99": b.quantile(0.99),
                "max": b.quantile(1.0),
                "repeatable_below": b.thresholds.repeatable_below,
                "not_repeatable_above": b.thresholds.not_repeatable_above,
                "derivatives": b.derivatives,
                "repeatable": b.repeatable,
                "verdict": self.verdict,
                "worst": [_worst_entry(b, k, arm) for k in b.worst()],
            },
            "drift": self._drift_dict(),
            "timings_s": {key: float(value) for key, value in self.timings_s.items()},
        }

    def _drift_dict(self) -> dict[str, Any]:
        path, sim = self.drift.path, self.drift.simulation
        return {
            "path": {
                "kind": "circle",
                "center": path.center.tolist(),
                "radius": self.spec.radius,
                "start": path.start.tolist(),
            },
            "start": self.spec.start.tolist(),
            "cycles": self.spec.cycles,
            "speed": SPEED,
            "method": METHOD,
            "rtol": RTOL,
            "atol": ATOL,
            "error": self.drift.error,
            "drift": None if sim is None else sim.drift.tolist(),
            "end_of_cycle": None if sim is None else sim.end_of_cycle.tolist(),
            "max_joint_speed": None if sim is None else float(sim.max_joint_speed),
            "max_tracking_error": None if sim is None else float(sim.max_tracking_error),
        }


def _worst_entry(b: BracketCheck, k: int, arm: Manipulator) -> dict[str, Any]:
    p = int(np.argmax(b.residuals[k])) if b.pairs else None
    pair = None if p is None else [arm.task_names[i] for i in b.pairs[p]]
    return {
        "q": b.points[k].tolist(),
        "residual": float(b.per_point[k]),
        "pair": pair,
        "margin": float(b.margins[k]),
    }


def load_check(path: str | os.PathLike[str]) -> CheckSpec:
    """Read and validate the TOML check file ``path``; see the module docstring."""
    data, source, folder = read_toml(path)
    return parse_check(data, source, folder=folder)


@nesting_guarded
def parse_check(
    data: Mapping[str, Any],
    source: str = "<dict>",
    *,
    folder: str | os.PathLike[str] | None = None,
) -> CheckSpec:
    """Validate the check ``data`` (a parsed TOML document) and build its objects; files
    it names are relative to ``folder`` (``None``: the working directory)."""
    root = Table(data, "", source)
    root.only(SECTIONS)
    where = None if folder is None else pathlib.Path(folder)
    arm = read_robot(root.table("robot"), where)
    region = read_box(root.table("region"), arm, "lower", "upper")
    name, inverse = _inverse(root.table("inverse"), arm, where, region.center)
    table = root.table("check") if "check" in root else Table({}, "[check]", source)
    table.only(CHECK_KEYS)
    samples = table.integer("samples", 512, minimum=1, maximum=MAX_SAMPLES)
    start = region.center
    if "start" in table:
        start = table.vector("start", arm.n, f"joint values of {arm.name}")
        outside = (start < region.lower) | (start > region.upper)
        if np.any(outside):
            j = int(np.flatnonzero(outside)[0])
            raise table.error(
                "start",
                f"must lie in [region]: {arm.joint_names[j]} = {start[j]:g} is outside "
                f"[{region.lower[j]:g}, {region.upper[j]:g}]",
            )
    return CheckSpec(
        plain(data),
        arm,
        region,
        inverse,
        name,
        samples,
        table.integer("seed", 0),
        start,
        table.number("radius", 0.05, positive=True, within=(0, RADIUS_MAX)),
        table.integer("cycles", 3, minimum=1, maximum=MAX_CYCLES),
        source,
    )


def _inverse(
    table: Table, arm: Manipulator, folder: pathlib.Path | None, center: FloatArray
) -> tuple[str, GeneralizedInverse]:
    kind = table.choice("inverse", tuple(PARAMETERS))
    table.only(("name", "inverse", *PARAMETERS[kind]), f" for inverse {kind!r}")
    name = table.text("name", kind)
    if not NAME.fullmatch(name):
        raise table.error(
            "name",
            f"must be 1–64 letters, digits or _ . + - (not starting with a symbol), got {name!r}",
        )
    if kind == "design":
        from repik.experiment.design_store import load_design

        file = pathlib.Path(table.text("file"))
        with table.building("file"):
            path = file if folder is None or file.is_absolute() else folder / file
            return name, load_design(path, arm).inverse
    if kind in AFFINE:
        raise table.error("inverse", f"{kind!r} {AFFINE_REFUSAL}")
    parameters = inverse_parameters(table, kind, arm, center)
    with table.building(next(iter(parameters), "inverse")):
        return name, make_inverse(kind, arm, **parameters)


def check_bytes(spec: CheckSpec, residual_map: bool = True) -> int:
    """Peak bytes of :func:`run_check`: the Sobol points (``2^⌈log₂ samples⌉ · n``), the
    margins, masks and residuals of every point and of the map's, one chunk's derivative
    arrays (``4 · CHUNK · n² m``) and the circle's samples
    (:func:`~repik.simulation.budget.adaptive_bytes`, one piece per cycle)."""
    arm = spec.manipulator
    n, m, pairs = arm.n, arm.m, arm.m * (arm.m - 1) // 2
    points = spec.samples + (MAP_GRID**2 if _has_map(spec, residual_map) else 0)
    sobol = (1 << (spec.samples - 1).bit_length()) * (n + 1)
    brackets = sobol + points * (2 * n + 3 + 2 * pairs) + 4 * CHUNK * n * n * m
    return FLOAT * brackets + adaptive_bytes(spec.cycles, 1, SAMPLES_PER_SEGMENT, n, m, arm.r)


def _has_map(spec: CheckSpec, residual_map: bool) -> bool:
    return residual_map and spec.manipulator.n == 3 and bool(spec.region.free)


def run_check(
    spec: CheckSpec,
    progress: Callable[[str], None] | None = None,
    *,
    residual_map: bool = True,
    force_large: bool = False,
) -> CheckReport:
    """The Lie bracket statistics and the drift of the module docstring, and (for a
    3-joint arm with a free joint, unless ``residual_map`` is false) item 3's map;
    refused before any of them where :func:`check_bytes` exceeds the free memory,
    unless ``force_large``."""
    say = progress or (lambda message: None)
    require_memory(
        check_bytes(spec, residual_map),
        f"the check at {spec.samples} points and {spec.cycles} cycle(s)",
        force=force_large,
    )
    timings: dict[str, float] = {}
    began = time.perf_counter()
    say(f"Lie bracket residuals at {spec.samples} points of the region")
    points = spec.region.sobol(spec.samples, seed=spec.seed)[0][: spec.samples]
    bracket = check_brackets(spec.inverse, points)
    timings["lie_bracket"] = time.perf_counter() - began
    began = time.perf_counter()
    say(f"simulating {spec.cycles} cycle(s) of a {spec.radius:g} m circle")
    drift = drift_check(spec.inverse, spec.start, spec.radius, spec.cycles, force_large)
    timings["drift"] = time.perf_counter() - began
    grid = None
    if _has_map(spec, residual_map):
        began = time.perf_counter()
        say(f"Lie bracket residuals on a {MAP_GRID}-point grid over the last free joints")
        grid = residual_grid(spec.inverse, spec.region, spec.start)
        timings["residual_map"] = time.perf_counter() - began
    return CheckReport(spec, bracket, drift, timings, grid)


def residual_grid(
    inverse: GeneralizedInverse, region: Box, start: FloatArray, grid: int = MAP_GRID
) -> ResidualMap:
    """The :class:`ResidualMap` over ``region``'s last two (or one) free joints."""
    joints = region.free[-2:]
    axes = tuple(np.linspace(region.lower[j], region.upper[j], grid) for j in joints)
    mesh = np.meshgrid(*axes, indexing="ij")
    q = np.tile(start, (mesh[0].size, 1))
    for j, values in zip(joints, mesh, strict=True):
        q[:, j] = values.ravel()
    residual = check_brackets(inverse, q).per_point.reshape(mesh[0].shape)
    for array in (*axes, residual):
        array.setflags(write=False)
    return ResidualMap(tuple(joints), axes, residual)


def inverse_margins(inverse: GeneralizedInverse, q: FloatArray) -> FloatArray:
    """``margin(q)`` at ``q: (k, n)``, NaN where it cannot be computed: ``(k,)``."""
    with np.errstate(all="ignore"):
        try:
            return np.asarray(inverse.margin(q), dtype=float)
        except np.linalg.LinAlgError:  # one bad point spoils the batch: go one by one
            return np.array([_margin(inverse, p) for p in q])


def _margin(inverse: GeneralizedInverse, q: FloatArray) -> float:
    try:
        return float(inverse.margin(q))
    except np.linalg.LinAlgError:
        return float("nan")


def check_brackets(inverse: GeneralizedInverse, points: FloatArray) -> BracketCheck:
    """:class:`BracketCheck` at ``points: (k, n)``, singular points left out (no error)."""
    margins = inverse_margins(inverse, points)
    regular = np.isfinite(margins) & (margins >= inverse.singularity_tol)
    pairs = tuple(combinations(range(inverse.m), 2))
    residuals = np.full((points.shape[0], len(pairs)), np.nan)
    index = np.flatnonzero(regular)
    with np.errstate(all="ignore"):
        for chunk in np.array_split(index, max(1, -(-index.size // CHUNK))):
            if chunk.size:
                residuals[chunk] = bracket_residuals(inverse, points[chunk])
    bad = regular & ~np.all(np.isfinite(residuals), axis=-1)
    residuals[bad] = np.nan
    kept = regular & ~bad
    for array in (margins, kept, residuals):
        array.setflags(write=False)
    return BracketCheck(
        points,
        margins,
        kept,
        residuals,
        pairs,
        int(np.count_nonzero(~regular)),
        int(np.count_nonzero(bad)),
        thresholds_for(inverse),
        "analytic" if has_analytic_derivative(inverse) else "finite-difference",
    )


def drift_check(
    inverse: GeneralizedInverse,
    start: FloatArray,
    radius: float,
    cycles: int,
    force_large: bool = False,
) -> DriftCheck:
    """``cycles`` of the circle of ``radius`` through ``f(start)``; a singularity is kept
    as its message (``force_large`` goes to :func:`~repik.simulation.simulate.simulate`)."""
    path = verification_circle(inverse.manipulator, start, radius)
    try:
        sim = simulate(
            inverse,
            path,
            start,
            cycles=cycles,
            speed=SPEED,
            method=METHOD,
            rtol=RTOL,
            atol=ATOL,
            force_large=force_large,
        )
    except SingularityError as exc:
        return DriftCheck(path, None, str(exc))
    return DriftCheck(path, sim, None)


def format_q(q: FloatArray) -> str:
    """A configuration as ``[q1, q2, …]`` to four decimals, for tables and verdicts."""
    return "[" + ", ".join(f"{float(v):.4f}" for v in q) + "]"
