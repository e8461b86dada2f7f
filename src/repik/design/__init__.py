"""Design of repeatable inverses nearest to a desired one: method 1 (PDE) and the direct method."""

from repik.design.basis import GradientSpan, linear_basis
from repik.design.direct import (
    DirectResult,
    PaperDirectResult,
    design_direct,
    paper_direct_design,
    region_cost,
)

__all__ = [
    "DirectResult",
    "GradientSpan",
    "PaperDirectResult",
    "design_direct",
    "linear_basis",
    "paper_direct_design",
    "region_cost",
]
