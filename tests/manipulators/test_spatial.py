"""Spatial serial chains: pose, geometric Jacobian and its derivative against finite
differences, task selections, rotation coordinates, task error, SymPy forms."""

from __future__ import annotations

import numpy as np
import pytest

from repik._symbolic import lambdify_batch
from repik.errors import InputError, UnknownNameError
from repik.inverses import Pseudoinverse
from repik.manipulators import JointSpec, SerialChain, panda
from repik.manipulators.joints import transform
from repik.manipulators.tasks import rotation_angle, rotation_matrix, rotation_vector
from repik.simulation import Circle, simulate

H = 1e-6


def central_difference(fn, q: np.ndarray) -> np.ndarray:
    """``∂fn/∂q_k`` stacked on a new last axis (step 1e-6: error ~1e-10)."""
    steps = H * np.eye(q.shape[-1])
    return np.stack([(fn(q + s) - fn(q - s)) / (2 * H) for s in steps], axis=-1)


def random_transform(rng: np.random.Generator, size: float) -> np.ndarray:
    return transform(rng.uniform(-size, size, 3), rng.uniform(-np.pi, np.pi, 3))


def random_chain(
    rng: np.random.Generator, kinds: str, task: str | list[str] = "pose"
) -> SerialChain:
    """Random origins, axes, base and tip: nothing aligned, nothing special."""
    joints = [
        JointSpec(f"j{i}", kind, random_transform(rng, 0.5), rng.normal(size=3))
        for i, kind in enumerate(kinds)
    ]
    base, tip = random_transform(rng, 1.0), random_transform(rng, 0.3)
    return SerialChain(joints, base=base, tip=tip, task=task, name=f"random-{kinds}")


def pose_derivative_twist(chain: SerialChain, q: np.ndarray) -> np.ndarray:
    """``[∂p/∂q_k; axial((∂R/∂q_k) Rᵀ)]`` from central differences of the pose: (..., 6, n)."""
    T = chain.pose(q)
    dT = central_difference(chain.pose, q)  # (..., 4, 4, n)
    v = dT[..., :3, 3, :]
    W = np.einsum("...abk,...cb->...kac", dT[..., :3, :3, :], T[..., :3, :3])
    w = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)  # (..., n, 3)
    return np.concatenate([v, np.swapaxes(w, -1, -2)], axis=-2)


KINDS = ["RRRRRRR", "RPRRPRR", "PRRRR", "RRPR"]


@pytest.mark.parametrize("kinds", KINDS)
def test_geometric_jacobian_equals_pose_differences(kinds: str) -> None:
    rng = np.random.default_rng(len(kinds))
    chain = random_chain(rng, kinds, "pose" if len(kinds) > 6 else "position")
    q = rng.uniform(-np.pi, np.pi, (5, chain.n))
    np.testing.assert_allclose(
        chain.geometric_jacobian(q), pose_derivative_twist(chain, q), rtol=0, atol=1e-8
    )


@pytest.mark.parametrize("kinds", KINDS)
def test_jacobian_derivative_equals_finite_differences(kinds: str) -> None:
    rng = np.random.default_rng(10 + len(kinds))
    chain = random_chain(rng, kinds, "pose" if len(kinds) > 6 else "position")
    q = rng.uniform(-np.pi, np.pi, (5, chain.n))
    np.testing.assert_allclose(
        chain.geometric_jacobian_derivative(q),
        central_difference(chain.geometric_jacobian, q),
        rtol=0,
        atol=1e-8,
    )


