"""Repeatability analysis: the numeric Lie bracket test and its exact symbolic forms."""

from repik.repeatability.lie_bracket import LieBracketReport, bracket_residuals, check_lie_bracket
from repik.repeatability.symbolic import (
    SymbolicReport,
    check_symbolic,
    curl_condition,
    integrability_expressions,
    lie_bracket,
)

__all__ = [
    "LieBracketReport",
    "SymbolicReport",
    "bracket_residuals",
    "check_lie_bracket",
    "check_symbolic",
    "curl_condition",
    "integrability_expressions",
    "lie_bracket",
]
