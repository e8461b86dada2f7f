"""URDF chains: agreement with Pinocchio on real arms, and one clear line for every bad file.

The references are example-robot-data's URDFs read by Pinocchio (an independent URDF
parser and kinematics library) with the fingers locked by ``buildReducedModel``; both
are test extras, and a missing one fails these tests rather than skipping them.
"""

from __future__ import annotations

import importlib.metadata
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from repik.errors import InputError
from repik.limits import MAX_JOINTS
from repik.manipulators.urdf import MAX_BYTES, RobotDescriptionError, load_urdf

CONFIGURATIONS = 30
TOL = 1e-12


def robot_file(name: str) -> Path:
    """An example-robot-data URDF, found through the installed package's file list."""
    for file in importlib.metadata.files("example-robot-data") or []:
        if str(file).endswith(f"/{name}"):
            return Path(str(file.locate()))
    raise FileNotFoundError(f"example-robot-data has no {name}")


def reference(
    urdf: Path, locked: dict[str, float], frame: str
) -> tuple[Any, Any, int, list[tuple[int, int]]]:
    """Pinocchio's model with ``locked`` joints held, its data, the frame id, and for each
    remaining joint its ``(idx_q, nq)`` (continuous joints are ``(cos, sin)`` pairs)."""
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(urdf))
    q_ref = pin.neutral(full)
    for joint, value in locked.items():
        jid = full.getJointId(joint)
        q_ref[full.joints[jid].idx_q] = value
    model = pin.buildReducedModel(full, [full.getJointId(j) for j in locked], q_ref)
    slots = [(model.joints[i].idx_q, model.joints[i].nq) for i in range(1, model.njoints)]
    return model, model.createData(), model.getFrameId(frame), slots


def pinocchio_pose_and_jacobian(
    urdf: Path, locked: dict[str, float], frame: str, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The frame's pose (4×4) and LOCAL_WORLD_ALIGNED Jacobian [v; ω] at each row of q."""
    import pinocchio as pin

    model, data, fid, slots = reference(urdf, locked, frame)
    poses, jacobians = [], []
    for row in q:
        q_pin = np.zeros(model.nq)
        for value, (idx, nq) in zip(row, slots, strict=True):
            q_pin[idx : idx + nq] = value if nq == 1 else (np.cos(value), np.sin(value))
        pin.framesForwardKinematics(model, data, q_pin)
        pin.computeJointJacobians(model, data, q_pin)
        poses.append(data.oMf[fid].homogeneous.copy())
        jacobians.append(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED))
    return np.array(poses), np.array(jacobians)


def within_limits(chain: Any, seed: int) -> np.ndarray:
    lower = np.array([j.lower for j in chain.joints])
    upper = np.array([j.upper for j in chain.joints])
    lower, upper = np.maximum(lower, -np.pi), np.minimum(upper, np.pi)  # continuous joints
    return np.random.default_rng(seed).uniform(lower, upper, (CONFIGURATIONS, len(lower)))


PANDA_FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


# --- against Pinocchio ---------------------------------------------------------------------------


@pytest.mark.parametrize("tip", ["panda_link8", "panda_hand"])
def test_panda_pose_and_jacobian_equal_pinocchio(tip: str) -> None:
    urdf = robot_file("panda.urdf")
    chain = load_urdf(urdf, base="panda_link0", tip=tip, lock=PANDA_FINGERS)
    assert chain.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert (chain.n, chain.m) == (7, 6)
    q = within_limits(chain, seed=1)
    pose, J = pinocchio_pose_and_jacobian(urdf, PANDA_FINGERS, tip, q)
    np.testing.assert_allclose(chain.pose(q), pose, rtol=0, atol=TOL)
    np.testing.assert_allclose(chain.jacobian(q), J, rtol=0, atol=TOL)


def test_panda_limits_come_from_the_file() -> None:
    chain = load_urdf(robot_file("panda.urdf"), base="panda_link0", tip="panda_link8")
    limits = [(j.lower, j.upper) for j in chain.joints]
    assert limits[3] == (-3.0718, -0.0698) and limits[5] == (-0.0175, 3.7525)


