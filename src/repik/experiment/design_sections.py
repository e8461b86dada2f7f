"""The sections that both objectives of a design file read the same way.

:func:`read_box` (``[region]``'s or ``[margin]``'s bounds, one per joint),
:func:`read_desired` (``[desired]``: the inverse ``G_d`` to come near; affine controls
refused), :func:`read_families` (the ``[[basis]]`` families, validated by building them
on a box), :func:`read_epsilon` (``[margin] epsilon``) and :func:`read_objective`
(``[objective] kind``: :data:`OBJECTIVES`) and :func:`read_proof_seconds`
(``[margin] proof_seconds``). :mod:`repik.experiment.design_file` (the
region objective) and :mod:`repik.experiment.design_task_file` (the task objective)
build on them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from repik._validation import FloatArray
from repik.design.bases import build_basis
from repik.design.proof import PROOF_SECONDS
from repik.errors import InputError
from repik.experiment.fields import ExperimentError, Table
from repik.experiment.inverse_keys import AFFINE, inverse_parameters
from repik.experiment.inverse_keys import PARAMETERS as INVERSE_PARAMETERS
from repik.inverses.base import GeneralizedInverse
from repik.inverses.registry import make_inverse
from repik.manipulators.base import Manipulator
from repik.region import Box

OBJECTIVES = ("region", "task")  # [objective] kind: nearest over a box, or on the task
PROOF_SECONDS_MAX = 86_400.0  # s: a day
DESIRED = tuple(name for name in INVERSE_PARAMETERS if name != "design")


def read_objective(root: Table) -> tuple[str, Table]:
    """``[objective] kind`` (default ``"region"``) and the table (empty where absent)."""
    table = optional(root, "objective")
    return table.choice("kind", OBJECTIVES, "region"), table


def read_box(
    table: Table, arm: Manipulator, low: str, high: str, keys: tuple[str, ...] = ()
) -> Box:
    """The box ``table[low] ≤ q ≤ table[high]`` (one bound per joint of ``arm``); the
    ``[region]`` table may hold nothing else but ``keys``."""
    if table.label == "[region]":
        table.only((low, high, *keys))
    lower = table.vector(low, arm.n, f"one bound per joint of {arm.name}")
    upper = table.vector(high, arm.n, f"one bound per joint of {arm.name}")
    if np.any(upper < lower):
        bad = int(np.flatnonzero(upper < lower)[0])
        raise table.error(high, f"below {low} for joint {arm.joint_names[bad]}")
    return Box(lower, upper)


def read_desired(table: Table | None, arm: Manipulator, center: FloatArray) -> GeneralizedInverse:
    """``[desired]``'s inverse (default the pseudoinverse); ``center (n,)`` is the default
    ``reference`` of an extended Jacobian."""
    if table is None:
        return make_inverse("pseudoinverse", arm)
    kind = table.choice("inverse", DESIRED, "pseudoinverse")
    if kind in AFFINE:
        raise table.error(
            "inverse",
            f"{kind!r} is an affine control q̇ = G_d ẋ + b(q); a design comes near a G alone: "
            "name its G_d (pseudoinverse, or weighted_pseudoinverse with its weights)",
        )
    table.only(("inverse", *INVERSE_PARAMETERS[kind]), f" for inverse {kind!r}")
    parameters = inverse_parameters(table, kind, arm, center)
    with table.building(next(iter(parameters), "inverse")):
        return make_inverse(kind, arm, **parameters)


def read_families(root: Table, arm: Manipulator, region: Box) -> tuple[dict[str, Any], ...]:
    """The ``[[basis]]`` tables, checked by building them scaled on ``region``."""
    tables = root.tables("basis")
    families = tuple(dict(t.data) for t in tables)
    with root.building("basis"):
        try:
            build_basis(families, arm.n, region=region, manipulator=arm)
        except InputError as exc:
            raise ExperimentError(str(exc), key="[[basis]]", source=root.source) from None
    return families


def read_epsilon(margin: Table) -> float:
    """``[margin] epsilon``: the required algorithmic margin, in ``[0, 1)`` (default 0)."""
    epsilon = margin.number("epsilon", 0.0)
    if not 0.0 <= epsilon < 1.0:
        raise margin.error("epsilon", f"must be in [0, 1) (|n_J·v|/‖v‖ ≤ 1), got {epsilon:g}")
    return epsilon


def optional(root: Table, name: str) -> Table:
    """The table ``[name]``, empty where the file has none."""
    return root.table(name) if name in root else Table({}, f"[{name}]", root.source)


def read_proof_seconds(margin: Table) -> float:
    """``[margin] proof_seconds``: the margin proof's whole budget (s, default
    :data:`~repik.design.proof.PROOF_SECONDS`), at most :data:`PROOF_SECONDS_MAX`."""
    return margin.number(
        "proof_seconds", PROOF_SECONDS, positive=True, within=(0, PROOF_SECONDS_MAX)
    )
