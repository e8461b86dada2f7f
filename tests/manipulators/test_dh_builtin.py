"""DH tables against the textbook closed forms, the built-in arms, and the existing
inverses and Lie bracket test on the Panda (pose task r = 1, position task r = 4)."""

from __future__ import annotations

import numpy as np
import pytest

from repik.errors import InputError, UnknownNameError
from repik.inverses import AugmentedInverse, Pseudoinverse, WeightedPseudoinverse
from repik.manipulators import MODELS, dh_chain, iiwa14, panda
from repik.repeatability import check_lie_bracket
from repik.simulation import Circle, simulate

H = 1e-6


def standard_row(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Denavit–Hartenberg (1955) ``Rz(θ) Tz(d) Tx(a) Rx(α)`` written out."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def modified_row(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Craig's ``Rx(α) Tx(a) Rz(θ) Tz(d)`` written out."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0, 0, 0, 1],
        ]
    )


def hand_pose(table, joints, offsets, q, row, tip) -> np.ndarray:
    T = np.eye(4)
    for (a, alpha, d, theta), kind, offset, qi in zip(table, joints, offsets, q, strict=True):
        if kind == "R":
            T = T @ row(a, alpha, d, theta + qi + offset)
        else:
            T = T @ row(a, alpha, d + qi + offset, theta)
    return T @ tip


@pytest.mark.parametrize(
    ("convention", "row"), [("standard", standard_row), ("modified", modified_row)]
)
def test_dh_against_closed_forms(convention: str, row) -> None:
    rng = np.random.default_rng(1)
    table = np.column_stack(
        [
            rng.uniform(-0.5, 0.5, 7),
            rng.uniform(-np.pi, np.pi, 7),
            rng.uniform(-0.5, 0.5, 7),
            rng.uniform(-np.pi, np.pi, 7),
        ]
    )
    joints = "RRPRRPR"
    offsets = rng.uniform(-1, 1, 7)
    tip = standard_row(0.1, 0.3, 0.2, -0.4)
    chain = dh_chain(table, convention=convention, joints=joints, offsets=offsets, tip=tip)
    for q in rng.uniform(-np.pi, np.pi, (10, 7)):
        expected = hand_pose(table, joints, offsets, q, row, tip)
        np.testing.assert_allclose(chain.pose(q), expected, rtol=0, atol=1e-14)
    assert chain.joint_kinds == tuple(joints)


def central_difference(fn, q: np.ndarray) -> np.ndarray:
    steps = H * np.eye(q.shape[-1])
    return np.stack([(fn(q + s) - fn(q - s)) / (2 * H) for s in steps], axis=-1)


def random_dh(convention: str):
    rng = np.random.default_rng(2)
    table = rng.uniform(-1, 1, (7, 4))
    return dh_chain(table, convention=convention, joints="RPRRRPR", offsets=rng.normal(size=7))


@pytest.mark.parametrize(
    "make",
    [panda, iiwa14, lambda: random_dh("standard"), lambda: random_dh("modified")],
    ids=["panda", "iiwa14", "dh-standard-RP", "dh-modified-RP"],
)
def test_jacobian_and_derivative_equal_finite_differences(make) -> None:
    chain = make()
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, (4, 7))
    dJ = chain.jacobian_derivative(q)
    np.testing.assert_allclose(dJ, central_difference(chain.jacobian, q), rtol=0, atol=1e-8)
    J = chain.jacobian(q)
    np.testing.assert_allclose(
        J[..., :3, :], central_difference(lambda x: chain.fk(x)[..., :3], q), atol=1e-8
    )


