"""Generalized inverses ``G(q)`` with ``J G = I``: the contract, classic and repeatable ones."""

from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse, kinematic_margin
from repik.inverses.extended import ExtendedJacobianInverse
from repik.inverses.family import NullSpaceInverse, symbolic_unit_null_vector, w_of
from repik.inverses.nullspace import null_space_basis, null_vector
from repik.inverses.pseudoinverse import Pseudoinverse, WeightedPseudoinverse
from repik.inverses.registry import INVERSES, make_inverse

__all__ = [
    "INVERSES",
    "AugmentedInverse",
    "ExtendedJacobianInverse",
    "GeneralizedInverse",
    "NullSpaceInverse",
    "Pseudoinverse",
    "WeightedPseudoinverse",
    "kinematic_margin",
    "make_inverse",
    "null_space_basis",
    "null_vector",
    "symbolic_unit_null_vector",
    "w_of",
]
