"""The ``[start]``, ``[path]`` and ``[integrator]`` sections of an experiment.

Each reader validates its section and builds the object it describes; see
:mod:`repik.experiment` for the schema.
"""

from __future__ import annotations

import pathlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray
from repik.errors import PathError
from repik.experiment.fields import Table, describe
from repik.experiment.robots import joint_limits
from repik.experiment.trajectory_file import read_trajectory
from repik.inverses.base import SINGULARITY_TOL, kinematic_margin
from repik.limits import MAX_CYCLES, MAX_STEPS_PER_CYCLE, SPEED_RANGE
from repik.manipulators.base import Manipulator
from repik.simulation.expression_path import ExpressionPath, cycle_expressions
from repik.simulation.paths import DIRECTIONS, REL_TOL, Circle, Path, Polygon
from repik.simulation.segment_path import SegmentLoop
from repik.simulation.simulate import METHODS
from repik.simulation.tableaus import FIXED_METHODS
from repik.simulation.waypoint_path import WaypointPath

PATH_KEYS: dict[str, tuple[str, ...]] = {
    "circle": (
        "kind",
        "center",
        "center_offset",
        "radius",
        "normal",
        "in_plane",
        "direction",
        "start",
        "speed",
        "cycles",
    ),
    "polygon": ("kind", "vertices", "vertex_offsets", "start", "speed", "cycles"),
    "expression": ("kind", "period", "offset", "rotation", "start", "cycles"),
    "waypoints": (
        "kind",
        "positions",
        "rotations",
        "quaternions",
        "speed",
        "period",
        "corners",
        "start",
        "cycles",
    ),
    "file": ("kind", "file", "start", "cycles"),
}
INTEGRATOR_KEYS = {"adaptive": ("method", "rtol", "atol"), "fixed": ("method", "steps_per_cycle")}
START_TOL = 1e-9  # m: the simulator's default start_tol
PLANE_TOL = 1e-9  # |cos| of the angle between normal and start − centre: Circle's test
PROJECT_TOL = 1e-3  # in_plane = "project" moves a centre at most this far off (in |cos|)


@dataclass(frozen=True)
class Integrator:
    """The integrator of every simulation of the experiment: an adaptive ``solve_ivp``
    method with ``rtol`` and ``atol``, or a fixed-step one (``"rk4"``, ``"rk8"``, see
    :mod:`repik.simulation.tableaus`) with ``steps_per_cycle``."""

    method: str = "DOP853"
    rtol: float = 1e-12
    atol: float = 1e-12
    steps_per_cycle: int = 1000

    @property
    def fixed_step(self) -> bool:
        """Whether ``method`` is a fixed-step method."""
        return self.method in FIXED_METHODS


def read_limit_policy(table: Table) -> bool:
    """``stop`` of ``[limits]`` (default ``true``): whether a control's run ends at its
    first position-limit crossing."""
    table.only(("stop",))
    stop = table.get("stop", True)
    if not isinstance(stop, bool):
        raise table.error("stop", f"must be true or false, got {describe(stop)}")
    return stop


def read_start(table: Table, arm: Manipulator) -> FloatArray:
    """``q0`` of ``[start]``, checked to be regular (``J(q0)`` of full rank)."""
    table.only(("q",))
    units = "rad for R joints, m for P joints"
    q0 = table.vector("q", arm.n, f"one per joint of {arm.name}, {units}")
    for (name, lower, upper), value in zip(joint_limits(arm), q0, strict=False):
        if not lower <= value <= upper:
            raise table.error(
                "q", f"{name} = {value:g} is outside its joint limits [{lower:g}, {upper:g}]"
            )
    margin = float(kinematic_margin(arm.jacobian(q0)))
    if margin < SINGULARITY_TOL:
        raise table.error(
            "q", f"kinematic singularity at the start: J loses rank (σ_min/σ_max = {margin:.2e})"
        )
    return q0


def read_path(
    table: Table,
    arm: Manipulator,
    q0: FloatArray,
    notes: list[str] | None = None,
    folder: pathlib.Path | None = None,
) -> tuple[Path, float, int]:
    """The closed path of ``[path]`` through ``f(q0)``, the speed (m/s) and the cycles;
    what was adjusted on the way (``in_plane = "project"``) is appended to ``notes``. A
    trajectory ``file`` is relative to ``folder`` (the working directory when ``None``)."""
    kind = table.choice("kind", tuple(PATH_KEYS))
    table.only(PATH_KEYS[kind], f" for a {kind} path")
    start = arm.fk(q0)[: arm.position_dim]
    if "start" in table:
        _check_start(table, start)
    notes = [] if notes is None else notes
    cycles = table.integer("cycles", 1, minimum=1, maximum=MAX_CYCLES)
    if kind == "expression":
        expression = _expression(table, arm, q0)
        return expression, expression.speed, cycles
    if kind == "waypoints":
        loop = _waypoints(table, arm, q0)
        return loop, loop.speed, cycles
    if kind == "file":
        file = pathlib.Path(table.text("file"))
        with table.building("file"):
            sampled = read_trajectory(
                file if folder is None or file.is_absolute() else folder / file, arm, q0
            )
        return sampled, sampled.speed, cycles
    path: Path = _circle(table, start, notes) if kind == "circle" else _polygon(table, start)
    speed = table.number("speed", 1.0, positive=True, within=SPEED_RANGE)
    return path, speed, cycles


