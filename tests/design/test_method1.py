"""Method 1 for the PPR arm: the class (20), the optimum (22)–(28), the stable surface."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import quad, solve_ivp
from scipy.optimize import minimize_scalar

from repik._symbolic import joint_symbols, lambdify_batch
from repik.design.method1 import Method1Result, cost, derive_class, design_method1, optimal_k
from repik.errors import InputError
from repik.inverses import (
    AugmentedInverse,
    NullSpaceInverse,
    Pseudoinverse,
    WeightedPseudoinverse,
)
from repik.manipulators import PlanarChain, ppr_arm
from repik.region import Box
from repik.repeatability.symbolic import check_symbolic, trig_reduce

Q = joint_symbols(3)
TH = Q[2]
S, C = sp.sin(TH), sp.cos(TH)
R2 = sp.sqrt(2)
K = sp.Symbol("k", real=True)
PAPER = (-math.pi / 12, math.pi / 12)


def n_G_19(w1: sp.Expr, w2: sp.Expr) -> sp.Matrix:
    """Eq. (19) as printed in math.md."""
    return sp.Matrix([w1 - S / R2, w2 + C / R2, -w1 * S + w2 * C - 1 / R2])


def n_dot_curl_n(n: sp.Matrix) -> sp.Expr:
    """``n·(∇×n)`` written out component by component (test-local)."""
    d = lambda i, j: sp.diff(n[i], Q[j])  # noqa: E731
    curl = [d(2, 1) - d(1, 2), d(0, 2) - d(2, 0), d(1, 0) - d(0, 1)]
    return sum(n[i] * curl[i] for i in range(3))


def angle_gap(phi: float, psi: float) -> float:
    """Distance of two angles modulo π (``φ`` and ``φ + π`` are the same member)."""
    x = (phi - psi) % math.pi
    return min(x, math.pi - x)


def reference_phi(a: float, b: float, w_d=None) -> tuple[float, float]:
    """Minimise ``∫_a^b ‖w − w_d‖²`` over ``φ`` with quad + grid + bounded Brent."""
    w_d = w_d or (lambda t: (0.0, 0.0))

    def C_phi(phi: float) -> float:
        k, sec2 = math.tan(phi), 1 / math.cos(phi) ** 2

        def integrand(t: float) -> float:
            d1, d2 = w_d(t)
            beta = (math.sin(t) + k * math.cos(t)) / math.sqrt(2)
            return (beta - (d1 - k * d2)) ** 2 / sec2  # eq. (24) for w_d = 0

        return quad(integrand, a, b, epsabs=1e-13, epsrel=1e-12)[0]

    grid = np.linspace(-math.pi / 2 + 1e-9, math.pi / 2 - 1e-9, 121)
    start = grid[int(np.argmin([C_phi(p) for p in grid]))]
    step = grid[1] - grid[0]
    lo, hi = start - step, start + step
    found = minimize_scalar(C_phi, bounds=(lo, hi), method="bounded", options={"xatol": 1e-11})
    return float(found.x), float(found.fun)


# --- the class (20) --------------------------------------------------------------------


def test_class_20_satisfies_condition_8_identically():
    w2 = sp.Function("w2")(TH)
    w1 = K * w2 + (S + K * C) / R2
    assert sp.simplify(n_dot_curl_n(n_G_19(w1, w2))) == 0


def test_infinite_k_member_satisfies_condition_8():
    w1 = sp.Function("w1")(TH)
    assert sp.simplify(n_dot_curl_n(n_G_19(w1, -C / R2))) == 0


def test_optimum_22_23_satisfies_condition_8():
    w1 = (S + K * C) / (R2 * (K**2 + 1))
    w2 = -K * (S + K * C) / (R2 * (K**2 + 1))
    assert sp.simplify(n_dot_curl_n(n_G_19(w1, w2))) == 0
    assert sp.simplify(w1**2 + w2**2 - (S + K * C) ** 2 / (2 * (K**2 + 1))) == 0  # eq. (24)


def test_a_member_outside_the_class_violates_condition_8():
    assert sp.simplify(n_dot_curl_n(n_G_19(sp.Integer(0), sp.Integer(0)))) != 0


def test_derive_class_reproduces_the_paper():
    d = derive_class()
    w1, w2 = d.w
    n1, n2 = w1 - S / R2, w2 + C / R2
    assert sp.simplify(d.reduced_condition - (n2 * n1.diff(TH) - n1 * n2.diff(TH))) == 0
    assert sp.simplify(d.condition - n_dot_curl_n(n_G_19(w1, w2))) == 0
    assert sp.simplify(d.w1_class - (d.k * w2 + (S + d.k * C) / R2)) == 0
    assert sp.simplify(d.w2_at_infinity + C / R2) == 0
    expected = sp.Matrix([1, -d.k]) * (S + d.k * C) / (R2 * (d.k**2 + 1))
    assert sp.simplify(d.w_optimal - expected) == sp.zeros(2, 1)
    assert d.ode_solution.lhs == sp.Function("n1")(TH)


# --- the cost and its minimiser ----------------------------------------------------------


def quad_cost(k: float, a: float, b: float) -> float:
    if math.isinf(k):
        return quad(lambda t: math.cos(t) ** 2 / 2, a, b)[0]
    return quad(lambda t: (math.sin(t) + k * math.cos(t)) ** 2 / (2 * (k**2 + 1)), a, b)[0]


@pytest.mark.parametrize("k", [0.0, 0.7, -3.0, 1e6, math.inf, -math.inf])
@pytest.mark.parametrize("interval", [(-0.3, 0.9), (1.0, 5.5), PAPER])
def test_cost_closed_form_equals_quadrature(k, interval):
    assert cost(k, *interval) == pytest.approx(quad_cost(k, *interval), rel=1e-9, abs=1e-12)


def random_intervals() -> list[tuple[float, float]]:
    rng = np.random.default_rng(7)
    out = []
    for short in [True] * 9 + [False] * 9:
        length = rng.uniform(0.05, math.pi - 0.05) if short else rng.uniform(math.pi + 0.05, 6.2)
        a = rng.uniform(-math.pi, math.pi)
        out.append((a, a + length))
    return [*out, (math.pi / 2 - 0.4, math.pi / 2 + 0.4), (-0.5, 4.0)]


@pytest.mark.parametrize("interval", random_intervals())
def test_closed_form_k_star_is_the_numeric_minimiser(interval):
    best = optimal_k(*interval)
    phi, value = reference_phi(*interval)
    assert best.unique
    assert angle_gap(best.phi, phi) < 1e-5
    assert cost(best.k, *interval) == pytest.approx(value, rel=1e-8, abs=1e-12)


def test_interval_centred_at_half_pi_gives_infinite_k():
    best = optimal_k(math.pi / 2 - 0.4, math.pi / 2 + 0.4)
    assert best.k == math.inf and best.phi == pytest.approx(math.pi / 2)
    result = design_method1((math.pi / 2 - 0.4, math.pi / 2 + 0.4))
    assert result.k_star_is_infinite
    assert sp.simplify(result.w - sp.Matrix([0, -C / R2])) == sp.zeros(2, 1)


def test_half_turn_interval_is_flat_and_not_unique():
    best = optimal_k(0.2, 0.2 + math.pi)
    assert not best.unique
    for k in (-2.0, 0.0, 5.0, math.inf):
        assert cost(k, 0.2, 0.2 + math.pi) == pytest.approx(math.pi / 4)


@pytest.mark.parametrize("interval", [(0.0, 0.0), (1.0, 0.5), (0.0, 2 * math.pi), (0.0, math.inf)])
def test_interval_outside_the_range_is_rejected(interval):
    with pytest.raises(InputError, match="region"):
        optimal_k(*interval)


# --- the design ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper() -> Method1Result:
    return design_method1(PAPER)


def test_paper_region_gives_k_zero(paper):
    assert paper.k_star == 0.0 and paper.phi_star == 0.0 and paper.k_star_unique
    assert not paper.k_star_is_infinite
    assert paper.w == sp.Matrix([S / R2, 0])
    assert paper.cost == pytest.approx(math.pi / 24 - 1 / 8, rel=1e-12)


@pytest.mark.parametrize("interval", [PAPER, (0.3, 1.4), (-1.0, 3.0)])
def test_optimal_inverse_is_an_inverse_and_repeatable(interval):
    result = design_method1(interval)
    q = Box.around(np.zeros(3), {0: (-2, 2), 1: (-2, 2), 2: interval}).sample(32, seed=3)
    JG = ppr_arm().jacobian(q) @ result.inverse(q)
    np.testing.assert_allclose(JG, np.broadcast_to(np.eye(2), JG.shape), atol=1e-12)
    report = check_symbolic(result.inverse, "curl")
    assert report.status == "identically zero"


def test_optimal_inverse_passes_the_bracket_test(paper):
    assert check_symbolic(paper.inverse, "bracket").status == "identically zero"


def null_vector_of_G_transpose(G: np.ndarray) -> np.ndarray:
    return np.linalg.svd(np.swapaxes(G, -1, -2))[2][..., -1, :]


@pytest.mark.parametrize("interval", [PAPER, (0.3, 1.4), (1.0, 5.0)])
def test_stable_surface_gradient_is_parallel_to_n_G(interval):
    result = design_method1(interval)
    grad = sp.Matrix([sp.diff(result.h, x) for x in Q])
    n_G = result.inverse.symbolic_null_vector()
    for entry in grad.cross(n_G):
        assert trig_reduce(entry, Q) == 0
    u0 = result.phi_star
    q = Box.around(np.zeros(3), {0: (-2, 2), 1: (-2, 2), 2: interval}).sample(64, seed=5)
    q = q[np.abs(np.cos(q[:, 2] + u0)) > 1e-3]  # h is singular where cos(θ3 + φ) = 0
    g = lambdify_batch(grad, 3)(q)[..., 0]
    n = null_vector_of_G_transpose(result.inverse(q))
    cross = np.cross(g / np.linalg.norm(g, axis=-1, keepdims=True), n)
    assert np.max(np.abs(cross)) < 1e-10


def test_h_is_constant_along_a_cyclic_task(paper):
    h = paper.inverse.stable_surface_functions()[0]
    inverse = paper.inverse

    def rhs(t: float, q: np.ndarray) -> np.ndarray:
        xdot = np.array([-math.sin(t), math.cos(t)]) * 0.5
        return inverse.apply(q, xdot)

    trajectory = solve_ivp(rhs, (0, 2 * math.pi), [0.0, 0.0, 0.1], rtol=1e-10, atol=1e-12)
    values = h.value(trajectory.y.T)
    assert np.ptp(values) < 1e-7
    assert np.linalg.norm(trajectory.y[:, -1] - trajectory.y[:, 0]) < 1e-6  # repeatable


def test_paper_h_is_the_hand_formula(paper):
    u = TH
    hand = Q[1] - 2 * sp.log((1 + sp.sin(u)) / sp.cos(u)) + sp.sin(u)
    values = np.linspace(-0.5, 0.5, 7)
    f = sp.lambdify(Q, paper.h - hand)
    np.testing.assert_allclose([f(0.3, -0.2, t) for t in values], 0.0, atol=1e-12)


# --- other desired inverses --------------------------------------------------------------


@pytest.mark.parametrize("interval", [(-0.4, 1.1), (-0.5, 4.0)])
def test_pseudoinverse_as_desired_reproduces_eq_28(interval):
    closed = design_method1(interval)
    numeric = design_method1(interval, desired=Pseudoinverse(ppr_arm()))
    assert angle_gap(closed.phi_star, numeric.phi_star) < 1e-10
    assert numeric.cost == pytest.approx(closed.cost, rel=1e-10)
    assert numeric.h is not None


def test_weighted_pseudoinverse_as_desired():
    desired = WeightedPseudoinverse(ppr_arm(), [1.0, 2.0, 3.0])
    interval = (0.3, 1.2)
    result = design_method1(interval, desired=desired)

    def w_d(t: float) -> tuple[float, float]:
        G = desired(np.array([0.0, 0.0, t]))
        n_J = np.array([math.sin(t), -math.cos(t), 1.0]) / math.sqrt(2)
        return tuple(G.T @ n_J)

    phi, value = reference_phi(*interval, w_d=w_d)
    assert angle_gap(result.phi_star, phi) < 1e-5
    assert result.cost == pytest.approx(value, rel=1e-7)
    w_result = lambda t: result.inverse.w(np.array([0.0, 0.0, t]))  # noqa: E731
    distance = quad(lambda t: float(np.sum((w_result(t) - w_d(t)) ** 2)), *interval)[0]
    assert distance == pytest.approx(result.cost, rel=1e-7)
    assert check_symbolic(result.inverse, "curl").status == "identically zero"


def test_desired_of_another_arm_is_rejected():
    with pytest.raises(InputError, match="PPR"):
        design_method1(PAPER, desired=Pseudoinverse(PlanarChain("RRR", [1, 1, 1])))


def test_desired_depending_on_the_prismatic_joints_is_rejected():
    desired = AugmentedInverse(ppr_arm(), Q[0] ** 2 / 10 + Q[2])
    with pytest.raises(InputError, match="θ3 only"):
        design_method1(PAPER, desired=desired)


def test_region_as_a_box():
    box = Box.around(np.zeros(3), {2: PAPER})
    assert design_method1(box).k_star == 0.0
    with pytest.raises(InputError, match="θ3"):
        design_method1(Box.around(np.zeros(3), {0: (0, 1), 2: PAPER}))


def test_desired_without_a_symbolic_form_gives_a_numeric_design():
    def w_d(q: np.ndarray) -> np.ndarray:
        return np.stack([0.2 * np.cos(q[..., 2]), 0.1 + 0 * q[..., 2]], axis=-1)

    desired = NullSpaceInverse(ppr_arm(), w_d)
    interval = (-0.2, 0.9)
    result = design_method1(interval, desired=desired)
    assert result.w is None and result.h is None
    phi, value = reference_phi(*interval, w_d=lambda t: tuple(w_d(np.array([0.0, 0.0, t]))))
    assert angle_gap(result.phi_star, phi) < 1e-5
    assert result.cost == pytest.approx(value, rel=1e-7)
    q = Box.around(np.zeros(3), {0: (-1, 1), 2: interval}).sample(16, seed=2)
    JG = ppr_arm().jacobian(q) @ result.inverse(q)
    np.testing.assert_allclose(JG, np.broadcast_to(np.eye(2), JG.shape), atol=1e-12)


@pytest.mark.parametrize("k", ["x", None, math.nan])
def test_cost_rejects_a_k_that_is_not_a_number(k):
    with pytest.raises(InputError, match="k must be"):
        cost(k, 0.0, 1.0)


def test_result_derives_the_class_only_when_asked():
    result = design_method1()
    assert "derivation" not in vars(result)  # not computed by the design
    assert result.derivation is derive_class()
    assert "derivation" in vars(result)  # kept once asked
