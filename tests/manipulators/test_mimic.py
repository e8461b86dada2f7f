"""Mimic joints on a chain, ``q_j = a·q_i + b``: against Pinocchio's mimic joints, finite
differences, the coupling written out, and the uncoupled chain at ``q_all = C q + d``.

The hand-written URDF has a revolute mimic (``a = −0.5``, ``b = 0.3``) and a prismatic
one (``a = 2``, ``b = 0.01``) between seven free joints; Pinocchio 4 reads it with
``mimic=True`` (its mimic joints have no coordinate of their own, and its Jacobian
carries their motion in their leaders' columns).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from repik.errors import InputError
from repik.manipulators import JointSpec, SerialChain
from repik.manipulators.coupling import Mimic
from repik.manipulators.urdf import RobotDescriptionError, load_urdf

TOL = 1e-12
FREE = ("j1", "j2", "j3", "j4", "j5", "j6", "j7")


def urdf_joint(
    name: str, kind: str, k: int, xyz: str, rpy: str, axis: str, limit: str, mimic: str = ""
) -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="l{k}"/><child link="l{k + 1}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
        f'<limit lower="{limit.split()[0]}" upper="{limit.split()[1]}" effort="1" '
        f'velocity="{limit.split()[2]}"/>{mimic}</joint>'
    )


def arm_urdf(mimics: bool = True) -> str:
    m1 = '<mimic joint="j1" multiplier="-0.5" offset="0.3"/>' if mimics else ""
    m2 = '<mimic joint="j4" multiplier="2" offset="0.01"/>' if mimics else ""
    joints = [
        urdf_joint("j1", "revolute", 0, "0 0 0.3", "0 0 0", "0 0 1", "-2 2 2"),
        urdf_joint("j2", "revolute", 1, "0.1 0 0.2", "0.1 0 0", "0 1 0", "-2 2 1"),
        urdf_joint("m1", "revolute", 2, "0 0.05 0.1", "0 0.2 0", "1 0 0", "-0.4 0.9 0.5", m1),
        urdf_joint("j3", "revolute", 3, "0 0 0.25", "0 0 0.3", "0 0.6 0.8", "-2 2 1"),
        urdf_joint("j4", "prismatic", 4, "0.05 0 0.1", "0 0 0", "1 0 0", "-0.2 0.5 1"),
        urdf_joint("m2", "prismatic", 5, "0 0 0.1", "0.3 0 0", "0 0 1", "-1 1 3", m2),
        urdf_joint("j5", "revolute", 6, "0 0 0.2", "0 0 0", "0 0 1", "-2 2 1"),
        urdf_joint("j6", "revolute", 7, "0 0.1 0.1", "0 -0.2 0", "0 1 0", "-2 2 1"),
        urdf_joint("j7", "revolute", 8, "0.1 0 0.1", "0 0 0", "1 0 0", "-2 2 1"),
    ]
    inertial = '<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'  # noqa: E501
    links = "".join(f'<link name="l{k}">{inertial}</link>' for k in range(10))
    return f'<robot name="mimicked">{links}{"".join(joints)}</robot>'


def pinocchio_reference(path: Path, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's tip pose and LOCAL_WORLD_ALIGNED Jacobian columns of the free joints."""
    model = pin.buildModelFromUrdf(str(path), mimic=True)
    data, frame = model.createData(), model.getFrameId("l9", pin.FrameType.BODY)
    free = [model.getJointId(name) for name in FREE]
    assert all(model.joints[j].nv == 1 for j in free)
    assert [model.joints[model.getJointId(m)].nv for m in ("m1", "m2")] == [0, 0]
    poses, jacobians = [], []
    for row in q:
        q_pin = pin.neutral(model)
        for value, j in zip(row, free, strict=True):
            q_pin[model.joints[j].idx_q] = value
        pin.framesForwardKinematics(model, data, q_pin)
        pin.computeJointJacobians(model, data, q_pin)
        poses.append(data.oMf[frame].homogeneous.copy())
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        jacobians.append(J[:, [model.joints[j].idx_v for j in free]])
    return np.array(poses), np.array(jacobians)


@pytest.fixture(scope="module")
def arm_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mimic") / "mimicked.urdf"
    path.write_text(arm_urdf(), encoding="utf-8")
    return path


def samples(chain: SerialChain, count: int = 6) -> np.ndarray:
    return np.random.default_rng(3).uniform(chain.lower, chain.upper, (count, chain.n))