def test_a_lock_on_the_chain_removes_that_joint() -> None:
    urdf = robot_file("panda.urdf")
    lock = {**PANDA_FINGERS, "panda_joint4": -1.5}
    chain = load_urdf(urdf, base="panda_link0", tip="panda_hand", lock=lock, task="position")
    assert chain.n == 6 and "panda_joint4" not in chain.joint_names
    q = within_limits(chain, seed=2)
    pose, J = pinocchio_pose_and_jacobian(urdf, lock, "panda_hand", q)
    np.testing.assert_allclose(chain.pose(q), pose, rtol=0, atol=TOL)
    np.testing.assert_allclose(chain.jacobian(q), J[:, :3], rtol=0, atol=TOL)


def test_xarm7_equals_pinocchio() -> None:
    urdf = robot_file("xarm7.urdf")
    chain = load_urdf(urdf, base="world", tip="link_eef")
    assert chain.n == 7
    q = within_limits(chain, seed=3)
    pose, J = pinocchio_pose_and_jacobian(urdf, {}, "link_eef", q)
    np.testing.assert_allclose(chain.pose(q), pose, rtol=0, atol=TOL)
    np.testing.assert_allclose(chain.jacobian(q), J, rtol=0, atol=TOL)


def test_kinova_continuous_joints_are_unlimited_and_equal_pinocchio() -> None:
    urdf = robot_file("kinova.urdf")
    base, tip = "j2s6s200_link_base", "j2s6s200_end_effector"
    chain = load_urdf(urdf, base=base, tip=tip, task="position")
    assert [j.upper for j in chain.joints][::3] == [np.inf, np.inf]  # joints 1 and 4
    q = within_limits(chain, seed=4)
    model, *_ = reference(urdf, {}, tip)
    full_pose, J = pinocchio_pose_and_jacobian(urdf, {}, tip, q)
    # Pinocchio's world is the file's root link; the chain's is the base link.
    root_to_base = pinocchio_pose_and_jacobian(urdf, {}, base, q[:1])[0][0]
    pose = np.linalg.inv(root_to_base) @ full_pose
    np.testing.assert_allclose(chain.pose(q), pose, rtol=0, atol=TOL)
    R = root_to_base[:3, :3]
    np.testing.assert_allclose(chain.jacobian(q), R.T @ J[:, :3], rtol=0, atol=TOL)
    assert model.nq == 9  # three continuous joints as (cos, sin)


def test_text_bytes_and_paths_load_the_same_chain() -> None:
    urdf = robot_file("panda.urdf")
    q = within_limits(load_urdf(urdf, base="panda_link0", tip="panda_link8"), seed=5)
    poses = [
        load_urdf(source, base="panda_link0", tip="panda_link8", name="p").pose(q)
        for source in (urdf, str(urdf), urdf.read_text(), urdf.read_bytes())
    ]
    for pose in poses[1:]:
        np.testing.assert_array_equal(pose, poses[0])


# --- small hand-written files --------------------------------------------------------------------


def urdf_text(
    *joints: str, links: Sequence[str] = ("a", "b", "c", "d", "e"), head: str = ""
) -> str:
    body = "".join(f'<link name="{link}"/>' for link in links) + "".join(joints)
    return f'{head}<robot name="toy">{body}</robot>'


def joint(
    name: str,
    parent: str,
    child: str,
    kind: str = "revolute",
    extra: str = "",
    axis: str = "0 0 1",
) -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="{axis}"/>'
        f'<limit lower="-1" upper="1" effort="1" velocity="1"/>{extra}</joint>'
    )


CHAIN = (
    joint("j1", "a", "b"),
    joint("j2", "b", "c", "continuous"),
    joint("j3", "c", "d", "fixed"),
    joint("j4", "d", "e", "prismatic", axis="1 0 0"),
)


def test_fixed_joints_fold_and_kinds_and_limits_follow_the_file() -> None:
    chain = load_urdf(urdf_text(*CHAIN), base="a", tip="e", task=["x", "y"])
    assert chain.joint_names == ("j1", "j2", "j4") and chain.joint_kinds == ("R", "R", "P")
    assert [(j.lower, j.upper) for j in chain.joints] == [(-1, 1), (-np.inf, np.inf), (-1, 1)]
    np.testing.assert_allclose(chain.joints[2].origin[:3, 3], [0, 0, 2])  # j3's metre folded in
    np.testing.assert_allclose(chain.pose(np.zeros(3))[:3, 3], [0, 0, 4], atol=1e-15)
    assert chain.name == "toy"


