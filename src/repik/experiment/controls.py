"""The ``[[control]]`` tables of an experiment: named generalized inverses.

Each control names an inverse of :data:`~repik.experiment.inverse_keys.PARAMETERS`
with the keys it takes. The inverse is built through
:func:`repik.inverses.make_inverse`; expressions ``h`` go through the safe parser
(:mod:`repik.expressions`) inside :class:`~repik.inverses.AugmentedInverse`. Each
control is checked to be regular at the start configuration. The ``[compare]
desired`` table names an inverse the same way (:func:`read_inverse`). ``inverse = "design"``
loads a ``design.json`` written by ``repik design`` (``file``, relative to the
experiment file), refused unless it was designed for the same robot.
"""

from __future__ import annotations

import pathlib
import re
from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray
from repik.experiment.design_store import load_design
from repik.experiment.fields import Table
from repik.experiment.inverse_keys import AFFINE, AFFINE_REFUSAL, PARAMETERS, inverse_parameters
from repik.inverses.base import GeneralizedInverse
from repik.inverses.registry import make_inverse
from repik.manipulators.base import Manipulator

FEEDBACK_RANGE = (0.0, 1e6)  # 1/s: K of ẋ = ẋ_d + K e
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")


@dataclass(frozen=True, eq=False)
class ControlSpec:
    """One control of an experiment: its unique name, its built inverse and its
    task-space feedback gain ``K`` (1/s, :mod:`repik.simulation.feedback`)."""

    name: str
    inverse: GeneralizedInverse
    feedback: float = 0.0


def read_controls(
    root: Table, arm: Manipulator, q0: FloatArray, folder: pathlib.Path | None = None
) -> tuple[ControlSpec, ...]:
    """Every ``[[control]]`` of the file, in order, with unique names (at least one).

    A design ``file`` is relative to ``folder`` (the working directory when ``None``).
    """
    seen: dict[str, str] = {}
    controls = []
    for table in root.tables("control"):
        control = read_control(table, arm, q0, folder)
        if control.name in seen:
            raise table.error(
                "name", f"duplicate control name {control.name!r} (also {seen[control.name]})"
            )
        seen[control.name] = table.label
        controls.append(control)
    return tuple(controls)


def read_control(
    table: Table, arm: Manipulator, q0: FloatArray, folder: pathlib.Path | None = None
) -> ControlSpec:
    """The control of one ``[[control]]`` table."""
    name = table.text("name")
    if not NAME.fullmatch(name):
        raise table.error(
            "name",
            f"must be 1–64 letters, digits or _ . + - (not starting with a symbol), got {name!r}",
        )
    inverse = read_inverse(table, arm, q0, folder, ("name", "feedback"))
    feedback = table.number("feedback", 0.0, within=FEEDBACK_RANGE)
    return ControlSpec(name, inverse, feedback)


def read_inverse(
    table: Table,
    arm: Manipulator,
    q0: FloatArray,
    folder: pathlib.Path | None = None,
    other_keys: tuple[str, ...] = (),
) -> GeneralizedInverse:
    """The inverse a table names with ``inverse`` and the keys that inverse takes
    (:data:`~repik.experiment.inverse_keys.PARAMETERS`), checked to be regular at ``q0``:
    a control's, or ``[compare] desired``. ``other_keys`` are the table's own keys."""
    kind = table.choice("inverse", tuple(PARAMETERS))
    table.only(("inverse", *other_keys, *PARAMETERS[kind]), f" for inverse {kind!r}")
    if kind == "design":
        key = "file"
        file = pathlib.Path(table.text("file"))
        with table.building(key):
            inverse: GeneralizedInverse = load_design(
                file if folder is None or file.is_absolute() else folder / file, arm
            ).inverse
    else:
        parameters = inverse_parameters(table, kind, arm, q0)
        key = next(iter(parameters), "inverse")
        if kind == "posture":  # its errors are those of the weights (rest, gain: read)
            key = "weights" if "weights" in table else "inverse"
        with table.building(key):
            inverse = make_inverse(kind, arm, **parameters)
    _check_start(table, key, inverse, q0)
    return inverse


def read_compare(
    table: Table, arm: Manipulator, q0: FloatArray, folder: pathlib.Path | None = None
) -> GeneralizedInverse:
    """The desired inverse ``G_d`` of the ``[compare]`` table's ``desired``, against which
    the excess effort of every control is measured (:mod:`repik.simulation.measures`)."""
    table.only(("desired",))
    desired = table.table("desired")
    if desired.get("inverse") in AFFINE:
        raise desired.error("inverse", f"{desired.get('inverse')!r} {AFFINE_REFUSAL}")
    return read_inverse(desired, arm, q0, folder)


def _check_start(table: Table, key: str, inverse: GeneralizedInverse, q0: FloatArray) -> None:
    """``G(q0)`` must exist: clear of algorithmic singularities, and finite."""
    tol = inverse.singularity_tol
    G: FloatArray | None = None
    with np.errstate(all="ignore"):  # an h undefined at q0 gives nan, reported below
        for h in inverse.stable_surface_functions() or ():
            if not np.all(np.isfinite(h.gradient(q0))):
                raise table.error(key, "∇h is not finite at the start configuration")
        try:
            margin = float(inverse.margin(q0))
            G = inverse._evaluate(q0) if margin >= tol else None
        except np.linalg.LinAlgError:
            margin = float("nan")
    if margin < tol:
        raise table.error(
            key,
            f"algorithmic singularity at the start configuration: margin {margin:.2e} < "
            f"{tol:g} (∇h is zero or lies in the row space of J there)",
        )
    if G is None or not np.all(np.isfinite(G)):
        raise table.error(key, "G(q0) is not finite: undefined at the start configuration")
