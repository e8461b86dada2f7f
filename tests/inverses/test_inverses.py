"""Generalized inverses: J G = I, independent references, derivatives, singularities."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from repik.errors import (
    AlgorithmicSingularityError,
    InputError,
    KinematicSingularityError,
    UnknownNameError,
)
from repik.inverses import (
    INVERSES,
    AugmentedInverse,
    GeneralizedInverse,
    NullSpaceInverse,
    Pseudoinverse,
    WeightedPseudoinverse,
    kinematic_margin,
    make_inverse,
    null_space_basis,
    null_vector,
    w_of,
)
from repik.manipulators import PlanarChain, ppr_arm
from strategies import configurations, planar_arms


def all_inverses(arm: PlanarChain, rng: np.random.Generator) -> list[GeneralizedInverse]:
    q = arm.symbols
    inverses: list[GeneralizedInverse] = [
        Pseudoinverse(arm),
        WeightedPseudoinverse(arm, rng.uniform(0.5, 3.0, arm.n)),
        WeightedPseudoinverse(arm, _spd(rng, arm.n)),
        AugmentedInverse(arm, gradient=rng.normal(size=(arm.r, arm.n))),
        # Nonlinear h whose gradients never vanish: ∂h_k/∂q_{n-k} = 1.
        AugmentedInverse(arm, [q[-1 - k] + 0.3 * sp.sin(q[0]) * q[1] for k in range(arm.r)]),
    ]
    if arm.r == 1:
        inverses.append(NullSpaceInverse(arm, sp.Matrix([sp.cos(q[-1])] * arm.m)))
    return inverses


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


def regular(inverse: GeneralizedInverse, q: np.ndarray, tol: float = 1e-3) -> bool:
    return bool(np.all(inverse.margin(q) > tol))


@settings(max_examples=15)
@given(planar_arms(), st.data(), st.integers(0, 2**32 - 1))
def test_J_G_is_identity(arm: PlanarChain, data: st.DataObject, seed: int) -> None:
    q = data.draw(configurations(arm.n, 3))
    J = arm.jacobian(q)
    for inverse in all_inverses(arm, np.random.default_rng(seed)):
        assume(regular(inverse, q))
        G = inverse(q)
        assert G.shape == (3, arm.n, arm.m)
        identity = np.broadcast_to(np.eye(arm.m), (3, arm.m, arm.m))
        np.testing.assert_allclose(J @ G, identity, atol=1e-10 / inverse.margin(q).min())


@settings(max_examples=15)
@given(planar_arms(), st.data(), st.integers(0, 2**32 - 1))
def test_augmented_annihilates_gradients(arm: PlanarChain, data: st.DataObject, seed: int) -> None:
    """``G_rᵀ ∇h = 0``: joint motion stays on the level sets of ``h``."""
    q = data.draw(configurations(arm.n, 3))
    rng = np.random.default_rng(seed)
    s = arm.symbols
    inverse = AugmentedInverse(
        arm, [sp.cos(s[0]) * s[-1] + rng.normal() * s[k] for k in range(arm.r)]
    )
    assume(regular(inverse, q))
    V = inverse.gradients(q)
    residual = np.swapaxes(inverse(q), -1, -2) @ V
    assert np.abs(residual).max() <= 1e-9 / inverse.margin(q).min()


@given(planar_arms(), st.data())
def test_pseudoinverse_equals_svd_pinv(arm: PlanarChain, data: st.DataObject) -> None:
    q = data.draw(configurations(arm.n, 2))
    assume(regular(Pseudoinverse(arm), q))
    np.testing.assert_allclose(Pseudoinverse(arm)(q), np.linalg.pinv(arm.jacobian(q)), atol=1e-10)


def test_weighted_pseudoinverse_minimises_weighted_norm() -> None:
    """Reference: SciPy's constrained minimiser of q̇ᵀWq̇ subject to Jq̇ = ẋ."""
    arm = PlanarChain("RPRR", [1, 0.5, 1, 0.7])
    rng = np.random.default_rng(3)
    W = _spd(rng, 4)
    q, xdot = rng.normal(size=4), np.array([0.3, -0.8])
    J = arm.jacobian(q)
    result = minimize(
        lambda v: v @ W @ v,
        np.zeros(4),
        jac=lambda v: 2 * W @ v,
        constraints={"type": "eq", "fun": lambda v: J @ v - xdot, "jac": lambda v: J},
        tol=1e-14,
    )
    np.testing.assert_allclose(WeightedPseudoinverse(arm, W).apply(q, xdot), result.x, atol=1e-7)


