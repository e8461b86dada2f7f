"""``repik sweep``: every point of a sweep as one task, resumable, and its summary.

:func:`run_sweep` first keeps every point whose folder ``points/<id>/`` is complete
(:func:`~repik.report.sweep_point.verified`: its manifest and every file's checksum);
the others are submitted, one :func:`~repik.report.sweep_point.run_point` task each, to
the Dask ``client`` (a ``LocalCluster`` or a remote scheduler, opened by
:func:`repik.experiment.drift_dask.cluster`), or run here one after the other without
one. Points are written by the workers as they finish, so a worker lost mid-point has
its task recomputed by Dask elsewhere and an interrupted sweep (Ctrl-C) leaves every
completed point sealed; a point that fails is a row with its error, never a stop. At
the end ``sweep.json``, ``sweep.csv`` and the figures of
:mod:`repik.report.figures_sweep` are written into the output folder at once (staged).
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from repik.experiment.sweep_file import SweepSpec
from repik.files import write_file
from repik.report.output import MARKER, MARKER_TEXT, check_output_dir, staged_output
from repik.report.results import dumps
from repik.report.sweep_point import (
    MESSAGE_CHARS,
    PointOutcome,
    PointTask,
    point_folder,
    run_point,
    verified,
)
from repik.report.sweep_summary import summary_csv, summary_document

SUMMARY = ("sweep.json", "sweep.csv")


@dataclass(frozen=True)
class SweepResult:
    """The rows of a sweep, in the sweep file's order, and the summary files written."""

    rows: tuple[PointOutcome, ...]
    files: tuple[pathlib.Path, ...]

    @property
    def failed(self) -> tuple[PointOutcome, ...]:
        return tuple(row for row in self.rows if row.status == "failed")


def run_sweep(
    spec: SweepSpec,
    out: str | pathlib.Path,
    *,
    client: Any | None = None,
    figures: bool = True,
    point_figures: bool = True,
    force: bool = False,
    force_large: bool = False,
    progress: Callable[[str], None] | None = None,
    on_point: Callable[[PointOutcome], None] | None = None,
) -> SweepResult:
    """Run ``spec`` into the folder ``out`` (see the module); ``on_point`` is called with
    each outcome as it arrives (kept points first)."""
    say = progress or (lambda message: None)
    folder = pathlib.Path(out)
    check_output_dir(folder, force=force)
    ours = not folder.is_dir() or not any(folder.iterdir()) or (folder / MARKER).exists()
    folder.mkdir(parents=True, exist_ok=True)
    if ours:  # a new or empty folder (--force or not) is ours, even if interrupted
        write_file(folder / MARKER, MARKER_TEXT)
    outcomes: dict[str, PointOutcome] = {}
    tasks = []
    for point in spec.points:
        kept = verified(point_folder(folder, point.id), point.overrides, spec.kind, point.raw)
        if kept is not None:
            outcomes[point.id] = kept
            if on_point is not None:
                on_point(kept)
            continue
        tasks.append(
            PointTask(
                point.id,
                spec.kind,
                point.overrides,
                point.raw,
                spec.base,
                spec.folder,
                str(point_folder(folder, point.id)),
                point_figures,
                force_large,
            )
        )
    total = len(spec.points)
    say(f"{len(outcomes)} of {total} points complete already; {len(tasks)} to run")
    stream = _here(tasks) if client is None else _on_cluster(client, tasks)
    for outcome in stream:
        outcomes[outcome.id] = outcome
        note = outcome.error if outcome.error else f"{outcome.seconds or 0:.1f} s"
        say(f"point {len(outcomes)}/{total} {outcome.id} {outcome.status}: {note}")
        if on_point is not None:
            on_point(outcome)
    rows = tuple(outcomes[point.id] for point in spec.points)
    with staged_output(folder, force=force) as stage:
        written = [
            write_file(stage / SUMMARY[0], dumps(summary_document(spec, rows))),
            write_file(stage / SUMMARY[1], summary_csv(spec, rows)),
        ]
        if figures:
            from repik.report.figures_sweep import sweep_figures

            written += sweep_figures(spec.keys, rows, stage)
    return SweepResult(rows, tuple(folder / path.name for path in written))


def remaining(spec: SweepSpec, out: str | pathlib.Path) -> int:
    """How many points of ``spec`` have no complete folder under ``out`` yet."""
    folder = pathlib.Path(out)
    return sum(
        verified(point_folder(folder, p.id), p.overrides, spec.kind, p.raw) is None
        for p in spec.points
    )


def _here(tasks: list[PointTask]) -> Iterator[PointOutcome]:
    for task in tasks:
        yield run_point(task)


def _on_cluster(client: Any, tasks: list[PointTask]) -> Iterator[PointOutcome]:
    """Submit every task, yield the outcomes as they complete; a task that Dask gives up
    on (its workers lost too often) is a failed point."""
    from distributed import as_completed

    futures = {client.submit(run_point, task, pure=False): task for task in tasks}
    for future in as_completed(list(futures), loop=client.loop):
        task = futures[future]
        try:
            yield future.result()
        except Exception as exc:  # KilledWorker, a lost scheduler: this point only
            line = " ".join(f"{type(exc).__name__}: {exc}".split())[:MESSAGE_CHARS]
            yield PointOutcome(task.id, task.overrides, "failed", {}, None, line)
