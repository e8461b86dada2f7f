"""The links a URDF chain carries (``SerialChain.links``, ``frames``, ``link_poses``)
against Pinocchio: each link's world pose is Pinocchio's ``oMf`` of that link's body
frame, on random configurations, with the fingers locked closed and open."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from tests.manipulators.test_pinocchio_reference import FINGERS, panda_urdf

from repik.errors import InputError
from repik.manipulators import SerialChain
from repik.manipulators.links import LinkFrame
from repik.manipulators.urdf import load_urdf

MESHED = ["panda_link0", *(f"panda_link{i}" for i in range(1, 8)), "panda_hand",
          "panda_leftfinger", "panda_rightfinger"]  # fmt: skip


@pytest.mark.parametrize("fingers", [(0.0, 0.0), (0.03, 0.01)])
def test_link_poses_are_pinocchios_link_placements(fingers: tuple[float, float]) -> None:
    lock = dict(zip(FINGERS, fingers, strict=True))
    arm = load_urdf(panda_urdf(), tip="panda_link8", lock=lock)
    assert [link.link for link in arm.links] == MESHED
    full = pin.buildModelFromUrdf(str(panda_urdf()))
    reference = pin.neutral(full)
    for name, value in lock.items():
        reference[full.joints[full.getJointId(name)].idx_q] = value
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in FINGERS], reference)
    data = model.createData()
    rng = np.random.default_rng(18)
    qs = rng.uniform(arm.lower, arm.upper, size=(5, arm.n))
    poses = arm.link_poses(qs)
    assert poses.shape == (5, len(MESHED), 4, 4)
    for q, pose in zip(qs, poses, strict=True):
        pin.framesForwardKinematics(model, data, q)
        for link, T in zip(arm.links, pose, strict=True):
            frame = model.getFrameId(link.link, pin.BODY)
            np.testing.assert_allclose(T, data.oMf[frame].homogeneous, rtol=0, atol=1e-9)
        frames = arm.frames(q)  # the child link of moving joint i rides on frame i
        for i in range(1, model.njoints):
            np.testing.assert_allclose(frames[i], data.oMi[i].homogeneous, rtol=0, atol=1e-9)


def test_panda_meshes_are_resolved_from_package_names() -> None:
    arm = load_urdf(panda_urdf(), tip="panda_link8", lock=dict.fromkeys(FINGERS, 0.0))
    hand = next(link for link in arm.links if link.link == "panda_hand")
    assert [m.filename.rsplit("/", 1)[-1] for m in hand.collision] == ["hand.stl"]
    folder = panda_urdf().parent.parent
    assert hand.collision[0].path == str(folder / "meshes" / "collision" / "hand.stl")
    assert hand.visual[0].path == str(folder / "meshes" / "visual" / "hand.dae")


def test_urdf_text_resolves_no_relative_mesh_and_a_bad_frame_is_refused() -> None:
    text = """<robot name="r"><link name="a"><visual><geometry><mesh filename="m.stl"/>
      </geometry></visual></link><link name="b"/><link name="c"/><link name="d"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/>
      <limit lower="-1" upper="1"/></joint>
      <joint name="j3" type="revolute"><parent link="c"/><child link="d"/><axis xyz="0 1 0"/>
      <limit lower="-1" upper="1"/></joint></robot>"""
    arm = load_urdf(text, tip="d", task=["x", "y"])
    assert [(link.link, link.visual[0].path) for link in arm.links] == [("a", None)]
    bad = LinkFrame("x", 4, np.eye(4), (), ())
    with pytest.raises(InputError, match="frames 0 … 3"):
        SerialChain(arm.joints, task=["x", "y"], links=[bad])


@pytest.mark.parametrize("scale", ["1 2", "1 2 3 4", "nan 1 1", "0 1 1", "-1 1 1", "a b c"])
def test_a_malformed_mesh_is_left_out_and_the_urdf_still_loads(scale: str) -> None:
    """Meshes are for drawing only: a bad scale never stops the arm from loading."""
    text = f"""<robot name="r"><link name="a"><visual><geometry>
      <mesh filename="m.stl" scale="{scale}"/></geometry></visual>
      <visual><geometry><mesh filename="n.stl" scale="2 2 2"/></geometry></visual></link>
      <link name="b"/><link name="c"/><link name="d"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/>
      <limit lower="-1" upper="1"/></joint>
      <joint name="j3" type="revolute"><parent link="c"/><child link="d"/><axis xyz="0 1 0"/>
      <limit lower="-1" upper="1"/></joint></robot>"""
    try:
        arm = load_urdf(text, tip="d", task=["x", "y"])
    except InputError as exc:  # the parser itself may refuse the attribute: one line then
        assert "\n" not in str(exc)
        return
    meshes = arm.links[0].visual
    assert [m.filename for m in meshes] == ["n.stl"]
    np.testing.assert_array_equal(meshes[0].scale, [2.0, 2.0, 2.0])