@settings(max_examples=15)
@given(planar_arms(max_joints=4), st.data(), st.integers(0, 2**32 - 1))
def test_analytic_derivatives_equal_finite_differences(
    arm: PlanarChain, data: st.DataObject, seed: int
) -> None:
    q = data.draw(configurations(arm.n, 2))
    for inverse in all_inverses(arm, np.random.default_rng(seed)):
        if type(inverse).derivative is GeneralizedInverse.derivative:
            continue  # no analytic form to check: the reference would be the code itself
        # Fourth-order differences lose accuracy like (step/distance)⁴ near a singularity,
        # so the reference is trusted only at well-conditioned points, and its own error
        # is estimated by halving the step: |D(h) − D(h/2)| ≈ 15 |D(h/2) − ∂G|.
        assume(regular(inverse, q, 0.1))
        analytic = inverse.derivative(q)
        coarse, fine = inverse.finite_difference(q, 1e-3), inverse.finite_difference(q, 5e-4)
        scale = max(float(np.abs(analytic).max()), 1.0)
        assert np.abs(coarse - fine).max() < 1e-3 * scale  # the reference itself converges
        allowed = np.abs(coarse - fine) + 1e-7 * scale
        np.testing.assert_array_less(np.abs(analytic - fine), allowed)


def test_null_vector_sign_convention_and_ppr_formula() -> None:
    arm = ppr_arm()
    t = np.linspace(-3, 3, 13)
    q = np.stack([np.zeros_like(t), np.zeros_like(t), t], -1)
    J = arm.jacobian(q)
    n_J = null_vector(J)
    np.testing.assert_allclose(
        n_J, np.stack([np.sin(t), -np.cos(t), np.ones_like(t)], -1) / np.sqrt(2), atol=1e-15
    )
    assert np.all(np.linalg.det(np.concatenate([J, n_J[:, None, :]], axis=-2)) > 0)


def test_null_space_basis_is_orthonormal_for_r_2() -> None:
    arm = PlanarChain("RRRR", [1, 1, 1, 1])
    q = np.random.default_rng(0).normal(size=(5, 4))
    N = null_space_basis(arm.jacobian(q))
    assert N.shape == (5, 4, 2)
    np.testing.assert_allclose(arm.jacobian(q) @ N, 0, atol=1e-14)
    np.testing.assert_allclose(
        np.swapaxes(N, -1, -2) @ N, np.eye(2)[None].repeat(5, 0), atol=1e-14
    )


def test_family_parametrisation_round_trip() -> None:
    """Every inverse is ``J⁺ + n_J wᵀ`` with ``w = Gᵀ n_J`` (eq. (5)); ``‖G − J⁺‖_F = ‖w‖``."""
    arm = ppr_arm()
    q = np.random.default_rng(2).normal(size=(6, 3))
    G = AugmentedInverse(arm, gradient=[0.2, -0.5, 1.0])(q)
    w = w_of(AugmentedInverse(arm, gradient=[0.2, -0.5, 1.0]), q)
    rebuilt = NullSpaceInverse(
        arm, lambda p: w_of(AugmentedInverse(arm, gradient=[0.2, -0.5, 1.0]), p)
    )
    np.testing.assert_allclose(rebuilt(q), G, atol=1e-14)
    np.testing.assert_allclose(
        np.linalg.norm(G - Pseudoinverse(arm)(q), axis=(-2, -1)),
        np.linalg.norm(w, axis=-1),
        atol=1e-14,
    )


def test_ppr_direct_method_w_matches_eq_15() -> None:
    """``w = −G_dᵀv/(n_J·v)`` with ``G_d = J⁺`` (eq. (15)), written out for the PPR arm."""
    arm, v = ppr_arm(), np.array([0.3, -0.9, 1.0])
    t = np.linspace(-1, 1, 9)
    q = np.stack([t, -t, t], -1)
    s, c = np.sin(t), np.cos(t)
    # J⁺ of the PPR arm by hand: JJᵀ = [[1+s², −sc], [−sc, 1+c²]], det 2.
    Jp = np.stack(
        [
            np.stack([(1 + c**2) / 2, s * c / 2, -s / 2], -1),
            np.stack([s * c / 2, (1 + s**2) / 2, c / 2], -1),
        ],
        -1,
    )
    n_J = np.stack([s, -c, np.ones_like(t)], -1) / np.sqrt(2)
    expected = -np.einsum("kam,a->km", Jp, v) / (n_J @ v)[:, None]
    np.testing.assert_allclose(w_of(AugmentedInverse(arm, gradient=v), q), expected, atol=1e-14)


