"""Scalar functions (gradients, Hessians against finite differences) and joint-space boxes."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import quad

from repik._symbolic import joint_symbols
from repik.errors import InputError
from repik.region import Box
from repik.scalar import ScalarFunction

q1, q2, q3 = joint_symbols(3)


def test_gradient_and_hessian_equal_finite_differences() -> None:
    h = ScalarFunction(q1 * sp.sin(q3) + sp.exp(q2) * q1**2, 3)
    q = np.random.default_rng(4).normal(size=(5, 3))
    step = 1e-6 * np.eye(3)
    fd_grad = np.stack([(h.value(q + e) - h.value(q - e)) / 2e-6 for e in step], -1)
    fd_hess = np.stack([(h.gradient(q + e) - h.gradient(q - e)) / 2e-6 for e in step], -1)
    np.testing.assert_allclose(h.gradient(q), fd_grad, atol=1e-8)
    np.testing.assert_allclose(h.hessian(q), fd_hess, atol=1e-8)
    assert not h.is_linear


def test_linear_function_broadcasts_constants() -> None:
    h = ScalarFunction.linear([0.0, -0.9, 1.0])
    q = np.zeros((4, 2, 3))
    assert h.gradient(q).shape == (4, 2, 3) and h.hessian(q).shape == (4, 2, 3, 3)
    np.testing.assert_array_equal(h.gradient(q)[1, 1], [0.0, -0.9, 1.0])
    assert h.is_linear and h.expr == -sp.Rational(9, 10) * q2 + q3


def test_bad_functions() -> None:
    with pytest.raises(InputError, match="unknown symbol"):
        ScalarFunction(sp.Symbol("x") + q1, 3)
    with pytest.raises(InputError, match="zero vector"):
        ScalarFunction.linear([0, 0, 0])


def test_a_hessian_with_a_dirac_delta_is_refused_in_one_line() -> None:
    """``abs`` has a gradient (``sign``) but no Hessian as written: NumPy cannot evaluate
    ``DiracDelta``, so the Hessian is refused with the reason, not a NameError."""
    h = ScalarFunction("abs(q1 - 0.5) + q2**2", 2)
    q = np.array([[0.2, 0.3], [0.9, -0.1]])
    np.testing.assert_array_equal(h.gradient(q), [[-1.0, 0.6], [1.0, -0.2]])
    assert "DiracDelta(q1 - 1/2)" in h.not_twice_differentiable
    with pytest.raises(InputError, match=r"not twice differentiable \(its second derivatives"):
        h.hessian(q)
    for text in ("abs(q1*q2)", "abs(2*q1 + q2)*q2", "abs(sin(q1))"):  # a delta that stays
        assert "DiracDelta" in ScalarFunction(text, 2).not_twice_differentiable, text
    # |q1|³ and |q1 − q2|³ are twice differentiable: their deltas' factors vanish where
    # the deltas sit, and the Hessian is the gradient's central difference
    for text in ("abs(q1)**3 + q2**2", "abs(q1 - q2)**3"):
        f = ScalarFunction(text, 2)
        assert f.not_twice_differentiable == "", text
        h = 1e-6
        fd = np.stack(
            [(f.gradient(q + h * e) - f.gradient(q - h * e)) / (2 * h) for e in np.eye(2)], axis=-1
        )
        np.testing.assert_allclose(f.hessian(q), fd, rtol=0, atol=1e-8)
    smooth = ScalarFunction("sqrt(1 + q1**2) + q2**2", 2)
    assert smooth.not_twice_differentiable == ""
    np.testing.assert_allclose(smooth.hessian(q)[:, 0, 0], (1 + q[:, 0] ** 2) ** -1.5)


def test_gauss_legendre_integrates_exactly_and_skips_fixed_joints() -> None:
    box = Box.around([0.5, -1.0, 0.0], {2: (-np.pi / 12, np.pi / 12), 0: (0.0, 2.0)})
    nodes, weights = box.gauss_legendre(12)
    assert box.free == (0, 2) and nodes.shape == (144, 3)
    np.testing.assert_array_equal(nodes[:, 1], -1.0)
    f = nodes[:, 0] ** 3 * np.cos(nodes[:, 2])
    reference = 4.0 * quad(np.cos, -np.pi / 12, np.pi / 12)[0]  # ∫₀² x³ dx = 4
    assert abs(weights @ f - reference) < 1e-14
    assert np.isclose(weights.sum(), box.measure)


def test_box_sampling_and_validation() -> None:
    box = Box([0.0, -1.0], [1.0, 1.0])
    points = box.sample(1000, seed=1)
    assert (
        points.shape == (1000, 2) and np.all(points >= box.lower) and np.all(points <= box.upper)
    )
    np.testing.assert_array_equal(points, box.sample(1000, seed=1))
    with pytest.raises(InputError, match="must not be below"):
        Box([1.0, 0.0], [0.0, 1.0])
    with pytest.raises(InputError, match="joint index 5"):
        Box.around([0, 0, 0], {5: (0, 1)})


def test_sobol_rule_weights_and_accuracy() -> None:
    box = Box([0.0, -1.0, 0.5, 2.0], [1.0, 1.0, 0.5, 3.0])  # joint 3 fixed
    rule = box.quadrature("sobol", 3000, seed=5)
    assert rule.size == 4096 and rule.rule == "sobol"  # rounded up to a power of two
    assert rule.weights.sum() == pytest.approx(box.measure, rel=1e-14)
    assert np.all(rule.nodes[:, 2] == 0.5)
    assert np.all((rule.nodes >= box.lower) & (rule.nodes <= box.upper))
    f = np.exp(rule.nodes[:, 0]) * np.cos(rule.nodes[:, 1]) * rule.nodes[:, 3] ** 2
    exact = (np.e - 1) * 2 * np.sin(1.0) * (27 - 8) / 3
    assert rule.integrate(f) == pytest.approx(exact, rel=2e-4)
    other = box.quadrature("sobol", 4096, seed=6)
    assert not np.array_equal(other.nodes, rule.nodes)


def test_auto_rule_and_errors() -> None:
    assert Box(np.zeros(3), np.ones(3)).quadrature().rule == "gauss-legendre"
    assert Box(np.zeros(4), np.ones(4)).quadrature().rule == "sobol"
    gl = Box(np.zeros(2), np.ones(2)).quadrature("gauss-legendre", 5)
    assert gl.size == 25 and gl.points == 5
    with pytest.raises(InputError, match="unknown quadrature rule 'simpson'"):
        Box(np.zeros(2), np.ones(2)).quadrature("simpson")


def test_quadrature_sizes_are_bounded_before_any_node_is_built() -> None:
    from repik.limits import MAX_POINTS

    box = Box(np.zeros(7), np.ones(7))
    with pytest.raises(InputError, match=rf"points must be an integer in 1…{MAX_POINTS}, got"):
        box.sobol(MAX_POINTS + 1)
    with pytest.raises(InputError, match=r"100 points per joint over 7 free joints make 100\^7"):
        box.gauss_legendre(100)  # 10¹⁴ nodes: refused by counting, not by building
    with pytest.raises(InputError, match=r"size must be an integer in 1…"):
        box.sample(10**12)
    with pytest.raises(InputError, match=r"9\^7 nodes, more than 4194304"):
        box.gauss_legendre(9)  # 4 782 969 nodes, just above 2²²
    assert box.gauss_legendre(3)[0].shape == (3**7, 7)
