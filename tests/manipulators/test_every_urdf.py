"""Every URDF that example-robot-data ships, against Pinocchio.

The files are discovered at test time from the installed distribution (a test extra,
so a missing package fails here, never skips). For each file the chain runs from the
root link to the deepest link (the body frame with the most joints above it, in
Pinocchio's model); repik's pose and Jacobian must equal Pinocchio's there at random
configurations within the limits, with every joint off the chain at Pinocchio's
neutral value. A chain through a moving mimic joint is refused by repik (a coupling
it does not model), and the test checks with the XML itself that the joint named
there does carry a ``<mimic>``.
"""

from __future__ import annotations

import importlib.metadata
import warnings
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from repik.manipulators.urdf import RobotDescriptionError, load_urdf

TOL = 1e-12
CONFIGURATIONS = 5
AT_LEAST = 40  # chains compared: a guard against a test that compares nothing


def urdf_files() -> list[Path]:
    files = importlib.metadata.files("example-robot-data") or []
    found = sorted({Path(str(f.locate())) for f in files if str(f).endswith(".urdf")})
    assert found, "example-robot-data lists no URDF files"
    return found


def deepest(model: Any) -> tuple[str, list[int]]:
    """The body frame with the most joints above it, and those joints, root first."""
    best: tuple[int, str, list[int]] | None = None
    for frame in model.frames:
        if frame.type != pin.FrameType.BODY:
            continue
        joints = [j for j in model.supports[frame.parentJoint] if j != 0]
        if best is None or len(joints) > best[0]:
            best = (len(joints), frame.name, joints)
    assert best is not None
    return best[1], best[2]


def task_for(n: int) -> str | list[str] | None:
    """A redundant task for ``n`` joints: the pose, the position, or (x, y)."""
    if n >= 7:
        return "pose"
    if n >= 4:
        return "position"
    return ["x", "y"] if n == 3 else None


def mimics(path: Path) -> set[str]:
    """The joints that carry a ``<mimic>`` in the file, read with ElementTree."""
    root = ElementTree.parse(path).getroot()
    return {j.get("name", "") for j in root.iter("joint") if j.find("mimic") is not None}


def compare(path: Path) -> str:
    """``"compared"``, ``"mimic"``, ``"short"`` or ``"no reference"``; fails on a mismatch."""
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError):
        return "no reference"  # Pinocchio cannot read this file (e.g. a missing include)
    tip, joints = deepest(model)
    task = task_for(len(joints))
    if task is None:
        return "short"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a stray <mimic> on a fixed joint, by design
        try:
            chain = load_urdf(path, tip=tip, task=task)
        except RobotDescriptionError as exc:
            assert "mimic joints are not supported" in str(exc), (path.name, str(exc))
            named = str(exc).split("joint '", 1)[1].split("'", 1)[0]
            assert named in mimics(path), (path.name, named)
            return "mimic"
    assert chain.joint_names == tuple(model.names[j] for j in joints), path.name
    data, frame = model.createData(), model.getFrameId(tip, pin.FrameType.BODY)
    lower = np.maximum([j.lower for j in chain.joints], -np.pi)
    upper = np.minimum([j.upper for j in chain.joints], np.pi)
    rows = list(chain.task.rows)
    for q in np.random.default_rng(0).uniform(lower, upper, (CONFIGURATIONS, chain.n)):
        q_pin = pin.neutral(model)
        for value, j in zip(q, joints, strict=True):
            idx, nq = model.joints[j].idx_q, model.joints[j].nq
            q_pin[idx : idx + nq] = value if nq == 1 else (np.cos(value), np.sin(value))
        pin.framesForwardKinematics(model, data, q_pin)
        pin.computeJointJacobians(model, data, q_pin)
        pose = data.oMf[frame].homogeneous
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        columns = [model.joints[j].idx_v for j in joints]
        np.testing.assert_allclose(chain.pose(q), pose, rtol=0, atol=TOL, err_msg=path.name)
        np.testing.assert_allclose(
            chain.jacobian(q), J[np.ix_(rows, columns)], rtol=0, atol=TOL, err_msg=path.name
        )
    return "compared"


def test_every_example_robot_data_urdf_equals_pinocchio() -> None:
    outcomes = {path.name: compare(path) for path in urdf_files()}
    compared = [name for name, outcome in outcomes.items() if outcome == "compared"]
    assert len(compared) >= AT_LEAST, outcomes
    assert outcomes.get("panda.urdf") == "compared" and outcomes.get("xarm7.urdf") == "compared"
    missing = [name for name, outcome in outcomes.items() if outcome == "no reference"]
    assert len(missing) <= 2, missing  # files Pinocchio itself cannot read
