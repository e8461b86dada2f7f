"""Every URDF that example-robot-data ships, against Pinocchio.

The files are discovered at test time from the installed distribution (a test extra,
so a missing package fails here, never skips). For each file the chain runs from the
root link to the deepest link (the body frame with the most joints above it, in
Pinocchio's model); repik's pose and Jacobian must equal Pinocchio's there at random
configurations within the limits, with every joint off the chain at Pinocchio's
neutral value. A chain through a moving mimic joint is a coupling: where its leader is
on the chain, the chain is compared with Pinocchio's model read with ``mimic=True``
(whose mimic joints have no coordinate and add their motion to their leaders' Jacobian
columns); where the leader is off the chain or missing, repik refuses the chain, and the
test checks with the XML itself that the joint it names does mimic such a leader.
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


def mimics(path: Path) -> dict[str, str]:
    """Each joint that carries a ``<mimic>`` in the file, and its leader (ElementTree)."""
    root = ElementTree.parse(path).getroot()
    found = {j.get("name", ""): j.find("mimic") for j in root.findall("joint")}
    return {name: str(m.get("joint")) for name, m in found.items() if m is not None}


def refused(path: Path, message: str, on_chain: list[str]) -> str:
    """``"mimic refused"`` where ``message`` names a mimic joint on the chain whose leader,
    by the XML, is off the chain (or no joint at all); fails otherwise."""
    named = message.split("joint '", 1)[1].split("'", 1)[0]
    leaders = mimics(path)
    assert named in leaders and named in on_chain, (path.name, message)
    assert leaders[named] not in on_chain, (path.name, message)
    root = ElementTree.parse(path).getroot()
    exists = leaders[named] in {j.get("name") for j in root.findall("joint")}
    reason = "which is not on the chain" if exists else "which is no joint of the file"
    assert reason in message, (path.name, message)
    return "mimic refused"


def compare(path: Path) -> str:
    """``"compared"``, ``"mimic refused"``, ``"short"`` or ``"no reference"``; fails on a
    mismatch."""
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError):
        return "no reference"  # Pinocchio cannot read this file (e.g. a missing include)
    tip, joints = deepest(model)
    on_chain = [model.names[j] for j in joints]
    coupled = set(mimics(path)) & set(on_chain)  # moving mimic joints on the chain
    task = task_for(len(joints) - len(coupled))
    if task is None:
        return "short"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a stray <mimic> on a fixed joint, by design
        try:
            chain = load_urdf(path, tip=tip, task=task)
        except RobotDescriptionError as exc:
            return refused(path, str(exc), on_chain)
    if coupled:
        model = pin.buildModelFromUrdf(str(path), mimic=True)
        above = model.supports[model.frames[model.getFrameId(tip, pin.FrameType.BODY)].parentJoint]
        joints = [j for j in above if j != 0 and model.joints[j].nv > 0]  # mimics: nv = 0
    assert chain.joint_names == tuple(model.names[j] for j in joints), path.name
    data, frame = model.createData(), model.getFrameId(tip, pin.FrameType.BODY)
    lower = np.maximum(chain.lower, -np.pi)
    upper = np.minimum(chain.upper, np.pi)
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
    assert outcomes.get("pr2.urdf") == "compared"  # through a mimic joint of its gripper
    missing = [name for name, outcome in outcomes.items() if outcome == "no reference"]
    assert len(missing) <= 2, missing  # files Pinocchio itself cannot read
