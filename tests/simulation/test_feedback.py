"""Task-space feedback ``ẋ = ẋ_d + K e``: the error vector, lower tracking error, and
repeatable controls that stay closed while the pseudoinverse still drifts."""

from __future__ import annotations

import numpy as np
import pytest

from repik.errors import InputError
from repik.inverses import make_inverse
from repik.manipulators import PlanarChain, panda
from repik.manipulators.tasks import rotation_matrix
from repik.simulation.expression_path import ExpressionPath
from repik.simulation.feedback import closed_loop_velocity, task_error_vector
from repik.simulation.paths import Circle
from repik.simulation.simulate import simulate

Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])


def test_orientation_error_is_the_log_of_rd_rt() -> None:
    rng = np.random.default_rng(3)
    names = ("x", "y", "z", "wx", "wy", "wz")
    x, x_d = rng.normal(size=(5, 6)) * 0.5, rng.normal(size=(5, 6)) * 0.5
    e = task_error_vector(names, x, x_d)
    assert np.allclose(e[:, :3], x_d[:, :3] - x[:, :3])
    R, R_d = rotation_matrix(x[:, 3:]), rotation_matrix(x_d[:, 3:])
    assert np.allclose(rotation_matrix(e[:, 3:]) @ R, R_d, atol=1e-12)


def test_heading_error_is_wrapped_and_partial_orientation_is_not_fed_back() -> None:
    e = task_error_vector(("x", "y", "phi"), np.array([0.0, 0.0, 3.0]), np.array([1.0, 2.0, -3.0]))
    assert np.allclose(e, [1.0, 2.0, 2 * np.pi - 6.0])
    names = ("x", "y", "z", "wx", "wy")
    e = task_error_vector(names, np.zeros(5), np.ones(5))
    assert np.allclose(e, [1, 1, 1, 0, 0])
    xdot = np.arange(5.0)
    assert closed_loop_velocity(names, xdot, np.zeros(5), np.ones(5), 0.0) is xdot


def test_feedback_lowers_the_tracking_error() -> None:
    """At loose tolerances the open loop keeps the integration error; K = 20 removes most."""
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    q0 = np.array([0.2, 1.0, 0.8])
    path = Circle([0.6, 1.7], arm.fk(q0))
    G = make_inverse("pseudoinverse", arm)
    loose = {"method": "RK45", "rtol": 1e-6, "atol": 1e-6, "cycles": 2}
    open_loop = simulate(G, path, q0, **loose)
    closed = simulate(G, path, q0, feedback=20.0, **loose)
    assert open_loop.feedback == 0.0 and closed.feedback == 20.0
    assert closed.max_tracking_error < 0.5 * open_loop.max_tracking_error
    assert open_loop.max_tracking_error > 1e-6


def test_repeatable_controls_stay_closed_with_feedback_and_the_pseudoinverse_drifts() -> None:
    arm = panda()
    path = ExpressionPath.for_arm(
        arm,
        Q0,
        ["0.1*sin(2*pi*t)", "0.05*sin(4*pi*t)", "0.02*(1 - cos(2*pi*t))"],
        period=4.0,
        rotation=["0.2*sin(2*pi*t)", "0.1*(1 - cos(2*pi*t))", "0.1*sin(4*pi*t)"],
    )
    tight = {"cycles": 1, "speed": path.speed, "rtol": 1e-10, "atol": 1e-10}
    augmented = make_inverse("augmented", arm, h="q3")
    pinv = make_inverse("pseudoinverse", arm)
    for K in (0.0, 10.0):
        repeatable = simulate(augmented, path, Q0, feedback=K, **tight)
        assert np.all(repeatable.drift < 1e-8)
    open_loop = simulate(pinv, path, Q0, **tight)
    closed = simulate(pinv, path, Q0, feedback=10.0, **tight)
    assert np.all(closed.drift > 1e-2)
    assert np.allclose(closed.drift, open_loop.drift, rtol=1e-6)
    assert closed.max_tracking_error < open_loop.max_tracking_error


def test_negative_feedback_is_refused() -> None:
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    q0 = np.array([0.2, 1.0, 0.8])
    with pytest.raises(InputError, match="feedback must be a finite number ≥ 0"):
        simulate(
            make_inverse("pseudoinverse", arm), Circle([0.6, 1.7], arm.fk(q0)), q0, feedback=-1
        )