def test_kinematic_singularity_is_an_error_not_nan() -> None:
    arm = PlanarChain("RRR", [1, 1, 1])
    with pytest.raises(KinematicSingularityError, match="kinematic singularity at q"):
        Pseudoinverse(arm)([[0.1, 0.2, 0.3], [0.4, 0.0, 0.0]])
    assert kinematic_margin(arm.jacobian(np.zeros(3))) < 1e-15


def test_algorithmic_singularity_is_an_error() -> None:
    arm = ppr_arm()
    inverse = AugmentedInverse(arm, gradient=[0.0, -2.0, 1.0])  # Δ = 1 + 2 cos θ₃ = 0 at 2π/3
    with pytest.raises(AlgorithmicSingularityError, match="algorithmic singularity"):
        inverse([0.0, 0.0, 2 * np.pi / 3])
    assert inverse.algorithmic_margin(np.array([0.0, 0.0, 2 * np.pi / 3])) < 1e-15


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda a: WeightedPseudoinverse(a, [1, 2]), "weights must have shape"),
        (lambda a: WeightedPseudoinverse(a, [1, -2, 3]), "positive definite"),
        (lambda a: WeightedPseudoinverse(a, [[1, 2, 0], [0, 1, 0], [0, 0, 1]]), "symmetric"),
        (lambda a: AugmentedInverse(a), "exactly one of h"),
        (lambda a: AugmentedInverse(a, gradient=[1, 2]), "gradient must have shape"),
        (lambda a: AugmentedInverse(a, "q1 + q7"), "name 'q7' is not allowed"),
        (lambda a: AugmentedInverse(a, ["q1", "q2"]), "give 1 function"),
        (lambda a: NullSpaceInverse(a, sp.Matrix([1, 2, 3])), "w must be an 2×1"),
    ],
)
def test_bad_parameters(make, message: str) -> None:
    with pytest.raises(InputError, match=message):
        make(ppr_arm())


def registered(arm: PlanarChain) -> list[GeneralizedInverse]:
    """One inverse of every registered kind, with parameters that fit ``arm``."""
    parameters = {
        "weighted_pseudoinverse": {"weights": np.arange(1.0, arm.n + 1)},
        "augmented": {"gradient": np.eye(arm.n)[arm.m :] + 0.1},
        "damped_pseudoinverse": {"damping": 0.1},
        "posture": {"gain": 10.0, "rest": np.zeros(arm.n)},
        "extended_jacobian": {"objective": "-0.5*(q1**2 + q2**2 + q3**2 + q4**2)"},
    }
    return [make_inverse(name, arm, **parameters.get(name, {})) for name in INVERSES]


def test_J_G_is_identity_for_every_registered_exact_inverse() -> None:
    arm = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4], task="pose")
    q = np.array([[0.3, 0.9, -0.7, 0.5], [1.2, -0.4, 0.8, 0.2]])
    J = arm.jacobian(q)
    for inverse in registered(arm):
        gap = np.abs(J @ inverse(q) - np.eye(arm.m)).max()
        if inverse.exact:
            assert gap < 1e-12, inverse
            np.testing.assert_allclose(np.einsum("bia,ba->bi", J, inverse.bias(q)), 0, atol=1e-12)
        else:  # damped least squares: J G = JJᵀ(JJᵀ + λ²I)⁻¹
            assert gap > 1e-4, inverse


