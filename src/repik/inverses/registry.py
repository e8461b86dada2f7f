"""The names that experiment files and the CLI accept for generalized inverses."""

from __future__ import annotations

from typing import Any

from repik.errors import InputError, UnknownNameError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.inverses.damped import DampedPseudoinverse
from repik.inverses.extended import ExtendedJacobianInverse
from repik.inverses.posture import PostureInverse
from repik.inverses.pseudoinverse import Pseudoinverse, WeightedPseudoinverse
from repik.manipulators.base import Manipulator

INVERSES: dict[str, type[GeneralizedInverse]] = {
    cls.name: cls
    for cls in (
        Pseudoinverse,
        WeightedPseudoinverse,
        AugmentedInverse,
        ExtendedJacobianInverse,
        DampedPseudoinverse,
        PostureInverse,
    )
}

PARAMETERS: dict[str, tuple[str, ...]] = {
    "pseudoinverse": (),
    "weighted_pseudoinverse": ("weights",),
    "augmented": ("h", "gradient"),
    "extended_jacobian": ("objective", "reference"),
    "damped_pseudoinverse": ("damping",),
    "posture": ("gain", "rest", "weights"),
}


def make_inverse(name: str, manipulator: Manipulator, **parameters: Any) -> GeneralizedInverse:
    """The registered inverse ``name`` of ``manipulator`` with its parameters."""
    try:
        cls = INVERSES[name]
    except KeyError:
        raise UnknownNameError("inverse", name, INVERSES) from None
    try:
        return cls(manipulator, **parameters)
    except TypeError as exc:  # a missing or unexpected keyword
        accepted = ", ".join(PARAMETERS[name]) or "none"
        raise InputError(f"inverse {name!r}: {exc}; parameters: {accepted}") from None