def read_integrator(table: Table, pieces: int = 1) -> Integrator:
    """The integrator settings of ``[integrator]`` (every key optional); a fixed-step
    method needs at least one step per piece of the path (``pieces``)."""
    default = Integrator()
    method = table.choice("method", METHODS + FIXED_METHODS, default.method)
    kind = "fixed" if method in FIXED_METHODS else "adaptive"
    table.only(INTEGRATOR_KEYS[kind], f" for the {kind}-step method {method}")
    if kind == "fixed":
        steps = table.integer(
            "steps_per_cycle", default.steps_per_cycle, minimum=1, maximum=MAX_STEPS_PER_CYCLE
        )
        if steps < pieces:
            raise table.error(
                "steps_per_cycle",
                f"must be at least one step per piece of the path: ≥ {pieces}, got {steps}",
            )
        return Integrator(method=method, steps_per_cycle=steps)
    return Integrator(
        method=method,
        rtol=table.number("rtol", default.rtol, positive=True),
        atol=table.number("atol", default.atol, positive=True),
    )


def _check_start(table: Table, start: FloatArray) -> None:
    given = table.vector("start", start.shape[0], "the path's start point in m")
    gap = float(np.linalg.norm(given - start))
    if gap > START_TOL:
        raise table.error(
            "start",
            f"[start].q maps to {_point(start)} but [path].start is {_point(given)} "
            f"(distance {gap:.3g} m > {START_TOL:g} m)",
        )


def _circle(table: Table, start: FloatArray, notes: list[str]) -> Circle:
    d = start.shape[0]
    _one_of(table, "center", "center_offset")
    if "center_offset" in table:
        offset = table.vector("center_offset", d, "the centre's offset from f(q0) in m")
        if np.linalg.norm(offset) <= START_TOL:
            raise table.error("center_offset", "is zero: the radius would be zero")
        center = start + offset
    else:
        center = table.vector("center", d, "the circle's centre in m")
    direction = table.choice("direction", DIRECTIONS, "ccw")
    if np.linalg.norm(start - center) <= START_TOL:
        raise table.error(
            "center", f"is the start point f(q0) = {_point(start)}: the radius is zero"
        )
    if d == 3:
        normal, center = _normal(table, start, center, notes)
    else:
        normal = None
        for key in ("normal", "in_plane"):
            if key in table:
                raise table.error(key, "is only for 3-D paths; a 2-D circle lies in its plane")
    if "radius" in table:  # the same centre direction from f(q0), at this distance
        radius = table.number("radius", positive=True)
        if radius <= START_TOL:
            raise table.error("radius", f"must be more than {START_TOL:g} m, got {radius:g}")
        towards = (center - start) / np.linalg.norm(center - start)
        center = start + radius * towards
    with table.building("center"):
        return Circle(center, start, direction, normal=normal)


def _normal(
    table: Table, start: FloatArray, center: FloatArray, notes: list[str]
) -> tuple[FloatArray, FloatArray]:
    """The 3-D circle's unit plane normal, ⊥ ``start − center`` (the plane holds both
    points), and the centre: with ``in_plane = "project"`` a centre at most
    :data:`PROJECT_TOL` off that plane (in the cosine) is moved onto it, with a note."""
    normal = table.vector("normal", 3, "the normal of the circle's plane")
    project = table.choice("in_plane", ("exact", "project"), "exact") == "project"
    size = float(np.linalg.norm(normal))
    if size == 0.0:
        raise table.error("normal", "must be a nonzero vector")
    unit = normal / size
    offset = start - center
    cosine = float(unit @ offset) / float(np.linalg.norm(offset))
    height = float(unit @ offset)
    fixed = center + height * unit  # the centre moved into the plane through the start
    if PLANE_TOL < abs(cosine) <= PROJECT_TOL and project:
        notes.append(
            f"[path].center moved {abs(height):.3g} m onto the circle's plane through f(q0): "
            f"{_point(fixed, 12)}"
        )
        return unit, fixed
    if abs(cosine) > PLANE_TOL:
        hint = (
            f"e.g. center = {_point(fixed, 12)}"
            if np.linalg.norm(start - fixed) > START_TOL
            else "the normal points along start − centre"
        )
        raise table.error(
            "normal",
            f"is not ⊥ start − centre: f(q0) = {_point(start)} lies {height:.3g} m off the "
            f"plane through the centre; the circle's plane must hold both points ({hint}"
            + ("" if project else '; or in_plane = "project" for a centre nearly in it')
            + ")",
        )
    return unit, center


