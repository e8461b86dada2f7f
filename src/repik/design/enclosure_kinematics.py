"""Affine enclosures of ``J(q)`` over boxes.

The same formulas as the arms' numeric kinematics, in the affine arithmetic of
:mod:`repik.design.affine`, so that the result encloses ``J(q)`` for every ``q`` of
each box:

- :class:`~repik.manipulators.planar.PlanarChain`: headings ``φ_i = Σ_{j≤i} (offset_j +
  [R_j] q_j)``, revolute column ``k`` ``Σ_{i≥k} s_i e⊥_i``, prismatic column ``e_k`` (the
  arm snaps ``cos``/``sin`` of offsets within 1e-15 of 0, ±1, which the enclosures'
  ``TRIG_SLACK`` covers);
- :class:`~repik.manipulators.spatial.SerialChain`: the frames ``T_i = F_i M_i(q_i)``
  and the columns ``[a_j × (p − o_j); a_j]`` (revolute) or ``[a_j; 0]`` (prismatic).

:func:`null_space_rows` gives, where it can, a matrix ``J'' = A(q)⁻¹ J`` with the same
null space that varies less over a box; the null vector of ``J`` is in
:mod:`repik.design.enclosure_null`.
"""

from __future__ import annotations

import numpy as np

from repik._validation import FloatArray
from repik.design.affine import EPS, AffineForm
from repik.design.affine import AffineForm as Jet
from repik.manipulators.base import Manipulator
from repik.manipulators.planar import PlanarChain
from repik.manipulators.spatial import SerialChain

Rows = list[list[Jet]]  # J as rows of scalar jets, each of the boxes' shape
ORTHOGONAL = 1e-3  # how far from a rotation (and a unit axis) the link-frame rows allow


def supports(manipulator: Manipulator) -> bool:
    """Whether :func:`jacobian_jets` knows this arm's kinematics (not a chain with mimic
    joints: these formulas drive every joint by its own coordinate)."""
    coupled = getattr(manipulator, "coupling", None) is not None
    return type(manipulator) in (PlanarChain, SerialChain) and not coupled


def jacobian_jets(manipulator: Manipulator, q: list[Jet]) -> Rows:
    """``J`` (m rows of n jets) over the boxes whose joints are ``q`` (:func:`variables`)."""
    if isinstance(manipulator, PlanarChain):
        return _planar(manipulator, q)
    assert isinstance(manipulator, SerialChain)
    return _serial(manipulator, q)


def _planar(arm: PlanarChain, q: list[Jet]) -> Rows:
    revolute = [k == "R" for k in arm.joint_kinds]
    zero = q[0] * 0.0
    heading, e, perp, seg = zero, [], [], []
    for i, rev in enumerate(revolute):
        heading = heading + float(arm.offsets[i])
        if rev:
            heading = heading + q[i]
        c, s = heading.cos(), heading.sin()
        e.append((c, s))
        perp.append((-s, c))
        seg.append(zero + float(arm.lengths[i]) if rev else q[i] + float(arm.lengths[i]))
    columns = []
    for k, rev in enumerate(revolute):
        if not rev:
            columns.append(list(e[k]))
            continue
        tail = [zero, zero]
        for i in range(k, arm.n):
            tail = [tail[a] + seg[i] * perp[i][a] for a in range(2)]
        columns.append(tail)
    rows = [[columns[k][a] for k in range(arm.n)] for a in range(2)]
    if arm.task == "pose":
        rows.append([zero + float(rev) for rev in revolute])
    return rows


def _serial(arm: SerialChain, q: list[Jet]) -> Rows:
    zero = q[0] * 0.0
    R: list[list[Jet]] = [[zero + float(arm.base[a, b]) for b in range(3)] for a in range(3)]
    t: list[Jet] = [zero + float(arm.base[a, 3]) for a in range(3)]
    axes, origins = [], []
    for i, joint in enumerate(arm.joints):
        R, t = _compose_constant(R, t, joint.origin)
        axes.append([_dot_constant(R[a], joint.axis) for a in range(3)])
        origins.append(t)
        if joint.kind == "P":
            t = [t[a] + _dot_jets(R[a], [q[i] * float(x) for x in joint.axis]) for a in range(3)]
        else:
            M = _rotation(joint.axis, q[i].cos(), q[i].sin())
            R = [
                [_dot_jets(R[a], [M[b][col] for b in range(3)]) for col in range(3)]
                for a in range(3)
            ]
    _, p = _compose_constant(R, t, arm.tip)
    columns = []
    for kind, a, o in zip(arm.joint_kinds, axes, origins, strict=True):
        if kind == "R":
            columns.append(_cross(a, [p[k] - o[k] for k in range(3)]) + a)
        else:
            columns.append([*a, zero, zero, zero])
    return [[columns[k][row] for k in range(arm.n)] for row in arm.task.rows]


def _compose_constant(
    R: list[list[Jet]], t: list[Jet], C: FloatArray
) -> tuple[list[list[Jet]], list[Jet]]:
    """``[R t] · C`` for a constant 4×4 ``C``."""
    out_R = [[_dot_constant(R[a], C[:3, b]) for b in range(3)] for a in range(3)]
    out_t = [_dot_constant(R[a], C[:3, 3]) + t[a] for a in range(3)]
    return out_R, out_t


