"""Expression paths: the commanded twist against finite differences of the commanded
pose (SO(3) included), closure, the refusals, and the simulators reading them."""

from __future__ import annotations

import numpy as np
import pytest

from repik.errors import PathError
from repik.inverses import make_inverse
from repik.manipulators import PlanarChain, panda
from repik.manipulators.tasks import left_jacobian, rotation_matrix, rotation_vector, skew
from repik.simulation.batch import integrate_batch
from repik.simulation.expression_path import ExpressionPath, cycle_expressions
from repik.simulation.simulate import simulate

Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
OFFSET = ["0.1*sin(2*pi*t)", "0.05*sin(4*pi*t)", "0.02*(1 - cos(2*pi*t))"]
ROTATION = ["0.2*sin(2*pi*t)", "0.1*(1 - cos(2*pi*t))", "0.1*sin(4*pi*t)"]


def panda_path(period: float = 4.0, rotation: list[str] | None = ROTATION) -> ExpressionPath:
    return ExpressionPath.for_arm(panda(), Q0, OFFSET, period=period, rotation=rotation)


def test_left_jacobian_is_the_derivative_of_exp() -> None:
    """``d/dt exp([r]×) = [J_l(r) ṙ]× exp([r]×)``, by central differences, also near 0."""
    rng = np.random.default_rng(1)
    for r in (rng.normal(size=3), 1e-4 * rng.normal(size=3), 2.5 * rng.normal(size=3) / 3):
        rdot = rng.normal(size=3)
        h = 1e-6
        dR = (rotation_matrix(r + h * rdot) - rotation_matrix(r - h * rdot)) / (2 * h)
        expected = dR @ rotation_matrix(r).T
        assert np.allclose(skew(left_jacobian(r) @ rdot), expected, atol=1e-8)


def test_twist_matches_finite_differences_of_the_commanded_pose() -> None:
    path = panda_path()
    hold = np.zeros(3)
    s = np.linspace(0.03, 0.97, 9) * path.length
    h = 1e-5 * path.length
    dt = 2 * h / path.speed
    xdot = path.task_velocity(s, path.speed, 6)
    ahead, behind = path.task_value(s + h, hold), path.task_value(s - h, hold)
    v = (ahead[:, :3] - behind[:, :3]) / dt
    R_ahead, R_behind = rotation_matrix(ahead[:, 3:]), rotation_matrix(behind[:, 3:])
    omega = rotation_vector(R_ahead @ np.swapaxes(R_behind, -1, -2)) / dt
    assert np.allclose(xdot[:, :3], v, atol=1e-9)
    assert np.allclose(xdot[:, 3:], omega, atol=1e-9)
    assert np.max(np.abs(xdot[:, 3:])) > 0.1  # the tool does turn


def test_the_pose_follows_the_formulas_and_closes() -> None:
    arm = panda()
    path = panda_path()
    T0 = arm.pose(Q0)
    tau = np.array([0.0, 0.3, 1.0])
    x = path.task_value(tau * path.length, np.zeros(3))
    t = tau[:, None]
    offset = np.hstack(
        [
            0.1 * np.sin(2 * np.pi * t),
            0.05 * np.sin(4 * np.pi * t),
            0.02 * (1 - np.cos(2 * np.pi * t)),
        ]
    )
    r = np.hstack(
        [
            0.2 * np.sin(2 * np.pi * t),
            0.1 * (1 - np.cos(2 * np.pi * t)),
            0.1 * np.sin(4 * np.pi * t),
        ]
    )
    assert np.allclose(x[:, :3], T0[:3, 3] + offset, atol=1e-15)
    R = rotation_matrix(x[:, 3:])
    assert np.allclose(R, rotation_matrix(r) @ T0[:3, :3], atol=1e-14)
    assert np.max(np.abs(x[-1] - arm.fk(Q0))) < 1e-12
    assert np.max(np.abs(x[0] - arm.fk(Q0))) < 1e-12
    assert path.period == 4.0 and path.length / path.speed == pytest.approx(4.0)


def test_planar_pose_heading_and_position_task() -> None:
    arm = PlanarChain("RRRR", [1.0, 1.0, 1.0, 0.5], task="pose")
    q0 = np.array([0.3, 0.9, 0.6, -0.4])
    path = ExpressionPath.for_arm(
        arm,
        q0,
        ["0.2*sin(2*pi*t)", "0.1*(1 - cos(2*pi*t))"],
        period=2.0,
        rotation=["0.3*sin(2*pi*t)"],
    )
    s = np.linspace(0.1, 0.9, 5) * path.length
    h = 1e-6 * path.length
    fd = (path.task_value(s + h, [0.0]) - path.task_value(s - h, [0.0])) / (2 * h / path.speed)
    assert np.allclose(path.task_velocity(s, path.speed, 3), fd, atol=1e-8)
    result = simulate(make_inverse("pseudoinverse", arm), path, q0, speed=path.speed, cycles=2)
    assert result.max_tracking_error < 1e-9
    assert np.allclose(arm.fk(result.end_of_cycle), arm.fk(q0), atol=1e-9)
    assert result.drift[0] > 1e-4  # the pseudoinverse of a planar 4R pose task drifts


