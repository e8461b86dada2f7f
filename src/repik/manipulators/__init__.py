"""Manipulator models: the contract, planar chains (the PPR arm among them), spatial chains
from joint specs and DH tables, task selections, joint limits, and the built-in Panda and
iiwa 14."""

from repik.manipulators.base import JointKind, Manipulator, SymbolicKinematics
from repik.manipulators.builtin import MODELS, iiwa14, panda
from repik.manipulators.dh import dh_chain, dh_transform
from repik.manipulators.joint_limits import JointLimits
from repik.manipulators.joints import JointSpec
from repik.manipulators.planar import PlanarChain, ppr_arm
from repik.manipulators.spatial import SerialChain
from repik.manipulators.tasks import COMPONENTS, TaskSelection

__all__ = [
    "COMPONENTS",
    "MODELS",
    "JointKind",
    "JointLimits",
    "JointSpec",
    "Manipulator",
    "PlanarChain",
    "SerialChain",
    "SymbolicKinematics",
    "TaskSelection",
    "dh_chain",
    "dh_transform",
    "iiwa14",
    "panda",
    "ppr_arm",
]
