"""The numeric Lie bracket test against hand-computed and SymPy brackets, its invariances,
and its verdicts against long simulations' drift."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import sympy as sp

from closed_forms import ppr_pseudoinverse_residual
from repik.design.verification import verification_circle
from repik.errors import InputError, KinematicSingularityError
from repik.inverses import AugmentedInverse, NullSpaceInverse, Pseudoinverse, WeightedPseudoinverse
from repik.inverses.base import GeneralizedInverse
from repik.manipulators import PlanarChain, ppr_arm
from repik.manipulators.base import Manipulator
from repik.region import Box
from repik.repeatability import bracket_residuals, check_lie_bracket
from repik.repeatability.lie_bracket import ROUNDOFF_SHARE, Thresholds
from repik.simulation import simulate

PPR_BOX = Box([-1.0, -1.0, -np.pi], [1.0, 1.0, np.pi])
Q0 = np.array([0.2, 1.0, 0.8])  # the README's three-link start
README_BOX = Box(Q0 - 0.1, Q0 + 0.1)


def three_link() -> PlanarChain:
    return PlanarChain("RRR", [1.0, 1.0, 1.0])


def test_ppr_pseudoinverse_residual_by_hand() -> None:
    theta = np.linspace(-3, 3, 24)  # θ₃ ≠ 0, where n₁ = 0 would give 0/0 in the formula
    q = np.stack([np.zeros_like(theta), np.ones_like(theta), theta], -1)
    expected = ppr_pseudoinverse_residual(theta)
    np.testing.assert_allclose(bracket_residuals(Pseudoinverse(ppr_arm()), q)[:, 0], expected)


def rescaled_inverse(inverse: GeneralizedInverse, d: np.ndarray) -> GeneralizedInverse:
    """The same inverse in joint units ``q' = d·q``: ``G'(q') = D G(q'/d)``."""
    arm = inverse.manipulator

    class Scaled(Manipulator):
        name, joint_kinds, joint_names = "scaled", arm.joint_kinds, arm.joint_names
        task_names, position_dim = arm.task_names, arm.position_dim

        def _fk(self, q):  # type: ignore[no-untyped-def]
            return arm._fk(q / d)

        def _jacobian(self, q):  # type: ignore[no-untyped-def]
            return arm._jacobian(q / d) / d

        def _jacobian_derivative(self, q):  # type: ignore[no-untyped-def]
            return arm._jacobian_derivative(q / d) / d[:, None] / d

        def _symbolic_fk(self):  # type: ignore[no-untyped-def]
            raise NotImplementedError

    class ScaledInverse(GeneralizedInverse):
        name = "scaled"

        def _evaluate(self, q):  # type: ignore[no-untyped-def]
            return d[:, None] * inverse._evaluate(q / d)

        def derivative(self, q):  # type: ignore[no-untyped-def]
            return d[:, None, None] * inverse.derivative(q / d) / d

    return ScaledInverse(Scaled())


INVERSES: dict[str, Callable[[PlanarChain], GeneralizedInverse]] = {
    "pinv": Pseudoinverse,
    "wpinv": lambda arm: WeightedPseudoinverse(arm, [1.0, 2.0, 3.0]),
    "wpinv-1e8": lambda arm: WeightedPseudoinverse(arm, [1.0, 1.0, 1e8]),
    "augmented": lambda arm: AugmentedInverse(arm, "q1*sin(q2) + q3**2"),
}


@pytest.mark.parametrize("name", INVERSES)
@pytest.mark.parametrize("d", [(1.0, 1e6, 1e-3), (1e-4, 1.0, 50.0), (180 / np.pi,) * 3])
def test_residual_is_invariant_under_joint_units(name: str, d: tuple[float, ...]) -> None:
    arm = three_link()
    inverse, scale = INVERSES[name](arm), np.array(d)
    q = README_BOX.sample(40, seed=3)
    plain = bracket_residuals(inverse, q)
    scaled = bracket_residuals(rescaled_inverse(inverse, scale), q * scale)
    if name == "augmented":  # round-off either way
        assert plain.max() < 1e-12 and scaled.max() < 1e-12
    else:
        assert plain.min() > 1e-2
        np.testing.assert_allclose(scaled, plain, rtol=1e-7)


@pytest.mark.parametrize("c", [1e-9, 3.0, 1e9])
def test_residual_is_invariant_under_weight_scaling(c: float) -> None:
    arm, q = three_link(), README_BOX.sample(40, seed=4)
    W = np.array([1.0, 1e-3, 5.0])  # (weight ratios of 1e12 cost G itself ~4 digits)
    np.testing.assert_allclose(
        bracket_residuals(WeightedPseudoinverse(arm, c * W), q),
        bracket_residuals(WeightedPseudoinverse(arm, W), q),
        rtol=1e-9,
    )


@pytest.mark.parametrize("weight", [1e-12, 1e-10, 1e-6, 1e-4, 1e4, 1e8, 1e12])
@pytest.mark.parametrize("joint", [1, 2])
def test_anisotropic_weights_cannot_hide_the_drift(weight: float, joint: int) -> None:
    """The README's 3R arm: ``W = diag(1, 1e-12, 1)`` drifts 0.05 rad a cycle and
    ``diag(1, 1, 1e8)`` 9e-10; an earlier residual called both repeatable."""
    weights = np.ones(3)
    weights[joint] = weight
    report = check_lie_bracket(WeightedPseudoinverse(three_link(), weights), README_BOX)
    assert report.repeatable is False and report.max_residual > 1e-2
    assert "NOT repeatable" in report.verdict and "worst at q = [" in report.verdict


def test_finite_difference_path_sees_a_small_perturbation() -> None:
    """``w = (sin θ₃/√2, 0)``, method 1's optimum, is repeatable; adding ``δ·q₁`` is not,
    down to ``δ = 1e-8``; ``(0, s₃)`` is not."""
    arm = ppr_arm()
    s3, q1 = sp.sin(arm.symbols[2]), arm.symbols[0]
    good = check_lie_bracket(NullSpaceInverse(arm, sp.Matrix([s3 / sp.sqrt(2), 0])), PPR_BOX)
    assert good.derivatives == "finite-difference" and good.repeatable is True
    assert good.max_residual < 1e-8
    for delta in (1e-8, 1e-6, 1e-2):
        inverse = NullSpaceInverse(arm, sp.Matrix([s3 / sp.sqrt(2) + delta * q1, 0]))
        assert check_lie_bracket(inverse, PPR_BOX).repeatable is False
    bad = NullSpaceInverse(arm, sp.Matrix([0, s3]))
    assert check_lie_bracket(bad, PPR_BOX).repeatable is False


def test_undecided_between_the_thresholds() -> None:
    arm = ppr_arm()
    s3, q1 = sp.sin(arm.symbols[2]), arm.symbols[0]
    inverse = NullSpaceInverse(arm, sp.Matrix([s3 / sp.sqrt(2) + 1e-8 * q1, 0]))
    residual = check_lie_bracket(inverse, PPR_BOX).max_residual
    report = check_lie_bracket(
        inverse, PPR_BOX, thresholds=Thresholds(residual / 10, residual * 10)
    )
    assert report.repeatable is None and report.verdict.split(": ")[1].startswith("undecided")
    with pytest.raises(InputError, match="repeatable_below"):
        Thresholds(1e-3, 1e-6)


def test_points_instead_of_a_region_and_singular_points() -> None:
    arm = three_link()
    report = check_lie_bracket(Pseudoinverse(arm), [0.3, 0.5, 0.7])
    assert report.points.shape == (1, 3) and report.pairs == ((0, 1),)
    with pytest.raises(KinematicSingularityError):
        check_lie_bracket(Pseudoinverse(arm), [[0.3, 0.5, 0.7], [0.1, 0.0, 0.0]])


def symbolic_residual(inverse: GeneralizedInverse, arm: Manipulator) -> Callable:
    """The residual of the module docstring from ``G = D (J D)⁻¹`` in SymPy (``D`` the
    symbolic distribution, unsimplified), its SymPy derivatives, ``P = I − G J`` and
    ``B = I + |G||J|``, for the pair (0, 1) of a 3-joint arm."""
    from repik._symbolic import lambdify_batch

    q = sp.Matrix(arm.symbols)
    D, J = inverse.symbolic_distribution(), arm.symbolic().J
    M = J * D
    G = D * M.adjugate() / M.det()
    dg = [G[:, i].jacobian(q) for i in range(2)]
    P = sp.eye(3) - G * J
    functions = [lambdify_batch(e, 3) for e in (G, P, J, dg[0], dg[1])]

    def residual(points: np.ndarray) -> np.ndarray:
        Gv, Pv, Jv, d0, d1 = (f(points) for f in functions)
        t = np.einsum("kab,kb->ka", d1, Gv[:, :, 0])
        s = np.einsum("kab,kb->ka", d0, Gv[:, :, 1])
        sigma = np.abs(Gv).sum(-1)
        size = np.einsum("kab,kb->ka", np.abs(d0) + np.abs(d1), sigma)
        Pt, Ps = np.einsum("kab,kb->ka", Pv, t), np.einsum("kab,kb->ka", Pv, s)
        B = np.eye(3) + np.abs(Gv) @ np.abs(Jv)
        floor = ROUNDOFF_SHARE * np.einsum("kab,kb->ka", B, size)
        return (np.abs(Pt - Ps) / (np.abs(Pt) + np.abs(Ps) + floor)).max(-1)

    return residual


@pytest.mark.parametrize("name", ["pinv", "wpinv", "wpinv-1e8"])
@pytest.mark.parametrize("arm", [ppr_arm(), PlanarChain("RRR", [1.0, 0.8, 0.6])])
def test_numeric_residual_equals_the_symbolic_one(name: str, arm: PlanarChain) -> None:
    """(``W = diag(1, 1, 1e8)`` moves the third joint 1e-8 as much as the others, and its
    residual rests on those parts: both routes lose about eight digits to it.)"""
    inverse = INVERSES[name](arm)
    q = np.random.default_rng(7).uniform(0.2, 1.2, size=(20, 3))
    expected = symbolic_residual(inverse, arm)(q)
    rtol = 1e-4 if name == "wpinv-1e8" else 1e-8
    np.testing.assert_allclose(bracket_residuals(inverse, q)[:, 0], expected, rtol=rtol)


def random_inverses(seed: int) -> list[tuple[str, GeneralizedInverse]]:
    """Weighted pseudoinverses with log-uniform weights, augmented inverses of random
    smooth ``h``, and null-space inverses ``w = ∇h``-like perturbations (finite
    differences), on the README's 3R arm."""
    rng, arm = np.random.default_rng(seed), three_link()
    q1, q2, q3 = arm.symbols
    out: list[tuple[str, GeneralizedInverse]] = []
    for k in range(4):
        out.append((f"wpinv{k}", WeightedPseudoinverse(arm, 10.0 ** rng.uniform(-2, 2, 3))))
    for k in range(4):
        a = rng.normal(size=4)
        h = a[0] * sp.sin(q1) * q2 + a[1] * q3**2 + a[2] * sp.cos(q2 - q3) + a[3] * q1 + q3
        out.append((f"augmented{k}", AugmentedInverse(arm, h)))
    for k in range(2):
        w = sp.Matrix(rng.normal(scale=0.3, size=2)) * sp.sin(q2) + sp.Matrix([0, q3])
        out.append((f"null{k}", NullSpaceInverse(arm, w)))
    return out


