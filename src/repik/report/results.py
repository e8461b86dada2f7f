"""Machine-readable results: ``results.json`` of ``repik reproduce`` and its JSON Schema.

The schema ships with the package (``results.schema.json`` beside this module) and
documents every key; the tests validate real output against it. Numbers are plain
JSON floats at full precision (``float`` round-trips through ``json`` exactly).
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

import numpy as np

from repik._version import __version__
from repik.paper import ControlRun, PaperReproduction
from repik.simulation.measures import cycle_measures

SCHEMA_NAME = "results.schema.json"


def results_schema() -> dict[str, Any]:
    """The JSON Schema of ``results.json``."""
    text = resources.files("repik.report").joinpath(SCHEMA_NAME).read_text(encoding="utf-8")
    schema: dict[str, Any] = json.loads(text)
    return schema


def paper_results(repro: PaperReproduction) -> dict[str, Any]:
    """``results.json`` content for a :class:`~repik.paper.PaperReproduction`."""
    m1, direct = repro.method1, repro.direct
    return {
        "repik_version": __version__,
        "region": [float(repro.region[0]), float(repro.region[1])],
        "cycles": repro.cycles,
        "orientation": repro.orientation,
        "method1": {
            "k_star": None if m1.k_star_is_infinite else float(m1.k_star),
            "k_star_is_infinite": bool(m1.k_star_is_infinite),
            "k_star_unique": bool(m1.k_star_unique),
            "cost": float(m1.cost),
        },
        "direct": {
            "alpha": float(direct.alpha),
            "beta": float(direct.beta),
            "gamma": float(direct.gamma),
            "r_max": float(repro.r_max),
            "cost": float(direct.cost),
            "min_singularity_margin": float(direct.min_singularity_margin),
        },
        "controls": {key: control_results(run) for key, run in repro.controls.items()},
        "timings_s": {key: float(value) for key, value in repro.timings.items()},
    }


def control_results(run: ControlRun) -> dict[str, Any]:
    """The per-control block: corners, end of each cycle, drift, speeds, errors, cost, the
    effort, excess effort (against the pseudoinverse) and change of each cycle, and the
    joint limits met (none on the paper's arm)."""
    sim = run.simulation
    measures = cycle_measures(sim)
    return {
        "label": run.label,
        "corners": to_json(sim.corners),
        "end_of_cycle": to_json(sim.end_of_cycle),
        "drift": to_json(sim.drift),
        "max_joint_speed": float(sim.max_joint_speed),
        "max_tracking_error": float(sim.max_tracking_error),
        "cost": float(run.cost),
        "effort": to_json(measures.effort),
        "excess_effort": to_json(measures.excess_effort),
        "cycle_change": to_json(measures.cycle_change),
        "limits": None if sim.limits is None else sim.limits.summary(),
    }


def to_json(value: Any) -> Any:
    """NumPy arrays and scalars as nested lists of Python floats (finite only)."""
    array = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise ValueError("results must be finite numbers")
    return array.tolist()


def dumps(data: dict[str, Any]) -> str:
    """JSON text with full-precision floats, refusing NaN and infinities."""
    return json.dumps(data, indent=2, allow_nan=False) + "\n"