def test_prismatic_columns_and_pose_by_hand() -> None:
    """A revolute joint about z at the origin and a prismatic joint along the rotated x."""
    joints = [
        JointSpec("turn", "R", np.eye(4), [0, 0, 1]),
        JointSpec("slide", "P", transform([0.5, 0, 0]), [1, 0, 0]),
        JointSpec("lift", "P", np.eye(4), [0, 0, 1]),
        JointSpec("wrist", "R", np.eye(4), [0, 0, 1]),
    ]
    chain = SerialChain(joints, tip=transform([0.2, 0, 0]), task="position")
    t, d, h, w = 0.3, 0.4, 0.1, -0.7
    reach = 0.5 + d + 0.2 * np.cos(w)
    side = 0.2 * np.sin(w)
    expected = [
        np.cos(t) * reach - np.sin(t) * side,
        np.sin(t) * reach + np.cos(t) * side,
        h,
    ]
    q = np.array([t, d, h, w])
    np.testing.assert_allclose(chain.fk(q), expected, atol=1e-15)
    J = chain.jacobian(q)
    np.testing.assert_allclose(J[:, 1], [np.cos(t), np.sin(t), 0], atol=1e-15)
    np.testing.assert_allclose(J[:, 2], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(J[:, 0], [-expected[1], expected[0], 0], atol=1e-15)


@pytest.mark.parametrize(
    ("task", "rows", "position_dim"),
    [
        ("pose", [0, 1, 2, 3, 4, 5], 3),
        ("position", [0, 1, 2], 3),
        (["x", "y", "z", "wx", "wy"], [0, 1, 2, 3, 4], 3),
        (["x", "z", "wz"], [0, 2, 5], 2),
        (["wx", "wy", "wz"], [3, 4, 5], 0),
    ],
)
def test_task_selects_rows(task: str | list[str], rows: list[int], position_dim: int) -> None:
    rng = np.random.default_rng(3)
    chain = random_chain(rng, "RRRRRRR", task)
    full = random_chain(np.random.default_rng(3), "RRRRRRR", "pose")
    q = rng.uniform(-np.pi, np.pi, (4, 7))
    assert chain.m == len(rows) and chain.r == 7 - len(rows)
    assert chain.position_dim == position_dim
    np.testing.assert_array_equal(chain.jacobian(q), full.geometric_jacobian(q)[..., rows, :])
    np.testing.assert_array_equal(
        chain.jacobian_derivative(q), full.geometric_jacobian_derivative(q)[..., rows, :, :]
    )
    np.testing.assert_array_equal(chain.fk(q), full.fk(q)[..., rows])
    # Position rows of J are the derivative of the position coordinates of f.
    d = position_dim
    np.testing.assert_allclose(
        chain.jacobian(q)[..., :d, :],
        central_difference(lambda x: chain.fk(x)[..., :d], q),
        atol=1e-8,
    )


def test_fk_angular_coordinates_are_the_rotation_vector() -> None:
    rng = np.random.default_rng(4)
    chain = random_chain(rng, "RRRRRRR")
    q = rng.uniform(-np.pi, np.pi, (20, 7))
    T = chain.pose(q)
    x = chain.fk(q)
    np.testing.assert_array_equal(x[:, :3], T[:, :3, 3])
    np.testing.assert_allclose(rotation_matrix(x[:, 3:]), T[:, :3, :3], atol=1e-13)
    assert np.all(np.linalg.norm(x[:, 3:], axis=-1) <= np.pi + 1e-15)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-7, 0.4, np.pi / 2, 2.5, np.pi - 1e-9, np.pi])
def test_rotation_vector_round_trip(angle: float) -> None:
    rng = np.random.default_rng(5)
    axes = rng.normal(size=(16, 3))
    w = angle * axes / np.linalg.norm(axes, axis=-1, keepdims=True)
    R = rotation_matrix(w)
    np.testing.assert_allclose(
        R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-15
    )
    back = rotation_vector(R)
    if angle < np.pi - 1e-6:
        np.testing.assert_allclose(back, w, rtol=0, atol=1e-12)
    else:  # the branch at π: ±θu are the same rotation
        np.testing.assert_allclose(rotation_matrix(back), R, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(back, axis=-1), angle, atol=1e-12)


