"""Cyclic simulation: closed end-effector paths and the integration of ``q̇ = G(q) ẋ``."""

from repik.simulation.batch import BatchResult, integrate_batch
from repik.simulation.expression_path import ExpressionPath
from repik.simulation.feedback import task_error_vector
from repik.simulation.fixed import simulate_fixed
from repik.simulation.measures import CycleMeasures, batch_measures, cycle_measures
from repik.simulation.paths import Circle, Path, Polygon, paper_square
from repik.simulation.segment_path import SegmentLoop
from repik.simulation.simulate import METHODS, SimulationResult, simulate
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