def test_the_coupled_chain_equals_pinocchio_mimic_joints(arm_file: Path) -> None:
    chain = load_urdf(arm_file, tip="l9")
    assert chain.joint_names == FREE and (chain.n, chain.m) == (7, 6)
    assert chain.joint_kinds == ("R", "R", "R", "P", "R", "R", "R")
    q = samples(chain)
    pose, J = pinocchio_reference(arm_file, q)
    np.testing.assert_allclose(chain.pose(q), pose, rtol=0, atol=TOL)
    np.testing.assert_allclose(chain.jacobian(q), J, rtol=0, atol=TOL)


def test_the_coupled_chain_is_the_free_chain_at_the_coupled_coordinates() -> None:
    chain = load_urdf(arm_urdf(), tip="l9")
    free = load_urdf(arm_urdf(mimics=False), tip="l9")  # nine joints: m1, m2 free
    q = samples(chain)
    j1, j2, j3, j4, j5, j6, j7 = q.T
    m1, m2 = -0.5 * j1 + 0.3, 2.0 * j4 + 0.01
    q_all = np.stack([j1, j2, m1, j3, j4, m2, j5, j6, j7], axis=-1)
    np.testing.assert_allclose(chain.pose(q), free.pose(q_all), rtol=0, atol=1e-15)


def test_the_jacobian_and_its_derivative_are_finite_differences() -> None:
    chain = load_urdf(arm_urdf(), tip="l9")
    q, h = samples(chain, 1)[0], 1e-6
    J, dJ = chain.jacobian(q), chain.jacobian_derivative(q)
    for k in range(chain.n):
        step = np.zeros(chain.n)
        step[k] = h
        plus, minus = chain.pose(q + step), chain.pose(q - step)
        velocity = (plus[:3, 3] - minus[:3, 3]) / (2 * h)
        spin = (plus[:3, :3] - minus[:3, :3]) / (2 * h) @ chain.pose(q)[:3, :3].T
        omega = np.array([spin[2, 1], spin[0, 2], spin[1, 0]])
        np.testing.assert_allclose(J[:, k], np.concatenate([velocity, omega]), atol=1e-8)
        fd = (chain.jacobian(q + step) - chain.jacobian(q - step)) / (2 * h)
        np.testing.assert_allclose(dJ[:, :, k], fd, atol=1e-8)


def test_a_mimic_bounds_its_leader_through_the_coupling() -> None:
    chain = load_urdf(arm_urdf(), tip="l9")
    # m1 = −0.5 j1 + 0.3 within [−0.4, 0.9]: j1 within [(0.9 − 0.3)/−0.5, (−0.4 − 0.3)/−0.5]
    # = [−1.2, 1.4], inside j1's own [−2, 2]; |ṁ1| ≤ 0.5: |j̇1| ≤ 1 (own limit 2).
    # m2 = 2 j4 + 0.01 within [−1, 1]: j4 within [−0.505, 0.495] ∩ [−0.2, 0.5]; speeds
    # 3/2 = 1.5 against j4's own 1.
    np.testing.assert_allclose(chain.position_limits[0], [-1.2, 1.4], rtol=0, atol=1e-15)
    np.testing.assert_allclose(chain.position_limits[3], [-0.2, 0.495], rtol=0, atol=1e-15)
    assert chain.velocity_limits is not None
    assert chain.velocity_limits.tolist() == [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]


def short_chain() -> SerialChain:
    """Three z-joints in a plane, the second following the first at half its angle."""
    shift = np.eye(4)
    shift[0, 3] = 1.0
    names = ("j1", "half", "j2", "j3")
    joints = [
        JointSpec(name, "R", np.eye(4) if name == "j1" else shift, [0, 0, 1]) for name in names
    ]
    return SerialChain(joints, task=["x", "y"], mimics=[Mimic("half", "j1", 0.5, 0.1)])


