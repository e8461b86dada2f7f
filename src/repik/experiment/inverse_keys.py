"""The keys each generalized inverse takes in a table, and reading them.

:data:`PARAMETERS` maps each inverse name that experiment, design and check files
accept (a name of :data:`repik.inverses.INVERSES`, plus ``design`` for a stored
``design.json``) to the keys it takes; :func:`inverse_parameters` reads them as the
keyword arguments of :func:`repik.inverses.make_inverse`. Expressions ``h`` are
passed on as text, for the safe parser (:mod:`repik.expressions`) inside
:class:`~repik.inverses.AugmentedInverse`, and so is the ``objective`` ``φ`` of
``extended_jacobian``. Its ``reference`` configuration (``r > 1`` only) defaults to
the ``start`` the caller gives: the start of an experiment, the centre of the region
of a check or design file.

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
    "extended_jacobian": ("objective", "reference"),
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
    """The keyword arguments of :func:`~repik.inverses.make_inverse` for ``kind``;
    ``start: (n,)`` is the default ``reference`` of an ``extended_jacobian`` and the
    default ``rest`` of a posture (required where there is none)."""
    if kind == "weighted_pseudoinverse":
        return {"weights": table.numbers("weights")}
    if kind == "extended_jacobian":
        return _extended(table, arm, start)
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


def _extended(table: Table, arm: Manipulator, start: FloatArray | None) -> dict[str, Any]:
    objective = table.get("objective")
    if not isinstance(objective, str):
        raise table.error(
            "objective", f"must be an expression in q1..q{arm.n}, got {describe(objective)}"
        )
    if arm.r == 1:
        if "reference" in table:
            raise table.error("reference", f"is used only for r > 1; {arm.name} has r = 1")
        return {"objective": objective}
    if "reference" in table:
        start = table.vector("reference", arm.n, f"joint values of {arm.name}")
    if start is None:
        raise table.error("reference", f"missing required key ({arm.name} has r = {arm.r})")
    return {"objective": objective, "reference": start}


def _posture(table: Table, arm: Manipulator, start: FloatArray | None) -> dict[str, Any]:
    gain = table.number("gain", within=GAIN_RANGE)
    if "rest" in table or start is None:
        rest = table.vector("rest", arm.n, f"joint values of {arm.name}, rad or m")
    else:
        rest = np.array(start, dtype=np.float64)
    weights = table.numbers("weights") if "weights" in table else None
    return {"gain": gain, "rest": rest, "weights": weights}