def test_the_base_defaults_to_the_root_link() -> None:
    urdf = robot_file("panda.urdf")
    named = load_urdf(urdf, base="panda_link0", tip="panda_link8")
    rooted = load_urdf(urdf, tip="panda_link8")
    q = within_limits(named, seed=2)
    np.testing.assert_array_equal(rooted.pose(q), named.pose(q))
    assert rooted.joint_names == named.joint_names
    mid = load_urdf(urdf_text(*CHAIN), tip="e", task=["x", "y"])  # root "a"
    assert mid.joint_names == ("j1", "j2", "j4")
    two_roots = urdf_text(*CHAIN, links="abcdez")  # "z" is a second, loose root
    with pytest.raises(RobotDescriptionError, match=r"no single root link .*roots: a, z"):
        load_urdf(two_roots, tip="e")


def test_a_stray_mimic_on_a_fixed_joint_reads_as_fixed_and_off_the_chain_is_ignored() -> None:
    from repik.manipulators.urdf import RobotDescriptionWarning

    plain = load_urdf(urdf_text(*CHAIN), base="a", tip="e", task=["x", "y"])
    stray = joint("j3", "c", "d", "fixed", extra='<mimic joint="j2" multiplier="1"/>')
    with pytest.warns(RobotDescriptionWarning, match="fixed joint 'j3' carries a <mimic>"):
        chain = load_urdf(urdf_text(*CHAIN[:2], stray, CHAIN[3]), tip="e", task=["x", "y"])
    q = np.array([0.3, -0.2, 0.1])
    np.testing.assert_array_equal(chain.pose(q), plain.pose(q))
    side = joint("side", "b", "s", extra='<mimic joint="j1"/>')  # off the chain a → e
    text = urdf_text(*CHAIN, side, links="abcdes")
    np.testing.assert_array_equal(load_urdf(text, tip="e", task=["x", "y"]).pose(q), plain.pose(q))


def test_branches_off_the_chain_are_ignored_and_locks_fold_in() -> None:
    text = urdf_text(*CHAIN, joint("side", "b", "s", "planar"), links="abcdes")
    chain = load_urdf(text, base="a", tip="e", lock={"j1": 0.5}, task=["x"])
    assert chain.joint_names == ("j2", "j4")
    free = load_urdf(text, base="a", tip="e", task=["x"])
    q = np.array([0.3, 0.2])
    np.testing.assert_allclose(chain.pose(q), free.pose(np.array([0.5, *q])), atol=1e-15)


HUGE = "<robot>" + " " * MAX_BYTES + "</robot>"
LAUGHS = (  # 10⁹ "lol"s if expanded
    '<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol0 "lol">'
    + "".join(f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, 10))
    + ']><robot name="&lol9;"><link name="a"/></robot>'
)
EXTERNAL = (
    '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
    '<robot name="&x;"><link name="a"/></robot>'
)
REMOTE_DTD = (
    '<?xml version="1.0"?><!DOCTYPE robot SYSTEM "http://example.com/evil.dtd">'
    '<robot name="r"><link name="a"/></robot>'
)

