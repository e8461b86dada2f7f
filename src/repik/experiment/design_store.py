"""``design.json``: a designed inverse saved, versioned and checked, and loaded back.

The document (``format = "repik-design"``, ``version = 1``) holds the robot table (as
in experiment files; a URDF ``file`` made absolute), the region (a box, or for a
task-aware design the tube: :func:`read_region`), the desired inverse,
the basis (the family tables, and the product terms and expressions they expand to),
the coefficients ``A`` (N×r), the cost and its error estimate, the margin (``certified``:
the proven bound or ``null``; ``observed_min``: the refined sample; see
:func:`margin_status`, which reads old files' sampled ``certified`` as "sampled, not
proven"),
the baselines, the Lie bracket residual, the drift, the sweep and timings, and a
``sha256`` over everything else (:mod:`repik.experiment.design_document` writes it).
:func:`load_design` refuses a file that is not
JSON, has another format or version, misses keys, has the wrong shapes or a checksum
that does not match (a corrupt or hand-edited file), or was designed for another
robot than the one given (the same ``n`` and ``m``, and ``f`` and ``J`` equal at sample
points of the region).
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from repik._validation import FloatArray
from repik._version import __version__
from repik.design.bases import GradientBasis, build_basis
from repik.design.designed import DesignedInverse
from repik.design.proof import MarginProof
from repik.design.tube import Tube
from repik.errors import InputError, RepikError
from repik.experiment.fields import Table
from repik.experiment.robots import read_robot
from repik.files import FileReadError, read_input, write_file
from repik.manipulators.base import Manipulator
from repik.region import Box

FORMAT = "repik-design"
VERSION = 1
REQUIRED = (
    "format",
    "version",
    "repik_version",
    "robot",
    "region",
    "desired",
    "basis",
    "coefficients",
    "cost",
    "margin",
    "baselines",
    "lbc_residual",
    "drift",
    "sha256",
)
MATCH_TOL = 1e-9


class DesignFileError(InputError):
    """A ``design.json`` that cannot be used: names the file and the problem."""

    def __init__(self, source: str, message: str) -> None:
        super().__init__(f"{source}: {message}")


@dataclass(frozen=True, eq=False)
class LoadedDesign:
    """A design file loaded: the document, the arm and the inverse ``G_r``."""

    document: dict[str, Any]
    manipulator: Manipulator
    region: Box | Tube
    basis: GradientBasis
    inverse: DesignedInverse
    source: str


def checksum(document: dict[str, Any]) -> str:
    """``sha256`` of the canonical JSON of ``document`` without its ``sha256`` key."""
    body = {key: value for key, value in document.items() if key != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def seal(document: dict[str, Any]) -> dict[str, Any]:
    """``document`` with ``format``, ``version``, ``repik_version`` and its ``sha256``."""
    out = {"format": FORMAT, "version": VERSION, "repik_version": __version__, **document}
    out["sha256"] = checksum(out)
    return out


def robot_table(raw: dict[str, Any], folder: pathlib.Path | None) -> dict[str, Any]:
    """The ``[robot]`` table with a URDF ``file`` made absolute (the design outlives cwd)."""
    table = dict(raw)
    if "file" in table and isinstance(table["file"], str):
        path = pathlib.Path(table["file"])
        if not path.is_absolute():
            path = (folder or pathlib.Path.cwd()) / path
        table["file"] = str(path.resolve())
    return table


def load_design(
    path: str | os.PathLike[str], manipulator: Manipulator | None = None
) -> LoadedDesign:
    """Load and check ``design.json``; with ``manipulator``, the design must be for it."""
    source = os.fspath(path)
    try:
        text = read_input(source, "design").decode("utf-8")
    except FileReadError as exc:
        raise DesignFileError(source, exc.reason) from None
    except UnicodeDecodeError:
        raise DesignFileError(source, "not a design file (not UTF-8 text)") from None
    try:
        document = json.loads(text, parse_constant=_no_constant, parse_float=_finite)
    except json.JSONDecodeError as exc:
        raise DesignFileError(source, f"not a design file (invalid JSON: {exc})") from None
    except RecursionError:
        raise DesignFileError(source, "not a design file (JSON nested too deeply)") from None
    except ValueError as exc:
        raise DesignFileError(source, f"corrupt design file: {exc}") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise DesignFileError(source, f'not a design file (no "format": "{FORMAT}")')
    if document.get("version") != VERSION:
        raise DesignFileError(
            source,
            f"design format version {document.get('version')!r} is not supported "
            f"(this repik reads version {VERSION}); design it again",
        )
    missing = [key for key in REQUIRED if key not in document]
    if missing:
        raise DesignFileError(source, f"corrupt design file: missing {', '.join(missing)}")
    if document["sha256"] != checksum(document):
        raise DesignFileError(
            source,
            "corrupt design file: the sha256 does not match its contents (edited or "
            "truncated); design it again",
        )
    try:
        arm = read_robot(Table(document["robot"], "robot", source))
    except RepikError as exc:
        raise DesignFileError(
            source, f"its robot cannot be built: {_strip(exc, source)}"
        ) from None
    if manipulator is not None and (arm.n, arm.m) != (manipulator.n, manipulator.m):
        check_same_robot(arm, manipulator, Box(np.zeros(arm.n), np.zeros(arm.n)), source)
    try:
        region = read_region(document["region"])
        box = region if isinstance(region, Box) else region.bounding_box()
        basis = build_basis(document["basis"], arm.n, region=box, manipulator=arm)
        coefficients = np.asarray(document["coefficients"], dtype=np.float64)
        inverse = DesignedInverse(manipulator or arm, basis, coefficients, region)
    except (RepikError, KeyError, TypeError, ValueError) as exc:
        raise DesignFileError(source, f"corrupt design file: {exc}") from None
    _check_terms(document, basis, source)
    if manipulator is not None:
        check_same_robot(arm, manipulator, box, source)
    return LoadedDesign(document, manipulator or arm, region, basis, inverse, source)


def read_region(table: dict[str, Any]) -> Box | Tube:
    """The ``region`` of a document: a box (``lower``, ``upper``; ``kind = "box"`` or
    none, as files before the tube had) or a tube (``kind = "tube"``, ``lines``: closed
    centre lines ``(K, n)`` each, ``radius (n,)``)."""
    kind = table.get("kind", "box")
    if kind == "tube":
        return Tube.around(table["lines"], table["radius"])
    if kind != "box":
        raise ValueError(f"unknown region kind {kind!r}")
    return Box(table["lower"], table["upper"])


def _finite(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):
        raise ValueError(f"number {text} overflows to {value}")
    return value


def _no_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name} (JSON has no NaN or infinities)")


def _strip(exc: Exception, source: str) -> str:
    """The message of ``exc`` without a leading ``source: `` (it is said once already)."""
    text = str(exc)
    return text[len(source) + 2 :] if text.startswith(f"{source}: ") else text


def _check_terms(document: dict[str, Any], basis: GradientBasis, source: str) -> None:
    """The stored expansion of the basis must be what this repik builds from its families."""
    stored = document.get("terms")
    built = None if basis.terms is None else basis.terms.spec()
    if stored is not None and stored != built:
        raise DesignFileError(
            source, "the basis expands differently in this repik version; design it again"
        )


def check_same_robot(designed: Manipulator, given: Manipulator, region: Box, source: str) -> None:
    """Refuse a design for another arm: joints, ``f`` and ``J`` at sample points."""
    if (designed.n, designed.m) != (given.n, given.m):
        raise DesignFileError(
            source,
            f"designed for {designed.name} (n = {designed.n}, m = {designed.m}), not for "
            f"{given.name} (n = {given.n}, m = {given.m})",
        )
    q = np.concatenate([region.center[None], region.sample(4, seed=3)])
    same = np.allclose(designed.fk(q), given.fk(q), atol=MATCH_TOL) and np.allclose(
        designed.jacobian(q), given.jacobian(q), atol=MATCH_TOL
    )
    if not same:
        raise DesignFileError(
            source,
            f"designed for a different robot: {designed.name} and {given.name} differ in f(q) "
            "or J(q) on the design region",
        )


def as_list(values: FloatArray | None) -> list[Any] | None:
    """A JSON-ready list, ``None`` for ``None`` (non-finite entries as ``None``)."""
    if values is None:
        return None
    array = np.asarray(values, dtype=float)
    return (
        [None if not np.isfinite(v) else float(v) for v in array.ravel()]
        if array.ndim <= 1
        else [as_list(row) for row in array]
    )


def proof_summary(proof: MarginProof | None) -> dict[str, Any] | None:
    """The margin proof as JSON: status, bound, boxes, method, seconds and what is left."""
    if proof is None:
        return None
    box = proof.unresolved
    return {
        "status": proof.status,
        "bound": finite_or_none(proof.bound),
        "boxes": proof.boxes,
        "method": proof.method,
        "seconds": proof.seconds,
        "reason": proof.reason,
        "unresolved": None
        if box is None
        else {"lower": as_list(box.lower), "upper": as_list(box.upper)},
        "unresolved_bound": finite_or_none(proof.unresolved_bound),
        "counterexample": as_list(proof.counterexample),
        "counterexample_margin": finite_or_none(proof.counterexample_margin),
    }


def finite_or_none(value: float | None) -> float | None:
    """``value`` as a float, ``None`` where it is ``None`` or not finite (an unbounded
    remainder's bound is ``-inf``; JSON has no infinities)."""
    return None if value is None or not np.isfinite(value) else float(value)


def margin_status(document: dict[str, Any]) -> str:
    """One line on a design file's margin: proven (bound, boxes, time), not proven (and
    why, with the observed minimum), or, for files written before the proof existed,
    "sampled, not proven" (their ``certified`` value was a sample minimum)."""
    margins = document.get("margins") or {}
    proof = margins.get("proof")
    if proof is None:
        return f"margin {margins.get('certified', document.get('margin'))}: sampled, not proven"
    observed = f"observed minimum {margins['observed_min']:.4f}"
    if proof["status"] == "proven":
        return (
            f"certified margin ≥ {proof['bound']:.4f} (proven: {proof['boxes']} boxes, "
            f"{proof['seconds']:.1f} s); {observed}"
        )
    return f"margin not proven ({proof['status']}: {proof['reason']}); {observed}"


def pde_summary(pde: Any) -> dict[str, Any]:
    """The PDE of method 1 and what SymPy made of it, as text."""
    derived, solution = pde
    return {
        "depends_on": [str(v) for v in getattr(derived, "variables", ())],
        "equations": [str(e) for e in getattr(derived, "equations", ())],
        "status": str(getattr(solution, "status", "")),
        "solutions": [str(s) for s in getattr(solution, "solutions", ())],
        "message": str(getattr(solution, "message", "")),
    }


def save_design(document: dict[str, Any], path: str | os.PathLike[str]) -> pathlib.Path:
    """Write the sealed ``document`` as JSON (indent 2); returns the path."""
    text = json.dumps(document, indent=2, allow_nan=False) + "\n"
    return write_file(path, text)
