"""Sampled cyclic trajectories from files (``[path] kind = "file"``): :func:`read_trajectory`.

A CSV file with a header, or a ``.npy`` array with the same columns in that order, holds
one cycle, one sample a row: the time in s, then the absolute task pose in the robot's
base frame. The columns are ``t``, the task's position components (``x, y, z`` or
``x, y``) and, for a spatial task with orientation rows, the unit quaternion
``qw, qx, qy, qz`` (scalar first; ``q`` and ``−q`` alike), or for a planar pose ``phi``
(rad). So a 6-D pose task reads ``t,x,y,z,qw,qx,qy,qz``.

The first row must match ``f(q0)`` to :data:`START_TOL` (the position, and the angle
between the orientations); the last row closes the cycle: its pose equals the first's
to :data:`CLOSE_TOL` and its time, less the first's, is the period. The samples in
between are the waypoints of a :class:`~repik.simulation.waypoint_path.WaypointPath`
at their times (periodic cubic splines through the positions and the rotation vectors
``log(R_i R_1ᵀ)``), taken as offsets from the first row and applied to the start pose
``f(q0)`` itself, so the path starts exactly there.

Refused, each with one line naming the row (data rows count from 1, the header not
counted): a header other than the columns, a row of the wrong length or with text,
NaN or infinity, times that do not increase, fewer than :data:`MIN_SAMPLES` samples, a
quaternion that is not unit to :data:`UNIT_TOL`, a first row off ``f(q0)``, and a last
row that does not close the cycle.
"""

from __future__ import annotations

import io
import pathlib

import numpy as np

from repik._validation import FloatArray
from repik.errors import InputError
from repik.files import FileReadError, read_input
from repik.manipulators.base import Manipulator
from repik.manipulators.tasks import rotation_angle, rotation_vector
from repik.simulation.cycle_path import start_pose
from repik.simulation.waypoint_path import WaypointPath, quaternion_matrix

__all__ = ["MIN_SAMPLES", "columns", "read_trajectory"]

MIN_SAMPLES = 4
START_TOL = 1e-6  # m and rad: the first row against f(q0)
CLOSE_TOL = 1e-9  # m and rad: the last row against the first
UNIT_TOL = 1e-6  # | ‖q‖ − 1 | of a row's quaternion
QUATERNION = ("qw", "qx", "qy", "qz")


def columns(arm: Manipulator) -> tuple[str, ...]:
    """The file's columns for ``arm``'s task (module docstring)."""
    names = arm.task_names
    d = arm.position_dim
    if "phi" in names:
        return ("t", *names[:d], "phi")
    return ("t", *names[:d], *(QUATERNION if len(names) > d else ()))


def read_trajectory(file: pathlib.Path, arm: Manipulator, q0: FloatArray) -> WaypointPath:
    """The closed path of the trajectory ``file`` for ``arm`` from ``q0``; an
    :class:`~repik.errors.InputError` naming ``file`` and the row otherwise."""
    names = columns(arm)
    try:
        raw = read_input(file, "trajectory")
    except FileReadError as exc:
        raise InputError(f"{file}: {exc.reason}") from None
    data = _npy(raw, file, names) if file.suffix.lower() == ".npy" else _csv(raw, file, names)
    return _path(data, file, arm, q0, names)


def _csv(raw: bytes, file: pathlib.Path, names: tuple[str, ...]) -> FloatArray:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{file}: not UTF-8 text") from None
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    if not lines:
        raise InputError(f"{file}: empty; expected the header {','.join(names)}")
    header = tuple(cell.strip() for cell in lines[0].split(","))
    if header != names:
        raise InputError(f"{file}: header {','.join(header)!r}, expected {','.join(names)!r}")
    rows = []
    for index, line in enumerate(lines[1:], 1):
        cells = line.split(",")
        if len(cells) != len(names):
            raise InputError(f"{file}: row {index}: {len(cells)} values, expected {len(names)}")
        try:
            rows.append([float(cell) for cell in cells])
        except ValueError:
            raise InputError(f"{file}: row {index}: not numbers: {line.strip()[:80]!r}") from None
    return np.array(rows, dtype=np.float64).reshape(-1, len(names))


