"""The posture task against formulas written here (NumPy, Pinocchio Jacobians)."""

from __future__ import annotations

import numpy as np
import pytest
from tests.inverses.test_damped import START, pinocchio_jacobians

from repik.errors import InputError
from repik.inverses import (
    AugmentedInverse,
    PostureInverse,
    Pseudoinverse,
    WeightedPseudoinverse,
    make_inverse,
)
from repik.manipulators import panda, ppr_arm
from repik.repeatability.lie_bracket import bracket_residuals, check_lie_bracket


def posture_reference(
    J: np.ndarray, q: np.ndarray, xdot: np.ndarray, k: float, rest: np.ndarray, W: np.ndarray
) -> np.ndarray:
    """``G_d ẋ + k (I − G_d J)(q_rest − q)`` with ``G_d = W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹`` by solves."""
    W_inv_Jt = np.linalg.solve(W, np.swapaxes(J, -1, -2))
    G_d = W_inv_Jt @ np.linalg.inv(J @ W_inv_Jt)
    P = np.eye(J.shape[-1]) - G_d @ J
    return np.einsum("bij,bj->bi", G_d, xdot) + k * np.einsum("bij,bj->bi", P, rest - q)


@pytest.mark.parametrize("weighted", [False, True])
def test_apply_equals_the_formula_on_pinocchio_jacobians(weighted: bool) -> None:
    rng = np.random.default_rng(0)
    q = START + rng.uniform(-0.4, 0.4, (10, 7))
    xdot = rng.normal(size=(10, 6))
    weights = np.arange(1.0, 8.0) if weighted else None
    inverse = PostureInverse(panda(), 25.0, START, weights)
    W = np.diag(weights) if weighted else np.eye(7)
    expected = posture_reference(pinocchio_jacobians(q), q, xdot, 25.0, START, W)
    np.testing.assert_allclose(inverse.apply(q, xdot), expected, atol=1e-10)
    G_d = WeightedPseudoinverse(panda(), weights) if weighted else Pseudoinverse(panda())
    np.testing.assert_allclose(inverse(q), G_d(q), atol=0)  # G is G_d


def test_the_bias_moves_in_the_null_space_only() -> None:
    arm = panda()
    inverse = PostureInverse(arm, 10.0, START)
    assert inverse.affine and inverse.exact
    q = START + np.random.default_rng(2).uniform(-0.3, 0.3, (6, 7))
    b = inverse.bias(q)
    assert b.shape == (6, 7) and np.abs(b).max() > 0.1
    np.testing.assert_allclose(np.einsum("bij,bj->bi", arm.jacobian(q), b), 0.0, atol=1e-12)
    np.testing.assert_allclose(inverse.bias(START), 0.0, atol=0)  # at rest: no pull
    assert np.all(Pseudoinverse(arm).bias(q) == 0.0)


def test_derivative_and_margin_are_those_of_G_d() -> None:
    arm = ppr_arm()
    inverse = PostureInverse(arm, 3.0, np.zeros(3), weights=[1.0, 2.0, 3.0])
    q = np.array([[0.2, 0.1, 0.4]])
    desired = WeightedPseudoinverse(arm, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(inverse.derivative(q), desired.derivative(q))
    np.testing.assert_array_equal(inverse.margin(q), desired.margin(q))


def test_the_lie_bracket_test_refuses_an_affine_control() -> None:
    inverse = PostureInverse(ppr_arm(), 10.0, np.zeros(3))
    with pytest.raises(InputError, match="affine control"):
        check_lie_bracket(inverse, np.array([0.2, 0.1, 0.4]))
    with pytest.raises(InputError, match="affine control"):
        bracket_residuals(inverse, np.array([0.2, 0.1, 0.4]))
    assert check_lie_bracket(AugmentedInverse(ppr_arm(), "q3"), [0.2, 0.1, 0.4]).repeatable


@pytest.mark.parametrize(
    ("parameters", "message"),
    [
        ({"gain": -1.0, "rest": START}, "gain"),
        ({"gain": 0.0, "rest": START}, "gain"),
        ({"gain": float("nan"), "rest": START}, "gain"),
        ({"gain": 1e7, "rest": START}, "gain"),
        ({"gain": "10", "rest": START}, "gain"),
        ({"gain": 10.0, "rest": START[:3]}, "rest must be 7 joint values"),
        ({"gain": 10.0, "rest": [np.nan] * 7}, "rest"),
        ({"gain": 10.0, "rest": START, "weights": -np.ones(7)}, "positive definite"),
        ({"gain": 10.0}, "parameters: gain, rest, weights"),
    ],
)
def test_bad_parameters_are_refused(parameters: dict, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(InputError, match=message):
        make_inverse("posture", panda(), **parameters)
