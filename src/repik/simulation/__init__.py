"""Cyclic simulation: closed end-effector paths and the integration of ``q̇ = G(q) ẋ``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from repik._lazy import exports
from repik.simulation.simulate import METHODS, SimulationResult, simulate

if TYPE_CHECKING:
    from repik.simulation.batch import BatchResult, integrate_batch
    from repik.simulation.expression_path import ExpressionPath
    from repik.simulation.feedback import task_error_vector
    from repik.simulation.fixed import simulate_fixed
    from repik.simulation.measures import CycleMeasures, batch_measures, cycle_measures
    from repik.simulation.paths import Circle, Path, Polygon, paper_square
    from repik.simulation.segment_path import SegmentLoop
    from repik.simulation.starts import Projection, project_starts, sample_box, translated
    from repik.simulation.tableaus import FIXED_METHODS, TABLEAUS, Tableau
    from repik.simulation.watch import LimitReport, Violation
    from repik.simulation.waypoint_path import WaypointPath

__all__ = [
    "FIXED_METHODS",
    "METHODS",
    "TABLEAUS",
    "BatchResult",
    "Circle",
    "CycleMeasures",
    "ExpressionPath",
    "LimitReport",
    "Path",
    "Polygon",
    "Projection",
    "SegmentLoop",
    "SimulationResult",
    "Tableau",
    "Violation",
    "WaypointPath",
    "batch_measures",
    "cycle_measures",
    "integrate_batch",
    "paper_square",
    "project_starts",
    "sample_box",
    "simulate",
    "simulate_fixed",
    "task_error_vector",
    "translated",
]

# Each public name's module, imported on first use (repik._lazy).
__getattr__, __dir__ = exports(
    __name__,
    {
        "BatchResult": "repik.simulation.batch",
        "integrate_batch": "repik.simulation.batch",
        "ExpressionPath": "repik.simulation.expression_path",
        "task_error_vector": "repik.simulation.feedback",
        "simulate_fixed": "repik.simulation.fixed",
        "CycleMeasures": "repik.simulation.measures",
        "batch_measures": "repik.simulation.measures",
        "cycle_measures": "repik.simulation.measures",
        "Circle": "repik.simulation.paths",
        "Path": "repik.simulation.paths",
        "Polygon": "repik.simulation.paths",
        "paper_square": "repik.simulation.paths",
        "SegmentLoop": "repik.simulation.segment_path",
        "Projection": "repik.simulation.starts",
        "project_starts": "repik.simulation.starts",
        "sample_box": "repik.simulation.starts",
        "translated": "repik.simulation.starts",
        "FIXED_METHODS": "repik.simulation.tableaus",
        "TABLEAUS": "repik.simulation.tableaus",
        "Tableau": "repik.simulation.tableaus",
        "LimitReport": "repik.simulation.watch",
        "Violation": "repik.simulation.watch",
        "WaypointPath": "repik.simulation.waypoint_path",
    },
)