def test_panda_at_zero_and_limits() -> None:
    arm = panda()
    T = arm.pose(np.zeros(7))
    # z = 0.333 + 0.316 + 0.384 − 0.107: straight up, the flange pointing down.
    np.testing.assert_allclose(T[:3, 3], [0.088, 0.0, 0.926], atol=1e-15)
    np.testing.assert_allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    np.testing.assert_array_equal(
        arm.lower, [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    )
    np.testing.assert_array_equal(
        arm.upper, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    )
    assert (arm.n, arm.m, arm.r, arm.position_dim) == (7, 6, 1, 3)


def test_iiwa14_geometry_and_limits() -> None:
    arm = iiwa14(task="position")
    straight_up = np.eye(4)
    straight_up[2, 3] = 0.36 + 0.42 + 0.4 + 0.126
    np.testing.assert_allclose(arm.pose(np.zeros(7)), straight_up, atol=1e-15)
    # Shoulder (joint 2 axis, 0.36 m up) to wrist (joint 6) depends on the elbow q4 only.
    rng = np.random.default_rng(4)
    q = rng.uniform(-2, 2, (10, 7))
    wrist = iiwa14(task="position")
    shoulder = np.array([0.0, 0.0, 0.36])
    upper = dh_chain(
        [
            (0, -np.pi / 2, 0.36, 0),
            (0, np.pi / 2, 0, 0),
            (0, np.pi / 2, 0.42, 0),
            (0, -np.pi / 2, 0, 0),
            (0, -np.pi / 2, 0.4, 0),
        ],
        task=["x", "y"],
    )
    distance = np.linalg.norm(upper.pose(q[:, :5])[:, :3, 3] - shoulder, axis=-1)
    expected = np.sqrt(0.42**2 + 0.4**2 + 2 * 0.42 * 0.4 * np.cos(q[:, 3]))
    np.testing.assert_allclose(distance, expected, atol=1e-14)
    degrees = [170, 120, 170, 120, 170, 120, 175]
    np.testing.assert_allclose(wrist.upper, np.deg2rad(degrees), rtol=1e-15)
    np.testing.assert_allclose(wrist.lower, -np.deg2rad(degrees), rtol=1e-15)
    assert arm.r == 4


def test_models_registry_and_tasks() -> None:
    assert set(MODELS) == {"panda", "iiwa14"}
    for name, make in MODELS.items():
        assert make().name == name and make().m == 6
        assert make(task="position").r == 4
        assert make(task=["x", "y", "z", "wx", "wy"]).r == 2


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"table": [[0, 0, 1]] * 4}, InputError, r"shape \(n, 4\), rows \(a, alpha, d, theta\)"),
        (
            {"table": np.zeros((4, 4)), "convention": "craig"},
            UnknownNameError,
            "valid choices: modified, standard",
        ),
        ({"table": np.zeros((4, 4)), "joints": "RRX R"}, InputError, "'R' or 'P' for each"),
        ({"table": np.zeros((4, 4)), "joints": "RRR"}, InputError, "each of the 4 table rows"),
        (
            {"table": np.zeros((4, 4)), "limits": [[0, 1]] * 3},
            InputError,
            r"limits must have shape \(4, 2\)",
        ),
        ({"table": np.zeros((4, 4)), "limits": [[1, 0]] * 4}, InputError, "lower limit above"),
        ({"table": np.zeros((4, 4)), "offsets": [0, 0]}, InputError, "offsets must have shape"),
        ({"table": np.zeros((4, 4))}, InputError, "needs more than 6 joints"),
    ],
)
def test_bad_tables(kwargs: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        dh_chain(**kwargs)


# --- the existing inverses and the Lie bracket test on the Panda ---------------------

# Four functions for the position task (r = 4), nonlinear so that span(G_r) is not a
# constant coordinate subspace (with h = q1, q3, q5, q7 the brackets vanish trivially).
POSITION_HS = ["q1 + 0.3*q2", "q3 + q4**2/4", "q5 - 0.2*sin(q4)", "q7 + q6/2"]


def panda_points(count: int, seed: int = 0) -> np.ndarray:
    """Random configurations inside the Panda's limits (shrunk by 10 %)."""
    arm = panda()
    middle, half = (arm.upper + arm.lower) / 2, 0.45 * (arm.upper - arm.lower)
    return np.random.default_rng(seed).uniform(middle - half, middle + half, (count, 7))


@pytest.mark.parametrize("task", ["pose", "position"])
def test_inverses_satisfy_J_G_equals_identity(task: str) -> None:
    arm = panda(task=task)
    q = panda_points(20)
    hs = ["q3"] if task == "pose" else POSITION_HS
    for inverse in (
        Pseudoinverse(arm),
        WeightedPseudoinverse(arm, np.linspace(1, 2, 7)),
        AugmentedInverse(arm, hs),
    ):
        JG = arm.jacobian(q) @ inverse(q)
        np.testing.assert_allclose(JG, np.broadcast_to(np.eye(arm.m), JG.shape), atol=1e-10)


def test_lie_bracket_verdicts_on_the_panda() -> None:
    points = panda_points(16)
    pose, position = panda(), panda(task="position")
    assert check_lie_bracket(Pseudoinverse(pose), points).repeatable is False
    assert check_lie_bracket(Pseudoinverse(position), points).repeatable is False
    report = check_lie_bracket(AugmentedInverse(pose, "q3"), points)
    assert report.repeatable is True and report.max_residual < 1e-11
    report = check_lie_bracket(AugmentedInverse(position, POSITION_HS), points)
    assert report.repeatable is True and report.max_residual < 1e-11


def test_panda_circle_drifts_with_the_pseudoinverse_and_closes_when_augmented() -> None:
    """Flange circle of radius 0.1 m in a horizontal plane, orientation held (pose task)."""
    arm = panda()
    q0 = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    start = arm.pose(q0)[:3, 3]
    circle = Circle(start - np.array([0.1, 0.0, 0.0]), start, normal=[0.0, 0.0, 1.0])
    drifting = simulate(Pseudoinverse(arm), circle, q0, cycles=2, samples_per_segment=50)
    closing = simulate(AugmentedInverse(arm, "q3"), circle, q0, cycles=2, samples_per_segment=50)
    assert drifting.drift[0] > 0.1 and drifting.drift[1] > 1.5 * drifting.drift[0]
    assert closing.drift.max() < 1e-9
    assert max(drifting.max_tracking_error, closing.max_tracking_error) < 1e-9


def test_built_in_speed_limits_are_the_published_ones() -> None:
    assert panda().velocity_limits.tolist() == [2.175] * 4 + [2.61] * 3  # type: ignore[union-attr]
    degrees = np.rad2deg(iiwa14().velocity_limits)
    np.testing.assert_allclose(degrees, [85, 85, 100, 75, 130, 135, 135], rtol=1e-15)


def test_dh_speed_limits_and_replaced_limits() -> None:
    table = [[0.0, 0.0, 0.3, 0.0]] * 2 + [[0.2, 0.0, 0.0, 0.0]] * 2
    arm = dh_chain(table, velocity_limits=[1.0, 2.0, np.inf, 3.0], task=["x", "y"])
    assert arm.velocity_limits is not None and arm.velocity_limits.tolist()[:2] == [1.0, 2.0]
    assert np.all(np.isinf(arm.position_limits))
    with pytest.raises(InputError, match="> 0"):
        dh_chain(table, velocity_limits=[1.0, 0.0, 1.0, 1.0])
    narrowed = panda().with_limits(position=[[-1.0, 1.0]] * 7)
    assert narrowed.position_limits.tolist() == [[-1.0, 1.0]] * 7
    assert narrowed.velocity_limits is not None  # kept
    assert panda().position_limits[3].tolist() == [-3.0718, -0.0698]  # the original is left alone
    q = np.linspace(-0.5, 0.5, 7)
    np.testing.assert_array_equal(narrowed.fk(q), panda().fk(q))


# --- reversed joints: the Robotics Toolbox's Kinova Jaco and Mico --------------------------------
# Numbers copied from roboticstoolbox/models/DH/Jaco.py and Mico.py (Robotics Toolbox for
# Python, P. Corke; after "DH Parameters of Jaco/Mico", Kinova, v1.0.8, 2013): standard DH,
# joint 1 flipped. Each link's transform there is A(q) with θ = −q + offset when flipped,
# θ = q + offset otherwise, A = Rz(θ) Tz(d) Tx(a) Rx(α), written out below independently.


def kinova_rows(D: tuple[float, ...], e2: float) -> list[tuple[float, float, float, float, bool]]:
    """``(a, alpha, d, offset, flip)`` per joint of the toolbox's Jaco/Mico."""
    D1, D2, D3, D4, D5, D6 = D
    aa = np.deg2rad(30.0)
    ratio = np.sin(aa) / np.sin(2 * aa)
    d4b, d5b, d6b = D3 + ratio * D4, ratio * (D4 + D5), ratio * D5 + D6
    return [
        (0.0, np.pi / 2, D1, 0.0, True),
        (D2, np.pi, 0.0, -np.pi / 2, False),
        (0.0, np.pi / 2, -e2, np.pi / 2, False),
        (0.0, 2 * aa, -d4b, 0.0, False),
        (0.0, 2 * aa, -d5b, -np.pi, False),
        (0.0, np.pi, -d6b, np.deg2rad(100.0), False),
    ]


KINOVA = {
    "jaco": kinova_rows((0.2755, 0.4100, 0.2073, 0.0743, 0.0743, 0.1687), 0.0098),
    "mico": kinova_rows((0.2755, 0.2900, 0.1233, 0.0741, 0.0741, 0.1600), 0.0070),
}


def toolbox_pose(rows: list[tuple[float, float, float, float, bool]], q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for (a, alpha, d, offset, flipped), value in zip(rows, q, strict=True):
        theta = (-value if flipped else value) + offset
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        A = np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0.0, sa, ca, d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        T = T @ A
    return T


@pytest.mark.parametrize("model", sorted(KINOVA))
def test_flipped_joints_match_the_toolbox_kinova_models(model: str) -> None:
    rows = KINOVA[model]
    table = [[a, alpha, d, 0.0] for a, alpha, d, _, _ in rows]
    chain = dh_chain(
        table,
        offsets=[offset for *_, offset, _ in rows],
        flip=[flipped for *_, flipped in rows],
        task="position",
        name=model,
    )
    q = np.random.default_rng(7).uniform(-np.pi, np.pi, (20, 6))
    for row in q:
        np.testing.assert_allclose(chain.pose(row), toolbox_pose(rows, row), atol=1e-14)
    plain = dh_chain(table, offsets=[offset for *_, offset, _ in rows], task="position")
    reversed_q = q * np.array([-1.0, 1, 1, 1, 1, 1])
    np.testing.assert_allclose(chain.pose(q), plain.pose(reversed_q), atol=1e-14)
    step = 1e-6  # the Jacobian follows the flip: central differences of f
    numeric = np.stack(
        [(chain.fk(q[0] + e) - chain.fk(q[0] - e)) / (2 * step) for e in step * np.eye(6)],
        axis=-1,
    )
    np.testing.assert_allclose(chain.jacobian(q[0]), numeric, atol=1e-8)
    with pytest.raises(InputError, match="flip must be 6 booleans"):
        dh_chain(table, flip=[True], task="position")