def _dot_constant(x: list[Jet], c: FloatArray) -> Jet:
    """``Σ_k x_k c_k``, skipping exact zeros of ``c``."""
    terms = [x[k] * float(c[k]) for k in range(len(x)) if c[k] != 0.0]
    return _total(terms, x[0] * 0.0)


def _dot_jets(x: list[Jet], y: list[Jet | float]) -> Jet:
    terms = []
    for a, b in zip(x, y, strict=True):
        if isinstance(b, Jet) or b != 0.0:
            terms.append(a * b)
    return _total(terms, x[0] * 0.0)


def _total(terms: list[Jet], zero: Jet) -> Jet:
    out = terms[0] if terms else zero
    for term in terms[1:]:
        out = out + term
    return out


def _rotation(axis: FloatArray, c: Jet, s: Jet) -> list[list[Jet | float]]:
    """Rodrigues ``M = c(I − aaᵀ) + s[a]× + aaᵀ``, constant entries kept as floats."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    M: list[list[Jet | float]] = []
    for a in range(3):
        row: list[Jet | float] = []
        for b in range(3):
            outer = float(axis[a] * axis[b])
            coefficient = float(a == b) - outer
            terms = []
            if coefficient:
                terms.append(c * coefficient)
            if K[a, b]:
                terms.append(s * float(K[a, b]))
            if not terms:
                row.append(outer)
            else:
                entry = _total(terms, terms[0])
                row.append(entry + outer if outer else entry)
        M.append(row)
    return M


def _cross(a: list[Jet], b: list[Jet]) -> list[Jet]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def null_space_rows(manipulator: Manipulator, q: list[Jet]) -> Rows:
    """Rows with the null space of ``J`` at every ``q`` of the boxes: for an
    all-revolute serial chain with the full pose task, ``J''`` of :func:`_link_frame`;
    otherwise ``J`` itself (:func:`jacobian_jets`)."""
    if isinstance(manipulator, SerialChain) and _full_pose(manipulator):
        return _link_frame(manipulator, q)
    return jacobian_jets(manipulator, q)


def _full_pose(arm: SerialChain) -> bool:
    """All six task rows, all joints revolute, and ``base F₁`` a rotation and ``a₁`` a
    unit vector to within ``ORTHOGONAL`` (so that ``R_X`` of :func:`_link_frame` has
    singular values within about ``1e-3`` of 1: invertible; the arms' constructors
    already hold rotations to about ``1e-5``)."""
    if sorted(arm.task.rows) != list(range(6)) or set(arm.joint_kinds) != {"R"}:
        return False
    R = (arm.base @ arm.joints[0].origin)[:3, :3]
    axis = arm.joints[0].axis
    gram = np.max(np.abs(R.T @ R - np.eye(3)))
    return bool(gram < ORTHOGONAL and abs(float(axis @ axis) - 1.0) < ORTHOGONAL)


def _link_frame(arm: SerialChain, q: list[Jet]) -> Rows:
    """The twists ``[o'_j × a'_j; a'_j]`` of the joints in the frame ``X = base F₁ M₁(q₁)``
    of the first moving link, ``(o'_j, a'_j)`` from ``F₂ M₂ ⋯ F_j`` (so column ``j``
    depends on ``q₂ … q_{j−1}`` only); column 1 is ``[0; a₁/κ]`` with ``M₁⁻¹a₁ = a₁/κ``,
    ``κ = ‖a₁‖² + cos q₁ (1 − ‖a₁‖²)`` (exactly, for the float axis).

    ``J = [[I, −[p]×], [0, I]] [[cof R_X, [t_X]× R_X], [0, R_X]] J''`` exactly (the point
    velocity of the tip ``p`` from the spatial twists, ``(R u) × (R w) = cof(R)(u × w)``
    for every 3×3 ``R``), and both factors are invertible (``R_X = (base F₁) M₁`` with
    both factors near rotations, :func:`_full_pose`), so ``J''`` has the null space of
    ``J``.
    """
    zero = q[0] * 0.0
    first = arm.joints[0].axis
    norm2 = float(first @ first)
    slack = 4 * EPS * norm2  # the rounding of ‖a₁‖²
    exact_norm2 = AffineForm(zero.x0 + norm2, zero.g, zero.r + slack)
    kappa = q[0].cos() * (exact_norm2 * -1.0 + 1.0) + exact_norm2
    inverse = kappa.reciprocal()
    columns = [[zero, zero, zero, *(inverse * float(x) for x in first)]]
    R = [[zero + float(a == b) for b in range(3)] for a in range(3)]
    t = [zero, zero, zero]
    for i, joint in enumerate(arm.joints[1:], start=1):
        R, t = _compose_constant(R, t, joint.origin)
        axis = [_dot_constant(R[a], joint.axis) for a in range(3)]
        columns.append(_cross(t, axis) + axis)
        M = _rotation(joint.axis, q[i].cos(), q[i].sin())
        R = [
            [_dot_jets(R[a], [M[b][col] for b in range(3)]) for col in range(3)] for a in range(3)
        ]
    return [[columns[k][row] for k in range(arm.n)] for row in range(6)]
