"""Gradient bases: the families, their spans, and refusing bases that cannot augment J."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from repik.design.bases import build_basis, check_span, from_functions
from repik.design.engine import design_inverse
from repik.design.span import GradientSpan
from repik.errors import InputError, RepikError, UnknownNameError
from repik.inverses import null_vector
from repik.manipulators import PlanarChain, ppr_arm
from repik.region import Box

ARM3 = PlanarChain("RRR", [1.0, 0.8, 0.6])
BOX3 = Box([0.1, 0.8, 0.5], [0.5, 1.2, 0.9])


@pytest.mark.parametrize(("joints", "degree"), [(["q3"], 7), (["q1", "q2", "q3"], 3), (None, 4)])
def test_polynomial_family_has_every_monomial_degree(joints, degree) -> None:  # type: ignore[no-untyped-def]
    basis = build_basis([{"kind": "polynomial", "joints": joints, "degree": degree}], 3)
    k = 3 if joints is None else len(joints)
    # monomials of total degree 2..d in k variables
    assert basis.size == math.comb(k + degree, degree) - 1 - k
    assert set(basis.terms.degrees.tolist()) == set(range(2, degree + 1))


def test_linear_plus_polynomial_spans_every_polynomial_gradient() -> None:
    # ∇(q1² q2 − 3 q3³ + q2) must lie in span{∇h_i} at every point: least squares residual 0.
    basis = build_basis([{"kind": "linear"}, {"kind": "polynomial", "degree": 3}], 3, region=BOX3)
    q = BOX3.sample(20, seed=2)
    target = np.stack([2 * q[:, 0] * q[:, 1], q[:, 0] ** 2 + 1, -9 * q[:, 2] ** 2], axis=-1)
    B = basis.gradients(q)  # (k, n, N) with one coefficient vector for all points
    A = B.transpose(0, 1, 2).reshape(-1, basis.size)
    a, *_ = np.linalg.lstsq(A, target.ravel(), rcond=None)
    np.testing.assert_allclose(A @ a, target.ravel(), atol=1e-10)


def test_trigonometric_family_and_labels() -> None:
    basis = build_basis(
        [{"kind": "trigonometric", "joints": ["q2"], "order": 2}], 3, manipulator=ARM3
    )
    assert basis.size == 4
    assert basis.labels == ("cos(q2)", "sin(q2)", "cos(2 q2)", "sin(2 q2)")
    q = np.array([0.3, 0.7, -0.2])
    np.testing.assert_allclose(
        basis.gradients(q)[1], [-np.sin(0.7), np.cos(0.7), -2 * np.sin(1.4), 2 * np.cos(1.4)]
    )


def test_expressions_family_and_union_order() -> None:
    basis = build_basis(
        [{"kind": "linear", "joints": [1]}, {"kind": "expressions", "h": ["sin(q1)*q3"]}], 3
    )
    assert basis.blocks == (1, 1)
    q = np.array([0.2, 0.0, 1.5])
    np.testing.assert_allclose(basis.gradients(q)[:, 1], [np.cos(0.2) * 1.5, 0, np.sin(0.2)])
    with pytest.raises(InputError, match="expression families after"):
        build_basis([{"kind": "expressions", "h": "q1"}, {"kind": "linear"}], 3)


@pytest.mark.parametrize(
    ("families", "match"),
    [
        ([], "non-empty list"),
        ([{"kind": "cubic"}], "unknown basis\\[1\\].kind"),
        ([{"kind": "polynomial", "degree": 0}], "degree: an integer ≥ 1"),
        ([{"kind": "polynomial", "degree": 3, "min_degree": 4}], "exceeds degree"),
        ([{"kind": "linear", "joints": ["q9"]}], "unknown joint 'q9'"),
        ([{"kind": "linear", "power": 2}], "unknown key\\(s\\) power"),
        ([{"kind": "linear"}, {"kind": "linear", "joints": ["q1"]}], "repeats a function"),
        ([{"kind": "trigonometric", "joints": ["d1"], "order": 1}], "prismatic"),
        ([{"kind": "expressions", "h": []}], "non-empty list of expressions"),
    ],
)
def test_bad_families_are_refused(families, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match=match):
        build_basis(families, 3, manipulator=ppr_arm())


def test_unknown_family_lists_the_valid_ones() -> None:
    with pytest.raises(UnknownNameError) as excinfo:
        build_basis([{"kind": "cubic"}], 3)
    assert "valid choices: expressions, linear, polynomial, trigonometric" in str(excinfo.value)


def test_a_combination_in_the_row_space_of_J_is_refused() -> None:
    # PPR: x = d1 + cos θ3 is a task coordinate; q1 and cos(q3) each can augment J, but
    # their sum cannot (its gradient is a row of J at every configuration).
    region = Box([0, 0, -0.5], [0, 0, 0.5])
    basis = from_functions(["q1", "cos(q3)", "q2"], 3)
    with pytest.raises(InputError, match="combination"):
        GradientSpan.build(ppr_arm(), basis, region, quadrature_points=8)


def test_check_span_refuses_dependent_gradients() -> None:
    q = BOX3.sample(10, seed=0)
    basis = from_functions(["q1", "2*q1 + 0*q2"], 3)
    B = basis.gradients(q)
    n_J = null_vector(ARM3.jacobian(q))
    Nb = np.einsum("pn,pnk->pk", n_J, B)[:, None, :]
    with pytest.raises(InputError, match="linearly dependent"):
        check_span(B, Nb, basis.labels)


LEGENDRE_REGION = Box([0.0, 0.0, -np.pi / 12], [1.0, 1.0, np.pi / 12])


def legendre_antiderivative(degree: int, shift: float = 0.0) -> sp.Expr:
    """``g`` with ``∂g/∂θ₃ = shift + P_degree(θ₃/a)``, ``a = π/12``: with ``shift = 0`` its
    gradient vanishes at the ``degree`` Gauss–Legendre nodes in ``θ₃`` and nowhere else
    on most of the region (up to 0.375/√2 between them)."""
    x, q3, a = sp.Symbol("x"), ppr_arm().symbols[2], sp.pi / 12
    return sp.integrate(shift + sp.legendre(degree, x), x).subs(x, q3 / a) * a


@pytest.mark.parametrize("others", [[], ["q1"], ["q1", "q2"]])
def test_a_function_invisible_at_the_nodes_is_refused(others: list[str]) -> None:
    basis = [*others, legendre_antiderivative(12)]
    with pytest.raises(InputError, match=rf"basis function {len(others) + 1} .*cannot see it"):
        design_inverse(
            ppr_arm(), basis, LEGENDRE_REGION, rule="gauss-legendre", points=12, verify=None
        )
    # with other nodes the same basis designs (or is refused for a reason of its own)
    try:
        design_inverse(
            ppr_arm(), basis, LEGENDRE_REGION, rule="gauss-legendre", points=13, verify=None
        )
    except RepikError as exc:
        assert "cannot see" not in str(exc)


def test_gradients_equal_at_the_nodes_only_are_refused() -> None:
    """``∂g/∂θ₃ = 1 + P₁₂`` equals ``∂θ₃/∂θ₃`` at the 12 nodes: dependent there only."""
    basis = ["q1", "q3", legendre_antiderivative(12, shift=1.0)]
    with pytest.raises(InputError, match="cannot tell them apart"):
        design_inverse(
            ppr_arm(), basis, LEGENDRE_REGION, rule="gauss-legendre", points=12, verify=None
        )
