"""Exact repeatability tests: hand-computed brackets and curls, verdicts checked numerically."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from repik._symbolic import joint_symbols
from repik._trig import trig_reduce
from repik.errors import InputError, UnknownNameError
from repik.inverses import AugmentedInverse, Pseudoinverse, WeightedPseudoinverse
from repik.inverses.base import GeneralizedInverse
from repik.manipulators import PlanarChain, ppr_arm
from repik.region import Box
from repik.repeatability.symbolic import (
    bracket_residuals,
    check_symbolic,
    curl_condition,
    integrability_expressions,
    lie_bracket,
)

q1, q2, q3, q4 = joint_symbols(4)
Q3 = joint_symbols(3)
S, C = sp.sin(q3), sp.cos(q3)


def planar_3r() -> PlanarChain:
    return PlanarChain("RRR", [1, 1, 1])


def fd_bracket_residual(inverse: GeneralizedInverse, q: np.ndarray, step: float = 1e-6) -> float:
    """Largest normalised component of ``[g_i, g_j]`` outside ``span(G)``, by central
    differences of the numeric ``G`` alone (independent of any symbolic code)."""
    G = inverse(q)
    n, m = G.shape
    dG = np.stack(
        [(inverse(q + step * e) - inverse(q - step * e)) / (2 * step) for e in np.eye(n)], axis=-1
    )  # dG[a, i, k] = ∂G_ai/∂q_k
    projector = np.eye(n) - G @ np.linalg.pinv(G)
    worst = 0.0
    for i in range(m):
        for j in range(i + 1, m):
            b = dG[:, j, :] @ G[:, i] - dG[:, i, :] @ G[:, j]
            scale = np.linalg.norm(G[:, i]) * np.linalg.norm(G[:, j])
            worst = max(worst, float(np.linalg.norm(projector @ b) / scale))
    return worst


# --- lie_bracket, curl, integrability against hand computations -------------------------


def test_lie_bracket_of_the_car_fields_by_hand():
    # u = (cos q3, sin q3, 0), v = e3: [u, v] = −(∂u/∂q3) = (sin q3, −cos q3, 0).
    u, v = sp.Matrix([C, S, 0]), sp.Matrix([0, 0, 1])
    assert lie_bracket(u, v, Q3) == sp.Matrix([S, -C, 0])
    assert lie_bracket(v, u, Q3) == -sp.Matrix([S, -C, 0])


def test_lie_bracket_of_polynomial_fields_by_hand():
    # u = (q2, 0, 0), v = (0, q1, 0): (∂v)u = (0, q2, 0), (∂u)v = (q1, 0, 0).
    u, v = sp.Matrix([q2, 0, 0]), sp.Matrix([0, q1, 0])
    assert lie_bracket(u, v, Q3) == sp.Matrix([-q1, q2, 0])


@settings(max_examples=10)
@given(
    st.lists(st.integers(-3, 3), min_size=9, max_size=9),
    st.lists(st.integers(-3, 3), min_size=9, max_size=9),
)
def test_lie_bracket_of_linear_fields_is_the_commutator(a, b):
    # For u = A q and v = B q: [u, v] = B A q − A B q.
    A, B = sp.Matrix(3, 3, a), sp.Matrix(3, 3, b)
    x = sp.Matrix(Q3)
    assert sp.expand(lie_bracket(A * x, B * x, Q3) - (B * A - A * B) * x) == sp.zeros(3, 1)


def test_lie_bracket_rejects_bad_shapes():
    with pytest.raises(InputError, match="u must be a 3×1"):
        lie_bracket(sp.Matrix([1, 2]), sp.Matrix([1, 2, 3]), Q3)


def test_contact_form_by_hand():
    # ω = −q2 dq1 + q1 dq2 + dq3: dω = 2 dq1∧dq2, ω∧dω = 2 dq1∧dq2∧dq3.
    n = sp.Matrix([-q2, q1, 1, 0])
    assert integrability_expressions(n, (q1, q2, q3, q4)) == {
        (0, 1, 2): 2,
        (0, 1, 3): 0,
        (0, 2, 3): 0,
        (1, 2, 3): 0,
    }
    assert curl_condition(n[:3, :], Q3) == 2


def test_multiple_of_a_gradient_is_integrable():
    q = (q1, q2, q3, q4)
    g = q1 * q2 + sp.sin(q3 * q4) + q4**2
    f = sp.exp(q1) + 2 + sp.cos(q2)
    n = f * sp.Matrix([sp.diff(g, x) for x in q])
    assert all(sp.simplify(e) == 0 for e in integrability_expressions(n, q).values())


@pytest.mark.parametrize(
    "field",
    [
        sp.Matrix([q2 * S, q1**2, sp.cos(q1 * q2)]),
        sp.Matrix([sp.exp(q3), q1 * q3, S * sp.cos(q2)]),
        Pseudoinverse(planar_3r()).symbolic_null_vector(),
    ],
)
def test_curl_condition_is_the_n3_integrability_expression(field):
    (expr,) = integrability_expressions(field, Q3).values()
    assert sp.simplify(curl_condition(field, Q3) - expr) == 0


def test_integrability_is_empty_below_three_joints():
    assert integrability_expressions(sp.Matrix([q2, q1]), (q1, q2)) == {}


# --- the PPR arm's closed forms ------------------------------------------------------


def test_ppr_pseudoinverse_closed_form():
    # n_J ∝ (s, −c, 1); curl = (−s, c, 0) by hand, so n·curl n = −s² − c² = −1.
    inverse = Pseudoinverse(ppr_arm())
    n = inverse.symbolic_null_vector()
    assert sp.simplify(n - sp.Matrix([S, -C, 1])) == sp.zeros(3, 1)
    for test in ("curl", "integrability"):
        (expr,) = check_symbolic(inverse, test).expressions
        assert expr == -1
    # [Jᵀe1, Jᵀe2] = (0, 0, s² + c²): det [d1 d2 b] = 1.
    ((det,),) = bracket_residuals(inverse).values()
    assert sp.simplify(det) == 1


def test_ppr_weighted_pseudoinverse_closed_form():
    # W = diag(1, 2, 3): d1 × d2 = (s/6, −c/3, 1/2) ∝ (s, −2c, 3), n·curl n = −2 (s² + c²).
    inverse = WeightedPseudoinverse(ppr_arm(), [1, 2, 3])
    n = inverse.symbolic_null_vector()
    ratio = [sp.simplify(a / b) for a, b in zip(n, [S, -2 * C, 3], strict=True)]
    assert len(set(ratio)) == 1 and ratio[0].is_number and ratio[0] != 0
    (expr,) = check_symbolic(inverse, "curl").expressions
    assert sp.simplify(expr / (-2 * ratio[0] ** 2)) == 1


# --- verdicts ------------------------------------------------------------------------


@pytest.mark.parametrize("arm", [ppr_arm(), planar_3r()], ids=["ppr", "3R"])
@pytest.mark.parametrize("test", ["integrability", "curl", "bracket"])
def test_pseudoinverse_is_not_repeatable(arm, test):
    inverse = Pseudoinverse(arm)
    report = check_symbolic(inverse, test, samples=16)
    assert report.status == "not zero" and report.repeatable is False
    assert report.value is not None and report.value > 1e-3
    assert report.counterexample is not None and report.counterexample.shape == (3,)
    assert fd_bracket_residual(inverse, report.counterexample) > 1e-3


@pytest.mark.parametrize("h", [q1 + q2 + q3, q1 * sp.sin(q3) + q2**2], ids=["linear", "nonlinear"])
@pytest.mark.parametrize("arm", [ppr_arm(), planar_3r()], ids=["ppr", "3R"])
def test_augmented_inverses_are_identically_zero(arm, h):
    inverse = AugmentedInverse(arm, h)
    for test in ("integrability", "curl", "bracket"):
        report = check_symbolic(inverse, test)
        assert report.status == "identically zero", test
        assert report.repeatable is True and report.counterexample is None
        assert all(e == 0 for e in report.expressions)


def test_augmented_inverse_is_numerically_involutive_too():
    inverse = AugmentedInverse(ppr_arm(), q1 * sp.sin(q3) + q2**2)
    assert fd_bracket_residual(inverse, np.array([0.3, -0.4, 0.7])) < 1e-6


def test_never_claims_zero_when_no_sample_exceeds_tol():
    report = check_symbolic(Pseudoinverse(ppr_arm()), "curl", tol=2.0)  # values are ≤ √2
    assert report.status == "undecided" and report.repeatable is None
    assert report.counterexample is None and report.expressions == (-1,)


def test_counterexample_lies_in_the_given_region():
    region = Box(np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.1, 1.2]))
    report = check_symbolic(Pseudoinverse(planar_3r()), "curl", samples=8, region=region)
    assert np.all(report.counterexample >= region.lower)
    assert np.all(report.counterexample <= region.upper)


def test_bracket_handles_more_than_one_degree_of_redundancy():
    arm = PlanarChain("RRRR", [1, 1, 1, 1])  # r = 2: (m+1)-minors of [Jᵀ | b]
    report = check_symbolic(Pseudoinverse(arm), "bracket", samples=8)
    assert report.status == "not zero" and len(report.expressions) == 4
    assert fd_bracket_residual(Pseudoinverse(arm), report.counterexample) > 1e-3


# --- the exact zero test ---------------------------------------------------------------


@pytest.mark.parametrize(
    "expr",
    [
        sp.sin(q1 + q2) - sp.sin(q1) * sp.cos(q2) - sp.cos(q1) * sp.sin(q2),
        sp.sin(q1) ** 4 - sp.cos(q1) ** 4 + sp.cos(2 * q1),
        sp.tan(q3) * C - S,
        sp.sqrt(2) * (sp.sin(q3 + sp.atan(sp.Rational(3, 7))) ** 2 - 1)
        + sp.sqrt(2) * sp.cos(q3 + sp.atan(sp.Rational(3, 7))) ** 2,
        (sp.sin(q2 - sp.Rational(3, 4)) ** 2 + sp.cos(q2 - sp.Rational(3, 4)) ** 2 - 1)
        / (q1**2 + 1),
    ],
)
def test_trig_reduce_proves_identities(expr):
    assert trig_reduce(expr, Q3) == 0


def test_trig_reduce_keeps_nonzero_and_declines_what_it_cannot_read():
    assert trig_reduce(sp.sin(q1) ** 2 - sp.cos(q1) ** 2, Q3) == -sp.cos(2 * q1)
    assert trig_reduce(sp.sin(q1 / 2), Q3) is None
    assert trig_reduce(sp.log(q1), Q3) is None


# --- errors --------------------------------------------------------------------------


def test_unknown_test_lists_the_choices():
    with pytest.raises(UnknownNameError, match="bracket, curl, integrability"):
        check_symbolic(Pseudoinverse(ppr_arm()), "frobenius")


def test_curl_needs_three_joints():
    arm = PlanarChain("RRRR", [1, 1, 1, 1], task="pose")  # r = 1, n = 4
    with pytest.raises(InputError, match="n = 3"):
        check_symbolic(Pseudoinverse(arm), "curl")


def test_integrability_needs_one_degree_of_redundancy():
    with pytest.raises(InputError, match="bracket"):
        check_symbolic(Pseudoinverse(PlanarChain("RRRR", [1, 1, 1, 1])), "integrability")


@pytest.mark.parametrize("samples", [0, -1, 2.5, True])
def test_samples_must_be_a_positive_integer(samples):
    with pytest.raises(InputError, match="samples"):
        check_symbolic(Pseudoinverse(ppr_arm()), samples=samples)
