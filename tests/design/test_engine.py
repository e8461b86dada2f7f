"""The design engine: cost for any r, the optimum against closed forms, certificates.

Independent references: method 1's closed-form optimum ``π/24 − 1/8`` (eq. (25)); the
unconstrained constant-gradient optimum by ``quad`` of eq. (29) and Nelder–Mead;
``‖G_r − G_d‖²_F`` from the designed inverse's own solve of ``[J; Vᵀ]``; central
differences; long simulations with the adaptive integrator.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize

from repik.design.bases import build_basis
from repik.design.designed import DesignedInverse
from repik.design.engine import PROOF_ROOM, design_inverse, imposed_margin
from repik.design.span import GradientSpan
from repik.design.subspace import SubspaceSolution, _margin_values, solve_subspace
from repik.design.verification import VerifyOptions, verification_circle
from repik.errors import DesignError, InputError
from repik.inverses import Pseudoinverse, WeightedPseudoinverse
from repik.manipulators import PlanarChain, panda, ppr_arm
from repik.region import Box
from repik.simulation import simulate

PPR_REGION = Box([0, 0, -np.pi / 12], [0, 0, np.pi / 12])
METHOD1_COST = np.pi / 24 - 1 / 8  # eq. (25) at k* = 0 for [−π/12, π/12]
ARM4 = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4])
Q4 = np.array([0.3, 0.9, 0.8, 0.7])
BOX4 = Box(Q4 - 0.2, Q4 + 0.2)


def span4(families: list[dict[str, object]], points: int = 4) -> GradientSpan:
    basis = build_basis(families, 4, region=BOX4, manipulator=ARM4)
    return GradientSpan.build(
        ARM4, basis, BOX4, quadrature=BOX4.quadrature("gauss-legendre", points)
    )


def test_r2_integrand_is_the_frobenius_distance_and_gauge_invariant() -> None:
    span = span4([{"kind": "linear"}, {"kind": "polynomial", "degree": 2}])
    A = np.random.default_rng(0).normal(size=(span.size, 2))
    G_r = DesignedInverse(ARM4, span.basis, A)(span.nodes)
    expected = np.sum((G_r - Pseudoinverse(ARM4)(span.nodes)) ** 2, axis=(-2, -1))
    np.testing.assert_allclose(span.integrand(A), expected, rtol=1e-9)
    R = np.array([[2.0, 0.3], [-0.5, 1.1]])
    assert span.cost(A @ R) == pytest.approx(span.cost(A), rel=1e-11)


def test_r2_cost_and_margin_gradients_equal_central_differences() -> None:
    span = span4([{"kind": "linear"}, {"kind": "polynomial", "degree": 2}], points=3)
    A = np.random.default_rng(1).normal(size=(span.size, 2))
    _, grad = span.cost_and_gradient(A)
    values, jac = _margin_values(span, A, 1, 0.05)
    h = 1e-7
    for k in range(A.size):
        E = np.zeros(A.size)
        E[k] = h
        E = E.reshape(A.shape)
        fd = (span.cost(A + E) - span.cost(A - E)) / (2 * h)
        assert grad.ravel()[k] == pytest.approx(fd, rel=1e-5, abs=1e-9 * np.abs(grad).max())
        dm = _margin_values(span, A + E, 1, 0.05)[0] - _margin_values(span, A - E, 1, 0.05)[0]
        np.testing.assert_allclose(jac[:, k], dm / (2 * h), atol=1e-6)
    assert values.shape == (span.nodes.shape[0],)


def test_solve_subspace_returns_a_frozen_solution_with_orthonormal_coefficients() -> None:
    span = span4([{"kind": "linear"}], points=3)
    found = solve_subspace(span, 0.0, 1)
    assert isinstance(found, SubspaceSolution)
    np.testing.assert_allclose(found.coefficients.T @ found.coefficients, np.eye(2), atol=1e-12)
    assert found.sign in (1, -1)
    assert (found.starts_tried, found.starts_converged) == (1, 1)
    assert found.iterations > 0 and found.message
    with pytest.raises(dataclasses.FrozenInstanceError):
        found.sign = -found.sign  # type: ignore[misc]


def test_ppr_cost_decreases_to_method_1_and_never_below() -> None:
    costs = []
    for degree in (None, 3, 5, 7):
        families = [{"kind": "linear"}]
        if degree is not None:
            families.append({"kind": "polynomial", "joints": ["q3"], "degree": degree})
        result = design_inverse(ppr_arm(), families, PPR_REGION, points=32, verify=None)
        costs.append(result.cost)
        assert result.cost >= METHOD1_COST * (1 - 1e-10)
        assert result.margin.observed_min > 0.98
    assert all(b <= a * (1 + 1e-12) for a, b in itertools.pairwise(costs))
    assert costs[1] == pytest.approx(METHOD1_COST, rel=1e-3)  # the 0.1 %, degree 3
    assert costs[-1] == pytest.approx(METHOD1_COST, rel=1e-9)  # what degree 7 reaches


def w_eq29(alpha: float, beta: float, t: float) -> np.ndarray:
    """Eq. (29), ``γ = 1``, ``n_J = (s, −c, 1)/√2``: ``w = −G_dᵀv/(n_J·v)``."""
    s, c = np.sin(t), np.cos(t)
    numerator = np.array(
        [alpha * (1 + c * c) + beta * s * c - s, alpha * s * c + beta * (1 + s * s) + c]
    )
    return -numerator / (np.sqrt(2) * (alpha * s - beta * c + 1))


def test_best_constant_gradient_matches_quad_and_nelder_mead() -> None:
    a, b = -np.pi / 12, np.pi / 12

    def cost(x: np.ndarray) -> float:
        return float(quad(lambda t: np.sum(w_eq29(x[0], x[1], t) ** 2), a, b, epsabs=1e-14)[0])

    ref = minimize(
        cost, [0.0, -0.5], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-16}
    )
    result = design_inverse(ppr_arm(), [{"kind": "linear"}], PPR_REGION, points=32, verify=None)
    assert result.cost == pytest.approx(ref.fun, rel=1e-9)
    v = result.inverse.gradients(np.zeros(3))[:, 0]  # constant; the basis is scaled
    np.testing.assert_allclose(v[:2] / v[2], ref.x, atol=1e-5)


def test_active_margin_constraint_is_met_and_certified() -> None:
    # A weighted desired inverse pulls v away from n_J: the free optimum's margin is 0.715.
    arm, box = PlanarChain("RRR", [1.0, 0.8, 0.6]), Box([0.1, 0.8, 0.5], [0.9, 1.6, 1.3])
    desired = WeightedPseudoinverse(arm, [1.0, 1.0, 100.0])
    free = design_inverse(arm, [{"kind": "linear"}], box, desired=desired, points=8, verify=None)
    eps = free.margin.observed_min + 0.05
    tight = design_inverse(
        arm, [{"kind": "linear"}], box, desired=desired, points=8, epsilon=eps, verify=None
    )
    # active at ε(1 + PROOF_ROOM), the room that lets the proof of ε close
    assert tight.margin.observed_min == pytest.approx(eps * (1 + PROOF_ROOM), abs=1e-6)
    assert tight.margin.certified is not None and tight.margin.certified >= eps
    assert tight.cost > free.cost
    # For the PPR over [−π/12, π/12] no constant gradient has |n_J·v|/‖v‖ ≥ 0.99 (max 0.983).
    with pytest.raises(DesignError, match="no feasible"):
        design_inverse(
            ppr_arm(), [{"kind": "linear"}], PPR_REGION, points=32, epsilon=0.99, verify=None
        )


def test_safety_region_is_checked_too() -> None:
    wide = Box([0, 0, -np.pi / 4], [0, 0, np.pi / 4])
    result = design_inverse(
        ppr_arm(), [{"kind": "linear"}], PPR_REGION, points=16, safety_region=wide, verify=None
    )
    assert result.margin.safety_margin is not None
    assert result.margin.safety_margin < result.margin.observed_min


def test_r2_design_is_repeatable_and_beats_the_baselines() -> None:
    families = [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}]
    verify = VerifyOptions(start=Q4, radius=0.05, cycles=2)
    result = design_inverse(
        ARM4, families, BOX4, epsilon=0.05, rule="sobol", points=2048, verify=verify
    )
    v = result.verification
    assert v is not None and v.drift is not None and v.desired_drift is not None
    finite = [c for c in v.baselines.values() if c is not None]
    assert finite and result.cost < min(finite)
    assert result.margin.observed_min >= 0.05
    assert v.lbc_residual < 1e-10
    assert np.all(v.drift < 1e-10) and v.desired_drift[0] > 1e-5
    assert result.cost_error < 1e-2 * result.cost


def test_designed_inverse_derivative_equals_central_differences() -> None:
    basis = build_basis([{"kind": "linear"}, {"kind": "polynomial", "degree": 2}], 4, region=BOX4)
    A = np.random.default_rng(3).normal(size=(basis.size, 2))
    G = DesignedInverse(ARM4, basis, A)
    q = BOX4.sample(3, seed=4)
    h = 1e-6
    fd = np.stack([(G(q + h * e) - G(q - h * e)) / (2 * h) for e in np.eye(4)], axis=-1)
    np.testing.assert_allclose(G.derivative(q), fd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(
        ARM4.jacobian(q) @ G(q), np.broadcast_to(np.eye(2), (3, 2, 2)), atol=1e-12
    )


def test_panda_polynomial_design_beats_baselines_and_returns() -> None:
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    arm = panda()
    region = Box(q0 - 0.3, q0 + 0.3)
    families = [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}]
    verify = VerifyOptions(start=q0, radius=0.1, cycles=2, lbc_samples=32)
    result = design_inverse(
        arm, families, region, epsilon=0.05, rule="sobol", points=1024, starts=1, verify=verify
    )
    v = result.verification
    assert v is not None and v.drift is not None
    assert result.cost < min(c for c in v.baselines.values() if c is not None)
    assert result.margin.observed_min > 0.05
    assert v.lbc_residual < 1e-12
    assert np.all(v.drift < 1e-9)
    # the same circle from the same start, integrated here independently
    path = verification_circle(arm, q0, 0.1)
    again = simulate(result.inverse, path, q0, cycles=1, speed=0.1)
    assert again.drift[0] == pytest.approx(v.drift[0], abs=1e-11)


def test_r2_active_epsilon_is_certified_as_the_smallest_principal_cosine() -> None:
    # A weighted desired inverse pulls span V away from the null space (free margin 0.606).
    desired = WeightedPseudoinverse(ARM4, [1.0, 1.0, 30.0, 100.0])
    kwargs = {"desired": desired, "rule": "sobol", "points": 256, "verify": None}
    free = design_inverse(ARM4, [{"kind": "linear"}], BOX4, **kwargs)
    eps = free.margin.observed_min + 0.02
    tight = design_inverse(ARM4, [{"kind": "linear"}], BOX4, epsilon=eps, **kwargs)
    assert tight.margin.meets_epsilon and tight.margin.observed_min >= eps * (1 - 1e-6)
    assert tight.cost > free.cost
    # the certificate is σ_min(N_Jᵀ Q) for an orthonormal Q of span V, computed here anew
    q = tight.margin.observed_at[None]
    Q, _ = np.linalg.qr(tight.inverse.gradients(q)[0])
    N = np.linalg.svd(ARM4.jacobian(q)[0])[2][2:].T  # an orthonormal basis of the null space
    smallest = np.linalg.svd(N.T @ Q, compute_uv=False).min()
    assert tight.margin.observed_min == pytest.approx(smallest, rel=1e-9)


def test_a_basis_with_a_non_finite_gradient_is_refused() -> None:
    with pytest.raises(DesignError, match=r"basis function 4 \(sqrt\(q3\)\).*not finite"):
        design_inverse(
            ppr_arm(),
            ["q1", "q2", "q3", "sqrt(q3)"],
            Box([0, 0, 0], [0, 0, 0.26]),
            points=16,
            verify=None,
        )


def test_the_span_memory_estimate_is_within_a_factor_two_of_the_peak() -> None:
    import tracemalloc

    from repik.design.engine import span_bytes

    families = [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}]
    arm3 = PlanarChain("RRR", [1.0, 0.8, 0.6])
    for arm, box, points in [(ARM4, BOX4, 2048), (arm3, Box(Q4[:3] - 0.2, Q4[:3] + 0.2), 1024)]:
        basis = build_basis(families, arm.n, region=box, manipulator=arm)
        nodes = box.quadrature("sobol", points, 0)
        tracemalloc.start()
        GradientSpan.build(arm, basis, box, None, quadrature=nodes)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        estimate = span_bytes(nodes.size, arm.n, arm.m, basis.size)
        assert 0.5 <= estimate / peak <= 2.0, (arm, estimate / peak)


def test_a_design_beyond_free_memory_is_refused_unless_forced(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import repik.limits

    monkeypatch.setattr(repik.limits, "free_memory", lambda: 2**10)  # 1 KiB free
    basis = [{"kind": "linear"}]
    with pytest.raises(InputError, match=r"would need about .* --force-large"):
        design_inverse(ppr_arm(), basis, PPR_REGION, points=64, verify=None)
    forced = design_inverse(ppr_arm(), basis, PPR_REGION, points=64, verify=None, force_large=True)
    assert np.isfinite(forced.cost)


def test_the_room_for_the_proof_never_asks_for_a_margin_of_one() -> None:
    assert imposed_margin(0.05) == pytest.approx(0.05 * 1.01, rel=1e-15)
    assert imposed_margin(0.0) == 0.0
    for epsilon in (0.98, 0.99, 0.999, 0.999999):
        assert epsilon < imposed_margin(epsilon) < 1.0
    # ε close to 1 cannot be met on the paper's arm: a DesignError saying so, not a
    # complaint that the margin it imposed itself is out of range
    arm = ppr_arm()
    region = Box([-1.0, -1.0, -np.pi / 12], [1.0, 1.0, np.pi / 12])
    with pytest.raises(DesignError, match="no feasible singularity-free design"):
        design_inverse(arm, [{"kind": "linear"}], region, epsilon=0.999, points=8, verify=None)