@pytest.mark.parametrize("seed", [11, 12])
def test_verdicts_agree_with_measured_drift(seed: int) -> None:
    """Every inverse called repeatable closes to 1e-9 on a 0.05 m circle from the box
    centre; every one called not repeatable drifts measurably (over 1e-9) on it."""
    arm = three_link()
    path = verification_circle(arm, Q0, 0.05)
    verdicts = set()
    for name, inverse in random_inverses(seed):
        report = check_lie_bracket(inverse, README_BOX, samples=64)
        assert report.repeatable is not None, (name, report.verdict)
        drift = simulate(inverse, path, Q0, cycles=2, speed=0.05).drift
        if report.repeatable:
            assert drift.max() < 1e-9, (name, drift)
        else:
            assert drift.min() > 1e-9, (name, drift, report.verdict)
        verdicts.add(report.repeatable)
    assert verdicts == {True, False}


class FiniteDifferenceAugmented(AugmentedInverse):
    """An augmented inverse whose derivative is the base class's finite differences."""

    derivative = GeneralizedInverse.derivative


@pytest.mark.parametrize("h", ["sin(3*q1)*cos(2*q2) + q3**3", "exp(q1)*q2 + q3"])
def test_finite_differences_near_a_singularity_do_not_fake_a_drift(h: str) -> None:
    """The box holds points within 5e-3 of an algorithmic singularity, where the largest
    step's stencil reaches across it (residual 1.7e-2 there); the smaller steps see the
    truth, which the analytic derivative confirms."""
    arm, box = three_link(), Box([-1.0, 0.3, 0.3], [1.0, 1.5, 1.5])
    analytic = check_lie_bracket(AugmentedInverse(arm, h), box)
    numeric = check_lie_bracket(FiniteDifferenceAugmented(arm, h), box)
    assert analytic.repeatable is True and numeric.derivatives == "finite-difference"
    assert numeric.repeatable is True, numeric.verdict


