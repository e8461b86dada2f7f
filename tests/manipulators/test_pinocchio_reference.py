"""Pinocchio as an independent reference: the Panda URDF of example-robot-data.

Pinocchio parses the URDF and computes poses and Jacobians; the SerialChain is built
from the same numbers (Pinocchio's joint placements and motion subspaces, not repik's
URDF loader), so the two must agree to round-off. The built-in ``panda()`` (Franka's
DH table) must equal the URDF flange ``panda_link8`` up to a constant base
transform, which turns out to be the identity.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from repik.manipulators import JointSpec, SerialChain, panda

FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
TOL = 1e-12


def panda_urdf() -> Path:
    """``panda.urdf`` as installed by the example-robot-data distribution."""
    for file in importlib.metadata.files("example-robot-data") or ():
        if file.as_posix().endswith("panda_description/urdf/panda.urdf"):
            return Path(str(file.locate()))
    raise FileNotFoundError("example-robot-data does not list panda_description/urdf/panda.urdf")


@pytest.fixture(scope="module")
def model() -> pin.Model:
    """The URDF Panda with both fingers locked at their neutral (closed) value."""
    full = pin.buildModelFromUrdf(str(panda_urdf()))
    locked = [full.getJointId(name) for name in FINGERS]
    return pin.buildReducedModel(full, locked, pin.neutral(full))


def chain_from_model(model: pin.Model, frame: str) -> SerialChain:
    """A SerialChain of the model's joints 1 … n up to ``frame``, from Pinocchio's numbers."""
    joints = []
    for i in range(1, model.njoints):
        assert model.parents[i] == i - 1, "a serial chain"
        jdata = model.joints[i].createData()
        model.joints[i].calc(jdata, pin.neutral(model))
        S = np.asarray(jdata.S).ravel()  # motion subspace [v; ω] in the joint frame
        kind = "R" if np.linalg.norm(S[3:]) > 0 else "P"
        axis = S[3:] if kind == "R" else S[:3]
        q = model.joints[i].idx_q
        joints.append(
            JointSpec(
                model.names[i],
                kind,
                model.jointPlacements[i].homogeneous,
                axis,
                model.lowerPositionLimit[q],
                model.upperPositionLimit[q],
            )
        )
    f = model.frames[model.getFrameId(frame)]
    assert f.parentJoint == model.njoints - 1
    return SerialChain(joints, tip=f.placement.homogeneous, task="pose", name="urdf-panda")


def random_configurations(model: pin.Model, count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (count, model.nq))


def reference(model: pin.Model, frame: str, q: np.ndarray, v: np.ndarray):
    """Pinocchio's pose, LOCAL_WORLD_ALIGNED Jacobian and its time variation along ``v``."""
    data = model.createData()
    fid = model.getFrameId(frame)
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    pin.framesForwardKinematics(model, data, q)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    dJ = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    return data.oMf[fid].homogeneous, J, dJ


@pytest.mark.parametrize("frame", ["panda_link8", "panda_hand"])
def test_chain_equals_pinocchio(model: pin.Model, frame: str) -> None:
    chain = chain_from_model(model, frame)
    assert chain.n == 7 and chain.joint_names[0] == "panda_joint1"
    qs = random_configurations(model, 50)
    vs = np.random.default_rng(1).normal(size=qs.shape)
    refs = [reference(model, frame, q, v) for q, v in zip(qs, vs, strict=True)]
    poses, jacobians, rates = (np.stack(r) for r in zip(*refs, strict=True))
    np.testing.assert_allclose(chain.pose(qs), poses, rtol=0, atol=TOL)
    np.testing.assert_allclose(chain.jacobian(qs), jacobians, rtol=0, atol=TOL)
    # J̇ = Σ_k ∂J/∂q_k q̇_k: the analytic derivative against Pinocchio's time variation.
    np.testing.assert_allclose(
        np.einsum("...ijk,...k->...ij", chain.jacobian_derivative(qs), vs),
        rates,
        rtol=0,
        atol=TOL,
    )


def test_chain_limits_are_the_urdf_limits(model: pin.Model) -> None:
    chain = chain_from_model(model, "panda_link8")
    np.testing.assert_array_equal(chain.lower, panda().lower)
    np.testing.assert_array_equal(chain.upper, panda().upper)


def test_builtin_panda_is_the_urdf_flange(model: pin.Model) -> None:
    urdf, builtin = chain_from_model(model, "panda_link8"), panda()
    qs = random_configurations(model, 50, seed=2)
    offsets = urdf.pose(qs) @ np.linalg.inv(builtin.pose(qs))
    base = offsets[0]
    np.testing.assert_allclose(offsets, np.broadcast_to(base, offsets.shape), atol=TOL)
    np.testing.assert_allclose(base, np.eye(4), atol=TOL)  # the same base frame, panda_link0
    np.testing.assert_allclose(urdf.jacobian(qs), builtin.jacobian(qs), rtol=0, atol=TOL)
