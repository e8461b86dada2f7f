"""The compiled damped least squares and posture kernels against repik's NumPy controls."""

from __future__ import annotations

import numpy as np
import pytest
from tests.fast.test_compiled import ARMS, RK4_A, RK4_B, START, configurations

from repik.fast import _single, compiled
from repik.inverses import DampedPseudoinverse, PostureInverse
from repik.manipulators import panda

TOL = 1e-10  # relative, as for the pseudoinverse: LDLᵀ of J Jᵀ (+ λ²I)


def controls(arm):  # type: ignore[no-untyped-def]
    rest = np.full(arm.n, 0.1)
    yield DampedPseudoinverse(arm, 0.01)
    yield DampedPseudoinverse(arm, 0.3)
    yield PostureInverse(arm, 10.0, rest)
    yield PostureInverse(arm, 1e3, rest, weights=np.arange(1.0, arm.n + 1))


@pytest.mark.parametrize("name", ["panda", "iiwa14-position", "dh-10-joints", "planar-RPRR"])
def test_matrix_and_velocities_equal_numpy(name: str) -> None:
    arm = ARMS[name]
    q = configurations(arm)
    xdot = np.random.default_rng(2).normal(size=(q.shape[0], arm.m))
    kernel = _single.velocity()
    for inverse in controls(arm):
        c = compiled(inverse)
        assert c is not None
        regular = inverse.margin(q) > 0.02
        G = inverse._evaluate(q[regular])
        np.testing.assert_allclose(c.matrix(q)[regular], G, atol=TOL * np.abs(G).max())  # no b
        ref = inverse.apply(q[regular], xdot[regular])
        scale = np.abs(ref).max()
        np.testing.assert_allclose(c.velocities(q, xdot)[regular], ref, atol=TOL * scale)
        for i in np.flatnonzero(regular)[:4]:
            expected = inverse.apply(q[i], xdot[i])
            np.testing.assert_allclose(c.velocity(q[i], xdot[i]), expected, atol=TOL * scale)
            out = np.empty(arm.n)  # the scalar fast path decides these itself
            assert kernel(q[i], xdot[i], out, c._F, c._I, c._one) == 0
            np.testing.assert_allclose(out, expected, atol=TOL * scale)


def test_damped_kernels_are_defined_at_a_kinematic_singularity() -> None:
    """At the stretched Panda ``J`` loses rank; DLS's margin is ``λ/σ_max`` there, below
    the screen's floor for a small ``λ``, so the exact margin and solve of ``[J λI]``
    decide it, as NumPy does."""
    arm = panda()
    q = np.zeros((3, 7))
    q[1, 3] = 1e-7  # next to it
    x = np.random.default_rng(3).normal(size=(3, 6))
    for lam in (1e-6, 0.01):
        inverse = DampedPseudoinverse(arm, lam)
        c = compiled(inverse)
        assert c is not None
        ref = inverse.apply(q, x)
        np.testing.assert_allclose(c.velocities(q, x), ref, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(c.velocity(q[0], x[0]), ref[0], rtol=1e-8, atol=1e-8)


def test_explicit_rk_equals_numpy_rk4_with_the_bias() -> None:
    from repik.simulation.explicit_rk import explicit_rk_numpy

    arm = panda()
    q0 = START + np.random.default_rng(4).uniform(-0.1, 0.1, (3, 7))
    xdot = np.random.default_rng(5).normal(size=(20, 4, 6)) * 0.2
    h, save = np.full(20, 0.01), np.arange(0, 20, 5)
    for inverse in (PostureInverse(arm, 50.0, START), DampedPseudoinverse(arm, 0.05)):
        c = compiled(inverse)
        assert c is not None
        states, singular = c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, save)
        ref, ref_singular = explicit_rk_numpy(inverse, q0, xdot, h, RK4_A, RK4_B, save)
        np.testing.assert_array_equal(singular, ref_singular)
        np.testing.assert_allclose(states, ref, atol=1e-12)
