"""The compiled largest task error (:mod:`repik.fast.task_error`) against an independent
computation: the chain's NumPy tip pose (itself checked against Pinocchio in
``tests/manipulators``) and SciPy's rotations for the angle, on the Panda, on a chain
with a prismatic joint and a mimic joint, and for partial tasks; each start's result the
same to the bit whatever the starts around it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from repik.fast.task_error import max_task_errors
from repik.manipulators import JointSpec, SerialChain, panda
from repik.manipulators.coupling import Mimic
from repik.manipulators.planar import PlanarChain

TOL = 1e-12  # m and rad: round-off of poses of size ~1 m


def transform(xyz: list[float], rotvec: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rotation.from_rotvec(rotvec).as_matrix(), xyz
    return T


def mixed_chain(task: str | list[str]) -> SerialChain:
    """Five joints, one prismatic on a tilted axis and one revolute mimic of the first."""
    joints = [
        JointSpec("a", "R", transform([0, 0, 0.3], [0, 0, 0]), [0, 0, 1]),
        JointSpec("b", "R", transform([0.1, 0, 0.2], [0.1, 0, 0]), [0, 1, 0]),
        JointSpec("p", "P", transform([0.05, 0, 0.1], [0, 0.2, 0]), [0.6, 0, 0.8]),
        JointSpec("m", "R", transform([0, 0.05, 0.1], [0, 0.2, 0.3]), [1, 0, 0]),
        JointSpec("c", "R", transform([0, 0, 0.2], [0.3, 0, 0]), [0, 0.6, 0.8]),
        JointSpec("d", "R", transform([0.1, 0, 0.1], [0, 0, 0.2]), [1, 0, 0]),
        JointSpec("e", "R", transform([0, 0.1, 0.1], [0, -0.2, 0]), [0, 1, 0]),
        JointSpec("f", "R", transform([0.1, 0, 0.1], [0, 0, 0]), [0, 0, 1]),
    ]
    return SerialChain(
        joints,
        tip=transform([0, 0, 0.1], [0.2, 0.1, 0]),
        base=transform([0.2, -0.1, 0.05], [0, 0, 0.4]),
        task=task,
        mimics=[Mimic("m", "a", -0.5, 0.3)],
    )


def reference(arm: SerialChain, q: np.ndarray, x_d: np.ndarray) -> np.ndarray:
    """The task error written out: distance of the selected positions and, for a full
    orientation, SciPy's angle of ``R_dᵀ R``: ``(B, S)``."""
    T = arm.pose(q)
    d = arm.task.position_dim
    rows = list(arm.task.rows[:d])
    squared = np.sum((T[..., :3, 3][..., rows] - x_d[..., :d]) ** 2, axis=-1)
    if arm.task.full_orientation:
        R = Rotation.from_matrix(T[..., :3, :3].reshape(-1, 3, 3))
        R_d = Rotation.from_rotvec(x_d[..., d:].reshape(-1, 3))
        squared = squared + ((R_d.inv() * R).magnitude().reshape(squared.shape)) ** 2
    return np.sqrt(squared)


def samples(arm: SerialChain, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Configurations ``(6, 30, n)`` and desired tasks ``(6, 12, m)`` near their poses
    (one with a desired rotation of angle 0 and one near π)."""
    q = rng.uniform(-1.5, 1.5, (6, 30, arm.n))
    x_d = arm.fk(q[:, ::3][:, :10])
    x_d = np.concatenate([x_d, x_d[:, :2]], axis=1) + rng.normal(0, 0.05, (6, 12, arm.m))
    if arm.task.full_orientation:
        x_d[0, 0, 3:] = 0.0
        x_d[1, 1, 3:] = [0.0, 0.0, np.pi - 1e-3]
    return q, x_d


ROWS = np.array([0, 3, 6, 9, 12, 15, 18, 21, 24, 27, 29, 1])


@pytest.mark.parametrize(
    "arm",
    [panda(), mixed_chain("pose"), mixed_chain("position"), mixed_chain(["x", "z", "wy"])],
    ids=["panda", "mimic-pose", "mimic-position", "mimic-partial"],
)
def test_the_largest_error_matches_the_error_written_out(arm: SerialChain) -> None:
    q, x_d = samples(arm, np.random.default_rng(3))
    worst = max_task_errors(arm, q, x_d, ROWS, np.arange(6))
    assert worst is not None
    expected = reference(arm, q[:, ROWS], x_d).max(axis=-1)
    np.testing.assert_allclose(worst, expected, rtol=0, atol=TOL)
    assert np.all(expected > 1e-3)  # errors well away from zero: the comparison bites


def test_each_start_gives_the_same_bits_in_any_batch_and_nan_propagates() -> None:
    arm = panda()
    q, x_d = samples(arm, np.random.default_rng(4))
    every = max_task_errors(arm, q, x_d, ROWS, np.arange(6))
    assert every is not None
    for starts in ([3], [5, 0], [1, 2, 4]):
        some = max_task_errors(arm, q, x_d[starts], ROWS, np.array(starts))
        assert some is not None
        assert np.array_equal(some, every[starts])
    q[2, ROWS[4], 1] = np.nan
    with_nan = max_task_errors(arm, q, x_d, ROWS, np.arange(6))
    assert with_nan is not None
    assert np.isnan(with_nan[2]) and np.array_equal(np.delete(with_nan, 2), np.delete(every, 2))


def test_an_arm_that_is_not_a_serial_chain_gets_none() -> None:
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    q = np.zeros((1, 2, 3))
    assert max_task_errors(arm, q, np.zeros((1, 2, 2)), np.arange(2), np.arange(1)) is None
