"""Serial chains from Denavit–Hartenberg tables, standard and modified conventions.

A table has one row ``(a, alpha, d, theta)`` per joint, **in that column order**:
link length ``a`` (m), link twist ``alpha`` (rad), link offset ``d`` (m), joint angle
``theta`` (rad). The joint variable ``q_i`` plus ``offsets[i]`` adds to ``theta``
(revolute joint) or to ``d`` (prismatic joint); a joint with ``flip[i]`` moves the
other way, ``−q_i`` plus the offset (the vendors' reversed joints, as the ``flip`` of
the Robotics Toolbox's DH links). Row ``i`` gives the transform

- ``"standard"`` (Denavit & Hartenberg 1955):
  ``T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)``, the joint moving about/along the ``z``
  axis of the previous frame;
- ``"modified"`` (Craig, *Introduction to Robotics*): ``T_i = Rx(α_i) Tx(a_i) Rz(θ_i) Tz(d_i)``,
  ``a_i`` and ``α_i`` being those of the link before joint ``i`` (Craig's
  ``a_{i−1}, α_{i−1}``), the joint moving about/along its own ``z`` axis.

The tip pose is ``base T_1 … T_n tip``. Each row becomes a
:class:`~repik.manipulators.joints.JointSpec` about/along ``z``: the fixed factors
before the joint's motion go into its origin, those after it into the next joint's
origin (or the tip). Rotations by multiples of ``π/2`` are exact (``cos(π/2) = 0``).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import reduce

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_float_array, as_vector
from repik.errors import InputError, UnknownNameError
from repik.manipulators.base import JointKind
from repik.manipulators.joint_limits import velocity_bounds
from repik.manipulators.joints import JointSpec, as_transform, transform
from repik.manipulators.spatial import SerialChain

CONVENTIONS = ("modified", "standard")
Z_AXIS = np.array([0.0, 0.0, 1.0])


def dh_transform(
    a: float, alpha: float, d: float, theta: float, convention: str = "standard"
) -> FloatArray:
    """The 4×4 transform of one DH row ``(a, alpha, d, theta)`` (module docstring)."""
    if convention not in CONVENTIONS:
        raise UnknownNameError("DH convention", convention, CONVENTIONS)
    before, after = _split(a, alpha, d, theta, "R", convention)
    return before @ after


def dh_chain(
    table: ArrayLike,
    *,
    convention: str = "standard",
    joints: str | Sequence[str] | None = None,
    offsets: ArrayLike | None = None,
    tip: ArrayLike | None = None,
    base: ArrayLike | None = None,
    limits: ArrayLike | None = None,
    velocity_limits: ArrayLike | None = None,
    flip: Sequence[bool] | None = None,
    joint_names: Sequence[str] | None = None,
    task: str | Sequence[str] = "pose",
    name: str = "dh",
) -> SerialChain:
    """A :class:`SerialChain` from a DH ``table`` ``(n, 4)`` of rows ``(a, alpha, d, theta)``.

    ``joints`` gives the joint types, ``"R"``/``"P"`` per row (default all revolute);
    ``offsets`` ``(n,)`` add to the joint variables; ``limits`` ``(n, 2)`` are
    ``(lower, upper)`` per joint (default unlimited), in the joint variable ``q``, and
    ``velocity_limits`` ``(n,)`` the joints' speed limits (default unknown, ``inf``);
    ``flip`` ``(n,)`` booleans reverse joints (default none); ``tip`` and ``base`` are
    fixed 4×4 transforms after the last and before the first row.
    """
    rows = _table(table)
    n = len(rows)
    if convention not in CONVENTIONS:
        raise UnknownNameError("DH convention", convention, CONVENTIONS)
    kinds = _kinds(joints, n)
    shift = as_vector(np.zeros(n) if offsets is None else offsets, "offsets", n)
    bounds = _limits(limits, n)
    speeds = np.full(n, np.inf) if velocity_limits is None else velocity_bounds(velocity_limits, n)
    reversed_ = _flips(flip, n)
    names = tuple(joint_names) if joint_names is not None else tuple(f"q{i + 1}" for i in range(n))
    if len(names) != n:
        raise InputError(f"joint_names must name the {n} joints, got {len(names)}")
    specs, carry = [], np.eye(4)
    for i, (a, alpha, d, theta) in enumerate(rows):
        if kinds[i] == "R":
            theta = theta + shift[i]
        else:
            d = d + shift[i]
        before, after = _split(a, alpha, d, theta, kinds[i], convention)
        axis = -Z_AXIS if reversed_[i] else Z_AXIS  # −q about z is q about −z
        specs.append(
            JointSpec(names[i], kinds[i], carry @ before, axis, *bounds[i], float(speeds[i]))
        )
        carry = after
    end = carry if tip is None else carry @ as_transform(tip, "tip")
    return SerialChain(specs, tip=end, base=base, task=task, name=name)


def _split(
    a: float, alpha: float, d: float, theta: float, kind: JointKind, convention: str
) -> tuple[FloatArray, FloatArray]:
    """The row's transform at ``q = 0`` as ``before @ after``, cut where the joint moves."""
    factors = {
        "Rz": _snap(transform(rpy=(0.0, 0.0, theta))),
        "Tz": transform(xyz=(0.0, 0.0, d)),
        "Tx": transform(xyz=(a, 0.0, 0.0)),
        "Rx": _snap(transform(rpy=(alpha, 0.0, 0.0))),
    }
    order = ("Rz", "Tz", "Tx", "Rx") if convention == "standard" else ("Rx", "Tx", "Rz", "Tz")
    cut = order.index("Rz" if kind == "R" else "Tz") + 1
    before = reduce(np.matmul, [factors[f] for f in order[:cut]], np.eye(4))
    after = reduce(np.matmul, [factors[f] for f in order[cut:]], np.eye(4))
    return before, after