def test_rotation_angle_is_accurate_for_small_angles() -> None:
    rng = np.random.default_rng(6)
    R = rotation_matrix(rng.normal(size=(8, 3)))
    for angle in (1e-10, 1e-5, 0.3, 3.0):
        u = rng.normal(size=(8, 3))
        w = angle * u / np.linalg.norm(u, axis=-1, keepdims=True)
        np.testing.assert_allclose(
            rotation_angle(R, R @ rotation_matrix(w)), angle, rtol=1e-6, atol=0
        )


def test_task_error_for_pose_position_and_partial_tasks() -> None:
    rng = np.random.default_rng(7)
    q = rng.uniform(-np.pi, np.pi, 7)
    for task in ("pose", "position", ["x", "y", "z", "wx", "wy"]):
        chain = random_chain(np.random.default_rng(8), "RRRRRRR", task)
        assert chain.task_error(q, chain.fk(q)) == pytest.approx(0.0, abs=1e-15)
    chain = random_chain(np.random.default_rng(8), "RRRRRRR")
    T = chain.pose(q)
    turned = rotation_vector(T[:3, :3] @ rotation_matrix(np.array([0.0, 0.3, 0.0])))
    target = np.concatenate([T[:3, 3] + [0.0, 0.0, 0.4], turned])
    assert chain.task_error(q, target) == pytest.approx(0.5, abs=1e-14)  # √(0.4² + 0.3²)
    # Partial angular selections measure the position only (tasks module docstring).
    partial = random_chain(np.random.default_rng(8), "RRRRRRR", ["x", "y", "z", "wx"])
    assert partial.task_error(q, [*(T[:3, 3] + [0.0, 0.4, 0.0]), 2.0]) == pytest.approx(0.4)
    with pytest.raises(InputError, match=r"x_desired must have shape \(\.\.\., 6\)"):
        chain.task_error(q, [0.0, 0.0, 0.0])


def test_pose_task_simulation_holds_the_orientation() -> None:
    """Flange circle of radius 0.1 m in a horizontal plane, orientation held: the task
    error (position and angle) stays at the integrator's tolerance."""
    arm = panda()
    q0 = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    start = arm.pose(q0)[:3, 3]
    circle = Circle(start - np.array([0.1, 0.0, 0.0]), start, normal=[0.0, 0.0, 1.0])
    result = simulate(Pseudoinverse(arm), circle, q0, samples_per_segment=100)
    assert result.max_tracking_error < 1e-9
    angles = rotation_angle(arm.pose(q0)[:3, :3], arm.pose(result.q)[:, :3, :3])
    assert angles.max() < 1e-9


def test_symbolic_equals_numeric() -> None:
    rng = np.random.default_rng(9)
    q = rng.uniform(-np.pi, np.pi, (6, 4))
    for task in (["x", "y", "wz"], ["wx", "wy", "wz"]):  # position: next test
        chain = random_chain(np.random.default_rng(9), "RPRR", task)
        sym = chain.symbolic()
        np.testing.assert_allclose(lambdify_batch(sym.f, 4)(q)[..., 0], chain.fk(q), atol=1e-12)
        np.testing.assert_allclose(lambdify_batch(sym.J, 4)(q), chain.jacobian(q), atol=1e-12)


def test_symbolic_position_jacobian_is_the_derivative_of_f() -> None:
    chain = random_chain(np.random.default_rng(11), "RRPR", "position")
    sym = chain.symbolic()
    derivative = sym.f.jacobian(list(sym.q))
    q = np.random.default_rng(12).uniform(-np.pi, np.pi, (5, 4))
    J = lambdify_batch(sym.J, 4)(q)
    np.testing.assert_allclose(lambdify_batch(derivative, 4)(q), J, atol=1e-12)
    np.testing.assert_allclose(J, chain.jacobian(q), atol=1e-12)
    np.testing.assert_allclose(lambdify_batch(sym.f, 4)(q)[..., 0], chain.fk(q), atol=1e-12)