def _npy(raw: bytes, file: pathlib.Path, names: tuple[str, ...]) -> FloatArray:
    stream = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(stream)
        read = (
            np.lib.format.read_array_header_1_0
            if version == (1, 0)
            else np.lib.format.read_array_header_2_0
        )
        shape, _, dtype = read(stream, max_header_size=10_000)
        if int(np.prod(shape, dtype=object)) * dtype.itemsize > len(raw) - stream.tell():
            raise ValueError(f"its header claims shape {shape}, more than the file holds")
        stream.seek(0)
        data = np.load(stream, allow_pickle=False)
    except (ValueError, OSError, EOFError, SyntaxError, TypeError) as exc:
        raise InputError(f"{file}: not a .npy array ({' '.join(str(exc).split())})") from None
    if data.dtype.kind not in "biuf" or data.ndim != 2 or data.shape[1] != len(names):
        raise InputError(
            f"{file}: must be a real (N, {len(names)}) array with columns {','.join(names)}, "
            f"got {data.dtype} {data.shape}"
        )
    return np.asarray(data, dtype=np.float64)


def _path(
    data: FloatArray, file: pathlib.Path, arm: Manipulator, q0: FloatArray, names: tuple[str, ...]
) -> WaypointPath:
    for index, row in enumerate(data, 1):
        if not np.all(np.isfinite(row)):
            raise InputError(f"{file}: row {index}: NaN or infinite value")
    if len(data) < MIN_SAMPLES:
        raise InputError(f"{file}: {len(data)} samples; at least {MIN_SAMPLES} are needed")
    for index in range(1, len(data)):
        if data[index, 0] <= data[index - 1, 0]:
            raise InputError(
                f"{file}: row {index + 1}: time {data[index, 0]:g} s does not follow row "
                f"{index}'s {data[index - 1, 0]:g} s (times must increase)"
            )
    d = arm.position_dim
    p0, task_names, orientation = start_pose(arm, q0)
    P = data[:, 1 : 1 + d]
    R = None
    if names[-4:] == QUATERNION:
        Q = data[:, 1 + d :]
        for index, norm in enumerate(np.linalg.norm(Q, axis=-1), 1):
            if abs(norm - 1.0) > UNIT_TOL:
                raise InputError(f"{file}: row {index}: not a unit quaternion (‖q‖ = {norm:.9g})")
        R = quaternion_matrix(Q / np.linalg.norm(Q, axis=-1, keepdims=True))
    heading = data[:, -1] if "phi" in names else None
    start_gap, close_gap = _gaps(P, R, heading, p0, orientation)
    if start_gap > START_TOL:
        raise InputError(
            f"{file}: row 1: the pose is {start_gap:.3g} off f(q0) (> {START_TOL:g}); the start "
            "configuration must match the recorded start"
        )
    if close_gap > CLOSE_TOL:
        raise InputError(
            f"{file}: row {len(data)}: does not close the cycle: its pose is {close_gap:.3g} "
            f"off row 1's (> {CLOSE_TOL:g})"
        )
    times = data[:, 0] - data[0, 0]
    period = float(times[-1])
    rotations = None
    if R is not None:
        rotations = rotation_vector(R[1:-1] @ R[0].T)
    elif "phi" in names:
        rotations = data[1:-1, -1:] - data[0, -1]
    try:
        return WaypointPath(
            P[1:-1] - P[0],
            start=p0,
            task_names=task_names,
            rotations=rotations,
            orientation=orientation,
            period=period,
            knots=np.concatenate([times[:-1] / period, [1.0]]),
        )
    except InputError as exc:
        raise InputError(f"{file}: {exc}") from None


def _gaps(
    P: FloatArray,
    R: FloatArray | None,
    heading: FloatArray | None,
    p0: FloatArray,
    orientation: FloatArray | float | None,
) -> tuple[float, float]:
    """The first row's distance from the start pose and the last row's from the first
    (position, and the angle between orientations or the heading difference)."""
    start = float(np.sum((P[0] - p0) ** 2))
    close = float(np.sum((P[-1] - P[0]) ** 2))
    if R is not None:
        start += float(rotation_angle(np.asarray(orientation), R[0])) ** 2
        close += float(rotation_angle(R[0], R[-1])) ** 2
    if heading is not None:
        start += (float(heading[0]) - float(np.asarray(orientation))) ** 2
        close += (float(heading[-1]) - float(heading[0])) ** 2
    return float(np.sqrt(start)), float(np.sqrt(close))
