"""mink on the Panda circle: pink's formulation on MuJoCo, a peer of issue 14.

mink solves the same QP as :mod:`benchmarks.peer_pink` (a FrameTask on ``panda_link8``
with position and orientation costs 1 and gain 1, a PostureTask towards the start,
Tikhonov damping 10⁻¹²) with MuJoCo's kinematics, under its default limits (the
configuration limits only). Its loop is ``solve_ik(configuration, tasks, dt, solver)``
then ``configuration.integrate_inplace(v, dt)``, at ``dt = 1 ms`` around the circle of
:mod:`benchmarks.peer_circle`.

The MuJoCo model is example-robot-data's ``panda.urdf`` (the Pinocchio model of the
other benchmarks) through MuJoCo's own URDF import, cut at ``panda_link8`` and without
meshes, with ``fusestatic`` off so that ``panda_link8`` stays a body: no model is
downloaded. :func:`panda_mujoco` checks that its flange pose equals Pinocchio's.

``python -m benchmarks.peer_mink`` prints the table for posture costs 10⁻³ and 10⁻¹ over
10 cycles. Needs the ``bench`` extra (``mink``, ``mujoco``, ``daqp``).
"""

from __future__ import annotations

import importlib.metadata
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from defusedxml.ElementTree import parse

from benchmarks._common import START
from benchmarks.peer_circle import DT, PERIOD, Circle, CycleMeter, PeerRun, peer_main
from benchmarks.peer_circle import missing as missing_modules

FRAME = "panda_link8"
REQUIRED = ("mink", "mujoco", "daqp", "pin", "example-robot-data")
DISTRIBUTIONS = ("mink", "mujoco", "daqp", "qpsolvers")  # the versions printed


def missing() -> str | None:
    """One line naming what mink's run lacks, or ``None`` when it can run."""
    return missing_modules("mink", REQUIRED)


def panda_urdf() -> Path:
    for file in importlib.metadata.files("example-robot-data") or ():
        if file.as_posix().endswith("panda_description/urdf/panda.urdf"):
            return Path(str(file.locate()))
    raise FileNotFoundError("panda.urdf of example-robot-data")


def panda_mujoco_xml() -> str:
    """The URDF of links 0–8 and joints 1–8, geometry dropped, static bodies kept."""
    root = parse(panda_urdf()).getroot()
    links = {f"panda_link{i}" for i in range(9)}
    joints = {f"panda_joint{i}" for i in range(1, 9)}
    for child in list(root):
        kept = (child.tag == "link" and child.get("name") in links) or (
            child.tag == "joint" and child.get("name") in joints
        )
        if not kept:
            root.remove(child)
            continue
        for part in child.findall("visual") + child.findall("collision"):
            child.remove(part)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", fusestatic="false", discardvisual="true")
    return ET.tostring(root, encoding="unicode")


def panda_mujoco(meter: CycleMeter, seed: int = 0, samples: int = 5) -> Any:
    """The MuJoCo Panda, checked against Pinocchio's flange pose at random ``q`` (1e-12)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(panda_mujoco_xml())
    data = mujoco.MjData(model)
    body = model.body(FRAME).id
    lower, upper = model.jnt_range.T
    for q in np.random.default_rng(seed).uniform(lower, upper, (samples, model.nq)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        p, R = meter.pose(q)
        error = max(np.abs(data.xpos[body] - p).max(), np.abs(data.xmat[body] - R.ravel()).max())
        if error > 1e-12:
            raise RuntimeError(f"MuJoCo's {FRAME} differs from Pinocchio's by {error:.1e}")
    return model


def run_mink(
    posture_cost: float = 1e-3,
    cycles: int = 10,
    dt: float = DT,
    period: float = PERIOD,
    q0: np.ndarray = START,
    solver: str = "daqp",
    progress: Callable[[int], None] | None = None,
) -> PeerRun:
    """Run mink's IK loop for ``cycles`` cycles from ``q0`` (7,) and measure every cycle.

    As :func:`benchmarks.peer_pink.run_pink`: the step time covers setting the target,
    ``solve_ik`` and ``integrate_inplace``.
    """
    import mink

    circle = Circle(period)
    meter = CycleMeter(circle, dt, q0)
    model = panda_mujoco(meter)
    configuration = mink.Configuration(model, np.array(q0, dtype=float))
    frame_task = mink.FrameTask(FRAME, "body", position_cost=1.0, orientation_cost=1.0)
    posture_task = mink.PostureTask(model, cost=posture_cost)
    posture_task.set_target(np.array(q0, dtype=float))
    tasks = [frame_task, posture_task]
    rotation = mink.SO3.from_matrix(meter.rotation)
    steps = cycles * meter.steps_per_cycle
    spent = np.empty(steps)
    for k in range(steps):
        q = configuration.q.copy()
        begin = time.perf_counter()
        target = circle.position((k + 1) * dt)
        frame_task.set_target(mink.SE3.from_rotation_and_translation(rotation, target))
        v = mink.solve_ik(configuration, tasks, dt, solver=solver)
        configuration.integrate_inplace(v, dt)
        spent[k] = time.perf_counter() - begin
        meter.step(k, q, v, configuration.q)
        if progress is not None and (k + 1) % meter.steps_per_cycle == 0:
            progress((k + 1) // meter.steps_per_cycle)
    return meter.result(f"mink {solver}", posture_cost, spent)


def main(argv: list[str] | None = None) -> None:
    peer_main("mink", run_mink, REQUIRED, DISTRIBUTIONS, argv, __doc__)


if __name__ == "__main__":
    main()
