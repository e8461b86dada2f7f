"""``repik report DIR``: the interactive report of a finished output folder.

The folder's ``results.json`` says which command wrote it and holds the input file as
read; :func:`folder_report` runs that file again (the runs are deterministic: the
simulations have no randomness, the check's points and the drift map's starts are
seeded or stored) and returns the page of :mod:`repik.report.html_report`. A drift map
is run again from the starts stored in ``drift.npz``. A design folder has no
``results.json``: its ``design.json`` holds the design file as read (``design``), which
is designed again (deterministic too: a fixed rule or seeded points). Files that the
input names (a URDF, a task's experiment file) are found relative to ``inputs`` (the
working directory by default), as the original run found them relative to its TOML
file's folder.
"""

from __future__ import annotations

import io
import json
import pathlib
from collections.abc import Callable
from typing import Any

import numpy as np

from repik.errors import InputError
from repik.files import FileReadError, read_input

RESULTS = "results.json"
DESIGN = "design.json"


def folder_report(
    folder: str | pathlib.Path,
    inputs: str | pathlib.Path | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    force_large: bool = False,
) -> str:
    """The text of ``report.html`` for the output ``folder`` (see the module). A drift
    map is held to ``repik drift``'s bounds on its size unless ``force_large``."""
    out = pathlib.Path(folder)
    results = out / RESULTS
    if not results.is_file():
        if (out / DESIGN).is_file():
            return _design(_read_json(out / DESIGN), str(out / DESIGN), inputs, progress)
        raise InputError(
            f"{out}: no {RESULTS} or {DESIGN} there (not a repik run, drift, design or "
            "check folder)"
        )
    data = _read_json(results)
    source = str(results)
    if "check" in data:
        return _check(data["check"], source, inputs, progress)
    if "drift_map" in data and "experiment" in data:
        return _drift(data, out, source, inputs, progress, force_large)
    if "experiment" in data and "controls" in data:
        return _run(data["experiment"], source, inputs, progress)
    raise InputError(
        f"{results}: no 'experiment' or 'check' key: not written by run, drift, check"
    )


def _read_json(path: pathlib.Path) -> dict[str, Any]:
    try:
        data = json.loads(read_input(path, "design"))
    except FileReadError as exc:
        raise InputError(f"{path}: {exc.reason}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise InputError(f"{path}: cannot be read as JSON ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a repik results file (a JSON object)")
    return data


def _design(data: dict[str, Any], source: str, inputs: Any, progress: Any) -> str:
    from repik.experiment.design_file import parse_design_spec, run_design
    from repik.report.html_report import design_report

    raw = data.get("design")
    if not isinstance(raw, dict):
        raise InputError(
            f"{source}: no 'design' key (the design file as read; written by repik design "
            "since the report); run repik design FILE --report"
        )
    return design_report(run_design(parse_design_spec(raw, source, folder=inputs), progress))


def _run(raw: Any, source: str, inputs: Any, progress: Any) -> str:
    from repik.experiment import parse_experiment, run_experiment
    from repik.report.html_report import run_report

    experiment = parse_experiment(raw, source, folder=inputs)
    return run_report(run_experiment(experiment, progress=progress))


def _check(raw: Any, source: str, inputs: Any, progress: Any) -> str:
    from repik.experiment.check import parse_check, run_check
    from repik.report.html_report import check_report

    return check_report(run_check(parse_check(raw, source, folder=inputs), progress=progress))


def _drift(
    data: dict[str, Any],
    out: pathlib.Path,
    source: str,
    inputs: Any,
    progress: Any,
    force_large: bool,
) -> str:
    from repik.experiment import parse_experiment
    from repik.experiment.drift import MODES, check_drift_job, drift_map
    from repik.report.html_report import drift_report

    settings = data["drift_map"]
    mode = settings.get("mode", "project") if isinstance(settings, dict) else None
    if mode not in MODES:
        raise InputError(
            f"{source}: drift_map.mode: must be one of {', '.join(MODES)}, got {mode!r}"
        )
    arrays = out / "drift.npz"
    if not arrays.is_file():
        raise InputError(f"{out}: no drift.npz there (a drift.zarr map is not re-run)")
    try:
        raw = io.BytesIO(read_input(arrays, "starts"))
        with np.load(raw, allow_pickle=False) as npz:
            samples = np.asarray(npz["samples"], dtype=np.float64)
            names = [str(c) for c in np.asarray(npz["controls"]).ravel()]
    except FileReadError as exc:
        raise InputError(f"{arrays}: {exc.reason}") from None
    except (OSError, KeyError, ValueError, TypeError, EOFError) as exc:
        raise InputError(f"{arrays}: cannot read its samples and controls ({exc})") from None
    experiment = parse_experiment(data["experiment"], source, folder=inputs)
    n = experiment.manipulator.n
    if samples.ndim != 2 or samples.shape[1] != n or not samples.shape[0]:
        raise InputError(f"{arrays}: samples must have shape (N, {n}), got {samples.shape}")
    known = [c.name for c in experiment.controls]
    unknown = [name for name in names if name not in known]
    if unknown or not names:
        raise InputError(
            f"{arrays}: controls {unknown or names} are not controls of the experiment; "
            f"valid choices: {', '.join(known)}"
        )
    check_drift_job(experiment, samples.shape[0], len(names), force_large=force_large)
    result = drift_map(experiment, samples, mode=mode, controls=names, progress=progress)
    return drift_report(result)
