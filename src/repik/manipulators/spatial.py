"""Spatial serial chains of revolute and prismatic joints with URDF semantics.

Frames. The world frame is the chain's base frame moved by ``base``. Joint ``i``
(a :class:`~repik.manipulators.joints.JointSpec`) sits at ``F_i = T_{i−1} origin_i``
and moves about (revolute, rad) or along (prismatic, m) its ``axis`` given in
``F_i``: ``T_i = F_i M_i(q_i)``, ``T_0 = base``. The tip is ``T = T_n tip``.

Jacobian. With world axes ``a_j = R(F_j) axis_j``, joint origins ``o_j`` and tip
position ``p``, column ``j`` of the geometric Jacobian is the world-aligned twist
``[v; ω]`` of the tip origin: ``[a_j × (p − o_j); a_j]`` (revolute) or ``[a_j; 0]``
(prismatic). Its derivative follows from ``∂a_j/∂q_k = [R_k][k < j] a_k × a_j``,
``∂o_j/∂q_k = [k < j] ([R_k] a_k × (o_j − o_k) + [P_k] a_k)`` and ``∂p/∂q_k = v_k``;
by the Jacobi identity these reduce to

- ``k < j``: ``∂J_j/∂q_k = [R_k] a_k × J_j`` (joint ``k`` turns column ``j`` rigidly);
- ``k ≥ j``: ``∂v_j/∂q_k = [R_j] a_j × v_k``, ``∂ω_j/∂q_k = 0``.

The task (:mod:`repik.manipulators.tasks`) selects rows; angular rows are angular
velocities, not derivatives of the angular coordinates of ``fk``.

Mimic joints. With ``mimics`` (:class:`~repik.manipulators.coupling.Mimic`), the chain's
coordinates ``q ∈ Rⁿ`` are those of its actuated joints (the ones that mimic nothing),
every joint moves by ``q_all = C q + d``, and ``pose``, ``J`` and ``∂J/∂q`` are those
above at ``q_all`` by the chain rule of :mod:`repik.manipulators.coupling` (``J = J_all C``);
``joint_names``, ``joint_kinds`` and the limits are the actuated joints'.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from repik._symbolic import nice_constant
from repik._validation import FloatArray
from repik.errors import InputError
from repik.manipulators.base import Manipulator, SymbolicKinematics
from repik.manipulators.coupling import Coupling, Mimic
from repik.manipulators.joint_limits import JointLimits
from repik.manipulators.joints import JointSpec, as_transform
from repik.manipulators.links import LinkFrame
from repik.manipulators.tasks import TaskSelection, skew, symbolic_rotation_vector

_Frames = tuple[FloatArray, FloatArray, FloatArray]


class SerialChain(Manipulator):
    """A spatial chain of ``n`` moving joints; see the module docstring for frames.

    Parameters
    ----------
    joints:
        The moving joints from base to tip (fixed joints folded into their origins),
        mimic joints included.
    tip, base:
        Fixed 4×4 transforms after the last joint and before the first one.
    task:
        ``"pose"``, ``"position"`` or a selection of ``x, y, z, wx, wy, wz``.
    mimics:
        Joints of ``joints`` that follow another one, ``q_j = a q_i + b``; ``coupling``
        is then their :class:`~repik.manipulators.coupling.Coupling` (else ``None``).
    links:
        The links that ride on the chain (:class:`~repik.manipulators.links.LinkFrame`,
        from a URDF), for drawing: :meth:`link_poses`.
    """

    def __init__(
        self,
        joints: Sequence[JointSpec],
        *,
        tip: ArrayLike | None = None,
        base: ArrayLike | None = None,
        task: str | Sequence[str] = "pose",
        name: str = "chain",
        mimics: Sequence[Mimic] = (),
        links: Sequence[LinkFrame] = (),
    ) -> None:
        if isinstance(joints, JointSpec) or not all(isinstance(j, JointSpec) for j in joints):
            raise InputError("joints must be a sequence of JointSpec")
        self.joints = tuple(joints)
        names = tuple(j.name for j in self.joints)
        if len(set(names)) != len(names):
            raise InputError(f"joint names must be distinct, got {list(names)!r}")
        self.tip = as_transform(np.eye(4) if tip is None else tip, "tip")
        self.base = as_transform(np.eye(4) if base is None else base, "base")
        self.task = TaskSelection.parse(task)
        self.name = name
        self.links = tuple(links)
        frames = len(self.joints) + 1
        for link in self.links:
            if not 0 <= link.frame < frames:
                raise InputError(
                    f"{name}: link {link.link!r} rides on frame {link.frame}; the chain has "
                    f"frames 0 … {frames - 1}"
                )
        self.coupling = Coupling.build(self.joints, mimics) if len(mimics) else None
        free = range(len(names)) if self.coupling is None else self.coupling.actuated
        self.joint_names = tuple(names[i] for i in free)
        self.joint_kinds = tuple(self.joints[i].kind for i in free)
        self.task_names = self.task.names
        self.position_dim = self.task.position_dim
        if self.n <= self.m:
            raise InputError(
                f"{name}: a {self.m}-D task ({self.task.label}) needs more than {self.m} "
                f"joints to be redundant, got {self.n}"
            )
        if self.coupling is None:
            self.lower = np.array([j.lower for j in self.joints])
            self.upper = np.array([j.upper for j in self.joints])
            self._velocity = np.array([j.velocity for j in self.joints])
        else:
            c = self.coupling
            self.lower, self.upper, self._velocity = c.lower, c.upper, c.velocity
        self._revolute = np.array([j.kind == "R" for j in self.joints])
        # Per-joint constants of M_i(q_i): the axis a, [a]× and a aᵀ, stacked (N, …).
        self._axes = np.stack([j.axis for j in self.joints])
        self._skews = np.stack([skew(j.axis) for j in self.joints])
        self._outers = np.stack([np.outer(j.axis, j.axis) for j in self.joints])
        self._rows = list(self.task.rows)

    def default_limits(self) -> JointLimits:
        """The joints' own position and speed limits (with mimics: intersected)."""
        return JointLimits(np.stack([self.lower, self.upper], axis=-1), self._velocity)

    # --- numeric kinematics ----------------------------------------------------------

    def pose(self, q: ArrayLike) -> FloatArray:
        """Tip pose ``base ∏ origin_i M_i(q_i) tip``: ``(..., n) → (..., 4, 4)``."""
        return self._tip(self._all(self.check_q(q)))

    def skeleton(self, q: ArrayLike) -> FloatArray:
        """The arm as a polyline, for drawing: the base origin, the joint origins ``o_1 … o_n``
        and the tip position, in world coordinates: ``(..., n) → (..., N + 2, 3)`` (m), ``N``
        the moving joints (the mimic joints of a coupling included)."""
        q = self.check_q(q)
        _, origins, tip = self._frames(self._all(q))
        base = np.broadcast_to(self.base[:3, 3], (*q.shape[:-1], 1, 3))
        return np.concatenate([base, origins, tip[..., None, :3, 3]], axis=-2)

    def frames(self, q: ArrayLike) -> FloatArray:
        """The world pose of every chain frame: ``T_0 = base`` and ``T_i = F_i M_i(q_i)``
        after each moving joint ``i`` (mimic joints included): ``(..., n) → (..., N + 1,
        4, 4)``; the child link of moving joint ``i`` has the pose ``T_i``."""
        q_all = self._all(self.check_q(q))
        T = np.broadcast_to(self.base, (*q_all.shape[:-1], 4, 4))
        M = self._motions(q_all)
        poses = [T]
        for i, joint in enumerate(self.joints):
            T = (T @ joint.origin) @ M[..., i, :, :]
            poses.append(T)
        return np.stack(poses, axis=-3)

    def link_poses(self, q: ArrayLike) -> FloatArray:
        """The world pose of each of :attr:`links`, ``frames(q)[..., frame] @ offset``:
        ``(..., n) → (..., L, 4, 4)``."""
        T = self.frames(q)
        if not self.links:
            return np.zeros((*T.shape[:-3], 0, 4, 4))
        index = [link.frame for link in self.links]
        offsets = np.stack([link.offset for link in self.links])
        return T[..., index, :, :] @ offsets

    def geometric_jacobian(self, q: ArrayLike) -> FloatArray:
        """All six twist rows ``[v; ω]``: ``(..., n) → (..., 6, n)``."""
        return self._full_jacobian(self.check_q(q))

    def geometric_jacobian_derivative(self, q: ArrayLike) -> FloatArray:
        """``∂J_ij/∂q_k`` of all six rows: ``(..., n) → (..., 6, n, n)``."""
        return self._full_jacobian_derivative(self.check_q(q))

    def _all(self, q: FloatArray) -> FloatArray:
        """Every joint's coordinate ``q_all = C q + d``: ``(..., n) → (..., N)``."""
        return q if self.coupling is None else self.coupling.expand(q)

    def _frames(self, q: FloatArray) -> _Frames:
        """At every joint's coordinate ``q (..., N)``: world axes ``a`` (..., N, 3), joint
        origins ``o`` (..., N, 3), tip pose (..., 4, 4)."""
        T = np.broadcast_to(self.base, (*q.shape[:-1], 4, 4))
        M = self._motions(q)
        axes, origins = [], []
        for i, joint in enumerate(self.joints):
            F = T @ joint.origin
            axes.append(F[..., :3, :3] @ joint.axis)
            origins.append(F[..., :3, 3])
            T = F @ M[..., i, :, :]
        return np.stack(axes, axis=-2), np.stack(origins, axis=-2), T @ self.tip

    def _motions(self, q: FloatArray) -> FloatArray:
        """Every joint's ``M_i(q_i)``: ``cos q I + sin q [a]× + (1 − cos q) a aᵀ`` (revolute)
        or the translation ``q a`` (prismatic): ``(..., N) → (..., N, 4, 4)``."""
        c, s = np.cos(q)[..., None, None], np.sin(q)[..., None, None]
        R = c * np.eye(3) + s * self._skews + (1.0 - c) * self._outers
        M = np.zeros((*q.shape, 4, 4))
        M[..., :3, :3] = np.where(self._revolute[:, None, None], R, np.eye(3))
        M[..., :3, 3] = np.where(self._revolute[:, None], 0.0, q[..., None] * self._axes)
        M[..., 3, 3] = 1.0
        return M

    def _tip(self, q: FloatArray) -> FloatArray:
        """The tip pose alone at every joint's coordinate ``q (..., N)``: ``(..., 4, 4)``,
        the same products in the same order as :meth:`_frames`' (so the same bits),
        without its axes and origins."""
        T = np.broadcast_to(self.base, (*q.shape[:-1], 4, 4))
        M = self._motions(q)
        for i, joint in enumerate(self.joints):
            T = (T @ joint.origin) @ M[..., i, :, :]
        return np.asarray(T @ self.tip)

    def _columns(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Axes ``a``, twist columns ``v``, ``ω``, each ``(..., N, 3)``, at ``q (..., N)``."""
        a, o, T = self._frames(q)
        rev = self._revolute[:, None]
        v = np.where(rev, np.cross(a, T[..., None, :3, 3] - o), a)
        w = np.where(rev, a, 0.0)
        return a, v, w

    def _full_jacobian(self, q: FloatArray) -> FloatArray:
        return self._stack_jacobian(*self._columns(self._all(q)))

    def _full_jacobian_derivative(self, q: FloatArray) -> FloatArray:
        return self._stack_jacobian_derivative(*self._columns(self._all(q)))

    def _stack_jacobian(self, a: FloatArray, v: FloatArray, w: FloatArray) -> FloatArray:
        """The six twist rows from the columns of :meth:`_columns`: ``(..., 6, n)``."""
        J = np.swapaxes(np.concatenate([v, w], axis=-1), -1, -2)
        return J if self.coupling is None else self.coupling.jacobian(J)

    def _stack_jacobian_derivative(
        self, a: FloatArray, v: FloatArray, w: FloatArray
    ) -> FloatArray:
        """``∂J/∂q`` of the six rows from the columns of :meth:`_columns`: ``(..., 6, n, n)``."""
        n = len(self.joints)
        Cv = np.cross(a[..., :, None, :], v[..., None, :, :])  # [x, y] = a_x × v_y
        Cw = np.cross(a[..., :, None, :], w[..., None, :, :])
        j, k = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        before = ((k < j) & self._revolute[k])[..., None]  # joint k turns column j
        after = ((k >= j) & self._revolute[j])[..., None]  # column j sees p move
        dv = np.where(before, np.swapaxes(Cv, -2, -3), 0.0) + np.where(after, Cv, 0.0)
        dw = np.where(before, np.swapaxes(Cw, -2, -3), 0.0)
        H = np.moveaxis(np.concatenate([dv, dw], axis=-1), -1, -3)  # (..., 6, j, k)
        return H if self.coupling is None else self.coupling.jacobian_derivative(H)

    def _fk(self, q: FloatArray) -> FloatArray:
        return self.task.coordinates(self._tip(self._all(q)))

    def _jacobian(self, q: FloatArray) -> FloatArray:
        return self._full_jacobian(q)[..., self._rows, :]

    def _jacobian_derivative(self, q: FloatArray) -> FloatArray:
        return self._full_jacobian_derivative(q)[..., self._rows, :, :]

    def _jacobian_pair(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``J`` and ``∂J/∂q`` from one evaluation of the frames."""
        columns = self._columns(self._all(q))
        J = self._stack_jacobian(*columns)[..., self._rows, :]
        return J, self._stack_jacobian_derivative(*columns)[..., self._rows, :, :]

    def _task_error(self, q: FloatArray, x_desired: FloatArray) -> FloatArray:
        return self.task.error(self._tip(self._all(q)), x_desired)

    # --- symbolic kinematics ---------------------------------------------------------

    def symbolic(self) -> SymbolicKinematics:
        """``f`` and ``J`` as SymPy matrices from the same joint specs (built lazily).

        ``f``'s angular entries are the rotation vector on its ``0 < θ < π`` branch.
        ``J`` is the symbolic *geometric* Jacobian (the module's formula), whose
        angular rows are angular velocities: for them ``J ≠ ∂f/∂q``. No
        simplification is attempted; keep symbolic work to short chains.
        """
        return self._symbolic_kinematics

    @cached_property
    def _symbolic_kinematics(self) -> SymbolicKinematics:
        J = self._symbolic_chain[1][list(self.task.rows), :]
        return SymbolicKinematics(q=self.symbols, f=self._symbolic_fk(), J=J)

    def _symbolic_fk(self) -> sp.Matrix:
        T, _ = self._symbolic_chain
        coordinates = T[:3, 3]
        if self.m > self.position_dim:
            coordinates = coordinates.col_join(symbolic_rotation_vector(T[:3, :3]))
        return sp.Matrix([coordinates[i] for i in self.task.rows])

    @cached_property
    def _symbolic_chain(self) -> tuple[sp.Matrix, sp.Matrix]:
        """The tip pose (4×4) and the 6×n geometric Jacobian in ``q1 … qn``."""
        T = _exact(self.base)
        axes, origins = [], []
        coupled = self.coupling
        coordinates = self.symbols if coupled is None else coupled.symbolic(self.symbols)
        for joint, q in zip(self.joints, coordinates, strict=True):
            F = T * _exact(joint.origin)
            axes.append(F[:3, :3] * _exact(joint.axis))
            origins.append(F[:3, 3])
            T = F * _symbolic_motion(joint, q)
        T = T * _exact(self.tip)
        p = T[:3, 3]
        columns = [
            a.cross(p - o).col_join(a) if kind == "R" else a.col_join(sp.zeros(3, 1))
            for a, o, kind in zip(axes, origins, (j.kind for j in self.joints), strict=True)
        ]
        J = sp.Matrix.hstack(*columns)
        return T, J if coupled is None else J * coupled.symbolic_matrix()

    def __repr__(self) -> str:
        kinds, task = "".join(self.joint_kinds), self.task.label
        return f"<SerialChain {self.name!r}: {kinds}, task={task}, n={self.n}, m={self.m}>"


def _symbolic_motion(joint: JointSpec, q: sp.Expr) -> sp.Matrix:
    """``M(q)`` of :meth:`SerialChain._motions` in SymPy, with the axis as exact constants
    where possible."""
    a = _exact(joint.axis)
    M = sp.eye(4)
    if joint.kind == "P":
        M[:3, 3] = q * a
        return M
    K = sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    M[:3, :3] = sp.cos(q) * sp.eye(3) + sp.sin(q) * K + (1 - sp.cos(q)) * (a * a.T)
    return M


def _exact(values: FloatArray) -> sp.Matrix:
    """A numeric vector or matrix as SymPy constants (rationals and π-multiples where exact)."""
    array = np.atleast_2d(values)
    matrix = sp.Matrix([[nice_constant(float(x)) for x in row] for row in array])
    return matrix.T if np.ndim(values) == 1 else matrix
