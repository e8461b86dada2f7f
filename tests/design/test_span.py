"""The coefficients a span accepts: ``A (N, r)`` for every ``r``, and ``a (N,)`` for ``r = 1``.

For an ``r = 1`` span the column ``(N, 1)`` and the vector ``(N,)`` are one design and
must give identical results in every method; any other shape is refused with an
:class:`InputError` naming the shapes accepted. The ``r > 1`` form of the cost
(``subspace_cost``) agrees with eq. (16) for ``r = 1`` to round-off.
"""

from __future__ import annotations

import numpy as np
import pytest

from repik.design.span import GradientSpan
from repik.errors import InputError
from repik.manipulators import PlanarChain
from repik.region import Box

ARM3 = PlanarChain("RRR", [1.0, 1.0, 1.0])
BOX3 = Box([0.0, 0.7, 0.5], [0.6, 1.3, 1.1])
ARM4 = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4])
BOX4 = Box([0.1, 0.7, 0.6, 0.5], [0.5, 1.1, 1.0, 0.9])


@pytest.fixture(scope="module")
def span1() -> GradientSpan:
    """An ``r = 1`` span with a nonlinear function, so the inverse is a designed one."""
    return GradientSpan.build(ARM3, ["q1", "q2", "q3", "cos(q2)"], BOX3, quadrature_points=3)


@pytest.fixture(scope="module")
def span2() -> GradientSpan:
    return GradientSpan.build(ARM4, ["q1", "q2", "q3", "q4"], BOX4, quadrature_points=2)


def column_and_vector(span: GradientSpan) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([0.2, -0.3, 2.0, 0.4])
    assert a.shape == (span.size,)
    return a[:, None], a


def test_a_column_and_a_vector_give_identical_results_for_r_1(span1: GradientSpan) -> None:
    column, vector = column_and_vector(span1)
    q = BOX3.sample(16, seed=5)
    assert span1.cost(column) == span1.cost(vector)
    np.testing.assert_array_equal(span1.integrand(column), span1.integrand(vector))
    np.testing.assert_array_equal(span1.margins(column), span1.margins(vector))
    np.testing.assert_array_equal(span1.margins_at(column, q), span1.margins_at(vector, q))
    np.testing.assert_array_equal(span1.check_coefficients(column), vector)
    np.testing.assert_array_equal(span1.inverse(column)(q), span1.inverse(vector)(q))
    value_c, grad_c = span1.cost_and_gradient(column)
    value_v, grad_v = span1.cost_and_gradient(vector)
    assert value_c == value_v
    assert grad_c.shape == (span1.size, 1) and grad_v.shape == (span1.size,)
    np.testing.assert_array_equal(grad_c[:, 0], grad_v)


def test_the_subspace_form_of_the_cost_is_eq_16_for_r_1(span1: GradientSpan) -> None:
    column, vector = column_and_vector(span1)
    value, grad = span1.subspace_cost_and_gradient(column)
    assert span1.subspace_cost(column) == value
    assert value == pytest.approx(span1.cost(vector), rel=1e-12)
    np.testing.assert_allclose(grad[:, 0], span1.cost_and_gradient(vector)[1], rtol=1e-10)


@pytest.mark.parametrize("shape", [(3,), (5,), (4, 2), (1, 4), (4, 1, 1), ()])
def test_other_shapes_are_refused_for_r_1(span1: GradientSpan, shape: tuple[int, ...]) -> None:
    bad = np.ones(shape)
    for method in (span1.cost, span1.integrand, span1.margins, span1.inverse):
        with pytest.raises(InputError, match=r"must have shape \(4,\) or \(4, 1\)"):
            method(bad)
    with pytest.raises(InputError, match=r"must have shape \(4,\) or \(4, 1\)"):
        span1.margins_at(bad, BOX3.center[None])
    with pytest.raises(InputError, match=r"must have shape \(4,\) or \(4, 1\)"):
        span1.subspace_cost(bad)


@pytest.mark.parametrize("shape", [(4,), (4, 1), (2, 4), (4, 3)])
def test_other_shapes_are_refused_for_r_2(span2: GradientSpan, shape: tuple[int, ...]) -> None:
    bad = np.ones(shape)
    for method in (span2.cost, span2.cost_and_gradient, span2.margins, span2.inverse):
        with pytest.raises(InputError, match=r"must have shape \(4, 2\), got"):
            method(bad)
    with pytest.raises(InputError, match=r"must have shape \(4, 2\), got"):
        span2.margins_at(bad, BOX4.center[None])


def test_non_finite_coefficients_are_refused(span1: GradientSpan) -> None:
    column, _ = column_and_vector(span1)
    with pytest.raises(InputError, match="NaN or infinite"):
        span1.cost(np.where(column == 2.0, np.nan, column))