def test_registry_names_and_unknown_name() -> None:
    arm = ppr_arm()
    assert isinstance(make_inverse("pseudoinverse", arm), Pseudoinverse)
    assert isinstance(make_inverse("augmented", arm, h="q1 + q2 + q3"), AugmentedInverse)
    with pytest.raises(
        UnknownNameError,
        match="valid choices: augmented, damped_pseudoinverse, extended_jacobian, posture, "
        "pseudoinverse, weighted_pseudoinverse",
    ):
        make_inverse("transpose", arm)


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")  # ∇√q₃ at q₃ = 0, on purpose
def test_nan_margins_count_as_singular() -> None:
    """A chain of zero-length links has J ≡ 0: σ_min/σ_max would be 0/0."""
    arm = PlanarChain("RRR", [0.0, 0.0, 0.0])
    assert kinematic_margin(arm.jacobian(np.zeros(3))) == 0.0
    with pytest.raises(KinematicSingularityError):
        Pseudoinverse(arm)(np.zeros(3))
    sqrt_h = AugmentedInverse(ppr_arm(), "sqrt(q3) + q3")  # ∇h is infinite at q3 = 0
    with pytest.raises(AlgorithmicSingularityError):
        sqrt_h(np.zeros(3))


def test_parameter_errors_name_the_parameters() -> None:
    with pytest.raises(InputError, match="parameters: weights"):
        make_inverse("weighted_pseudoinverse", ppr_arm())
    with pytest.raises(InputError, match="must be an expression"):
        AugmentedInverse(ppr_arm(), 5)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="do not broadcast"):
        Pseudoinverse(ppr_arm()).apply(np.zeros((4, 3)), np.ones((3, 2)))


def test_family_for_more_than_one_redundant_degree() -> None:
    """r = 2 (planar 4R position) and r = 4 (Panda position): G = J⁺ + N_J Wᵀ."""
    from repik.manipulators import panda

    rng = np.random.default_rng(11)
    for arm in (PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4]), panda(task="position")):
        q = rng.uniform(-1.0, 1.0, size=(6, arm.n)) + (
            0 if arm.n == 4 else [0, 0, 0, -1.5, 0, 1.5, 0]
        )
        W = rng.normal(size=(arm.m, arm.r))
        E = null_space_basis(arm.jacobian(q[0]))  # reference: N_J at a nominal configuration
        inverse = NullSpaceInverse(
            arm, lambda p, W=W: np.broadcast_to(W, (*p.shape[:-1], *W.shape)), reference=E
        )
        G, J = inverse(q), arm.jacobian(q)
        np.testing.assert_allclose(
            J @ G, np.broadcast_to(np.eye(arm.m), (6, arm.m, arm.m)), atol=1e-12
        )
        N = inverse.basis(q)
        np.testing.assert_allclose(J @ N, 0, atol=1e-12)
        np.testing.assert_allclose(
            np.swapaxes(N, -1, -2) @ N,
            np.broadcast_to(np.eye(arm.r), (6, arm.r, arm.r)),
            atol=1e-12,
        )
        np.testing.assert_allclose(G - Pseudoinverse(arm)(q), N @ W.T, atol=1e-12)


def test_loewdin_basis_is_smooth_and_closest_to_the_projected_reference() -> None:
    arm = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4])
    E = np.eye(4)[:, 2:]
    q = np.array([0.3, 0.7, -0.4, 0.9])
    N = null_space_basis(arm.jacobian(q), E)
    PE = E - np.linalg.pinv(arm.jacobian(q)) @ arm.jacobian(q) @ E
    M = N.T @ PE  # the closest orthonormal basis makes NᵀPE symmetric positive definite
    np.testing.assert_allclose(M, M.T, atol=1e-14)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    direction = np.random.default_rng(0).normal(size=4)
    steps = [null_space_basis(arm.jacobian(q + t * direction), E) - N for t in (1e-4, 2e-4)]
    ratio = np.linalg.norm(steps[1]) / np.linalg.norm(steps[0])
    assert abs(ratio - 2.0) < 1e-2  # changes linearly: no jumps or sign flips


def test_family_reference_errors() -> None:
    arm = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4])
    with pytest.raises(InputError, match=r"reference must have shape \(4, 2\)"):
        NullSpaceInverse(arm, sp.zeros(2, 2), reference=np.eye(4))
    with pytest.raises(InputError, match="w must be an 2×2 matrix"):
        NullSpaceInverse(arm, sp.zeros(2, 1), reference=np.eye(4)[:, :2])
    with pytest.raises(InputError, match="give reference"):
        NullSpaceInverse(arm, sp.zeros(2, 2))
    with pytest.raises(InputError, match="reference applies to r > 1"):
        NullSpaceInverse(ppr_arm(), sp.zeros(2, 1), reference=np.eye(3)[:, :1])
