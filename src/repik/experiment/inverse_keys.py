"""The keys each generalized inverse takes in a table, and reading them.

:data:`PARAMETERS` maps each inverse name that experiment, design and check files
accept (a name of :data:`repik.inverses.INVERSES`, plus ``design`` for a stored
``design.json``) to the keys it takes; :func:`inverse_parameters` reads them as the
keyword arguments of :func:`repik.inverses.make_inverse`. Expressions ``h`` are
passed on as text, for the safe parser (:mod:`repik.expressions`) inside
:class:`~repik.inverses.AugmentedInverse`.

The practitioners' controls: ``damped_pseudoinverse`` takes ``damping`` (``λ``, in
:data:`~repik.inverses.damped.DAMPING_RANGE`); ``posture`` takes ``gain`` (``k``, 1/s,
in :data:`~repik.inverses.posture.GAIN_RANGE`), ``rest`` (n joint values, default: the
experiment's start) and optional ``weights`` (as ``weighted_pseudoinverse``'s). The
names in :data:`AFFINE` are affine controls, which check and design files refuse.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from repik._validation import FloatArray
from repik.experiment.fields import Table, describe
from repik.inverses.damped import DAMPING_RANGE
from repik.inverses.posture import GAIN_RANGE
from repik.manipulators.base import Manipulator

PARAMETERS: dict[str, tuple[str, ...]] = {
    "pseudoinverse": (),
    "weighted_pseudoinverse": ("weights",),
    "augmented": ("h", "gradient"),
    "damped_pseudoinverse": ("damping",),
    "posture": ("gain", "rest", "weights"),
    "design": ("file",),
}
AFFINE = ("posture",)
AFFINE_REFUSAL = (
    "is an affine control q̇ = G ẋ + b(q): the Lie bracket test and the designs read G "
    "alone, which says nothing about its repeatability; simulate it with repik run"
)


def inverse_parameters(
    table: Table, kind: str, arm: Manipulator, start: FloatArray | None = None
) -> dict[str, Any]:
    """The keyword arguments of :func:`~repik.inverses.make_inverse` for ``kind``; a
    posture's ``rest`` defaults to ``start`` (required where there is none)."""
    if kind == "weighted_pseudoinverse":
        return {"weights": table.numbers("weights")}
    if kind == "damped_pseudoinverse":
        return {"damping": table.number("damping", within=DAMPING_RANGE)}
    if kind == "posture":
        return _posture(table, arm, start)
    if kind != "augmented":
        return {}
    given = [key for key in ("h", "gradient") if key in table]
    if len(given) != 1:
        got = "both" if given else "neither"
        raise table.error(
            None, f"an augmented inverse needs exactly one of h or gradient, got {got}"
        )
    if given == ["gradient"]:
        return {"gradient": table.numbers("gradient")}
    return {"h": _expressions(table, arm)}


def _expressions(table: Table, arm: Manipulator) -> str | list[str]:
    value = table.get("h")
    if isinstance(value, str) or (
        isinstance(value, list) and value and all(isinstance(item, str) for item in value)
    ):
        return value
    raise table.error(
        "h",
        f"must be an expression in q1..q{arm.n} or a list of {arm.r} of them, "
        f"got {describe(value)}",
    )


def _posture(table: Table, arm: Manipulator, start: FloatArray | None) -> dict[str, Any]:
    gain = table.number("gain", within=GAIN_RANGE)
    if "rest" in table or start is None:
        rest = table.vector("rest", arm.n, f"joint values of {arm.name}, rad or m")
    else:
        rest = np.array(start, dtype=np.float64)
    weights = table.numbers("weights") if "weights" in table else None
    return {"gain": gain, "rest": rest, "weights": weights}