def test_an_undefined_point_never_hides_a_drift_nor_makes_a_verdict() -> None:
    arm = three_link()

    def w(q: np.ndarray) -> np.ndarray:
        return np.stack([np.sqrt(0.5 - q[..., 0]), 0 * q[..., 0]], axis=-1)

    inverse = NullSpaceInverse(arm, w)
    report = check_lie_bracket(inverse, [[0.4999999, 1.0, 1.0], [0.2, 1.0, 1.0]])
    assert report.repeatable is False  # the defined point drifts
    lone = check_lie_bracket(inverse, [[0.4999999, 1.0, 1.0]])
    assert lone.undefined == 1 and lone.repeatable is None and "undefined" in lone.verdict


def test_a_damped_inverse_at_an_exact_singularity_reads_undefined_not_a_traceback() -> None:
    """DLS still has a G where J loses rank, but J G is singular there: the oblique
    projector G (J G)⁻¹ and so the residual are undefined at that point (counted, no
    traceback), and defined at the regular ones."""
    from repik.inverses import DampedPseudoinverse
    from repik.manipulators import PlanarChain

    arm = PlanarChain("RRR", [1.0, 0.8, 0.6])
    straight = np.zeros(3)  # rank 1: every link along x
    bent = np.array([0.3, 0.9, 0.7])
    report = check_lie_bracket(DampedPseudoinverse(arm, 0.1), np.stack([straight, bent]))
    residuals = np.asarray(report.residuals)
    assert not np.isfinite(residuals[0]).all()
    assert np.isfinite(residuals[1]).all()
