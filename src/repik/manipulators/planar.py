"""Planar serial chains of revolute and prismatic joints, and the paper's PPR arm.

Frames. The chain starts at the origin heading along ``+x``. Joint ``i`` first turns
the heading by a fixed ``offset_i``; a revolute joint then turns it by ``q_i``. Link
``i`` follows along the new heading with length ``l_i`` for a revolute joint and
``l_i + q_i`` for a prismatic joint (a prismatic joint slides along its heading).
With headings ``φ_i = Σ_{j≤i} (offset_j + [R_j] q_j)`` and segment lengths ``s_i``,
the tip is ``p = Σ_i s_i (cos φ_i, sin φ_i)``; the pose task adds ``φ = φ_n``.

The PPR arm of eqs. (17)–(18) is ``"PPR"`` with lengths ``(0, 0, 1)`` and offsets
``(0, π/2, −π/2)``: ``x = d₁ + cos θ₃, y = d₂ + sin θ₃``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, cast

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import nice_constant
from repik._validation import FloatArray, as_vector
from repik.errors import InputError, UnknownNameError
from repik.manipulators.base import JointKind, Manipulator

Task = Literal["position", "pose"]
TASKS: dict[str, tuple[str, ...]] = {"position": ("x", "y"), "pose": ("x", "y", "phi")}


class PlanarChain(Manipulator):
    """A planar serial chain; see the module docstring for frames and units.

    Parameters
    ----------
    joints:
        One letter per joint, ``"R"`` (revolute, rad) or ``"P"`` (prismatic, m).
    lengths:
        Link lengths in metres, one per joint.
    offsets:
        Fixed heading offsets in radians applied before each joint (default zeros).
    task:
        ``"position"`` (``x, y``) or ``"pose"`` (``x, y, φ``).
    """

    def __init__(
        self,
        joints: str,
        lengths: Sequence[float],
        offsets: Sequence[float] | None = None,
        task: str = "position",
        *,
        joint_names: Sequence[str] | None = None,
        name: str | None = None,
    ) -> None:
        kinds = _parse_joints(joints)
        n = len(kinds)
        if task not in TASKS:
            raise UnknownNameError("task", task, TASKS)
        self.lengths = as_vector(lengths, "lengths", n)
        self.offsets = as_vector(np.zeros(n) if offsets is None else offsets, "offsets", n)
        self.joint_kinds = kinds
        self.task = cast(Task, task)
        self.task_names = TASKS[task]
        self.position_dim = 2
        if n <= len(self.task_names):
            raise InputError(
                f"joints {joints!r}: a {task} task needs more than {len(self.task_names)} "
                f"joints to be redundant, got {n}"
            )
        names = (
            tuple(joint_names) if joint_names is not None else tuple(f"q{i + 1}" for i in range(n))
        )
        if len(names) != n or len(set(names)) != n:
            raise InputError(f"joint_names must be {n} distinct names, got {names!r}")
        self.joint_names = names
        self.name = name if name is not None else f"planar-{''.join(kinds)}"
        self._revolute = np.array([k == "R" for k in kinds])
        self._prismatic = ~self._revolute
        self._offset_turns = _snap(np.cos(self.offsets)) + 1j * _snap(np.sin(self.offsets))

    def _geometry(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Headings φ (..., n), segment lengths s (..., n), unit headings e (..., n, 2)."""
        joint_angle = np.where(self._revolute, q, 0.0)
        phi = np.cumsum(self.offsets + joint_angle, axis=-1)
        seg = self.lengths + np.where(self._prismatic, q, 0.0)
        # Headings as products of unit complex numbers, so that offsets of multiples of
        # π/2 (the PPR arm) give exact zeros in J rather than cos(π/2) ≈ 6e-17.
        turn = np.cumprod(self._offset_turns * np.exp(1j * joint_angle), axis=-1)
        e = np.stack([turn.real, turn.imag], axis=-1)
        return phi, seg, e

    def skeleton(self, q: ArrayLike) -> FloatArray:
        """The arm as a polyline in the plane ``z = 0``, for drawing: the base (the
        origin), the joint origins ``o_1 … o_n`` (``o_1`` at the base, ``o_(i+1) = o_i +
        s_i e_i``) and the tip ``p``: ``(..., n) → (..., n + 2, 3)`` (m), the layout of
        :meth:`repik.manipulators.spatial.SerialChain.skeleton`."""
        q = self.check_q(q)
        _, seg, e = self._geometry(q)
        steps = seg[..., None] * e  # (..., n, 2)
        ends = np.cumsum(steps, axis=-2)
        zero = np.zeros((*q.shape[:-1], 2, 2))
        points = np.concatenate([zero, ends], axis=-2)  # base, o_1 = base, o_2 … o_n, tip
        return np.concatenate([points, np.zeros((*points.shape[:-1], 1))], axis=-1)

    def _fk(self, q: FloatArray) -> FloatArray:
        phi, seg, e = self._geometry(q)
        p: FloatArray = np.einsum("...i,...id->...d", seg, e)
        if self.task == "pose":
            return np.concatenate([p, phi[..., -1:]], axis=-1)
        return p

    def _jacobian(self, q: FloatArray) -> FloatArray:
        _, seg, e = self._geometry(q)
        return self._jacobian_of(seg, e)

    def _jacobian_derivative(self, q: FloatArray) -> FloatArray:
        _, seg, e = self._geometry(q)
        return self._jacobian_derivative_of(seg, e)

    def _jacobian_pair(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``J`` and ``∂J/∂q`` from one evaluation of the geometry."""
        _, seg, e = self._geometry(q)
        return self._jacobian_of(seg, e), self._jacobian_derivative_of(seg, e)

    def _jacobian_of(self, seg: FloatArray, e: FloatArray) -> FloatArray:
        """``J`` from the segment lengths and unit headings of :meth:`_geometry`."""
        e_perp = np.stack([-e[..., 1], e[..., 0]], axis=-1)
        # Column k of a revolute joint: Σ_{i≥k} s_i e⊥_i; of a prismatic joint: e_k.
        tail = _reverse_cumsum(seg[..., None] * e_perp)
        columns = np.where(self._revolute[:, None], tail, e)  # (..., n, 2)
        J = np.swapaxes(columns, -1, -2)
        if self.task == "pose":
            row = np.broadcast_to(self._revolute.astype(np.float64), (*seg.shape[:-1], 1, self.n))
            J = np.concatenate([J, row], axis=-2)
        return J

    def _jacobian_derivative_of(self, seg: FloatArray, e: FloatArray) -> FloatArray:
        """``∂J/∂q`` from the segment lengths and unit headings of :meth:`_geometry`."""
        n = self.n
        e_perp = np.stack([-e[..., 1], e[..., 0]], axis=-1)
        tail_e = _reverse_cumsum(seg[..., None] * e)  # T_j = Σ_{i≥j} s_i e_i
        k, l = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        rev_l = self._revolute[l][..., None]
        pri_l = self._prismatic[l][..., None]
        # Revolute column k: ∂/∂q_l = [P_l][l≥k] e⊥_l − [R_l] T_max(k,l)
        d_rev = np.where(pri_l & (l >= k)[..., None], e_perp[..., l, :], 0.0)
        d_rev = d_rev - np.where(rev_l, tail_e[..., np.maximum(k, l), :], 0.0)
        # Prismatic column k: ∂e_k/∂q_l = [R_l][l≤k] e⊥_k
        d_pri = np.where(rev_l & (l <= k)[..., None], e_perp[..., k, :], 0.0)
        d = np.where(self._revolute[k][..., None], d_rev, d_pri)  # (..., k, l, 2)
        dJ = np.moveaxis(d, -1, -3)  # (..., 2, n, n)
        if self.task == "pose":
            dJ = np.concatenate([dJ, np.zeros((*seg.shape[:-1], 1, n, n))], axis=-3)
        return dJ

    def _symbolic_fk(self) -> sp.Matrix:
        q = self.symbols
        heading = sp.Integer(0)
        x = sp.Integer(0)
        y = sp.Integer(0)
        for i, kind in enumerate(self.joint_kinds):
            heading = heading + nice_constant(float(self.offsets[i]))
            heading = heading + q[i] if kind == "R" else heading
            length = nice_constant(float(self.lengths[i]))
            seg = length + q[i] if kind == "P" else length
            x += seg * sp.cos(heading)
            y += seg * sp.sin(heading)
        rows = [x, y, heading] if self.task == "pose" else [x, y]
        return sp.Matrix(rows)

    def __repr__(self) -> str:
        return (
            f"PlanarChain({''.join(self.joint_kinds)!r}, lengths={self.lengths.tolist()}, "
            f"offsets={self.offsets.tolist()}, task={self.task!r})"
        )


def ppr_arm() -> PlanarChain:
    """The paper's arm: prismatic ``d₁`` along x, prismatic ``d₂`` along y, a 1 m link ``θ₃``.

    ``x = d₁ + cos θ₃``, ``y = d₂ + sin θ₃`` (eq. (17)),
    ``J = [[1, 0, −sin θ₃], [0, 1, cos θ₃]]`` (eq. (18)).
    """
    return PlanarChain(
        "PPR",
        lengths=(0.0, 0.0, 1.0),
        offsets=(0.0, np.pi / 2, -np.pi / 2),
        joint_names=("d1", "d2", "theta3"),
        name="ppr",
    )


def _parse_joints(joints: str) -> tuple[JointKind, ...]:
    if not isinstance(joints, str) or not joints:
        raise InputError(f"joints must be a non-empty string of 'R' and 'P', got {joints!r}")
    bad = sorted(set(joints.upper()) - {"R", "P"})
    if bad:
        raise InputError(f"joints {joints!r}: unknown joint letter(s) {bad}; valid: 'R', 'P'")
    return tuple(cast(JointKind, c) for c in joints.upper())


def _reverse_cumsum(a: FloatArray) -> FloatArray:
    """``out[..., j, :] = Σ_{i≥j} a[..., i, :]`` along axis −2."""
    return np.flip(np.cumsum(np.flip(a, axis=-2), axis=-2), axis=-2)


def _snap(values: FloatArray) -> FloatArray:
    """Round entries within 1e-15 of −1, 0 or 1 to those values."""
    nearest = np.round(values)
    return np.where(np.abs(values - nearest) < 1e-15, nearest, values)
