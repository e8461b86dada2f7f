"""An independent reference for an expression path that turns the tool: Pinocchio + SciPy.

The test builds the commanded trajectory itself from the path's formulas (hand-written
derivatives, ``ω = exp3(r) Jexp3(r) ṙ``: Pinocchio's right Jacobian of SO(3) turned
into the world frame, which is the left Jacobian), takes the Panda URDF flange
``panda_link8`` and its ``LOCAL_WORLD_ALIGNED`` Jacobian from Pinocchio, integrates
``q̇ = J⁺ ẋ_d`` with SciPy's DOP853 and compares the pseudoinverse's drift with repik's
simulation of the same experiment (built-in Panda, whose flange equals the URDF's).
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from repik.inverses import make_inverse
from repik.manipulators import panda
from repik.simulation.expression_path import ExpressionPath
from repik.simulation.simulate import simulate

FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
PERIOD = 4.0
TWO_PI = 2 * np.pi


def panda_model() -> pin.Model:
    """The URDF Panda of example-robot-data, fingers locked at their neutral value."""
    for file in importlib.metadata.files("example-robot-data") or ():
        if file.as_posix().endswith("panda_description/urdf/panda.urdf"):
            full = pin.buildModelFromUrdf(str(Path(str(file.locate()))))
            locked = [full.getJointId(name) for name in FINGERS]
            return pin.buildReducedModel(full, locked, pin.neutral(full))
    raise FileNotFoundError("example-robot-data does not list panda_description/urdf/panda.urdf")


def rotation_and_rate(t: float) -> tuple[np.ndarray, np.ndarray]:
    """``r(t)`` and ``ṙ(t)`` (per unit of the cycle parameter) of the test path."""
    r = np.array(
        [0.3 * np.sin(TWO_PI * t), 0.2 * (1 - np.cos(TWO_PI * t)), 0.25 * np.sin(2 * TWO_PI * t)]
    )
    rdot = np.array(
        [
            0.3 * TWO_PI * np.cos(TWO_PI * t),
            0.2 * TWO_PI * np.sin(TWO_PI * t),
            0.25 * 2 * TWO_PI * np.cos(2 * TWO_PI * t),
        ]
    )
    return r, rdot


def twist(t: float) -> np.ndarray:
    """``[v; ω]`` at cycle parameter ``t`` (1/period per unit of ``t``)."""
    v = np.array(
        [
            0.08 * TWO_PI * np.cos(TWO_PI * t),
            0.04 * 2 * TWO_PI * np.cos(2 * TWO_PI * t),
            0.03 * TWO_PI * np.sin(TWO_PI * t),
        ]
    )
    r, rdot = rotation_and_rate(t)
    omega = pin.exp3(r) @ pin.Jexp3(r) @ rdot
    return np.concatenate([v, omega]) / PERIOD


def reference_drift(model: pin.Model, cycles: int) -> np.ndarray:
    data = model.createData()
    frame = model.getFrameId("panda_link8")

    def rhs(time: float, q: np.ndarray) -> np.ndarray:
        J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        return np.linalg.pinv(J) @ twist((time / PERIOD) % 1.0)

    q, drift = Q0.copy(), []
    for _ in range(cycles):
        solution = solve_ivp(rhs, (0.0, PERIOD), q, method="DOP853", rtol=1e-12, atol=1e-12)
        assert solution.status == 0
        q = solution.y[:, -1]
        drift.append(np.linalg.norm(q - Q0))
    # The reference's own pose closes: the flange is back at its start pose.
    start, end = model.createData(), model.createData()
    pin.framesForwardKinematics(model, start, Q0)
    pin.framesForwardKinematics(model, end, q)
    gap = pin.log6(start.oMf[frame].inverse() * end.oMf[frame]).vector
    assert np.linalg.norm(gap) < 1e-9
    return np.array(drift)


def test_pseudoinverse_drift_matches_pinocchio_on_a_turning_path() -> None:
    arm = panda()
    path = ExpressionPath.for_arm(
        arm,
        Q0,
        ["0.08*sin(2*pi*t)", "0.04*sin(4*pi*t)", "0.03*(1 - cos(2*pi*t))"],
        period=PERIOD,
        rotation=["0.3*sin(2*pi*t)", "0.2*(1 - cos(2*pi*t))", "0.25*sin(4*pi*t)"],
    )
    result = simulate(make_inverse("pseudoinverse", arm), path, Q0, cycles=2, speed=path.speed)
    expected = reference_drift(panda_model(), 2)
    assert expected[0] > 1e-2  # the pseudoinverse drifts on this path
    assert np.allclose(result.drift, expected, rtol=1e-8, atol=1e-10)
    assert result.max_tracking_error < 1e-9