def test_the_symbolic_kinematics_carry_the_coupling() -> None:
    chain = short_chain()
    q = np.array([0.4, -0.7, 1.1])
    # the planar arm written out: headings φ1 = q1, φ2 = 1.5 q1 + 0.1, then + q2, + q3
    headings = np.cumsum([q[0], 0.5 * q[0] + 0.1, q[1], q[2]])
    expected = np.array([np.sum(np.cos(headings[:3])), np.sum(np.sin(headings[:3]))])
    np.testing.assert_allclose(chain.fk(q), expected, rtol=0, atol=1e-15)
    symbolic = chain.symbolic()
    values = dict(zip(symbolic.q, q, strict=True))
    np.testing.assert_allclose(np.array(symbolic.f.subs(values), dtype=float)[:, 0], expected)
    J = np.array(symbolic.J.subs(values), dtype=float)
    np.testing.assert_allclose(J, chain.jacobian(q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(
        J, np.array(symbolic.f.jacobian(list(symbolic.q)).subs(values), dtype=float), atol=1e-14
    )


def test_the_compiled_kernels_refuse_a_coupled_chain_and_auto_falls_back() -> None:
    from repik.fast import compiled
    from repik.inverses import Pseudoinverse
    from repik.simulation import Circle, integrate_batch

    chain = short_chain()
    q0 = np.array([0.3, 0.9, 0.7])
    p0 = chain.fk(q0)
    circle = Circle(p0 - 0.3 * p0 / np.linalg.norm(p0), p0)
    inverse = Pseudoinverse(chain)
    assert compiled(inverse) is None
    auto = integrate_batch(inverse, circle, q0[None], steps_per_cycle=40)
    slow = integrate_batch(inverse, circle, q0[None], steps_per_cycle=40, backend="numpy")
    assert auto.backend == "numpy"
    np.testing.assert_array_equal(auto.end_of_cycle, slow.end_of_cycle)
    with pytest.raises(InputError, match=r"^backend 'compiled': .*has mimic joints, which") as e:
        integrate_batch(inverse, circle, q0[None], steps_per_cycle=40, backend="compiled")
    assert "\n" not in str(e.value)


def test_locks_hold_mimics_through_their_leaders() -> None:
    held = load_urdf(arm_urdf(), tip="l9", lock={"j1": 0.4}, task="position")  # m1 = 0.1
    assert held.joint_names == FREE[1:] and held.coupling is not None  # m2 still follows j4
    by_hand = {"j1": 0.4, "m1": 0.1}  # the uncoupled file, m1 locked at −0.5·0.4 + 0.3
    locked = load_urdf(arm_urdf(mimics=False), tip="l9", lock=by_hand, task="position")
    q = samples(held)
    q_all = np.insert(q, 3, 2.0 * q[:, 2] + 0.01, axis=1)
    np.testing.assert_allclose(held.pose(q), locked.pose(q_all), rtol=0, atol=1e-15)
    with pytest.raises(RobotDescriptionError, match="lock: joint 'm1' mimics 'j1' on the chain"):
        load_urdf(arm_urdf(), tip="l9", lock={"m1": 0.1}, task="position")
    with pytest.raises(RobotDescriptionError, match=r"holds its mimic joint 'm2' at 1\.01"):
        load_urdf(arm_urdf(), tip="l9", lock={"j4": 0.5}, task="position")


def test_a_mimic_whose_leader_is_off_the_chain_is_refused_or_held_by_a_lock() -> None:
    side = urdf_joint("side", "revolute", 0, "0 0 0", "0 0 0", "0 0 1", "-1 1 1")
    side = side.replace('child link="l1"', 'child link="s"')
    text = arm_urdf().replace('mimic joint="j1"', 'mimic joint="side"')
    text = text.replace("</robot>", f'<link name="s"/>{side}</robot>')
    with pytest.raises(RobotDescriptionError) as info:
        load_urdf(text, tip="l9")
    message = str(info.value)
    assert "\n" not in message and info.value.argument == "lock"
    assert "joint 'm1' on the chain mimics 'side', which is not on the chain" in message
    assert "the chain cannot drive it; lock 'm1' to hold it" in message
    held = load_urdf(text, tip="l9", lock={"m1": 0.2}, task="position")
    locked = load_urdf(arm_urdf(mimics=False), tip="l9", lock={"m1": 0.2}, task="position")
    q = samples(held)
    q_all = np.insert(q, 4, 2.0 * q[:, 3] + 0.01, axis=1)  # m2 = 2 j4 + 0.01 after j4
    np.testing.assert_allclose(held.pose(q), locked.pose(q_all), rtol=0, atol=1e-15)


def test_the_skeleton_draws_the_mimic_joints_too() -> None:
    chain = load_urdf(arm_urdf(), tip="l9")
    free = load_urdf(arm_urdf(mimics=False), tip="l9")
    q = samples(chain)
    j1, j2, j3, j4, j5, j6, j7 = q.T
    q_all = np.stack([j1, j2, -0.5 * j1 + 0.3, j3, j4, 2.0 * j4 + 0.01, j5, j6, j7], axis=-1)
    drawn = chain.skeleton(q)
    assert drawn.shape == (*q.shape[:-1], 9 + 2, 3)
    np.testing.assert_allclose(drawn, free.skeleton(q_all), rtol=0, atol=1e-15)
