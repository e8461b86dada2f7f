"""Repeatability analysis: the numeric Lie bracket test and its exact symbolic forms."""

from repik.repeatability.lie_bracket import LieBracketReport, bracket_residuals, check_lie_bracket

__all__ = ["LieBracketReport", "bracket_residuals", "check_lie_bracket"]
