"""The arrays of a chain that the compiled kernels read: one source of truth, the model.

:func:`chain_model` turns a :class:`~repik.manipulators.SerialChain` (built-in, URDF or
DH) or a :class:`~repik.manipulators.PlanarChain` into a :class:`ChainModel`, the
same chain with every joint *z-aligned*: a joint about/along the unit axis ``a`` is
``M(q) = R_a Rz(q) R_aᵀ`` (or ``R_a Tz(q) R_aᵀ``) with ``R_a e_z = a``, and the constant
``R_a``, ``R_aᵀ`` are folded into the neighbouring fixed transforms. The base is
folded into the first origin, so the tip pose is ``O_0 M_0(q_0) O_1 … M_{n−1} O_n``.

A planar chain is the spatial chain in the ``xy``-plane of its module docstring:
revolute joints about ``z``, prismatic joints along the heading, the pose task's ``φ``
row being ``ω_z``.

A spatial chain with mimic joints (:mod:`repik.manipulators.coupling`) has no model:
the kernels drive every joint by its own coordinate, so :func:`chain_model` gives
``None`` (and :func:`unsupported` the reason) and callers keep the NumPy path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik.manipulators.base import Manipulator
from repik.manipulators.planar import PlanarChain
from repik.manipulators.spatial import SerialChain

IntArray = NDArray[np.int64]
_E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class ChainModel:
    """A z-aligned chain: ``geo (n+1, 12)`` the origins ``O_0 … O_n`` as 3×4 row-major
    transforms (``O_n`` the tip), ``prismatic (n,)`` 0/1, ``rows (m,)`` the task's
    indices into the twist ``[v; ω]``."""

    geo: FloatArray
    prismatic: IntArray
    rows: IntArray

    @property
    def n(self) -> int:
        return int(self.prismatic.shape[0])

    @property
    def m(self) -> int:
        return int(self.rows.shape[0])


def unsupported(manipulator: Manipulator) -> str | None:
    """Why :func:`chain_model` has no model of ``manipulator`` (one line), or ``None``."""
    if isinstance(manipulator, SerialChain) and manipulator.coupling is not None:
        return f"{manipulator.name} has mimic joints, which the compiled kernels do not model"
    if isinstance(manipulator, SerialChain | PlanarChain):
        return None
    return f"{type(manipulator).__name__} arms have no compiled model"


def chain_model(manipulator: Manipulator) -> ChainModel | None:
    """The :class:`ChainModel` of a spatial or planar chain; ``None`` for other kinds and
    for chains with mimic joints (:func:`unsupported`)."""
    if unsupported(manipulator) is not None:
        return None
    if isinstance(manipulator, SerialChain):
        origins = [joint.origin for joint in manipulator.joints]
        origins[0] = manipulator.base @ origins[0]
        axes = [joint.axis for joint in manipulator.joints]
        kinds = manipulator.joint_kinds
        return _z_aligned(origins, axes, manipulator.tip, kinds, manipulator.task.rows)
    if isinstance(manipulator, PlanarChain):
        return _planar(manipulator)
    return None


def _z_aligned(
    origins: list[FloatArray],
    axes: list[FloatArray],
    tip: FloatArray,
    kinds: tuple[str, ...],
    rows: tuple[int, ...],
) -> ChainModel:
    geo = []
    undo = np.eye(4)  # R_aᵀ of the previous joint
    for origin, axis in zip(origins, axes, strict=True):
        R_a = np.eye(4)
        R_a[:3, :3] = _rotation_to(axis)
        geo.append(undo @ origin @ R_a)
        undo = R_a.T
    geo.append(undo @ tip)
    return ChainModel(
        geo=np.ascontiguousarray(np.stack(geo)[:, :3, :].reshape(len(geo), 12)),
        prismatic=np.array([k == "P" for k in kinds], dtype=np.int64),
        rows=np.array(rows, dtype=np.int64),
    )


def _rotation_to(a: FloatArray) -> FloatArray:
    """A rotation ``R`` with ``R e_z = a`` (unit ``a``); the identity when ``a = e_z``."""
    if np.array_equal(a, _E_Z):
        return np.eye(3)
    if np.array_equal(a, -_E_Z):
        return np.diag([1.0, -1.0, -1.0])
    k = np.cross(_E_Z, a)  # sin θ times the rotation axis
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    R = np.eye(3) + K + K @ K / (1.0 + a[2])  # Rodrigues with cos θ = a_z
    nearest = np.round(R)
    snapped: FloatArray = np.where(np.abs(R - nearest) < 1e-15, nearest, R)
    return snapped


def _planar(chain: PlanarChain) -> ChainModel:
    """Revolute: ``O_j = carry Rz(offset_j)``, then ``carry = Tx(l_j)``; prismatic:
    ``O_j = carry Rz(offset_j) Tx(l_j)`` sliding along the heading ``x``, ``carry = I``."""
    origins, axes = [], []
    carry = np.eye(4)
    for kind, length, offset in zip(chain.joint_kinds, chain.lengths, chain.offsets, strict=True):
        turn = np.eye(4)
        c, s = _snap(np.cos(offset)), _snap(np.sin(offset))
        turn[:2, :2] = [[c, -s], [s, c]]
        slide = np.eye(4)
        slide[0, 3] = length
        if kind == "R":
            origins.append(carry @ turn)
            axes.append(_E_Z)
            carry = slide
        else:
            origins.append(carry @ turn @ slide)
            axes.append(np.array([1.0, 0.0, 0.0]))
            carry = np.eye(4)
    rows = (0, 1, 5) if chain.task == "pose" else (0, 1)
    return _z_aligned(origins, axes, carry, chain.joint_kinds, rows)


def _snap(x: float) -> float:
    nearest = float(np.round(x))
    return nearest if abs(x - nearest) < 1e-15 else float(x)
