"""Cyclic simulation: closed end-effector paths and the integration of ``q̇ = G(q) ẋ``."""

from repik.simulation.paths import Circle, Path, Polygon, paper_square
from repik.simulation.simulate import METHODS, SimulationResult, simulate

__all__ = ["METHODS", "Circle", "Path", "Polygon", "SimulationResult", "paper_square", "simulate"]
