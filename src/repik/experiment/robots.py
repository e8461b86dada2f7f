"""The ``[robot]`` section of an experiment: planar chains, URDF files, DH tables, built-ins.

:data:`ROBOT_KEYS` maps each robot kind to the keys it takes; :func:`read_robot`
validates the section and builds the manipulator. See :mod:`repik.experiment` for the
schema. The URDF reader (and its parser) is imported only when a file asks for it.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence

import numpy as np

from repik.errors import InputError
from repik.experiment.fields import Table, describe
from repik.limits import MAX_JOINTS
from repik.manipulators.base import Manipulator
from repik.manipulators.builtin import MODELS
from repik.manipulators.dh import CONVENTIONS, dh_chain
from repik.manipulators.planar import TASKS, PlanarChain, ppr_arm
from repik.manipulators.tasks import COMPONENTS, TaskSelection
from repik.manipulators.tasks import TASKS as SPATIAL_TASKS

LIMIT_KEYS = ("limits", "velocity_limits")
ROBOT_KEYS: dict[str, tuple[str, ...]] = {
    "planar": ("kind", "joints", "lengths", "offsets", "task", *LIMIT_KEYS),
    "ppr": ("kind", *LIMIT_KEYS),
    "urdf": ("kind", "file", "base", "tip", "lock", "task", *LIMIT_KEYS),
    "dh": ("kind", "convention", "table", "joints", "offsets", "flip", "task", *LIMIT_KEYS),
    "panda": ("kind", "task", *LIMIT_KEYS),
    "iiwa14": ("kind", "task", *LIMIT_KEYS),
}
URDF_KEYS = {"source": "file", "base": "base", "tip": "tip", "lock": "lock"}


def read_robot(table: Table, folder: pathlib.Path | None = None) -> Manipulator:
    """The manipulator of ``[robot]``; a URDF ``file`` is relative to ``folder`` (or the
    working directory when ``None``). ``limits`` and ``velocity_limits``, where given,
    replace the arm's own (:func:`read_limits`)."""
    kind = table.choice("kind", tuple(ROBOT_KEYS))
    table.only(ROBOT_KEYS[kind], f" for a {kind} robot")
    return read_limits(table, _arm(table, kind, folder))


def _arm(table: Table, kind: str, folder: pathlib.Path | None) -> Manipulator:
    if kind == "ppr":
        return ppr_arm()
    if kind == "planar":
        return _planar(table)
    if kind == "urdf":
        return _urdf(table, folder)
    if kind == "dh":
        return _dh(table)
    return _builtin(table, kind)


def read_limits(table: Table, arm: Manipulator) -> Manipulator:
    """``arm`` with the ``limits = [[lower, upper], …]`` (one row per joint, rad for R
    joints and m for P joints, ``lower < upper``) and ``velocity_limits = […]`` (one
    speed bound per joint, rad/s or m/s, ``> 0``) of ``[robot]``, where given."""
    position = velocity = None
    units = "rad for R joints, m for P joints"
    if "limits" in table:
        position = table.numbers("limits")
        if position.shape != (arm.n, 2):
            raise table.error(
                "limits",
                f"must be {arm.n} rows [lower, upper], one per joint of {arm.name} ({units}), "
                f"got shape {position.shape}",
            )
        bad = np.flatnonzero(~(position[:, 0] < position[:, 1]))
        if bad.size:
            i = int(bad[0])
            raise table.error(
                "limits",
                f"{arm.joint_names[i]}: lower {position[i, 0]:g} must be below upper "
                f"{position[i, 1]:g}",
            )
    if "velocity_limits" in table:
        velocity = table.vector(
            "velocity_limits", arm.n, f"one speed bound per joint of {arm.name}, rad/s or m/s"
        )
        bad = np.flatnonzero(~(velocity > 0))
        if bad.size:
            i = int(bad[0])
            raise table.error(
                "velocity_limits",
                f"{arm.joint_names[i]}: must be > 0, got {velocity[i]:g}",
            )
    if position is None and velocity is None:
        return arm
    with table.building("limits" if position is not None else "velocity_limits"):
        return arm.with_limits(position, velocity)


def _joints(table: Table) -> str:
    joints = table.text("joints")
    if len(joints) > MAX_JOINTS:
        raise table.error("joints", f"at most {MAX_JOINTS} joints, got {len(joints)}")
    if not joints or set(joints) - {"R", "P"}:
        raise table.error(
            "joints", f"must be one letter per joint, 'R' or 'P' (e.g. 'RRR'), got {joints!r}"
        )
    return joints


