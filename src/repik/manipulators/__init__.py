"""Manipulator models: the contract and the planar chains (the PPR arm among them)."""

from repik.manipulators.base import JointKind, Manipulator, SymbolicKinematics
from repik.manipulators.planar import PlanarChain, ppr_arm

__all__ = ["JointKind", "Manipulator", "PlanarChain", "SymbolicKinematics", "ppr_arm"]