def test_component_task_commands_its_angular_rows() -> None:
    arm = panda(task=["x", "y", "z", "wx", "wy"])
    path = ExpressionPath.for_arm(arm, Q0, OFFSET, period=4.0, rotation=ROTATION)
    full = panda_path()
    s = np.linspace(0.1, 0.9, 4) * path.length
    assert np.allclose(
        path.task_velocity(s, path.speed, 5), full.task_velocity(s, full.speed, 6)[:, :5]
    )
    result = simulate(make_inverse("pseudoinverse", arm), path, Q0, speed=path.speed)
    assert result.max_tracking_error < 1e-9


@pytest.mark.parametrize(
    ("texts", "size", "message"),
    [
        (
            ["0.1*sin(2*pi*t)", "0.1*cos(2*pi*t)"],
            2,
            "offset[2] = '0.1*cos(2*pi*t)': is 0.1 at t = 0",
        ),
        (
            ["0.1*t", "0"],
            2,
            "offset[1] = '0.1*t': is 0.1 at t = 1, not 0 to 1e-12: the path must close",
        ),
        (["abs(sin(2*pi*t))", "0"], 2, "offset[1] = 'abs(sin(2*pi*t))': is not differentiable"),
        (["q1*sin(2*pi*t)", "0"], 2, "name 'q1' is not allowed; valid: numbers, t,"),
        (["sqrt(t)*sin(2*pi*t)", "0"], 2, "not finite at t = 0"),
        (["sin(2*pi*t)"], 2, "offset: needs 2 expressions of t, got 1"),
        (["__import__('os')", "0"], 2, "is not allowed"),
    ],
)
def test_bad_expressions_are_refused_naming_the_expression(
    texts: list[str], size: int, message: str
) -> None:
    with pytest.raises(PathError) as caught:
        cycle_expressions(texts, size, "offset")
    assert message in str(caught.value)


def test_closure_tolerance_is_1e_12() -> None:
    cycle_expressions(["1e-13*(1 + t)", "0"], 2, "offset")
    with pytest.raises(PathError, match="is 1e-11 at t = 0"):
        cycle_expressions(["1e-11*(1 + t)", "0"], 2, "offset")


def test_rotation_needs_orientation_rows_and_the_right_task() -> None:
    arm = panda(task="position")
    with pytest.raises(PathError, match="rotation: the task has no orientation rows"):
        ExpressionPath.for_arm(arm, Q0, OFFSET, period=1.0, rotation=ROTATION)
    path = ExpressionPath.for_arm(arm, Q0, OFFSET, period=1.0)
    with pytest.raises(PathError, match="built for the task rows"):
        simulate(make_inverse("pseudoinverse", panda()), path, Q0)


def test_start_pose_is_checked() -> None:
    path = panda_path()
    moved = Q0 + np.array([0, 0, 0, 0, 0, 0, 0.1])  # same flange position, other orientation
    with pytest.raises(PathError):
        simulate(make_inverse("pseudoinverse", panda()), path, moved, speed=path.speed)


def test_fixed_steps_and_the_compiled_kernel_agree_with_the_adaptive_run() -> None:
    arm = panda()
    path = panda_path()
    G = make_inverse("augmented", arm, h="q3")
    adaptive = simulate(G, path, Q0, speed=path.speed)
    numpy_batch = integrate_batch(
        G, path, Q0[None], speed=path.speed, steps_per_cycle=400, method="rk8", backend="numpy"
    )
    assert not numpy_batch.singular[0]
    assert np.allclose(numpy_batch.end_of_cycle[0, 0], adaptive.end_of_cycle[0], atol=1e-9)
    pinv = make_inverse("pseudoinverse", arm)
    exact = simulate(pinv, path, Q0, speed=path.speed).end_of_cycle[0]
    for backend in ("numpy", "auto"):
        batch = integrate_batch(
            pinv,
            path,
            Q0[None],
            speed=path.speed,
            steps_per_cycle=400,
            method="rk8",
            backend=backend,
        )
        assert np.allclose(batch.end_of_cycle[0, 0], exact, atol=1e-8)