BAD: list[Any] = [
    pytest.param(HUGE, {}, f"larger than {MAX_BYTES} bytes", id="too large"),
    pytest.param(LAUGHS, {}, "refused: the document declares a DTD", id="billion laughs"),
    pytest.param(EXTERNAL, {}, "refused", id="external entity"),
    pytest.param(REMOTE_DTD, {}, "refused", id="external DTD"),
    pytest.param("<robot name='r'><link name='a'></robot>", {}, "malformed XML", id="malformed"),
    pytest.param("<robt name='r'/>", {}, "root element is <robt>, expected <robot>", id="root"),
    pytest.param(
        urdf_text('<joint name="j" type="fixed"><child link="b"/></joint>'),
        {},
        "malformed URDF: joint 'j' lacks <parent link=...>",
        id="no parent",
    ),
    pytest.param(
        urdf_text('<joint><parent link="a"/><child link=""/></joint>'),
        {},
        "<joint> 1 lacks a name, a type, <child link=...>",
        id="bare joint",
    ),
    pytest.param("<robot><link name='a'/></robot>", {}, "<robot> has no name", id="no name"),
    pytest.param(urdf_text(links=["a", ""]), {}, "<link> 2 has no name", id="nameless link"),
    pytest.param(
        urdf_text(*CHAIN, links="abcdeb"), {}, "two links named 'b'", id="duplicate link"
    ),
    pytest.param(
        urdf_text(*CHAIN, joint("j1", "e", "f"), links="abcdef"),
        {},
        "two joints named 'j1'",
        id="duplicate joint",
    ),
    pytest.param(
        urdf_text(*CHAIN).replace('xyz="0 0 1"', 'xyz="0 0 one"', 1),
        {},
        "malformed URDF: could not convert string to float",
        id="not a number",
    ),
    pytest.param(
        urdf_text(*CHAIN),
        {"base": "base_link"},
        "no base link 'base_link'; links: a, b, c, d, e",
        id="missing base",
    ),
    pytest.param(
        urdf_text(*CHAIN, links=[f"l{i}" for i in range(12)] + list("abcde")),
        {"tip": "hand"},
        "no tip link 'hand'; links: l0, l1",
        id="missing tip",
    ),
    pytest.param(urdf_text(*CHAIN), {"tip": "a"}, "same link", id="base is tip"),
    pytest.param(
        urdf_text(*CHAIN), {"base": "e", "tip": "a"}, "not a chain from base to tip", id="upwards"
    ),
    pytest.param(
        urdf_text(*CHAIN, joint("j5", "a", "s"), links="abcdes"),
        {"base": "s"},
        "tip 'e' is not below base 's': not a chain",
        id="sibling",
    ),
    pytest.param(
        urdf_text(*CHAIN, joint("j5", "a", "c")), {}, "child of two joints", id="not a tree"
    ),
    pytest.param(
        urdf_text(joint("j1", "a", "b", "floating"), *CHAIN[1:]),
        {},
        "joint 'j1' has unsupported joint type 'floating'",
        id="floating",
    ),
    pytest.param(
        urdf_text(joint("j1", "a", "b", "planar"), *CHAIN[1:]),
        {},
        "unsupported joint type 'planar'; supported: revolute",
        id="planar",
    ),
    pytest.param(
        urdf_text(
            joint("j1", "a", "b", extra='<mimic joint="side"/>'),
            *CHAIN[1:],
            joint("side", "a", "s"),
            links="abcdes",
        ),
        {},
        "joint 'j1' on the chain mimics 'side', which is not on the chain from the base to "
        "the tip: the chain cannot drive it; lock 'j1' to hold it",
        id="mimic of a joint off the chain",
    ),
    pytest.param(
        urdf_text(joint("j1", "a", "b", extra='<mimic joint="nope"/>'), *CHAIN[1:]),
        {},
        "joint 'j1' on the chain mimics 'nope', which is no joint of the file",
        id="mimic of no joint",
    ),
    pytest.param(
        urdf_text(joint("j1", "a", "b", extra="<mimic/>"), *CHAIN[1:]),
        {},
        "joint 'j1': <mimic> has no joint attribute",
        id="mimic without a leader",
    ),
    pytest.param(
        urdf_text(joint("j1", "a", "b", extra='<mimic joint="j3"/>'), *CHAIN[1:]),
        {},
        "mimics 'j3', a fixed joint: a leader must move",
        id="mimic of a fixed joint",
    ),
    pytest.param(
        urdf_text(
            joint("j1", "a", "b", extra='<mimic joint="j2"/>'),
            joint("j2", "b", "c", extra='<mimic joint="j4"/>'),
            *CHAIN[2:],
        ),
        {},
        "mimics 'j2', itself a mimic joint (of 'j4'): a leader must be free",
        id="mimic of a mimic",
    ),
    pytest.param(
        urdf_text(joint("j1", "a", "b", extra='<mimic joint="j2" multiplier="0"/>'), *CHAIN[1:]),
        {},
        "mimic joint 'j1': multiplier must be nonzero",
        id="mimic multiplier 0",
    ),
    pytest.param(
        urdf_text(joint("j1", "a", "b", extra='<mimic joint="j4" offset="5"/>'), *CHAIN[1:]),
        {},
        "joint 'j4': its limits and those of its mimic joint 'j1', mapped through "
        "q = 1·q_leader + 5, leave no range",
        id="mimic limits leave no range",
    ),
    pytest.param(
        urdf_text(*CHAIN),
        {"lock": {"j9": 0.0}},
        "lock: no joint 'j9'; joints: j1, j2, j3, j4",
        id="unknown lock",
    ),
    pytest.param(
        urdf_text(*CHAIN),
        {"lock": {"j1": 1.5}},
        "value 1.5 for joint 'j1' is outside its limits",
        id="lock outside limits",
    ),
    pytest.param(urdf_text(*CHAIN), {"lock": {"j3": 0.0}}, "'j3' is fixed", id="lock fixed"),
    pytest.param(urdf_text(*CHAIN), {"lock": {"j1": "0"}}, "must be a number", id="lock text"),
    pytest.param(
        urdf_text(joint("j1", "a", "b", axis="0 0 0"), *CHAIN[1:]),
        {},
        "axis must be nonzero",
        id="zero axis",
    ),
]


