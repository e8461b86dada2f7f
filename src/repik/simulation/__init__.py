"""Cyclic simulation: closed end-effector paths and the integration of ``q̇ = G(q) ẋ``."""

from repik.simulation.batch import BatchResult, integrate_batch
from repik.simulation.fixed import simulate_fixed
from repik.simulation.paths import Circle, Path, Polygon, paper_square
from repik.simulation.simulate import METHODS, SimulationResult, simulate
from repik.simulation.starts import Projection, project_starts, sample_box, translated
from repik.simulation.tableaus import FIXED_METHODS, TABLEAUS, Tableau
from repik.simulation.watch import LimitReport, Violation

__all__ = [
    "FIXED_METHODS",
    "METHODS",
    "TABLEAUS",
    "BatchResult",
    "Circle",
    "LimitReport",
    "Path",
    "Polygon",
    "Projection",
    "SimulationResult",
    "Tableau",
    "Violation",
    "integrate_batch",
    "paper_square",
    "project_starts",
    "sample_box",
    "simulate",
    "simulate_fixed",
    "translated",
]
