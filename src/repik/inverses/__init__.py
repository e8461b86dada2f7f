"""Generalized inverses ``G(q)``: the contract, classic and repeatable ones (``J G = I``),
and the practitioners' damped least squares and null-space posture controls."""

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