def _table(table: ArrayLike) -> FloatArray:
    rows = as_float_array(table, "table")
    if rows.ndim != 2 or rows.shape[1] != 4 or rows.shape[0] == 0:
        raise InputError(
            f"table must have shape (n, 4), rows (a, alpha, d, theta), got {rows.shape}"
        )
    return rows


def _flips(flip: Sequence[bool] | None, n: int) -> tuple[bool, ...]:
    if flip is None:
        return (False,) * n
    values = list(flip) if isinstance(flip, list | tuple) else None
    if values is None or len(values) != n or not all(isinstance(v, bool) for v in values):
        raise InputError(f"flip must be {n} booleans, one per table row, got {flip!r}")
    return tuple(values)


def _kinds(joints: str | Sequence[str] | None, n: int) -> tuple[JointKind, ...]:
    letters = ["R"] * n if joints is None else [str(j).upper() for j in joints]
    if len(letters) != n or any(c not in ("R", "P") for c in letters):
        raise InputError(
            f"joints must give 'R' or 'P' for each of the {n} table rows, got {joints!r}"
        )
    return tuple("R" if c == "R" else "P" for c in letters)


def _limits(limits: ArrayLike | None, n: int) -> list[tuple[float, float]]:
    if limits is None:
        return [(-np.inf, np.inf)] * n
    try:
        bounds = np.asarray(limits, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"limits must be numbers, got {limits!r}") from None
    if bounds.shape != (n, 2) or np.isnan(bounds).any():
        raise InputError(f"limits must have shape ({n}, 2), (lower, upper) per joint")
    return [(float(lo), float(hi)) for lo, hi in bounds]


def _snap(T: FloatArray) -> FloatArray:
    """Round entries within 1e-15 of −1, 0 or 1 to those values (``cos(π/2) → 0``)."""
    nearest = np.round(T)
    return np.where(np.abs(T - nearest) < 1e-15, nearest, T)
