"""The posture and DLS controls around the Panda circle, against an integration written
here: Pinocchio Jacobians, NumPy formulas and SciPy's ``solve_ivp``.

The task is that of docs/peers.md: the 0.1 m horizontal circle of
examples/panda_circle.toml from its start, at one cycle per second (``2π·0.1`` m/s),
with the flange orientation held.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from tests.manipulators.test_pinocchio_reference import FINGERS, panda_urdf

from repik.inverses import DampedPseudoinverse, PostureInverse
from repik.manipulators import panda
from repik.simulation import Circle, integrate_batch, simulate, simulate_fixed

START = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
P0 = np.array([0.473724040111762, 0.0, 0.515513206152051])
CENTER = P0 - [0.1, 0.0, 0.0]
SPEED = 2 * np.pi * 0.1  # m/s: one cycle per second
CIRCLE = Circle(CENTER, P0, "ccw", normal=[0.0, 0.0, 1.0])
TOL = 1e-10


@functools.cache
def pinocchio_panda() -> tuple[pin.Model, pin.Data, int]:
    full = pin.buildModelFromUrdf(str(panda_urdf()))
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in FINGERS], pin.neutral(full))
    return model, model.createData(), model.getFrameId("panda_link8")


def jacobian(q: np.ndarray) -> np.ndarray:
    model, data, frame = pinocchio_panda()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return np.asarray(pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED))


def circle_velocity(t: float) -> np.ndarray:
    """``ẋ = (ṗ, 0)``: counterclockwise about +z at ``ω = SPEED / 0.1``, orientation held."""
    omega = SPEED / 0.1
    u = (P0 - CENTER) / 0.1
    w = np.cross([0.0, 0.0, 1.0], u)
    p_dot = 0.1 * omega * (-np.sin(omega * t) * u + np.cos(omega * t) * w)
    return np.concatenate([p_dot, np.zeros(3)])


def reference_ends(control: str, value: float, cycles: int) -> np.ndarray:
    """``q`` at the end of each cycle, ``(cycles, 7)``, of ``"posture"`` (gain ``value``,
    rest = start) or ``"dls"`` (damping ``value``), by ``solve_ivp``."""

    def rhs(t: float, q: np.ndarray) -> np.ndarray:
        J, xdot = jacobian(q), circle_velocity(t)
        if control == "dls":
            return J.T @ np.linalg.solve(J @ J.T + value**2 * np.eye(6), xdot)
        J_pinv = J.T @ np.linalg.inv(J @ J.T)
        e = START - q
        return J_pinv @ xdot + value * (e - J_pinv @ (J @ e))

    times = np.arange(1.0, cycles + 1)
    sol = solve_ivp(rhs, (0.0, cycles), START, "DOP853", times, rtol=TOL, atol=TOL)
    assert sol.success
    return np.asarray(sol.y.T)


@pytest.mark.parametrize(("gain", "cycles", "drift"), [(10.0, 3, 5.2e-3), (100.0, 1, 1.3e-5)])
def test_posture_drift_equals_the_independent_integration(
    gain: float, cycles: int, drift: float
) -> None:
    result = simulate(
        PostureInverse(panda(), gain, START), CIRCLE, START, cycles=cycles, speed=SPEED,
        rtol=TOL, atol=TOL,
    )  # fmt: skip
    expected = reference_ends("posture", gain, cycles)
    np.testing.assert_allclose(result.end_of_cycle, expected, atol=1e-7)
    np.testing.assert_allclose(result.drift[0], drift, rtol=0.05)  # docs/peers.md
    assert result.max_tracking_error < 1e-8  # the bias moves in the null space only
    if cycles > 1:  # a limit cycle: the later cycles change the joints far less
        change = np.linalg.norm(np.diff(result.end_of_cycle, axis=0), axis=-1)
        assert np.all(change < 1e-2 * result.drift[0])


def test_dls_drifts_and_lags_like_the_independent_integration() -> None:
    result = simulate(
        DampedPseudoinverse(panda(), 0.01), CIRCLE, START, speed=SPEED, rtol=TOL, atol=TOL
    )
    np.testing.assert_allclose(result.end_of_cycle, reference_ends("dls", 0.01, 1), atol=1e-7)
    assert 0.17 < result.drift[0] < 0.19  # the pseudoinverse's 0.180, nearly
    assert 1e-4 < result.max_tracking_error < 1e-2  # not exact: it lags the path


@pytest.mark.parametrize(
    "inverse",
    [PostureInverse(panda(), 10.0, START), DampedPseudoinverse(panda(), 0.01)],
    ids=["posture", "dls"],
)
def test_fixed_steps_and_both_batch_backends_add_the_bias(inverse) -> None:  # type: ignore[no-untyped-def]
    adaptive = simulate(inverse, CIRCLE, START, speed=SPEED, rtol=TOL, atol=TOL)
    fixed = simulate_fixed(inverse, CIRCLE, START, speed=SPEED, steps_per_cycle=400)
    np.testing.assert_allclose(fixed.end_of_cycle, adaptive.end_of_cycle, atol=1e-6)  # rk4
    xdot_end = circle_velocity(1.0)  # q̇ of the samples: G ẋ + b at the same q
    np.testing.assert_allclose(fixed.joint_velocity[-1], inverse.apply(fixed.q[-1], xdot_end))
    starts = START + np.random.default_rng(0).uniform(-0.05, 0.05, (2, 7))
    runs = [
        integrate_batch(inverse, CIRCLE, starts, speed=SPEED, steps_per_cycle=100,
                        backend=backend, relative=True)
        for backend in ("numpy", "compiled")
    ]  # fmt: skip
    assert runs[1].backend == "compiled" and not runs[0].singular.any()
    np.testing.assert_allclose(runs[1].end_of_cycle, runs[0].end_of_cycle, atol=1e-11)


def test_posture_with_task_feedback_tracks_and_settles() -> None:
    inverse = PostureInverse(panda(), 10.0, START)
    result = simulate(
        inverse, CIRCLE, START, cycles=2, speed=SPEED, rtol=TOL, atol=TOL, feedback=10.0
    )
    np.testing.assert_allclose(result.drift, [5.2e-3, 5.2e-3], rtol=0.05)
    assert result.max_tracking_error < 1e-9
