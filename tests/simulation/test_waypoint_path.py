"""Waypoint loops: through every waypoint pose, periodic to C², the twist against finite
differences, quaternions and rotation vectors alike, and the refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from repik.cli import main
from repik.errors import PathError
from repik.inverses import make_inverse
from repik.manipulators import PlanarChain, panda
from repik.manipulators.tasks import rotation_matrix, rotation_vector
from repik.simulation.batch import integrate_batch
from repik.simulation.segment_path import SegmentLoop
from repik.simulation.simulate import simulate
from repik.simulation.waypoint_path import WaypointPath, quaternion_matrix

Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
POSITIONS = [[0.08, 0.05, 0.0], [0.16, 0.0, 0.03], [0.08, -0.06, 0.0]]
ROTATIONS = [[0.15, 0.0, 0.1], [0.0, 0.2, 0.0], [-0.15, 0.0, -0.1]]
ROOT = Path(__file__).resolve().parents[2]
SEAM = ROOT / "examples" / "panda_seam.toml"


def loop(**kwargs: object) -> WaypointPath:
    options: dict[str, object] = {"rotations": ROTATIONS, "speed": 0.1, **kwargs}
    return WaypointPath.for_arm(panda(), Q0, POSITIONS, **options)  # type: ignore[arg-type]


def test_the_loop_passes_through_every_waypoint_pose() -> None:
    arm, path = panda(), loop()
    T0 = arm.pose(Q0)
    x = path.task_value(path.breakpoints, np.zeros(3))
    expected = np.concatenate([[T0[:3, 3]], T0[:3, 3] + POSITIONS, [T0[:3, 3]]])
    assert np.allclose(x[:, :3], expected, atol=1e-14)
    R = rotation_matrix(x[:, 3:])
    turns = np.concatenate([[np.zeros(3)], ROTATIONS, [np.zeros(3)]])
    assert np.allclose(R, rotation_matrix(turns) @ T0[:3, :3], atol=1e-13)
    assert path.period == pytest.approx(path.length / 0.1)


def test_the_spline_is_periodic_to_c2() -> None:
    path = loop()
    for spline in (path.position_spline, path.turn_spline):
        for order in range(3):
            assert np.allclose(spline(0.0, order), spline(1.0, order), atol=1e-12)


def test_twist_matches_finite_differences_of_the_commanded_pose() -> None:
    path = loop()
    s = np.linspace(0.03, 0.97, 11) * path.length
    h = 1e-6 * path.length
    dt = 2 * h / path.speed
    xdot = path.task_velocity(s, path.speed, 6)
    ahead, behind = path.task_value(s + h, np.zeros(3)), path.task_value(s - h, np.zeros(3))
    v = (ahead[:, :3] - behind[:, :3]) / dt
    R_a, R_b = rotation_matrix(ahead[:, 3:]), rotation_matrix(behind[:, 3:])
    omega = rotation_vector(R_a @ np.swapaxes(R_b, -1, -2)) / dt
    assert np.allclose(xdot[:, :3], v, atol=1e-8)
    assert np.allclose(xdot[:, 3:], omega, atol=1e-8)


def test_quaternions_give_the_rotation_vectors_loop() -> None:
    R = rotation_matrix(np.array(ROTATIONS))
    quats = []
    for i, Ri in enumerate(R):
        w = np.sqrt(1 + np.trace(Ri)) / 2
        q = np.array([w, Ri[2, 1] - Ri[1, 2], Ri[0, 2] - Ri[2, 0], Ri[1, 0] - Ri[0, 1]])
        q[1:] /= 4 * w
        quats.append(q if i != 1 else -q)  # q and −q: the same rotation
    assert np.allclose(quaternion_matrix(np.array(quats)), R)
    by_quaternion = loop(rotations=None, quaternions=quats)
    s = np.linspace(0, 1, 7) * by_quaternion.length
    assert np.allclose(
        by_quaternion.task_velocity(s, 0.1, 6), loop().task_velocity(s, 0.1, 6), atol=1e-12
    )


def test_repeatable_control_closes_and_pseudoinverse_drifts() -> None:
    arm, path = panda(), loop()
    pinv = simulate(make_inverse("pseudoinverse", arm), path, Q0, speed=path.speed)
    hold = simulate(make_inverse("augmented", arm, h="q3"), path, Q0, speed=path.speed)
    assert pinv.drift[0] > 1e-2 and hold.drift[0] < 1e-10
    assert pinv.max_tracking_error < 1e-10 and hold.max_tracking_error < 1e-10


def test_planar_pose_waypoints_with_headings() -> None:
    arm = PlanarChain("RRRR", [1.0, 1.0, 1.0, 0.5], task="pose")
    q0 = np.array([0.3, 0.9, 0.6, -0.4])
    path = WaypointPath.for_arm(
        arm, q0, [[0.2, 0.0], [0.2, 0.2], [0.0, 0.2]], rotations=[0.1, 0.3, -0.2], period=3.0
    )
    result = simulate(make_inverse("pseudoinverse", arm), path, q0, speed=path.speed)
    assert result.max_tracking_error < 1e-9
    assert path.length / path.speed == pytest.approx(3.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"positions": [[0.1, 0, 0]]}, "at least 2 waypoints"),
        ({"positions": [[0.1, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]}, "positions[2]: coincides"),
        (
            {"quaternions": [[1, 0, 0, 0], [0.9, 0, 0, 0], [1, 0, 0, 0]]},
            "quaternions[2]: not a unit",
        ),
        ({"rotations": [[3.2, 0, 0], [0, 0, 0], [0, 0, 0]]}, "rotations[1]: turns by 3.2"),
        ({"period": 2.0}, "give one of period and speed"),
    ],
)
def test_bad_waypoints_are_refused(kwargs: dict[str, object], message: str) -> None:
    options: dict[str, object] = {"rotations": ROTATIONS, "speed": 0.1, **kwargs}
    if "quaternions" in kwargs:
        options["rotations"] = None
    positions = options.pop("positions", POSITIONS)
    with pytest.raises(PathError) as caught:
        WaypointPath.for_arm(panda(), Q0, positions, **options)  # type: ignore[arg-type]
    assert message in str(caught.value)


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("[0.16, 0.0, 0.03]", "[0.08, 0.05, 0.0]", "[path].positions"),
        ("speed = 0.1", "speed = 0.1\nperiod = 2.0", "[path].period"),
        ('task = "pose"', 'task = "position"', "[path].rotations"),
        ("[0.0, 0.2, 0.0]", "[0.0, 3.3, 0.0]", "[path].rotations"),
        ("[0.0, 0.2, 0.0]", "[0.0, 0.2]", "[path].rotations"),
    ],
)
def test_bad_seam_files_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, key: str
) -> None:
    text = SEAM.read_text()
    assert old in text
    file = tmp_path / "bad.toml"
    file.write_text(text.replace(old, new, 1).replace("cycles = 5", "cycles = 1"))
    out = tmp_path / "never"
    assert main(["run", str(file), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.toml" in err and key in err, err
    assert not out.exists()


def test_fixed_steps_agree_with_the_adaptive_run() -> None:
    arm, path = panda(), loop()
    pinv = make_inverse("pseudoinverse", arm)
    exact = simulate(pinv, path, Q0, speed=path.speed).end_of_cycle[0]
    batch = integrate_batch(
        pinv, path, Q0[None], speed=path.speed, steps_per_cycle=600, method="rk8", backend="numpy"
    )
    assert np.allclose(batch.end_of_cycle[0, 0], exact, atol=1e-8)


# --- corners = true: straight segments, slerped orientation ----------------------------


def segments() -> SegmentLoop:
    return SegmentLoop.for_arm(panda(), Q0, POSITIONS, rotations=ROTATIONS, speed=0.1)


def test_segments_pass_through_the_waypoint_poses_at_their_corners() -> None:
    arm, path = panda(), segments()
    T0 = arm.pose(Q0)
    assert path.n_pieces == 4 and path.period == pytest.approx(path.length / 0.1)
    hold = np.zeros(3)
    turns = np.concatenate([[np.zeros(3)], ROTATIONS, [np.zeros(3)]])
    R_expected = rotation_matrix(turns) @ T0[:3, :3]
    for index in range(path.n_pieces):  # both ends of every piece, by its own formula
        for end, corner in (
            (path.breakpoints[index], index),
            (path.breakpoints[index + 1], index + 1),
        ):
            x = path.task_value(end, hold, piece=index)
            assert np.allclose(rotation_matrix(x[3:]), R_expected[corner], atol=1e-13)
            assert np.allclose(x[:3], path.corners[corner], atol=1e-14)


def test_segment_twist_matches_finite_differences_and_is_constant_per_segment() -> None:
    path = segments()
    hold = np.zeros(3)
    for index in range(path.n_pieces):
        a, b = path.breakpoints[index], path.breakpoints[index + 1]
        s = np.linspace(a, b, 5)[1:-1]
        h = 1e-6 * (b - a)
        xdot = path.task_velocity(s, 0.1, 6, piece=index)
        ahead = path.task_value(s + h, hold, piece=index)
        behind = path.task_value(s - h, hold, piece=index)
        dt = 2 * h / 0.1
        omega = rotation_vector(
            rotation_matrix(ahead[:, 3:]) @ np.swapaxes(rotation_matrix(behind[:, 3:]), -1, -2)
        )
        assert np.allclose(xdot[:, :3], (ahead[:, :3] - behind[:, :3]) / dt, atol=1e-9)
        assert np.allclose(xdot[:, 3:], omega / dt, atol=1e-8)
        assert np.allclose(np.linalg.norm(xdot[:, :3], axis=-1), 0.1)
        assert np.allclose(xdot, xdot[0])


def test_segments_close_for_a_repeatable_control() -> None:
    arm, path = panda(), segments()
    hold = simulate(make_inverse("augmented", arm, h="q3"), path, Q0, speed=path.speed)
    pinv = simulate(make_inverse("pseudoinverse", arm), path, Q0, speed=path.speed)
    assert hold.drift[0] < 1e-10 and pinv.drift[0] > 1e-2
    assert hold.max_tracking_error < 1e-10


def test_corners_must_be_a_boolean(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "bad.toml"
    file.write_text(SEAM.read_text().replace("speed = 0.1", 'corners = "yes"\nspeed = 0.1', 1))
    assert main(["run", str(file), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err.strip()
    assert "[path].corners" in err and len(err.splitlines()) == 1
