"""Design of repeatable inverses nearest to a desired one.

Method 1 (the PDE method: :func:`design_method1` for the paper's arm,
:func:`integrability_pde` / :func:`solve_pde` for any single-redundancy arm), the
paper's direct method (:func:`design_direct`) and the design engine (:func:`design_inverse`:
any arm and ``r``, rich gradient bases, certified margins, built-in verification).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from repik._lazy import exports

if TYPE_CHECKING:
    from repik.design.bases import FAMILIES, GradientBasis, build_basis, from_functions
    from repik.design.certificate import MarginCertificate
    from repik.design.designed import DesignedInverse
    from repik.design.direct import (
        DirectResult,
        PaperDirectResult,
        design_direct,
        paper_direct_design,
        region_cost,
    )
    from repik.design.engine import DesignResult, design_inverse
    from repik.design.method1 import Method1Result, derive_class, design_method1, optimal_k
    from repik.design.pde import PdeResult, PdeSolution, integrability_pde, satisfies, solve_pde
    from repik.design.span import GradientSpan, linear_basis
    from repik.design.terms import ProductTerms
    from repik.design.verification import Verification, VerifyOptions

__all__ = [
    "FAMILIES",
    "DesignResult",
    "DesignedInverse",
    "DirectResult",
    "GradientBasis",
    "GradientSpan",
    "MarginCertificate",
    "Method1Result",
    "PaperDirectResult",
    "PdeResult",
    "PdeSolution",
    "ProductTerms",
    "Verification",
    "VerifyOptions",
    "build_basis",
    "derive_class",
    "design_direct",
    "design_inverse",
    "design_method1",
    "from_functions",
    "integrability_pde",
    "linear_basis",
    "optimal_k",
    "paper_direct_design",
    "region_cost",
    "satisfies",
    "solve_pde",
]

# Each public name's module, imported on first use (repik._lazy).
__getattr__, __dir__ = exports(
    __name__,
    {
        "FAMILIES": "repik.design.bases",
        "GradientBasis": "repik.design.bases",
        "build_basis": "repik.design.bases",
        "from_functions": "repik.design.bases",
        "MarginCertificate": "repik.design.certificate",
        "DesignedInverse": "repik.design.designed",
        "DirectResult": "repik.design.direct",
        "PaperDirectResult": "repik.design.direct",
        "design_direct": "repik.design.direct",
        "paper_direct_design": "repik.design.direct",
        "region_cost": "repik.design.direct",
        "DesignResult": "repik.design.engine",
        "design_inverse": "repik.design.engine",
        "Method1Result": "repik.design.method1",
        "derive_class": "repik.design.method1",
        "design_method1": "repik.design.method1",
        "optimal_k": "repik.design.method1",
        "PdeResult": "repik.design.pde",
        "PdeSolution": "repik.design.pde",
        "integrability_pde": "repik.design.pde",
        "satisfies": "repik.design.pde",
        "solve_pde": "repik.design.pde",
        "GradientSpan": "repik.design.span",
        "linear_basis": "repik.design.span",
        "ProductTerms": "repik.design.terms",
        "Verification": "repik.design.verification",
        "VerifyOptions": "repik.design.verification",
    },
)
