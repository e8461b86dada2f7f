"""One point of a sweep: run it, write its usual output folder, seal it with a manifest.

:func:`run_point` is the task a worker runs for a
:class:`~repik.experiment.sweep_file.SweepPoint`: the base kind's loader on the
overridden document, then the command's own work (``repik design``, ``run`` or
``check``: the same functions, the same ``design.json`` or ``results.json`` and figures),
written through :func:`~repik.report.output.staged_output` into ``points/<id>/``.
Only then is :data:`MANIFEST` written (atomically), holding the SHA-256 of every file of
the folder, the overrides and the :func:`headline` numbers; a folder is complete exactly
when :func:`verified` finds its manifest and every file matching it. A point that fails
(a bad combination, a singular design, anything raised) returns its one-line error and
writes no manifest, so a rerun computes it again.

:func:`headline` reads the numbers of one point from its document: for a design, the
``cost``, the ``margin`` (certified: blank where not proven) and ``margin_observed``
(the least observed), the ``lbc_residual`` and the verification's drift per cycle; for
a check, the largest Lie bracket residual and the drift per cycle; for an experiment,
each control's ``<name>.drift_per_cycle``, ``<name>.lbc_residual`` and
``<name>.cycles_to_limit`` (the cycle of its first joint-limit violation). The drift per
cycle is the drift after the last cycle over the number of cycles. ``seconds`` is the
point's wall time.
"""

from __future__ import annotations

import hashlib
import json
import pathlib
import shutil
import time
from dataclasses import dataclass
from typing import Any

from repik.errors import InputError
from repik.experiment.check import parse_check, run_check
from repik.experiment.design_document import design_document
from repik.experiment.design_file import parse_design_spec, run_design
from repik.experiment.run import run_experiment
from repik.experiment.spec import parse_experiment
from repik.files import FileReadError, read_input, write_file
from repik.report.output import MARKER, staged_output
from repik.report.results import dumps

MANIFEST = "manifest.json"
OUTPUT = {"design": "design.json", "check": "results.json", "experiment": "results.json"}
MESSAGE_CHARS = 400  # a longer error is cut, as on the command line


@dataclass(frozen=True)
class PointTask:
    """What a worker needs for one point: the base ``kind``, the overridden document
    ``raw``, the base file's name and folder, the point folder ``out``."""

    id: str
    kind: str
    overrides: dict[str, Any]
    raw: dict[str, Any]
    source: str
    folder: str
    out: str
    figures: bool = True
    force_large: bool = False


@dataclass(frozen=True)
class PointOutcome:
    """A point's row: ``status`` ``"done"`` (computed now), ``"kept"`` (verified from an
    earlier run) or ``"failed"`` (with its one-line ``error``), and its numbers."""

    id: str
    overrides: dict[str, Any]
    status: str
    headline: dict[str, float | None]
    seconds: float | None
    error: str | None = None