def _planar(table: Table) -> PlanarChain:
    joints = _joints(table)
    n = len(joints)
    lengths = table.vector("lengths", n, f"one link length in m per joint of {joints!r}")
    if np.any(lengths < 0):
        raise table.error("lengths", f"link lengths must be ≥ 0 m, got {lengths.tolist()}")
    offsets = _offsets(table, n, "one heading offset in rad per joint")
    task = table.choice("task", tuple(TASKS), "position")
    with table.building("joints"):  # PlanarChain checks that the task is redundant
        return PlanarChain(joints, lengths.tolist(), offsets, task)


def _offsets(table: Table, n: int, what: str) -> list[float] | None:
    return table.vector("offsets", n, what).tolist() if "offsets" in table else None


def _task(table: Table) -> TaskSelection:
    """A spatial ``task``: ``"pose"`` (default), ``"position"`` or a list of components."""
    value = table.get("task", "pose")
    if not (isinstance(value, str) or (isinstance(value, list) and value)):
        raise table.error(
            "task",
            f"must be {' or '.join(repr(t) for t in SPATIAL_TASKS)} or a list of components "
            f"from {', '.join(COMPONENTS)}, got {describe(value)}",
        )
    with table.building("task"):
        task = TaskSelection.parse(value)
    if task.position_dim < 2:
        raise table.error(
            "task",
            f"selects {task.position_dim} position component(s); the path needs 2 or 3 of x, y, z",
        )
    return task


def _redundant(table: Table, n: int, task: TaskSelection, name: str) -> None:
    m = len(task.names)
    if n <= m:
        raise table.error(
            "task",
            f"the {task.label} task has {m} coordinates: {name}'s {n} joints are not "
            "redundant for it (need more joints than task coordinates)",
        )


def _urdf(table: Table, folder: pathlib.Path | None) -> Manipulator:
    from repik.manipulators.urdf import RobotDescriptionError, load_urdf

    file = table.text("file")
    path = pathlib.Path(file) if folder is None else folder / file
    base = table.text("base") if "base" in table else None  # None: the URDF's root link
    tip = table.text("tip")
    lock = _lock(table)
    task = _task(table)
    try:
        return load_urdf(path, base=base, tip=tip, lock=lock, task=task.names)
    except RobotDescriptionError as exc:
        raise table.error(URDF_KEYS.get(exc.argument, "file"), str(exc)) from exc
    except InputError as exc:  # the chain's own check: the task is not redundant
        raise table.error("task", str(exc)) from exc


def _lock(table: Table) -> dict[str, float]:
    value = table.get("lock", {})
    if not isinstance(value, dict) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value.values()
    ):
        raise table.error(
            "lock",
            f"must be a table {{joint = value}} of numbers (rad or m), got {describe(value)}",
        )
    return {str(k): float(v) for k, v in value.items()}


def _dh(table: Table) -> Manipulator:
    convention = table.choice("convention", CONVENTIONS)
    joints = _joints(table)
    n = len(joints)
    rows = table.numbers("table")
    if rows.shape != (n, 4):
        raise table.error(
            "table",
            f"must be {n} rows [a, alpha, d, theta] (one per joint of {joints!r}; m and rad), "
            f"got shape {rows.shape}",
        )
    offsets = _offsets(table, n, "one joint offset per joint, rad for R and m for P")
    flip = table.get("flip", [False] * n)
    if not (isinstance(flip, list) and len(flip) == n and all(isinstance(f, bool) for f in flip)):
        raise table.error("flip", f"must be {n} booleans (true: the joint turns the other way)")
    task = _task(table)
    _redundant(table, n, task, "the DH chain")
    with table.building("table"):
        return dh_chain(
            rows,
            convention=convention,
            joints=joints,
            offsets=offsets,
            flip=flip,
            task=task.names,
            name=f"dh-{joints}",
        )


def _builtin(table: Table, kind: str) -> Manipulator:
    task = _task(table)
    with table.building("task"):
        return MODELS[kind](task=task.names)


def joint_limits(arm: Manipulator) -> Sequence[tuple[str, float, float]]:
    """``(name, lower, upper)`` of every joint, ``±inf`` where unlimited; none for an arm
    without any finite position limit."""
    if not arm.limits.has_position:
        return ()
    rows = zip(arm.joint_names, arm.position_limits.tolist(), strict=True)
    return [(name, float(lo), float(hi)) for name, (lo, hi) in rows]
