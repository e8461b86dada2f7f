"""The numeric Lie bracket test against hand-computed brackets and long simulations' verdicts."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from repik.errors import KinematicSingularityError
from repik.inverses import AugmentedInverse, NullSpaceInverse, Pseudoinverse, WeightedPseudoinverse
from repik.manipulators import PlanarChain, ppr_arm
from repik.region import Box
from repik.repeatability import bracket_residuals, check_lie_bracket

PPR_BOX = Box([-1.0, -1.0, -np.pi], [1.0, 1.0, np.pi])


def test_ppr_pseudoinverse_residual_by_hand() -> None:
    """Rows of J: u = (1, 0, −s), v = (0, 1, c), functions of θ₃ only.

    (∂v/∂q)u = (0, 0, −s)·u₃ = (0, 0, s²) and (∂u/∂q)v = (0, 0, −c)·v₃ = (0, 0, −c²), so
    [u, v] = e₃. Its part outside span(u, v) is (n_J·e₃) n_J with n_J = (s, −c, 1)/√2,
    of norm 1/√2; the normalisation is ‖u‖‖v‖ = √((1+s²)(1+c²)).
    """
    t = np.linspace(-3, 3, 25)
    q = np.stack([np.zeros_like(t), np.ones_like(t), t], -1)
    expected = (1 / np.sqrt(2)) / np.sqrt((1 + np.sin(t) ** 2) * (1 + np.cos(t) ** 2))
    np.testing.assert_allclose(bracket_residuals(Pseudoinverse(ppr_arm()), q)[:, 0], expected)


@pytest.mark.parametrize(
    "arm", [ppr_arm(), PlanarChain("RRR", [1, 1, 1]), PlanarChain("RRRR", [1, 0.7, 0.5, 0.3])]
)
def test_classic_inverses_are_not_repeatable(arm: PlanarChain) -> None:
    box = Box(np.full(arm.n, 0.2), np.full(arm.n, 1.2))
    for inverse in (Pseudoinverse(arm), WeightedPseudoinverse(arm, np.arange(1.0, arm.n + 1))):
        report = check_lie_bracket(inverse, box, samples=64)
        assert not report.repeatable and report.max_residual > 1e-2
        assert report.derivatives == "analytic" and "NOT repeatable" in report.verdict
        worst = bracket_residuals(inverse, report.worst_point)
        assert np.isclose(worst.max(), report.max_residual)


@pytest.mark.parametrize(
    "arm", [ppr_arm(), PlanarChain("RRR", [1, 1, 1]), PlanarChain("RRRR", [1, 0.7, 0.5, 0.3])]
)
def test_augmented_inverses_are_repeatable(arm: PlanarChain) -> None:
    q = arm.symbols
    box = Box(np.full(arm.n, 0.2), np.full(arm.n, 1.2))
    hs = [q[-1 - k] + sp.sin(q[0]) * q[1] ** 2 for k in range(arm.r)]
    report = check_lie_bracket(AugmentedInverse(arm, hs), box, samples=64)
    assert report.repeatable and report.max_residual < 1e-12


def test_finite_difference_path_for_null_space_inverses() -> None:
    """w = (sin θ₃/√2, 0), method 1's optimum on [−π/12, π/12], is repeatable; (0, s₃) not."""
    arm = ppr_arm()
    s3 = sp.sin(arm.symbols[2])
    good = NullSpaceInverse(arm, sp.Matrix([s3 / sp.sqrt(2), 0]))
    bad = NullSpaceInverse(arm, sp.Matrix([0, s3]))
    good_report = check_lie_bracket(good, PPR_BOX, samples=64)
    assert good_report.derivatives == "central-difference" and good_report.repeatable
    assert good_report.max_residual < 1e-8
    assert not check_lie_bracket(bad, PPR_BOX, samples=64).repeatable


def test_points_instead_of_a_region_and_singular_points() -> None:
    arm = PlanarChain("RRR", [1, 1, 1])
    report = check_lie_bracket(Pseudoinverse(arm), [0.3, 0.5, 0.7])
    assert report.points.shape == (1, 3) and report.pairs == ((0, 1),)
    with pytest.raises(KinematicSingularityError):
        check_lie_bracket(Pseudoinverse(arm), [[0.3, 0.5, 0.7], [0.1, 0.0, 0.0]])


@pytest.mark.parametrize(
    "make",
    [
        lambda arm: Pseudoinverse(arm),
        lambda arm: WeightedPseudoinverse(arm, [1.0, 2.0, 3.0]),
        lambda arm: AugmentedInverse(
            arm, arm.symbols[0] * sp.sin(arm.symbols[2]) + arm.symbols[1]
        ),
    ],
)
@pytest.mark.parametrize("arm", [ppr_arm(), PlanarChain("RRR", [1.0, 0.8, 0.6])])
def test_numeric_residual_equals_the_symbolic_bracket(make, arm: PlanarChain) -> None:
    """Independent route: SymPy differentiates the symbolic fields D; the part of b = [d₁, d₂]
    outside span(D) has norm |det[D | b]|/√det(DᵀD) (a volume ratio), over ‖d₁‖‖d₂‖.
    (The normalised residual is unchanged when all fields are scaled by one function, as
    the augmented inverse's adjugate columns are.)"""
    from repik._symbolic import lambdify_batch
    from repik.repeatability.symbolic import lie_bracket

    inverse = make(arm)
    D = inverse.symbolic_distribution()
    b = lie_bracket(D[:, 0], D[:, 1], arm.symbols)
    volume = lambdify_batch(sp.Matrix.hstack(D, b).det(), 3)
    gram = lambdify_batch((D.T * D).det(), 3)
    norms = lambdify_batch(sp.sqrt((D[:, 0].T * D[:, 0])[0] * (D[:, 1].T * D[:, 1])[0]), 3)
    q = np.random.default_rng(7).uniform(0.2, 1.2, size=(20, 3))
    expected = np.abs(volume(q)) / np.sqrt(gram(q)) / norms(q)
    np.testing.assert_allclose(bracket_residuals(inverse, q)[:, 0], expected, atol=1e-12)
