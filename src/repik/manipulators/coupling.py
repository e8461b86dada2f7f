"""Mimic joints: a linear coupling of a chain's moving joints, ``q_all = C q + d``.

A mimic joint ``j`` follows its leader ``i``: ``q_j = a q_i + b`` (URDF
``<mimic joint="i" multiplier="a" offset="b"/>``). Of a chain's ``N`` moving joints the
``n`` that mimic nothing are *actuated*; their coordinates ``q ∈ Rⁿ`` are the chain's,
and every joint's coordinate is ``q_all = C q + d`` with ``C (N, n)``: ``C[l, k] = 1``
where joint ``l`` is actuated joint ``k``, ``C[l, k] = a`` where joint ``l`` mimics
actuated joint ``k`` (else 0), and ``d[l] = b`` for a mimic (else 0). By the chain rule

- the pose is ``T(q) = T_all(C q + d)``;
- the Jacobian is ``J(q) = J_all(C q + d) C``: a mimic's column, times ``a``, is added to
  its leader's column;
- its derivative is ``∂J_ij/∂q_k = Σ_{l,p} ∂(J_all)_il/∂(q_all)_p C_lj C_pk``.

Limits. A mimic's own limits ``lo_j ≤ a q_i + b ≤ hi_j`` bound its leader to
``[(lo_j − b)/a, (hi_j − b)/a]`` (the ends swapped where ``a < 0``), and its speed limit
to ``|q̇_i| ≤ v_j/|a|``; the leader's limits are its own intersected with every such
range, and an empty intersection is an error.

A leader must be an actuated joint of the same chain (not itself a mimic), a joint
mimics at most one leader, and ``a ≠ 0`` (a joint with ``a = 0`` is a fixed joint).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from repik._symbolic import nice_constant
from repik._validation import FloatArray
from repik.errors import InputError
from repik.manipulators.joints import JointSpec


@dataclass(frozen=True)
class Mimic:
    """Joint ``joint`` follows joint ``leader``: ``q_joint = multiplier · q_leader + offset``."""

    joint: str
    leader: str
    multiplier: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for what in ("multiplier", "offset"):
            value = getattr(self, what)
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                raise InputError(f"mimic joint {self.joint!r}: {what} must be a number")
            if not math.isfinite(float(value)):
                raise InputError(f"mimic joint {self.joint!r}: {what} must be finite")
            object.__setattr__(self, what, float(value))
        if self.multiplier == 0.0:
            raise InputError(
                f"mimic joint {self.joint!r}: multiplier must be nonzero (with 0 the joint "
                "is fixed)"
            )


@dataclass(frozen=True, eq=False)
class Coupling:
    """``q_all = C q + d`` for ``N`` joints of which ``actuated`` (``n`` indices) are free:
    ``C (N, n)``, ``d (N,)``; ``lower``, ``upper``, ``velocity`` ``(n,)`` the actuated
    joints' limits intersected with their mimics' (module docstring)."""

    C: FloatArray
    d: FloatArray
    actuated: tuple[int, ...]
    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray

    @classmethod
    def build(cls, joints: Sequence[JointSpec], mimics: Sequence[Mimic]) -> Coupling:
        """The coupling of ``joints`` (all ``N`` moving joints) by ``mimics``."""
        names = [joint.name for joint in joints]
        followers: dict[str, Mimic] = {}
        for mimic in mimics:
            if not isinstance(mimic, Mimic):
                raise InputError(f"mimics must be Mimic entries, got {type(mimic).__name__}")
            for role, name in (("mimic joint", mimic.joint), ("leader", mimic.leader)):
                if name not in names:
                    raise InputError(f"{role} {name!r} is not a joint of the chain")
            if mimic.joint in followers:
                raise InputError(f"joint {mimic.joint!r} mimics two joints")
            followers[mimic.joint] = mimic
        for mimic in followers.values():
            if mimic.leader in followers:
                raise InputError(
                    f"joint {mimic.joint!r} mimics {mimic.leader!r}, itself a mimic joint; "
                    "a leader must be a free joint"
                )
        actuated = tuple(i for i, name in enumerate(names) if name not in followers)
        column = {names[i]: k for k, i in enumerate(actuated)}
        C, d = np.zeros((len(names), len(actuated))), np.zeros(len(names))
        lower = np.array([joints[i].lower for i in actuated])
        upper = np.array([joints[i].upper for i in actuated])
        velocity = np.array([joints[i].velocity for i in actuated])
        for k, i in enumerate(actuated):
            C[i, k] = 1.0
        for l, name in enumerate(names):
            if name not in followers:
                continue
            mimic = followers[name]
            k, a, b = column[mimic.leader], mimic.multiplier, mimic.offset
            C[l, k], d[l] = a, b
            ends = sorted(((joints[l].lower - b) / a, (joints[l].upper - b) / a))
            lower[k], upper[k] = max(lower[k], ends[0]), min(upper[k], ends[1])
            velocity[k] = min(velocity[k], joints[l].velocity / abs(a))
            if not lower[k] <= upper[k]:
                raise InputError(
                    f"joint {mimic.leader!r}: its limits and those of its mimic joint "
                    f"{name!r}, mapped through q = {a:g}·q_leader + {b:g}, leave no range"
                )
        return cls(C, d, actuated, lower, upper, velocity)

    def expand(self, q: FloatArray) -> FloatArray:
        """``q_all = C q + d``: ``(..., n) → (..., N)``."""
        return np.asarray(q @ self.C.T + self.d)

    def jacobian(self, J_all: FloatArray) -> FloatArray:
        """``J_all C``: ``(..., m, N) → (..., m, n)``."""
        return np.asarray(J_all @ self.C)

    def jacobian_derivative(self, H_all: FloatArray) -> FloatArray:
        """``Σ_{l,p} H_all[..., i, l, p] C_lj C_pk``: ``(..., m, N, N) → (..., m, n, n)``."""
        return np.asarray(np.einsum("...ilp,lj,pk->...ijk", H_all, self.C, self.C))

    def symbolic(self, q: Sequence[sp.Symbol]) -> list[sp.Expr]:
        """``C q + d`` in SymPy (``N`` expressions in the ``n`` symbols ``q``)."""
        out = []
        for row, offset in zip(self.C, self.d, strict=True):
            terms = [nice_constant(float(c)) * s for c, s in zip(row, q, strict=True) if c]
            out.append(sp.Add(*terms) + nice_constant(float(offset)))
        return out

    def symbolic_matrix(self) -> sp.Matrix:
        """``C`` as SymPy constants."""
        return sp.Matrix([[nice_constant(float(c)) for c in row] for row in self.C])
