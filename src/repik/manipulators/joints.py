"""Joint descriptions shared by every spatial source (URDF files, DH tables, built-ins).

A :class:`JointSpec` follows URDF semantics: the joint frame is the parent frame moved
by the fixed ``origin`` transform (URDF ``<origin xyz rpy>``), then the joint moves
about (revolute, rad) or along (prismatic, m) the unit ``axis`` given in that frame.
Fixed joints are folded into the ``origin`` of the next moving joint or into the
chain's tip transform, so a chain is a sequence of moving joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_float_array, as_vector
from repik.errors import InputError
from repik.manipulators.base import JointKind


@dataclass(frozen=True)
class JointSpec:
    """One moving joint: ``name``, ``kind`` (``"R"``/``"P"``), ``origin`` (4×4), ``axis`` (3,),
    limits ``lower ≤ q ≤ upper`` (``±inf`` when unlimited) and the speed limit
    ``|q̇| ≤ velocity`` (rad/s or m/s; ``inf`` when unknown)."""

    name: str
    kind: JointKind
    origin: FloatArray
    axis: FloatArray
    lower: float = -np.inf
    upper: float = np.inf
    velocity: float = np.inf

    def __post_init__(self) -> None:
        if self.kind not in ("R", "P"):
            raise InputError(f"joint {self.name!r}: kind must be 'R' or 'P', got {self.kind!r}")
        object.__setattr__(
            self, "origin", as_transform(self.origin, f"joint {self.name!r} origin")
        )
        axis = as_vector(self.axis, f"joint {self.name!r} axis", 3)
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise InputError(f"joint {self.name!r}: axis must be nonzero")
        object.__setattr__(self, "axis", axis / norm)
        if not self.lower <= self.upper:
            raise InputError(f"joint {self.name!r}: lower limit above upper limit")
        if not self.velocity > 0:
            raise InputError(f"joint {self.name!r}: velocity limit must be > 0")


def rpy_matrix(rpy: ArrayLike) -> FloatArray:
    """URDF roll–pitch–yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, fixed axes."""
    roll, pitch, yaw = as_vector(rpy, "rpy", 3)
    cr, sr, cp, sp_, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp_ * sr - sy * cr, cy * sp_ * cr + sy * sr],
            [sy * cp, sy * sp_ * sr + cy * cr, sy * sp_ * cr - cy * sr],
            [-sp_, cp * sr, cp * cr],
        ]
    )


def transform(xyz: ArrayLike = (0.0, 0.0, 0.0), rpy: ArrayLike = (0.0, 0.0, 0.0)) -> FloatArray:
    """The 4×4 homogeneous transform of a URDF ``<origin xyz rpy>``."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy)
    T[:3, 3] = as_vector(xyz, "xyz", 3)
    return T


def as_transform(value: ArrayLike, name: str) -> FloatArray:
    """``value`` checked as a rigid 4×4 homogeneous transform."""
    T = as_float_array(value, name)
    if T.shape != (4, 4):
        raise InputError(f"{name} must be a 4×4 transform, got shape {T.shape}")
    R = T[:3, :3]
    if not (np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0):
        raise InputError(f"{name}: the rotation block is not a rotation matrix")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise InputError(f"{name}: the last row must be [0, 0, 0, 1]")
    return T