@pytest.mark.parametrize(("text", "options", "fragment"), BAD)
def test_bad_descriptions_fail_with_one_line(
    text: str, options: dict[str, Any], fragment: str
) -> None:
    arguments = {"base": "a", "tip": "e", "task": ["x", "y"], **options}
    start = time.perf_counter()
    with pytest.raises(RobotDescriptionError) as info:
        load_urdf(text, **arguments)
    assert time.perf_counter() - start < 1.0
    message = str(info.value)
    assert fragment in message and "\n" not in message, message
    assert isinstance(info.value, InputError)


def test_unreadable_files_name_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "nope.urdf"
    with pytest.raises(RobotDescriptionError, match=r"nope\.urdf: cannot read the URDF file"):
        load_urdf(missing, base="a", tip="b")
    with pytest.raises(RobotDescriptionError, match="cannot read"):
        load_urdf(tmp_path, base="a", tip="b")  # a directory
    big = tmp_path / "big.urdf"
    big.write_bytes(b" " * (MAX_BYTES + 10))
    with pytest.raises(RobotDescriptionError, match="larger than"):
        load_urdf(big, base="a", tip="b")


def test_meshes_and_external_files_are_never_opened(tmp_path: Path) -> None:
    mesh = '<visual><geometry><mesh filename="package://nowhere/x.stl"/></geometry></visual>'
    text = urdf_text(*CHAIN).replace('<link name="b"/>', f'<link name="b">{mesh}</link>')
    chain = load_urdf(text, base="a", tip="e", task=["x", "y"])
    assert chain.n == 3


def test_a_chain_longer_than_the_bound_is_refused_before_it_is_built() -> None:
    links = "".join(f'<link name="l{i}"/>' for i in range(MAX_JOINTS + 2))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(MAX_JOINTS + 1)
    )
    text = f'<robot name="long">{links}{joints}</robot>'
    with pytest.raises(RobotDescriptionError, match=f"has {MAX_JOINTS + 1} joints; at most"):
        load_urdf(text, base="l0", tip=f"l{MAX_JOINTS + 1}", task="position")
    chain = load_urdf(text, base="l0", tip=f"l{MAX_JOINTS}", task="position")
    assert chain.n == MAX_JOINTS


def test_speed_limits_come_from_the_file_and_match_the_built_in_panda() -> None:
    from repik.manipulators.builtin import panda

    chain = load_urdf(robot_file("panda.urdf"), base="panda_link0", tip="panda_link8")
    assert chain.velocity_limits is not None
    assert chain.velocity_limits.tolist() == [2.175] * 4 + [2.61] * 3
    built_in = panda()
    np.testing.assert_array_equal(chain.velocity_limits, built_in.velocity_limits)
    np.testing.assert_array_equal(chain.position_limits, built_in.position_limits)


def test_a_limit_without_a_positive_velocity_gives_no_speed_limit(tmp_path: Path) -> None:
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="0 0 0.3"/><axis xyz="{axis}"/>'
        f'<limit lower="-1" upper="1" effort="1"{speed}/></joint>'
        for i, (axis, speed) in enumerate(
            [("0 0 1", ' velocity="1.5"'), ("0 1 0", ' velocity="0"'), ("0 1 0", "")]
        )
    )
    links = "".join(f'<link name="l{i}"/>' for i in range(4))
    path = tmp_path / "arm.urdf"
    path.write_text(f'<robot name="arm">{links}{joints}</robot>')
    chain = load_urdf(path, base="l0", tip="l3", task=["x", "z"])
    assert chain.velocity_limits is not None
    assert chain.velocity_limits[0] == 1.5 and np.all(np.isinf(chain.velocity_limits[1:]))
    assert chain.position_limits.tolist() == [[-1.0, 1.0]] * 3
