"""Gregory's rule on uniform grids: exact on polynomials, eighth order on smooth functions."""

from __future__ import annotations

import numpy as np
import pytest

from repik.errors import InputError
from repik.simulation.quadrature import ORDER, end_corrections, uniform_weights


def smooth(t: np.ndarray) -> np.ndarray:
    """Not periodic on [0, 1], so the plain trapezoid rule is only second order."""
    return (1 + t) * np.exp(np.sin(2 * np.pi * t))


NODES, WEIGHTS = np.polynomial.legendre.leggauss(80)  # exact to round-off for this integrand
REFERENCE = float(WEIGHTS @ smooth((NODES + 1) / 2)) / 2


def test_the_first_correction_is_gregorys() -> None:
    assert end_corrections(2) == pytest.approx((-1 / 12, 1 / 12), rel=1e-15)


@pytest.mark.parametrize("samples", [2, 3, 5, 8, 9, 16, 40])
def test_polynomials_below_the_order_are_exact(samples: int) -> None:
    t = np.linspace(-0.5, 2.0, samples)
    w = uniform_weights(t)
    for degree in range(min(ORDER, samples)):
        exact = (2.0 ** (degree + 1) - (-0.5) ** (degree + 1)) / (degree + 1)
        assert w @ t**degree == pytest.approx(exact, rel=1e-13, abs=1e-13)


def test_the_error_falls_with_the_eighth_power_of_the_spacing() -> None:
    errors = {}
    for samples in (50, 100, 200):
        t = np.linspace(0.0, 1.0, samples)
        errors[samples] = abs(uniform_weights(t) @ smooth(t) - REFERENCE)
    assert errors[50] < 5e-9 and errors[100] < 5e-11 and errors[200] < 1e-13
    assert errors[50] / errors[100] > 2**7
    t = np.linspace(0.0, 1.0, 200)  # the trapezoid rule, for scale
    assert abs(uniform_weights(t, order=2) @ smooth(t) - REFERENCE) > 1e-7


def test_non_uniform_or_short_grids_are_refused() -> None:
    with pytest.raises(InputError, match="uniformly spaced"):
        uniform_weights(np.array([0.0, 0.1, 0.3]))
    with pytest.raises(InputError, match="at least two samples"):
        uniform_weights(np.array([0.0]))
