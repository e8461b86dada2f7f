"""Manipulator models: the contract, planar chains (the PPR arm among them), spatial chains
from joint specs and DH tables, task selections, joint limits, and the built-in Panda and
iiwa 14."""

from __future__ import annotations

from typing import TYPE_CHECKING

from repik._lazy import exports

if TYPE_CHECKING:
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

# Each public name's module, imported on first use (repik._lazy).
__getattr__, __dir__ = exports(
    __name__,
    {
        "JointKind": "repik.manipulators.base",
        "Manipulator": "repik.manipulators.base",
        "SymbolicKinematics": "repik.manipulators.base",
        "MODELS": "repik.manipulators.builtin",
        "iiwa14": "repik.manipulators.builtin",
        "panda": "repik.manipulators.builtin",
        "dh_chain": "repik.manipulators.dh",
        "dh_transform": "repik.manipulators.dh",
        "JointLimits": "repik.manipulators.joint_limits",
        "JointSpec": "repik.manipulators.joints",
        "PlanarChain": "repik.manipulators.planar",
        "ppr_arm": "repik.manipulators.planar",
        "SerialChain": "repik.manipulators.spatial",
        "COMPONENTS": "repik.manipulators.tasks",
        "TaskSelection": "repik.manipulators.tasks",
    },
)
