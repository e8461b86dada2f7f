"""Boundary checks refuse what NumPy would silently accept: complex, text, NaN."""

from __future__ import annotations

import numpy as np
import pytest

import repik
from repik.errors import InputError
from repik.fast import compiled

ARM = repik.PlanarChain("RRR", [1.0, 1.0, 1.0])
Q = np.array([0.2, 1.0, 0.8])


@pytest.mark.parametrize(
    ("q", "message"),
    [
        ([0.2 + 1e-3j, 1.0, 0.8], "complex"),
        (Q.astype(complex), "complex"),  # NumPy would drop the imaginary part
        (["0.2", "1.0", "0.8"], "text"),
        ("0.2", "text"),
        ([0.2, np.nan, 0.8], "NaN"),
        ([[0.2, 1.0], [0.8]], "array of numbers"),
    ],
)
def test_the_numpy_api_refuses_what_is_not_real_numbers(q: object, message: str) -> None:
    for call in (ARM.fk, ARM.jacobian, repik.Pseudoinverse(ARM)):
        with pytest.raises(InputError, match=message):
            call(q)


def test_the_compiled_inverse_refuses_nan_and_complex() -> None:
    G = compiled(repik.Pseudoinverse(ARM))
    with pytest.raises(InputError, match="xdot contains NaN"):
        G.velocity(Q, [np.nan, 0.0])
    with pytest.raises(InputError, match="q must be real"):
        G.velocity(Q.astype(complex), [1.0, 0.0])
    with pytest.raises(InputError, match="xdot contains NaN or infinite"):
        G.velocities(np.stack([Q, Q]), [np.inf, 0.0])
    with pytest.raises(InputError, match="q contains NaN"):
        G.matrix([Q, [np.nan, 0.0, 0.0]])
    np.testing.assert_allclose(G.velocity(list(Q), [1.0, 0.0]), G.velocity(Q, [1.0, 0.0]))


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ([1, 1e308, 1], "eigenvalues must lie in"),
        ([1, 1e-308, 1], "eigenvalues must lie in"),
        ([1, 1e15, 1], "condition number 1e\\+15 exceeds"),
    ],
)
def test_weights_that_leave_no_correct_digit_are_refused(
    weights: list[float], message: str
) -> None:
    with pytest.raises(InputError, match=message):
        repik.WeightedPseudoinverse(ARM, weights)
