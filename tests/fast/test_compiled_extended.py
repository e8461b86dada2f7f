"""The compiled extended Jacobian (``r = 1``) against repik's NumPy inverse, finite
differences of ``h`` and a compiled Panda cycle; ``r > 1`` and bad input refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from tests.fast.test_compiled import ARMS, RK4_A, RK4_B, START, configurations

from repik.errors import InputError
from repik.experiment import load_experiment
from repik.fast import _single, compiled
from repik.fast.compiled import unsupported
from repik.inverses.extended import ExtendedJacobianInverse
from repik.manipulators import PlanarChain, panda
from repik.simulation import Circle, integrate_batch
from repik.simulation.explicit_rk import explicit_rk_numpy

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
TOL = 1e-12  # relative: the kernel's ∇h direction and LDLᵀ solve against NumPy's LU


def centering(rest: np.ndarray) -> str:
    return (
        "-0.5*(" + " + ".join(f"(q{j + 1} - ({float(c)!r}))**2" for j, c in enumerate(rest)) + ")"
    )


def objectives(arm):  # type: ignore[no-untyped-def]
    """Joint centering, and one with every kind of tape instruction in ∇φ and ∇²φ."""
    yield centering(np.full(arm.n, 0.3))
    yield "sin(q1)*cos(q2) + sqrt(2 + q3**2) + exp(0.3*q1)/(1 + q2**2) + log(3 + q3)*atan(q1)"


@pytest.mark.parametrize("name", ["panda", "planar-RPRR"])
def test_matrix_and_velocities_equal_numpy(name: str) -> None:
    arm = ARMS[name]
    q = configurations(arm, 30, seed=11)
    xdot = np.random.default_rng(12).normal(size=(q.shape[0], arm.m))
    kernel = _single.velocity()
    for objective in objectives(arm):
        inverse = ExtendedJacobianInverse(arm, objective)
        c = compiled(inverse)
        assert c is not None and unsupported(inverse) is None
        regular = inverse.margin(q) > 0.02
        assert regular.sum() >= 10
        G = inverse._evaluate(q[regular])
        np.testing.assert_allclose(c.matrix(q)[regular], G, rtol=0, atol=TOL * np.abs(G).max())
        ref = inverse.apply(q[regular], xdot[regular])
        scale = np.abs(ref).max()
        np.testing.assert_allclose(c.velocities(q, xdot)[regular], ref, rtol=0, atol=TOL * scale)
        for i in np.flatnonzero(regular)[:4]:
            expected = inverse.apply(q[i], xdot[i])
            np.testing.assert_allclose(c.velocity(q[i], xdot[i]), expected, atol=TOL * scale)
            out = np.empty(arm.n)  # the scalar fast path decides these itself
            assert kernel(q[i], xdot[i], out, c._F, c._I, c._one) == 0
            np.testing.assert_allclose(out, expected, atol=TOL * scale)


def test_compiled_g_is_tangent_to_finite_difference_level_sets() -> None:
    """``∇hᵀ G = 0`` with ``∇h`` from central differences of the NumPy ``h(q) = n_J·∇φ``
    (not the analytic formula the kernel and NumPy share), and ``J G = I``."""
    arm = panda()
    inverse = ExtendedJacobianInverse(arm, centering(START + 0.2))
    q = START + np.random.default_rng(13).uniform(-0.3, 0.3, (6, 7))
    G = compiled(inverse).matrix(q)  # type: ignore[union-attr]
    step = 1e-5
    grad = np.stack(
        [
            (inverse.constraint(q + step * e) - inverse.constraint(q - step * e))[..., 0]
            / (2 * step)
            for e in np.eye(7)
        ],
        axis=-1,
    )
    residual = np.einsum("bj,bjm->bm", grad, G)
    bound = 1e-8 * np.linalg.norm(grad, axis=-1) * np.abs(G).max(axis=(1, 2))
    assert np.all(np.abs(residual).max(axis=-1) <= bound)
    np.testing.assert_allclose(
        arm.jacobian(q) @ G, np.broadcast_to(np.eye(6), (*G.shape[:1], 6, 6)), atol=1e-12
    )


def test_explicit_rk_equals_numpy_rk4() -> None:
    arm = panda()
    inverse = ExtendedJacobianInverse(arm, centering(START + 0.2))
    c = compiled(inverse)
    assert c is not None
    q0 = START + np.random.default_rng(14).uniform(-0.1, 0.1, (3, 7))
    xdot = np.random.default_rng(15).normal(size=(20, 4, 6)) * 0.2
    h, save = np.full(20, 0.01), np.arange(0, 20, 5)
    states, singular = c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, save)
    ref, ref_singular = explicit_rk_numpy(inverse, q0, xdot, h, RK4_A, RK4_B, save)
    np.testing.assert_array_equal(singular, ref_singular)
    np.testing.assert_allclose(states, ref, rtol=0, atol=1e-12)


def test_h_keeps_its_start_value_along_a_compiled_cycle() -> None:
    """The Panda circle of ``examples/panda_circle.toml``, RK4 in the compiled kernel:
    ``h(q) = n_J·∇φ`` (NumPy) stays at ``h(q₀) ≠ 0`` and the arm returns."""
    e = load_experiment(EXAMPLES / "panda_circle.toml")
    inverse = ExtendedJacobianInverse(e.manipulator, centering(START + 0.2))
    run = integrate_batch(
        inverse, e.path, e.q0[None], speed=e.speed, backend="compiled", record_steps=True
    )
    assert run.backend == "compiled" and not run.singular.any()
    assert run.q_steps is not None
    h = inverse.constraint(run.q_steps[0])[:, 0]
    assert abs(h[0]) > 1e-3
    assert np.abs(h - h[0]).max() < 1e-10
    assert np.abs(run.end_of_cycle[0, -1] - e.q0).max() < 1e-9


def test_r_above_one_and_bad_input_are_refused() -> None:
    arm = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4])  # position task: r = 2
    q0 = np.array([0.3, 0.6, 0.5, 0.4])
    inverse = ExtendedJacobianInverse(arm, "-0.5*(q1**2 + q3**2)", reference=q0)
    assert compiled(inverse) is None
    assert unsupported(inverse) == "repik.fast compiles the extended Jacobian for r = 1 only " + (
        f"({arm.name} has r = 2)"
    )
    p0 = arm.fk(q0)
    circle = Circle(p0 - 0.2 * p0 / np.linalg.norm(p0), p0)
    auto = integrate_batch(inverse, circle, q0[None], steps_per_cycle=40)
    assert auto.backend == "numpy"
    with pytest.raises(InputError, match=r"no compiled kernel .*\(repik.fast compiles the "):
        integrate_batch(inverse, circle, q0[None], steps_per_cycle=40, backend="compiled")
    q1, q2 = sp.symbols("q1 q2", real=True)
    odd = ExtendedJacobianInverse(panda(), sp.besselj(0, q1) + q2**2)  # nor has the tape
    assert compiled(odd) is None and "unsupported function" in str(unsupported(odd))
    with pytest.raises(InputError, match=r"not twice differentiable .*DiracDelta"):
        ExtendedJacobianInverse(panda(), "abs(q1 - 0.1) + q2**2")  # ∇²φ has a DiracDelta
    c = compiled(ExtendedJacobianInverse(panda(), centering(START)))
    assert c is not None
    for q, x in [(np.zeros(6), np.zeros(6)), (START, np.zeros(5)), (START[None], np.zeros(6))]:
        with pytest.raises(InputError, match=r"velocity needs|must be a 1-D array"):
            c.velocity(q, x)
    with pytest.raises(InputError):
        c.velocity(np.full(7, np.nan), np.zeros(6))
    with pytest.raises(InputError):
        c.matrix(np.zeros((3, 6)))
    with pytest.raises(InputError):
        c.velocities(np.zeros((3, 7)), np.zeros((2, 6)))
