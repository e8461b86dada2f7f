"""The run report's URDF meshes without a browser: each Mesh3d trace's per-frame poses
are Pinocchio's placements of its link at the frame's ``q``, its vertices the file's
(trimesh), the page of a long Panda run stays under 10 MB, a planar arm has no mesh, and
a mesh that does not load is left out (the link sketch stays)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from tests.manipulators.test_pinocchio_reference import FINGERS, panda_urdf
from tests.report.test_html_report_browser import panda_experiment

from repik.experiment import parse_experiment, run_experiment
from repik.manipulators.urdf import load_urdf
from repik.report.html_arm import arm_animation
from repik.report.html_meshes import MAX_FACES, link_meshes
from repik.report.html_report import run_report

# The fingers' only meshes are visual .dae files: trimesh reads them with pycollada,
# which repik does not depend on; links 0-7 and the hand have collision .stl meshes.
try:
    import collada  # noqa: F401

    COLLADA = True
except ImportError:
    COLLADA = False
MESHED = [*(f"panda_link{i}" for i in range(8)), "panda_hand",
          *(("panda_leftfinger", "panda_rightfinger") if COLLADA else ())]  # fmt: skip


@pytest.fixture(scope="module")
def long_run() -> Any:
    """The Panda of the browser test, seven cycles: the most frames an animation has."""
    experiment = panda_experiment()
    experiment["path"]["cycles"] = 7
    return run_experiment(parse_experiment(experiment, "<panda>"))


def test_each_frame_poses_the_meshes_at_pinocchios_link_placements(long_run: Any) -> None:
    fig = arm_animation(long_run.simulations, "t")
    meshes = [t for t in fig.data if t.type == "mesh3d"]
    assert [t.meta["link"] for t in meshes] == MESHED
    full = pin.buildModelFromUrdf(str(panda_urdf()))
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in FINGERS], pin.neutral(full))
    data = model.createData()
    first = next(iter(long_run.simulations))
    assert len(fig.frames) == 240
    for k in (0, 1, 77, 239):
        arm = next(t for t in fig.frames[k].data if t.name == f"{first}: arm")
        q = np.asarray(arm.customdata)[0]
        pin.framesForwardKinematics(model, data, q)
        for mesh in meshes:
            T = data.oMf[model.getFrameId(mesh.meta["link"], pin.BODY)].homogeneous
            pose = np.asarray(mesh.meta["poses"][k]).reshape(3, 4)
            np.testing.assert_allclose(pose, T[:3], rtol=0, atol=1e-9)
            if k == 0:  # drawn at frame 0 before the page's script runs
                local = np.asarray(mesh.meta["vertices"])
                drawn = np.c_[mesh.x, mesh.y, mesh.z]
                np.testing.assert_allclose(drawn, local @ T[:3, :3].T + T[:3, 3], atol=1e-9)


def test_the_meshes_are_the_files_within_the_face_budget() -> None:
    import trimesh

    arm = load_urdf(panda_urdf(), tip="panda_link8", lock=dict.fromkeys(FINGERS, 0.0))
    meshes = {m.link: m for m in link_meshes(arm)}
    folder = panda_urdf().parent.parent / "meshes"
    for name, stl in (("panda_link3", "link3.stl"), ("panda_hand", "hand.stl")):
        # the visual .dae is over the budget; the collision mesh has no <origin>
        mesh, read = meshes[name], trimesh.load(folder / "collision" / stl, force="mesh")
        assert mesh.kind == "collision" and not mesh.hull
        np.testing.assert_array_equal(mesh.vertices, read.vertices)
        np.testing.assert_array_equal(mesh.faces, read.faces)
    assert all(len(m.faces) <= MAX_FACES for m in meshes.values())


def test_the_long_panda_page_stays_small(long_run: Any) -> None:
    page = run_report(long_run)
    assert len(page.encode()) < 10 * 2**20
    assert page.count('"poses":') == len(MESHED) and "plotly_animatingframe" in page
    print(f"Panda page, {len(page.encode()) / 2**20:.2f} MiB")


def test_a_planar_arm_has_no_meshes() -> None:
    from tests.report.test_html_report import EXPERIMENT

    result = run_experiment(parse_experiment(EXPERIMENT))
    fig = arm_animation(result.simulations, "t")
    assert [t.type for t in fig.data] == ["scatter3d"] * 7
    assert '"poses"' not in fig.to_json()


URDF = """<robot name="r">
  <link name="a"><visual><geometry><mesh filename="missing.stl"/></geometry></visual></link>
  <link name="b"><visual><geometry><mesh filename="garbage.stl"/></geometry></visual>
    <collision><geometry><mesh filename="box.stl" scale="2 2 2"/></geometry></collision></link>
  <link name="c"><visual><origin xyz="0 0 1"/><geometry><mesh filename="fine.stl"/></geometry>
    </visual></link>
  <link name="d"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1"/></joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1"/></joint>
  <joint name="j3" type="revolute"><parent link="c"/><child link="d"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1"/></joint>
</robot>"""


def test_a_mesh_that_does_not_load_is_left_out_and_a_large_one_is_its_hull(
    tmp_path: Path,
) -> None:
    import trimesh

    (tmp_path / "garbage.stl").write_bytes(b"solid x\nnot a facet\n" * 10)
    box = trimesh.creation.box()
    for _ in range(4):
        box = box.subdivide()  # 12 · 4⁴ faces, over the budget; its hull is a box
    assert len(box.faces) > MAX_FACES
    box.export(tmp_path / "box.stl")
    fine = trimesh.creation.icosphere(subdivisions=1)
    fine.export(tmp_path / "fine.stl")
    (tmp_path / "r.urdf").write_text(URDF, encoding="utf-8")
    arm = load_urdf(tmp_path / "r.urdf", tip="d", task=["x", "y"])
    meshes = link_meshes(arm)
    assert [(m.link, m.kind, m.hull) for m in meshes] == [
        ("b", "collision", True), ("c", "visual", False)]  # fmt: skip
    hull, sphere = meshes
    assert len(hull.faces) <= 12 * 4 and np.allclose(np.abs(hull.vertices), 1.0)  # scale 2
    read = trimesh.load(tmp_path / "fine.stl", force="mesh")
    np.testing.assert_array_equal(sphere.vertices, read.vertices + np.array([0.0, 0.0, 1.0]))
