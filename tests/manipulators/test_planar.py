"""Planar chains: kinematics against finite differences, SymPy and the paper's eqs. (17)–(18)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from repik._symbolic import lambdify_batch
from repik.errors import InputError, UnknownNameError
from repik.manipulators import PlanarChain, ppr_arm
from strategies import configurations, planar_arms

H = 1e-6


def central_difference(fn, q: np.ndarray, n: int) -> np.ndarray:
    """``∂fn/∂q_k`` stacked on a new last axis (step 1e-6: error ~1e-10)."""
    steps = H * np.eye(n)
    return np.stack([(fn(q + steps[k]) - fn(q - steps[k])) / (2 * H) for k in range(n)], -1)


def test_ppr_matches_eqs_17_18() -> None:
    arm = ppr_arm()
    rng = np.random.default_rng(1)
    q = rng.uniform(-3, 3, size=(50, 3))
    d1, d2, t3 = q.T
    np.testing.assert_allclose(arm.fk(q), np.stack([d1 + np.cos(t3), d2 + np.sin(t3)], -1))
    J = arm.jacobian(q)
    expected = np.zeros((50, 2, 3))
    expected[:, 0, 0] = expected[:, 1, 1] = 1
    expected[:, 0, 2], expected[:, 1, 2] = -np.sin(t3), np.cos(t3)
    np.testing.assert_array_equal(J, expected)  # exact: offsets of π/2 are snapped
    q1, q2, q3 = arm.symbols
    assert arm.symbolic().f == sp.Matrix([q1 + sp.cos(q3), q2 + sp.sin(q3)])
    assert arm.joint_names == ("d1", "d2", "theta3") and arm.joint_kinds == ("P", "P", "R")


def test_three_r_arm_by_hand() -> None:
    lengths = np.array([1.0, 0.8, 0.5, 0.3])
    arm = PlanarChain("RRRR", lengths, task="pose")
    q = np.array([0.3, -0.4, 1.1, 0.7])
    a = np.cumsum(q)
    x = np.sum(lengths * np.cos(a))
    y = np.sum(lengths * np.sin(a))
    np.testing.assert_allclose(arm.fk(q), [x, y, a[-1]], rtol=0, atol=1e-15)


@given(planar_arms(), st.data())
def test_jacobian_equals_finite_differences(arm: PlanarChain, data: st.DataObject) -> None:
    q = data.draw(configurations(arm.n, 3))
    np.testing.assert_allclose(
        arm.jacobian(q), central_difference(arm.fk, q, arm.n), rtol=0, atol=1e-8
    )


@given(planar_arms(), st.data())
def test_jacobian_derivative_equals_finite_differences(
    arm: PlanarChain, data: st.DataObject
) -> None:
    q = data.draw(configurations(arm.n, 2))
    np.testing.assert_allclose(
        arm.jacobian_derivative(q), central_difference(arm.jacobian, q, arm.n), atol=1e-8
    )


@given(planar_arms(max_joints=4), st.data())
def test_numeric_equals_symbolic(arm: PlanarChain, data: st.DataObject) -> None:
    q = data.draw(configurations(arm.n, 4))
    sym = arm.symbolic()
    np.testing.assert_allclose(lambdify_batch(sym.f, arm.n)(q)[..., 0], arm.fk(q), atol=1e-12)
    np.testing.assert_allclose(lambdify_batch(sym.J, arm.n)(q), arm.jacobian(q), atol=1e-12)


@pytest.mark.parametrize("shape", [(), (1,), (7,), (2, 3)])
def test_batch_shapes(shape: tuple[int, ...]) -> None:
    arm = PlanarChain("RPRR", [1, 0.5, 1, 0.3], task="pose")
    q = np.random.default_rng(0).normal(size=(*shape, 4))
    assert arm.fk(q).shape == (*shape, 3)
    assert arm.jacobian(q).shape == (*shape, 3, 4)
    assert arm.jacobian_derivative(q).shape == (*shape, 3, 4, 4)
    flat = arm.jacobian(q.reshape(-1, 4)).reshape(*shape, 3, 4)
    np.testing.assert_array_equal(flat, arm.jacobian(q))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"joints": "RXR", "lengths": [1, 1, 1]}, "unknown joint letter"),
        ({"joints": "", "lengths": []}, "non-empty"),
        ({"joints": "RRR", "lengths": [1, 1]}, "lengths must have shape"),
        ({"joints": "RRR", "lengths": [1, 1, 1], "task": "pose"}, "needs more than 3 joints"),
        ({"joints": "RR", "lengths": [1, 1]}, "needs more than 2 joints"),
    ],
)
def test_bad_arms(kwargs: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        PlanarChain(**kwargs)


def test_unknown_task_lists_choices() -> None:
    with pytest.raises(UnknownNameError, match="valid choices: pose, position"):
        PlanarChain("RRR", [1, 1, 1], task="orientation")


def test_bad_configuration_shape() -> None:
    with pytest.raises(InputError, match=r"q must have shape \(\.\.\., 3\), got \(2,\)"):
        ppr_arm().fk([0.0, 1.0])
    with pytest.raises(InputError, match="NaN"):
        ppr_arm().jacobian([0.0, np.nan, 1.0])