def _polygon(table: Table, start: FloatArray) -> Polygon:
    key = _one_of(table, "vertices", "vertex_offsets")
    vertices = table.points(key, start.shape[0])
    if key == "vertex_offsets":
        vertices = vertices + start
    with table.building(key):
        polygon = Polygon.from_vertices(start, vertices)
    spread = polygon.vertices - start
    scale = max(1.0, float(np.abs(spread).max()))
    if np.linalg.matrix_rank(spread, tol=REL_TOL * scale) < 2:
        raise table.error(
            key,
            "the start f(q0) and the vertices lie on one line: the polygon encloses no "
            "area and every control retraces its way back",
        )
    return polygon


def _expression(table: Table, arm: Manipulator, q0: FloatArray) -> ExpressionPath:
    """The expression path of ``[path]`` (:mod:`repik.simulation.expression_path`)."""
    period = table.number("period", positive=True)
    d, angular = arm.position_dim, arm.m - arm.position_dim
    offset = _texts(table, "offset")
    with table.building("offset"):
        cycle_expressions(offset, d, "offset")
    rotation = None
    if "rotation" in table:
        if not angular:
            raise table.error("rotation", "the task has no orientation rows to turn")
        rotation = _texts(table, "rotation")
        size = 1 if "phi" in arm.task_names else 3
        with table.building("rotation"):
            cycle_expressions(rotation, size, "rotation")
    with table.building("offset"):
        path = ExpressionPath.for_arm(arm, q0, offset, period=period, rotation=rotation)
    low, high = SPEED_RANGE
    if not low <= path.speed <= high:
        raise table.error(
            "period",
            f"gives a mean speed of {path.speed:.3g} m/s over the {path.length:.3g} m cycle, "
            f"outside [{low:g}, {high:g}] m/s",
        )
    return path


def _waypoints(table: Table, arm: Manipulator, q0: FloatArray) -> WaypointPath | SegmentLoop:
    """The waypoint loop of ``[path]`` (:mod:`repik.simulation.waypoint_path`)."""
    given = [key for key in ("period", "speed") if key in table]
    if len(given) != 1:
        raise table.error("period", "give exactly one of period (s) and speed (m/s)")
    period = table.number("period", positive=True) if "period" in table else None
    speed = table.number("speed", positive=True, within=SPEED_RANGE) if "speed" in table else None
    positions = table.points("positions", arm.position_dim)
    rotations = table.numbers("rotations") if "rotations" in table else None
    quaternions = table.numbers("quaternions") if "quaternions" in table else None
    key = "quaternions" if quaternions is not None else "rotations"
    corners = table.get("corners", False)
    if not isinstance(corners, bool):
        raise table.error("corners", f"must be true or false, got {corners!r}")
    kind = SegmentLoop if corners else WaypointPath
    with _building_waypoints(table, key if key in table else "positions"):
        return kind.for_arm(
            arm,
            q0,
            positions,
            rotations=rotations,
            quaternions=quaternions,
            period=period,
            speed=speed,
        )


@contextmanager
def _building_waypoints(table: Table, fallback: str) -> Iterator[None]:
    """A :class:`PathError` of the loop under the key its message starts with."""
    try:
        yield
    except PathError as exc:
        text = str(exc)
        head = text.split(":", 1)[0].split("[", 1)[0]
        key = head if head in PATH_KEYS["waypoints"] else fallback
        raise table.error(key, text) from exc


def _texts(table: Table, key: str) -> list[str]:
    """The list of expression strings ``key`` (required)."""
    value = table.get(key)
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise table.error(key, "must be a list of expression strings in t")
    return value


def _one_of(table: Table, absolute: str, relative: str) -> str:
    """The one of the two keys the table gives (absolute, or relative to f(q0))."""
    given = [key for key in (absolute, relative) if key in table]
    if not given:
        raise table.error(absolute, f"missing required key (or {relative}, relative to f(q0))")
    if len(given) == 2:
        raise table.error(absolute, f"give one of {absolute} and {relative}, not both")
    return given[0]


def _point(p: FloatArray, digits: int = 10) -> str:
    return "(" + ", ".join(f"{float(c):.{digits}g}" for c in p) + ")"
