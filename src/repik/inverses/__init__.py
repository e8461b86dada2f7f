"""Generalized inverses ``G(q)``: the contract, classic and repeatable ones (``J G = I``),
and the practitioners' damped least squares and null-space posture controls."""

from __future__ import annotations

from typing import TYPE_CHECKING

from repik._lazy import exports

if TYPE_CHECKING:
    from repik.inverses.augmented import AugmentedInverse
    from repik.inverses.base import GeneralizedInverse, kinematic_margin
    from repik.inverses.damped import DampedPseudoinverse
    from repik.inverses.extended import ExtendedJacobianInverse
    from repik.inverses.family import NullSpaceInverse, symbolic_unit_null_vector, w_of
    from repik.inverses.nullspace import null_space_basis, null_vector
    from repik.inverses.posture import PostureInverse
    from repik.inverses.pseudoinverse import Pseudoinverse, WeightedPseudoinverse
    from repik.inverses.registry import INVERSES, make_inverse

__all__ = [
    "INVERSES",
    "AugmentedInverse",
    "DampedPseudoinverse",
    "ExtendedJacobianInverse",
    "GeneralizedInverse",
    "NullSpaceInverse",
    "PostureInverse",
    "Pseudoinverse",
    "WeightedPseudoinverse",
    "kinematic_margin",
    "make_inverse",
    "null_space_basis",
    "null_vector",
    "symbolic_unit_null_vector",
    "w_of",
]

# Each public name's module, imported on first use (repik._lazy).
__getattr__, __dir__ = exports(
    __name__,
    {
        "AugmentedInverse": "repik.inverses.augmented",
        "GeneralizedInverse": "repik.inverses.base",
        "kinematic_margin": "repik.inverses.base",
        "DampedPseudoinverse": "repik.inverses.damped",
        "ExtendedJacobianInverse": "repik.inverses.extended",
        "NullSpaceInverse": "repik.inverses.family",
        "symbolic_unit_null_vector": "repik.inverses.family",
        "w_of": "repik.inverses.family",
        "null_space_basis": "repik.inverses.nullspace",
        "null_vector": "repik.inverses.nullspace",
        "PostureInverse": "repik.inverses.posture",
        "Pseudoinverse": "repik.inverses.pseudoinverse",
        "WeightedPseudoinverse": "repik.inverses.pseudoinverse",
        "INVERSES": "repik.inverses.registry",
        "make_inverse": "repik.inverses.registry",
    },
)
