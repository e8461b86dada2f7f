"""The direct method (eqs. (12)–(16), (29)–(34)): cost identity, gradient, paper optimum, 3R arm.

References are independent of the code under test: the PPR cost is eq. (29) written
out here and integrated with ``scipy.integrate.quad``; the integrand is compared with
``‖G_r − G_d‖²_F`` from :class:`AugmentedInverse`; the gradient with central differences.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize, minimize_scalar

from repik.design.direct import design_direct, paper_direct_design, region_cost
from repik.design.span import GradientSpan, linear_basis
from repik.errors import DesignError, InputError
from repik.inverses import AugmentedInverse, Pseudoinverse, WeightedPseudoinverse, null_vector
from repik.manipulators import PlanarChain, ppr_arm
from repik.region import Box

PAPER = (-np.pi / 12, np.pi / 12)


def w_eq29(alpha: float, beta: float, gamma: float, t: float) -> np.ndarray:
    """Eq. (29) with the sign for ``n_J = (s, −c, 1)/√2``: ``w = −G_dᵀv/(n_J·v)``."""
    s, c = np.sin(t), np.cos(t)
    numerator = np.array(
        [
            alpha * (1 + c * c) + beta * s * c - gamma * s,
            alpha * s * c + beta * (1 + s * s) + gamma * c,
        ]
    )
    return -numerator / (np.sqrt(2) * (alpha * s - beta * c + gamma))


def quad_cost(alpha: float, beta: float, a: float, b: float) -> float:
    """``∫_a^b ‖w‖² dθ₃`` of eq. (29) with ``γ = 1`` by adaptive quadrature."""
    value, _ = quad(lambda t: float(np.sum(w_eq29(alpha, beta, 1.0, t) ** 2)), a, b, epsabs=1e-14)
    return float(value)


def polar(r: float, psi: float) -> tuple[float, float]:
    """``(α, β)`` from ``r sin ψ = α``, ``r cos ψ = −β``."""
    return r * np.sin(psi), -r * np.cos(psi)


def paper_box(a: float, b: float) -> Box:
    return Box.around(np.zeros(3), {2: (a, b)})


# --- the cost (16) against independent evaluations ------------------------------------


def test_eq29_sign_matches_the_null_vector_convention() -> None:
    arm = ppr_arm()
    t = 0.37
    n_J = null_vector(arm.jacobian(np.array([0.0, 0.0, t])))
    np.testing.assert_allclose(n_J, np.array([np.sin(t), -np.cos(t), 1]) / np.sqrt(2))
    v = np.array([0.3, -0.7, 1.0])
    G_r = AugmentedInverse(arm, gradient=v)(np.array([0.0, 0.0, t]))
    np.testing.assert_allclose(G_r.T @ n_J, w_eq29(*v, t), atol=1e-14)  # w = G_rᵀ n_J


def test_integrand_is_the_frobenius_distance_ppr() -> None:
    arm = ppr_arm()
    span = GradientSpan.build(arm, linear_basis(3), paper_box(-0.4, 0.9), quadrature_points=12)
    for a in np.random.default_rng(1).normal(size=(5, 3)) + np.array([0, 0, 3]):
        G_r = AugmentedInverse(arm, gradient=a)(span.nodes)
        expected = np.sum((G_r - Pseudoinverse(arm)(span.nodes)) ** 2, axis=(-2, -1))
        np.testing.assert_allclose(span.integrand(a), expected, rtol=1e-10)
        by_eq29 = [np.sum(w_eq29(*a, t) ** 2) for t in span.nodes[:, 2]]
        np.testing.assert_allclose(span.integrand(a), by_eq29, rtol=1e-10)


def test_integrand_is_the_frobenius_distance_nonlinear_basis_weighted_desired() -> None:
    arm = PlanarChain("RRR", [1.0, 0.8, 0.6])
    basis = ["q1", "sin(q2)*q3", "q3**2 + q1*q2"]
    desired = WeightedPseudoinverse(arm, [1.0, 2.0, 4.0])
    region = Box([0.1, 0.8, 0.5], [0.4, 1.2, 0.9])
    span = GradientSpan.build(arm, basis, region, desired, quadrature_points=3)
    a = np.array([0.2, -0.5, 1.0])
    G_r = span.inverse(a)
    expected = np.sum((G_r(span.nodes) - desired(span.nodes)) ** 2, axis=(-2, -1))
    np.testing.assert_allclose(span.integrand(a), expected, rtol=1e-9)
    assert span.cost(a) == pytest.approx(region_cost(G_r, desired, region, 3), rel=1e-10)
    np.testing.assert_allclose(
        arm.jacobian(span.nodes) @ G_r(span.nodes),
        np.broadcast_to(np.eye(2), (span.nodes.shape[0], 2, 2)),
        atol=1e-12,
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_matches_central_differences(seed: int) -> None:
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    region = Box([0.0, 0.7, 0.5], [0.6, 1.3, 1.1])
    span = GradientSpan.build(arm, ["q1", "q2", "q3", "cos(q2)"], region, quadrature_points=3)
    a = np.random.default_rng(seed).normal(size=4) + np.array([0, 0, 2, 0])
    _, grad = span.cost_and_gradient(a)
    h = 1e-6
    fd = [(span.cost(a + h * e) - span.cost(a - h * e)) / (2 * h) for e in np.eye(4)]
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())


def test_cost_is_scale_invariant_and_matches_quad() -> None:
    span = GradientSpan.build(ppr_arm(), linear_basis(3), paper_box(*PAPER))
    a = np.array([0.1, -0.6, 1.0])
    assert span.cost(-2.5 * a) == pytest.approx(span.cost(a), rel=1e-13)
    assert span.cost(a) == pytest.approx(quad_cost(0.1, -0.6, *PAPER), rel=1e-11)


def test_region_cost_of_the_paper_design_matches_quad() -> None:
    arm = ppr_arm()
    G_r = AugmentedInverse(arm, gradient=[0.0, -0.9, 1.0])
    cost = region_cost(G_r, Pseudoinverse(arm), paper_box(*PAPER))
    assert cost == pytest.approx(quad_cost(0.0, -0.9, *PAPER), rel=1e-11)
    assert region_cost(Pseudoinverse(arm), Pseudoinverse(arm), paper_box(*PAPER)) == 0.0


# --- the paper's example, eqs. (29)–(34) ----------------------------------------------


def test_paper_design_eq34() -> None:
    result = paper_direct_design(PAPER, r_max=0.9)
    assert result.alpha == pytest.approx(0.0, abs=1e-6)
    assert result.beta == pytest.approx(-0.9, abs=1e-6)
    assert result.gamma == 1.0
    assert result.status == 0 and result.starts_converged >= 1
    assert result.r == pytest.approx(0.9, abs=1e-9)
    assert result.psi == pytest.approx(0.0, abs=1e-6)
    assert result.cost == pytest.approx(quad_cost(0.0, -0.9, *PAPER), rel=1e-9)
    # |n_J·v|/‖v‖ = (1 + 0.9 cos θ₃)/(√2 √1.81), smallest at the ends of the interval
    edge = (1 + 0.9 * np.cos(np.pi / 12)) / np.sqrt(2 * 1.81)
    assert result.min_singularity_margin == pytest.approx(edge, rel=1e-6)
    assert abs(result.min_margin_at[2]) == pytest.approx(np.pi / 12)
    np.testing.assert_allclose(
        result.inverse.gradients(np.zeros(3))[:, 0], [0, -0.9, 1], atol=1e-6
    )


@pytest.mark.parametrize("interval", [(0.2, 0.6), (-1.0, -0.7), (2.5, 2.9)])
def test_paper_psi_is_the_midpoint_and_beats_a_brute_force_grid(
    interval: tuple[float, float],
) -> None:
    a, b = interval
    result = paper_direct_design(interval, r_max=0.9, quadrature_points=32)
    mid = (a + b) / 2
    assert result.psi == pytest.approx(mid, abs=1e-6)  # eq. (33)
    assert result.r == pytest.approx(0.9, abs=1e-9)  # the bound is active for b − a < π/6
    design_cost = quad_cost(result.alpha, result.beta, a, b)
    assert result.cost == pytest.approx(design_cost, rel=1e-9)
    rs, psis = np.linspace(0.5, 0.9, 5), mid + np.linspace(-0.4, 0.4, 9)
    grid = np.array([[quad_cost(*polar(r, p), a, b) for p in psis] for r in rs])
    assert design_cost <= grid.min() + 1e-12
    i, j = np.unravel_index(np.argmin(grid), grid.shape)
    assert (rs[i], psis[j]) == pytest.approx((0.9, mid))
    at_bound = minimize_scalar(
        lambda p: quad_cost(*polar(0.9, p), a, b),
        bounds=(a, b),
        method="bounded",
        options={"xatol": 1e-9},
    )
    assert at_bound.x == pytest.approx(mid, abs=1e-5)


def _reference_unconstrained_optimum() -> tuple[np.ndarray, float]:
    """Nelder–Mead of the quad cost over (α, β) from a grid of starts."""
    best = None
    for start in [(0.0, -0.5), (0.2, -0.9), (-0.2, -0.95), (0.0, -1.1)]:
        res = minimize(
            lambda x: quad_cost(x[0], x[1], *PAPER),
            start,
            method="Nelder-Mead",
            options={"xatol": 1e-10, "fatol": 1e-16, "maxiter": 2000},
        )
        if best is None or res.fun < best.fun:
            best = res
    assert best is not None
    return best.x, float(best.fun)


def test_lifting_r_max_finds_the_interior_unconstrained_optimum() -> None:
    x_ref, cost_ref = _reference_unconstrained_optimum()
    bounded = paper_direct_design(PAPER, r_max=0.999)
    free = paper_direct_design(PAPER, r_max=None, margin=0.05)
    for result in (bounded, free):
        np.testing.assert_allclose([result.alpha, result.beta], x_ref, atol=1e-6)
        assert result.cost == pytest.approx(cost_ref, rel=1e-9)
    # interior: r* ≈ 0.9664 < 1, below the 0.999 bound; cheaper than the r = 0.9 design
    assert 0.96 < bounded.r < 0.97
    assert bounded.cost < paper_direct_design(PAPER, r_max=0.9).cost


# --- a non-paper arm ------------------------------------------------------------------

ARM3 = PlanarChain("RRR", [1.0, 1.0, 1.0])
BOX3 = Box([0.0, 0.7, 0.5], [0.6, 1.3, 1.1])


@pytest.mark.parametrize("fixed", [{2: 1.0}, None])
def test_planar_3r_design_beats_feasible_coordinate_locks(fixed: dict[int, float] | None) -> None:
    eps = 0.1
    result = design_direct(
        ARM3, linear_basis(3), BOX3, fixed=fixed, margin=eps, quadrature_points=5
    )
    J_plus = Pseudoinverse(ARM3)
    assert result.cost == pytest.approx(region_cost(result.inverse, J_plus, BOX3, 5), rel=1e-10)
    dense = np.concatenate([BOX3.grid(9), BOX3.sample(300, seed=7)])
    feasible_locks = 0
    for i in range(3):
        lock = AugmentedInverse(ARM3, gradient=np.eye(3)[i])  # h = q_i
        if lock.algorithmic_margin(dense).min() >= eps:
            feasible_locks += 1
            assert result.cost <= region_cost(lock, J_plus, BOX3, 5)
    assert feasible_locks >= 1
    assert result.min_singularity_margin >= eps * (1 - 1e-3)
    assert result.inverse.algorithmic_margin(dense).min() >= eps * (1 - 1e-3)
    G = result.inverse(dense)
    identity = np.broadcast_to(np.eye(2), (len(dense), 2, 2))
    np.testing.assert_allclose(ARM3.jacobian(dense) @ G, identity, atol=1e-12)


def test_fixed_and_unit_norm_give_the_same_control() -> None:
    one = design_direct(ARM3, linear_basis(3), BOX3, fixed={2: 1.0}, quadrature_points=4)
    unit = design_direct(ARM3, linear_basis(3), BOX3, quadrature_points=4)
    assert np.linalg.norm(unit.coefficients) == pytest.approx(1.0)
    direction = one.coefficients / np.linalg.norm(one.coefficients)
    np.testing.assert_allclose(np.abs(direction @ unit.coefficients), 1.0, atol=1e-8)
    assert unit.cost == pytest.approx(one.cost, rel=1e-8)


def test_active_margin_is_respected_and_locally_optimal() -> None:
    desired = WeightedPseudoinverse(ARM3, [30.0, 1.0, 1.0])
    eps = 0.5
    result = design_direct(
        ARM3,
        linear_basis(3),
        BOX3,
        desired=desired,
        fixed={2: 1.0},
        margin=eps,
        quadrature_points=4,
    )
    assert result.node_margin == pytest.approx(eps, abs=1e-7)  # the constraint is active
    assert result.min_singularity_margin >= eps * (1 - 0.05)
    nodes = result.span.nodes
    best = region_cost(result.inverse, desired, BOX3, 4)
    rng = np.random.default_rng(3)
    feasible = 0
    for step in rng.normal(scale=0.05, size=(12, 2)) * np.abs(result.coefficients[:2]):
        trial = AugmentedInverse(ARM3, gradient=result.coefficients + np.append(step, 0.0))
        if trial.algorithmic_margin(nodes).min() >= eps:
            feasible += 1
            assert region_cost(trial, desired, BOX3, 4) >= best * (1 - 1e-9)
    assert feasible >= 3


def test_margin_holds_at_every_node_beyond_one_constraint_batch() -> None:
    # 8³ = 512 nodes: more than one SLSQP batch of margin constraints (cutting planes)
    desired = WeightedPseudoinverse(ARM3, [30.0, 1.0, 1.0])
    result = design_direct(
        ARM3,
        linear_basis(3),
        BOX3,
        desired=desired,
        fixed={2: 1.0},
        margin=0.5,
        quadrature_points=8,
    )
    assert result.node_count == 512
    margins = result.inverse.algorithmic_margin(result.span.nodes)
    assert margins.min() == pytest.approx(0.5, abs=1e-7)


# --- bad input and impossible designs -------------------------------------------------


def _one_line(excinfo: pytest.ExceptionInfo[BaseException]) -> str:
    message = str(excinfo.value)
    assert "\n" not in message
    return message


def test_rejects_redundancy_other_than_one() -> None:
    arm = PlanarChain("RRRR", [1.0, 1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="r = 1") as excinfo:
        design_direct(arm, linear_basis(4), Box(np.zeros(4), np.ones(4)))
    assert "r = 2" in _one_line(excinfo)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"basis": []}, "non-empty"),
        ({"basis": ["q1", "q4"]}, "q4"),
        ({"fixed": {3: 1.0}}, "0..2"),
        ({"fixed": {0: 0.0}}, "nonzero"),
        ({"fixed": {0: 1.0, 1: 1.0, 2: 1.0}}, "at most 2"),
        ({"norm_bounds": [((0, 5), 0.9)]}, "0..2"),
        ({"norm_bounds": [((0, 1), -1.0)]}, "positive"),
        ({"margin": 1.0}, r"\[0, 1\)"),
        ({"quadrature_points": 0}, "quadrature_points"),
        ({"starts": 0}, "starts"),
        ({"region": Box(np.zeros(2), np.ones(2))}, "region"),
        ({"desired": Pseudoinverse(PlanarChain("RRRR", [1.0] * 4, task="pose"))}, "desired"),
    ],
)
def test_bad_arguments_raise_one_line_input_errors(kwargs: dict[str, object], match: str) -> None:
    arguments: dict[str, object] = {
        "basis": linear_basis(3),
        "region": paper_box(*PAPER),
        "quadrature_points": 8,
        **kwargs,
    }
    with pytest.raises(InputError, match=match) as excinfo:
        design_direct(ppr_arm(), **arguments)
    _one_line(excinfo)


def test_basis_function_in_the_row_space_of_J_is_rejected() -> None:
    # h = x(q) = d1 + cos θ₃: ∇h = (1, 0, −sin θ₃) is the first row of J (eq. (18))
    with pytest.raises(InputError, match=r"basis function 2 .*row space") as excinfo:
        design_direct(ppr_arm(), ["q3", "q1 + cos(q3)"], paper_box(*PAPER), quadrature_points=8)
    _one_line(excinfo)
    # constant gradient e1 at θ₃ = 0 only: n_J = (0, −1, 1)/√2, so n_J·e1 = 0
    with pytest.raises(InputError, match=r"basis function 1 .*row space"):
        design_direct(ppr_arm(), linear_basis(3), paper_box(0.0, 0.0))


def test_no_singularity_free_design_raises_design_error() -> None:
    # e1, e2 only: n_J·v = (α sin θ₃ − β cos θ₃)/√2 changes sign on any interval longer than π
    with pytest.raises(DesignError, match="no feasible") as excinfo:
        design_direct(ppr_arm(), linear_basis(3)[:2], paper_box(-2.0, 2.0), quadrature_points=16)
    _one_line(excinfo)
    # a constant v keeps |n_J·v|/‖v‖ ≤ cos²(π/24) ≈ 0.983 on [−π/12, π/12]
    with pytest.raises(DesignError, match="no feasible"):
        paper_direct_design(PAPER, r_max=None, margin=0.99, quadrature_points=16)


def test_singularity_between_the_nodes_is_caught_by_the_dense_check() -> None:
    # two nodes at θ₃ = ±2/√3: n_J·v = (α sin θ₃ − β cos θ₃)/√2 can keep one sign there,
    # but not on all of [−2, 2]
    with pytest.raises(DesignError, match="algorithmic singularity") as excinfo:
        design_direct(ppr_arm(), linear_basis(3)[:2], paper_box(-2.0, 2.0), quadrature_points=2)
    _one_line(excinfo)


def test_paper_region_must_be_an_interval() -> None:
    with pytest.raises(InputError, match="a < b"):
        paper_direct_design((0.5, 0.5))


def test_best_run_falls_back_on_runs_stalled_at_round_off() -> None:
    """A converged run wins over a cheaper one that only stalled (SLSQP's line search at
    round-off); with no converged run, the cheapest feasible stalled one is taken."""
    from scipy.optimize import OptimizeResult

    from repik.design.optimise import Run, best_run

    def run(cost: float, feasible: bool, success: bool, stalled: bool) -> Run:
        result = OptimizeResult(success=success, status=0 if success else 8, message="m")
        if stalled:
            result.stalled = True
        return Run(np.ones(3), 1, cost, feasible, result)

    converged, stalled = run(2.0, True, True, False), run(1.0, True, False, True)
    assert best_run([stalled, converged], None) is converged  # type: ignore[arg-type]
    infeasible = run(0.5, False, False, True)
    assert best_run([infeasible, stalled, run(1.5, True, False, True)], None) is stalled  # type: ignore[arg-type]
    with pytest.raises(DesignError, match="did not converge"):
        best_run([run(1.0, True, False, False)], None)  # type: ignore[arg-type]