def document_digest(kind: str, raw: dict[str, Any]) -> str:
    """SHA-256 of a point's kind and overridden base document (canonical JSON): what its
    folder was computed from, so that a changed base file is never taken as done."""
    text = json.dumps([kind, raw], sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def run_point(task: PointTask) -> PointOutcome:
    """Compute one point and write its folder and manifest (see the module); never raises
    for a failing point, which is returned with its error."""
    began = time.perf_counter()
    out = pathlib.Path(task.out)
    try:
        if out.is_symlink():  # its files would land elsewhere, and it could not be emptied
            raise InputError(f"{out} is a symbolic link; a sweep's point folders are its own")
        (out / MANIFEST).unlink(missing_ok=True)  # an old point's seal: no longer valid
        name, data, figures = _compute(task)
        if (out / MARKER).is_file():  # an earlier run's folder: no stale file is sealed
            shutil.rmtree(out)
        with staged_output(out) as stage:
            write_file(stage / name, dumps(data))
            if task.figures:
                figures(stage)
        _refuse_failed_controls(task.kind, data)
        numbers = headline(task.kind, data)
        seconds = time.perf_counter() - began
        seal(out, task.overrides, document_digest(task.kind, task.raw), numbers, seconds)
    except Exception as exc:  # one point's failure must not stop the others
        line = " ".join(f"{type(exc).__name__}: {exc}".split())
        return PointOutcome(
            task.id,
            task.overrides,
            "failed",
            {},
            time.perf_counter() - began,
            line[:MESSAGE_CHARS],
        )
    return PointOutcome(task.id, task.overrides, "done", numbers, seconds)


def _compute(task: PointTask) -> tuple[str, dict[str, Any], Any]:
    """The output file's name, its document and the figures' writer of ``task``."""
    if task.kind == "design":
        spec = parse_design_spec(task.raw, task.source, folder=task.folder)
        run = run_design(spec, force_large=task.force_large)

        def design_figures(out: pathlib.Path) -> list[pathlib.Path]:
            from repik.report.figures_design import design_figures

            return design_figures(run, out)

        return "design.json", design_document(run), design_figures
    if task.kind == "check":
        check = parse_check(task.raw, task.source, folder=task.folder)
        report = run_check(check, force_large=task.force_large)

        def check_figures(out: pathlib.Path) -> list[pathlib.Path]:
            from repik.report.figures_check import check_figures

            return check_figures(report, out)

        return "results.json", report.results_dict(), check_figures
    experiment = parse_experiment(task.raw, task.source, folder=task.folder)
    result = run_experiment(experiment, force_large=task.force_large)

    def run_figures(out: pathlib.Path) -> list[pathlib.Path]:
        from repik.report.figures_run import experiment_figures

        return experiment_figures(result, out)

    return "results.json", result.results_dict(), run_figures


def _refuse_failed_controls(kind: str, data: dict[str, Any]) -> None:
    """An experiment point whose controls failed is a failed point (``repik run`` exits
    3 for it), though its ``results.json`` is written: it says how each failed."""
    if kind != "experiment":
        return
    failed = [
        name
        for name, control in (data.get("controls") or {}).items()
        if isinstance(control, dict) and control.get("error")
    ]
    if failed:
        names = ", ".join(repr(name) for name in failed)
        raise RuntimeError(f"{len(failed)} control(s) failed ({names}); see its results.json")


def headline(kind: str, data: dict[str, Any]) -> dict[str, float | None]:
    """The headline numbers of a point's document (see the module); ``None`` where a
    number does not apply or is missing."""
    if kind == "design":
        margins = data.get("margins") or {}
        return {
            "cost": _number(data.get("cost")),
            "margin": _number(margins.get("certified")),
            "margin_observed": _number(margins.get("observed_min")),
            "lbc_residual": _number(data.get("lbc_residual")),
            "drift_per_cycle": _per_cycle(data.get("drift")),
        }
    if kind == "check":
        return {
            "lbc_residual": _number((data.get("lie_bracket") or {}).get("max")),
            "drift_per_cycle": _per_cycle((data.get("drift") or {}).get("drift")),
        }
    numbers: dict[str, float | None] = {}
    for name, control in (data.get("controls") or {}).items():
        first = ((control.get("limits") or {}).get("first_violation")) or {}
        numbers[f"{name}.drift_per_cycle"] = _per_cycle(control.get("drift"))
        numbers[f"{name}.lbc_residual"] = _number(control.get("lbc_residual"))
        numbers[f"{name}.cycles_to_limit"] = _number(first.get("cycle"))
    return numbers


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _per_cycle(drift: Any) -> float | None:
    if not isinstance(drift, list) or not drift:
        return None
    last = _number(drift[-1])
    return None if last is None else last / len(drift)


def digests(folder: pathlib.Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` (relative names), but the manifest and the
    output marker."""
    out = {}
    for path in sorted(folder.rglob("*")):
        name = path.relative_to(folder).as_posix()
        if path.is_file() and name not in (MANIFEST, MARKER):
            out[name] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def seal(
    folder: pathlib.Path,
    overrides: dict[str, Any],
    document: str,
    numbers: dict[str, float | None],
    seconds: float,
) -> None:
    """Write ``folder``'s manifest: its files' digests, the overrides, the
    :func:`document_digest` it was computed from, the numbers."""
    manifest = {
        "overrides": overrides,
        "document": document,
        "headline": numbers,
        "seconds": seconds,
        "files": digests(folder),
    }
    write_file(folder / MANIFEST, dumps(manifest))


def verified(
    folder: pathlib.Path, overrides: dict[str, Any], kind: str, raw: dict[str, Any]
) -> PointOutcome | None:
    """The kept outcome of a complete point folder, or ``None`` when its manifest is
    missing, unreadable (or not a regular file), of other overrides or of another base
    document (:func:`document_digest` of ``kind`` and ``raw``), or any file is missing,
    extra or changed. The numbers are read again from the verified output file, never
    from the manifest."""
    try:
        manifest = json.loads(read_input(folder / MANIFEST, "design"))
        if manifest["overrides"] != json.loads(json.dumps(overrides)):
            return None
        if manifest["document"] != document_digest(kind, raw):
            return None
        if manifest["files"] != digests(folder):
            return None
        data = json.loads(read_input(folder / OUTPUT[kind], "design"))
        numbers = headline(kind, data)
        seconds = _number(manifest["seconds"])
    except (FileReadError, OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return PointOutcome(folder.name, overrides, "kept", numbers, seconds)


def point_folder(out: pathlib.Path, ident: str) -> pathlib.Path:
    """The folder of point ``ident`` under the sweep's output folder ``out``."""
    return out / "points" / ident
