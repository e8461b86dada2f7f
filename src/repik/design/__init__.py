"""Design of repeatable inverses nearest to a desired one: method 1 (PDE) and the direct method."""

from repik.design.basis import GradientSpan, linear_basis
from repik.design.direct import (
    DirectResult,
    PaperDirectResult,
    design_direct,
    paper_direct_design,
    region_cost,
)
from repik.design.method1 import Method1Result, derive_class, design_method1, optimal_k

__all__ = [
    "DirectResult",
    "GradientSpan",
    "Method1Result",
    "PaperDirectResult",
    "derive_class",
    "design_direct",
    "design_method1",
    "linear_basis",
    "optimal_k",
    "paper_direct_design",
    "region_cost",
]
