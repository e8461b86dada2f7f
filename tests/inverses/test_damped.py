"""Damped least squares against formulas written here, on repik's and Pinocchio's Panda."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp
from tests.manipulators.test_pinocchio_reference import FINGERS, panda_urdf

from repik.errors import InputError
from repik.inverses import DampedPseudoinverse, Pseudoinverse, make_inverse
from repik.manipulators import PlanarChain, panda, ppr_arm
from repik.repeatability.lie_bracket import check_lie_bracket

START = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])


def pinocchio_jacobians(q: np.ndarray) -> np.ndarray:
    """The flange's LOCAL_WORLD_ALIGNED Jacobians ``(B, 6, 7)`` of the URDF Panda."""
    full = pin.buildModelFromUrdf(str(panda_urdf()))
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in FINGERS], pin.neutral(full))
    data, frame = model.createData(), model.getFrameId("panda_link8")
    out = []
    for row in q:
        pin.computeJointJacobians(model, data, row)
        pin.updateFramePlacements(model, data)
        out.append(pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED))
    return np.array(out)


def damped_reference(J: np.ndarray, lam: float) -> np.ndarray:
    """``V diag(σ/(σ² + λ²)) Uᵀ`` from NumPy's SVD of ``J``."""
    U, sigma, Vt = np.linalg.svd(J, full_matrices=False)
    gains = sigma / (sigma**2 + lam**2)
    return np.einsum("...ki,...k,...jk->...ij", Vt, gains, U)


@pytest.mark.parametrize("lam", [1e-6, 0.01, 0.5])
def test_equals_the_svd_formula_on_pinocchio_jacobians(lam: float) -> None:
    q = START + np.random.default_rng(0).uniform(-0.4, 0.4, (12, 7))
    G = DampedPseudoinverse(panda(), lam)(q)
    np.testing.assert_allclose(G, damped_reference(pinocchio_jacobians(q), lam), atol=1e-11)


def test_not_exact_and_lags_by_the_damping() -> None:
    arm, lam = panda(), 0.05
    inverse = DampedPseudoinverse(arm, lam)
    assert not inverse.exact and not inverse.affine and Pseudoinverse(arm).exact
    J = arm.jacobian(START)
    JJt = J @ J.T
    np.testing.assert_allclose(
        J @ inverse(START), JJt @ np.linalg.inv(JJt + lam**2 * np.eye(6)), atol=1e-12
    )
    assert np.abs(J @ inverse(START) - np.eye(6)).max() > 1e-3
    np.testing.assert_array_equal(inverse.bias(START), np.zeros(7))


def test_exists_at_a_kinematic_singularity_with_a_positive_margin() -> None:
    arm, lam = panda(), 0.01
    inverse = DampedPseudoinverse(arm, lam)
    q = np.zeros(7)  # stretched straight up: J loses rank
    assert float(Pseudoinverse(arm).margin(q)) < 1e-9
    sigma = np.linalg.svd(arm.jacobian(q), compute_uv=False)
    expected = np.sqrt((sigma[-1] ** 2 + lam**2) / (sigma[0] ** 2 + lam**2))
    np.testing.assert_allclose(inverse.margin(q), expected, rtol=1e-10)
    G = inverse(q)  # no SingularityError
    assert np.all(np.isfinite(G)) and np.linalg.norm(G, 2) <= 1 / (2 * lam) * (1 + 1e-9)


@pytest.mark.parametrize("arm", [panda(), PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4])])
def test_analytic_derivative_equals_finite_differences(arm) -> None:  # type: ignore[no-untyped-def]
    inverse = DampedPseudoinverse(arm, 0.05)
    q = 0.2 + np.random.default_rng(1).uniform(-0.5, 0.5, (5, arm.n))
    # fourth-order differences: truncation ~ h⁴ (1e-16 here), round-off ~ ε/h (1e-12)
    np.testing.assert_allclose(
        inverse.derivative(q), inverse.finite_difference(q, 1e-4), atol=1e-9
    )


def test_symbolic_form_equals_the_numeric_one() -> None:
    arm = ppr_arm()
    inverse = DampedPseudoinverse(arm, 0.1)
    q = np.array([0.3, -0.2, 0.7])
    G = sp.lambdify(arm.symbols, inverse.symbolic())(*q)
    np.testing.assert_allclose(np.array(G, dtype=float), inverse(q), atol=1e-13)


def test_its_bracket_verdict_is_the_pseudoinverses() -> None:
    """``span(G) = span(Jᵀ)``: the oblique projector gives DLS the same verdict."""
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    q = np.array([[0.2, 1.0, 0.8], [0.5, 0.4, 1.2]])
    damped = check_lie_bracket(DampedPseudoinverse(arm, 0.05), q)
    plain = check_lie_bracket(Pseudoinverse(arm), q)
    assert damped.repeatable is False and plain.repeatable is False


@pytest.mark.parametrize("bad", [0.0, -0.01, 1e-7, 1e3, float("nan"), float("inf"), "0.1", True])
def test_bad_damping_is_refused(bad: object) -> None:
    with pytest.raises(InputError, match="damping"):
        make_inverse("damped_pseudoinverse", panda(), damping=bad)