@pytest.mark.parametrize("shape", [(), (1,), (2, 3)])
def test_batch_shapes(shape: tuple[int, ...]) -> None:
    chain = random_chain(np.random.default_rng(13), "RRPRRRR")
    q = np.random.default_rng(14).normal(size=(*shape, 7))
    assert chain.pose(q).shape == (*shape, 4, 4)
    assert chain.fk(q).shape == (*shape, 6)
    assert chain.jacobian(q).shape == (*shape, 6, 7)
    assert chain.jacobian_derivative(q).shape == (*shape, 6, 7, 7)
    assert chain.task_error(q, chain.fk(q)).shape == shape
    flat = chain.jacobian_derivative(q.reshape(-1, 7)).reshape(*shape, 6, 7, 7)
    np.testing.assert_array_equal(flat, chain.jacobian_derivative(q))


def test_limits_are_arrays() -> None:
    joints = [JointSpec(f"j{i}", "R", np.eye(4), [0, 0, 1], -i - 1.0, i + 1.0) for i in range(4)]
    chain = SerialChain(joints, task="position")
    np.testing.assert_array_equal(chain.lower, [-1, -2, -3, -4])
    np.testing.assert_array_equal(chain.upper, [1, 2, 3, 4])


def four_joints() -> list[JointSpec]:
    return [JointSpec(f"j{i}", "R", transform([0, 0, 0.3]), [0, 1, 0]) for i in range(4)]


@pytest.mark.parametrize(
    ("task", "message"),
    [
        (["x", "y", "q"], "non-empty selection of x, y, z, wx, wy, wz"),
        ([], "non-empty selection"),
        (["wx", "x"], "in the order x, y, z, wx, wy, wz"),
        (["x", "x"], "distinct"),
        ("pose", "a 6-D task \\(pose\\) needs more than 6 joints to be redundant, got 4"),
        (["x", "y", "z", "wx"], "needs more than 4 joints"),
    ],
)
def test_bad_tasks(task: str | list[str], message: str) -> None:
    with pytest.raises(InputError, match=message):
        SerialChain(four_joints(), task=task)


def test_unknown_task_name_lists_choices() -> None:
    with pytest.raises(UnknownNameError, match="valid choices: pose, position"):
        SerialChain(four_joints(), task="orientation")


def test_bad_chains() -> None:
    with pytest.raises(InputError, match="sequence of JointSpec"):
        SerialChain(["j1", "j2"])  # type: ignore[list-item]
    with pytest.raises(InputError, match="distinct"):
        SerialChain([four_joints()[0]] * 4, task="position")
    with pytest.raises(InputError, match="tip must be a 4×4 transform"):
        SerialChain(four_joints(), tip=np.eye(3), task="position")
    with pytest.raises(InputError, match="base: the rotation block"):
        SerialChain(four_joints(), base=2 * np.eye(4), task="position")
    with pytest.raises(InputError, match=r"q must have shape \(\.\.\., 4\)"):
        SerialChain(four_joints(), task="position").pose([0.0, 1.0])


def test_tip_pose_is_the_frames_tip_to_the_bit() -> None:
    """``pose`` and the task error take the tip from a products-only chain; it must be
    the tip of the full frames (axes and origins too) exactly, and the pose of the
    joint transforms composed by hand."""
    arm = panda()
    q = np.random.default_rng(4).uniform(-1.0, 1.0, (3, 4, arm.n))
    tip = arm.pose(q)
    assert tip.tobytes() == arm._frames(q)[2].tobytes()
    T = arm.base
    for joint, value in zip(arm.joints, q[1, 2], strict=True):
        assert joint.kind == "R" and np.array_equal(joint.axis, [0.0, 0.0, 1.0])
        T = T @ joint.origin @ transform(rpy=(0.0, 0.0, value))  # a turn about z
    np.testing.assert_allclose(tip[1, 2], T @ arm.tip, atol=1e-14)
