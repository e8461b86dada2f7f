"""Product terms (Legendre, cos, sin factors): values, gradients and Hessians.

References: SymPy's own ``legendre``, ``diff`` and ``hessian`` of the expression each
term stands for (built independently here from ``kinds``/``orders``), and central
differences of the values.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from repik._symbolic import joint_symbols
from repik.design.terms import COS, LEGENDRE, SIN, ProductTerms
from repik.errors import InputError


def reference_expression(kinds, orders, center, scale) -> sp.Expr:  # type: ignore[no-untyped-def]
    """The term's expression from SymPy's Legendre polynomials, written out here."""
    q = joint_symbols(len(kinds))
    expr = sp.Integer(1)
    for j, (kind, k) in enumerate(zip(kinds, orders, strict=True)):
        u = (q[j] - sp.Rational(center[j]).limit_denominator(10**6)) / sp.Rational(
            scale[j]
        ).limit_denominator(10**6)
        if kind == LEGENDRE:
            expr *= sp.legendre(int(k), u)
        elif kind == COS:
            expr *= sp.cos(int(k) * q[j])
        else:
            expr *= sp.sin(int(k) * q[j])
    return expr


@st.composite
def terms(draw: st.DrawFn) -> ProductTerms:
    n = draw(st.integers(1, 4))
    T = draw(st.integers(1, 4))
    kinds = np.array(
        [
            [draw(st.sampled_from([LEGENDRE, LEGENDRE, COS, SIN])) for _ in range(n)]
            for _ in range(T)
        ]
    )
    orders = np.array(
        [[draw(st.integers(1 if kinds[t, j] else 0, 5)) for j in range(n)] for t in range(T)]
    )
    center = np.array([draw(st.sampled_from([0.0, 0.25, -0.5])) for _ in range(n)])
    scale = np.array([draw(st.sampled_from([1.0, 0.5, 2.0])) for _ in range(n)])
    return ProductTerms(kinds, orders, center, scale)


@settings(max_examples=25, deadline=None)
@given(terms())
def test_values_gradients_hessians_equal_sympy(t: ProductTerms) -> None:
    q = np.random.default_rng(0).uniform(-1.0, 1.0, size=(6, t.n))
    s = joint_symbols(t.n)
    for index in range(t.size):
        expr = reference_expression(t.kinds[index], t.orders[index], t.center, t.scale)
        f = sp.lambdify(s, expr, "numpy")
        g = sp.lambdify(s, [sp.diff(expr, x) for x in s], "numpy")
        H = sp.lambdify(s, sp.hessian(expr, s), "numpy")
        value = np.array([f(*p) for p in q], dtype=float)
        grad = np.array([np.asarray(g(*p), dtype=float) for p in q])
        hess = np.array([np.asarray(H(*p), dtype=float) for p in q])
        scale = max(1.0, np.abs(value).max(), np.abs(grad).max(), np.abs(hess).max())
        np.testing.assert_allclose(t.values(q)[:, index], value, atol=1e-12 * scale)
        np.testing.assert_allclose(t.gradients(q)[:, :, index], grad, atol=1e-12 * scale)
        np.testing.assert_allclose(t.hessians(q)[..., index], hess, atol=1e-12 * scale)


def test_gradients_equal_central_differences_and_batch_shapes() -> None:
    t = ProductTerms(
        np.array([[0, 0, 0], [1, 0, 2], [0, 2, 0]]),
        np.array([[3, 1, 2], [2, 4, 1], [5, 3, 0]]),
        np.array([0.1, -0.2, 0.3]),
        np.array([0.4, 0.7, 1.0]),
    )
    q = np.random.default_rng(1).normal(size=(2, 5, 3))
    assert t.values(q).shape == (2, 5, 3)
    assert t.gradients(q).shape == (2, 5, 3, 3)
    assert t.hessians(q).shape == (2, 5, 3, 3, 3)
    h = 1e-6
    fd = np.stack(
        [(t.values(q + h * e) - t.values(q - h * e)) / (2 * h) for e in np.eye(3)], axis=-2
    )
    np.testing.assert_allclose(t.gradients(q), fd, rtol=1e-6, atol=1e-6)
    fd2 = np.stack(
        [(t.gradients(q + h * e) - t.gradients(q - h * e)) / (2 * h) for e in np.eye(3)],
        axis=-2,
    )
    np.testing.assert_allclose(t.hessians(q), fd2, rtol=1e-6, atol=1e-5)
    np.testing.assert_array_equal(t.values(q[0, 2]), t.values(q)[0, 2])


def test_spec_round_trip_and_labels() -> None:
    t = ProductTerms(np.array([[0, 1]]), np.array([[2, 3]]), np.zeros(2), np.ones(2))
    again = ProductTerms.from_spec(t.spec())
    np.testing.assert_array_equal(again.orders, t.orders)
    np.testing.assert_array_equal(again.kinds, t.kinds)
    assert t.labels(["a", "b"]) == ("P2(u1)·cos(3 b)",)
    assert ProductTerms(np.array([[0]]), np.array([[1]]), np.zeros(1), np.ones(1)).labels() == (
        "q1",
    )


@pytest.mark.parametrize(
    ("kinds", "orders", "center", "scale", "match"),
    [
        ([[0, 3]], [[1, 1]], [0, 0], [1, 1], "kinds must be"),
        ([[1]], [[0]], [0], [1], "order ≥ 1"),
        ([[0]], [[-1]], [0], [1], "orders ≥ 0"),
        ([[0]], [[1]], [0], [0], "scale > 0"),
        ([[0, 0]], [[1]], [0, 0], [1, 1], "equal"),
    ],
)
def test_invalid_terms_are_refused(kinds, orders, center, scale, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match=match):
        ProductTerms(
            np.array(kinds), np.array(orders), np.array(center, float), np.array(scale, float)
        )


def test_from_spec_refuses_malformed_data() -> None:
    with pytest.raises(InputError, match="expected keys"):
        ProductTerms.from_spec({"kinds": [[0]]})
    with pytest.raises(InputError):
        ProductTerms.from_spec({"kinds": "x", "orders": [[1]], "center": [0], "scale": [1]})
