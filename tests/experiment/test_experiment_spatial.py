"""Experiment files for spatial arms: the Panda example, URDF and DH robots, 3-D paths.

The Panda example is run in full (5 cycles of DOP853 at 1e-12, a few seconds): the
pseudoinverse drifts further every cycle while the augmented inverse ``h = q3``
returns to round-off, and the Lie bracket test agrees with both.
"""

from __future__ import annotations

import importlib.metadata
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from repik.experiment import (
    ExperimentError,
    ExperimentResult,
    load_experiment,
    parse_experiment,
    run_experiment,
)
from repik.inverses.base import kinematic_margin
from repik.manipulators import PlanarChain
from repik.manipulators.builtin import panda
from repik.manipulators.dh import dh_chain
from repik.manipulators.spatial import SerialChain
from repik.manipulators.tasks import rotation_angle
from repik.simulation import Circle, Polygon

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PANDA_CIRCLE = EXAMPLES / "panda_circle.toml"
THREE_LINK = EXAMPLES / "three_link_circle.toml"


@pytest.fixture(scope="module")
def panda_circle() -> ExperimentResult:
    return run_experiment(load_experiment(PANDA_CIRCLE))


# --- the Panda example ---------------------------------------------------------------------------


def test_panda_example_builds_what_it_says() -> None:
    experiment = load_experiment(PANDA_CIRCLE)
    arm = experiment.manipulator
    assert isinstance(arm, SerialChain) and arm.name == "panda"
    assert (arm.n, arm.m, arm.position_dim) == (7, 6, 3)
    np.testing.assert_array_equal(experiment.q0, [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    assert np.all((experiment.q0 >= arm.lower) & (experiment.q0 <= arm.upper))
    path = experiment.path
    assert isinstance(path, Circle) and path.dim == 3
    assert path.radius == pytest.approx(0.1, abs=1e-12)
    points = path.position(np.linspace(0.0, path.length, 50))
    np.testing.assert_allclose(points[:, 2], arm.fk(experiment.q0)[2], rtol=0, atol=1e-15)
    # counterclockwise about +z: the flange first moves in +y from the start
    assert path.tangent(0.0)[1] == pytest.approx(1.0)
    assert [c.name for c in experiment.controls] == ["pinv", "hold-q3"]
    assert experiment.cycles == 5


def test_panda_pseudoinverse_drifts_every_cycle_and_h_q3_returns(
    panda_circle: ExperimentResult,
) -> None:
    pinv, held = panda_circle.control("pinv"), panda_circle.control("hold-q3")
    drift = pinv.simulation.drift
    assert drift[0] > 1e-4 and np.all(np.diff(drift) > 1e-4)  # further every cycle
    assert held.simulation.drift.max() <= 1e-9
    assert pinv.lbc_residual > 1e-3 and held.lbc_residual < 1e-9
    arm = panda_circle.experiment.manipulator
    assert isinstance(arm, SerialChain)
    R0 = arm.pose(panda_circle.experiment.q0)[:3, :3]
    for result in panda_circle.controls:
        sim = result.simulation
        assert sim.max_tracking_error <= 1e-8
        assert rotation_angle(R0, arm.pose(sim.q)[:, :3, :3]).max() <= 1e-9  # orientation held
    np.testing.assert_allclose(held.simulation.q[:, 2], 0.0, rtol=0, atol=1e-9)


def test_panda_example_stays_within_limits_and_clear_of_singularities(
    panda_circle: ExperimentResult,
) -> None:
    """The margins quoted in the example file's comment."""
    arm = panda_circle.experiment.manipulator
    assert isinstance(arm, SerialChain)
    for result in panda_circle.controls:
        q = result.simulation.q
        assert np.all((q >= arm.lower) & (q <= arm.upper)), result.name
        assert kinematic_margin(arm.jacobian(q)).min() > 0.09
    held = panda_circle.control("hold-q3").simulation
    alg = held.inverse.algorithmic_margin(held.q)
    assert alg is not None and alg.min() > 0.45


# --- more spatial robots -------------------------------------------------------------------------

PANDA_POSITION = """
[robot]
kind = "panda"
task = "position"

[start]
q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]

[path]
kind = "polygon"
vertices = [[0.373724040111762, 0.05, 0.565513206152051],
            [0.373724040111762, -0.05, 0.465513206152051]]
cycles = 2

[[control]]
name = "pinv"
inverse = "pseudoinverse"

[[control]]
name = "wrist"
inverse = "augmented"
h = ["q3", "q5", "q6", "q7"]
"""


def test_a_position_task_has_four_redundant_degrees_and_a_3d_polygon() -> None:
    result = run_experiment(parse_experiment(tomllib.loads(PANDA_POSITION)))
    experiment = result.experiment
    assert experiment.manipulator.r == 4
    assert isinstance(experiment.path, Polygon) and experiment.path.dim == 3
    pinv, wrist = result.controls
    assert pinv.simulation.drift.min() > 1e-3 and pinv.lbc_residual > 1e-3
    assert wrist.simulation.drift.max() <= 1e-9 and wrist.lbc_residual <= 1e-9
    assert max(c.simulation.max_tracking_error for c in result.controls) <= 1e-8


RRRR = """
[robot]
kind = "planar"
joints = "RRRR"
lengths = [1.0, 1.0, 1.0, 1.0]

[start]
q = [0.2, 1.0, 0.8, 0.5]

[path]
kind = "circle"
center = [-0.374866119776161, 2.63847798769193]
cycles = 3

[[control]]
name = "pinv"
inverse = "pseudoinverse"

[[control]]
name = "q12-q4"
inverse = "augmented"
h = ["q1 + q2", "q4"]

[[control]]
name = "q2-q4"
inverse = "augmented"
h = ["q2", "q4"]
"""


def test_planar_4r_with_two_redundant_degrees_closes_with_two_functions() -> None:
    result = run_experiment(parse_experiment(tomllib.loads(RRRR)))
    assert result.experiment.manipulator.r == 2
    pinv, *augmented = result.controls
    assert np.all(np.diff(pinv.simulation.drift) > 1e-3) and pinv.lbc_residual > 1e-3
    for control in augmented:
        assert control.simulation.drift.max() <= 1e-9, control.name
        assert control.lbc_residual <= 1e-9 and control.simulation.max_tracking_error <= 1e-8


DH = """
[robot]
kind = "dh"
convention = "modified"
joints = "RRRRRRR"
table = [[0.0, 0.0, 0.333, 0.0], [0.0, -1.5707963267948966, 0.0, 0.0],
         [0.0, 1.5707963267948966, 0.316, 0.0], [0.0825, 1.5707963267948966, 0.0, 0.0],
         [-0.0825, -1.5707963267948966, 0.384, 0.0], [0.0, 1.5707963267948966, 0.0, 0.0],
         [0.088, 1.5707963267948966, 0.0, 0.0]]
offsets = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1]
task = ["x", "y", "z", "wx", "wy"]

[start]
q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.685]

[path]
kind = "circle"
center = [0.288, 0.0, 0.5]
normal = [0.0, 1.0, 0.0]

[[control]]
name = "pinv"
inverse = "pseudoinverse"
"""


def test_a_dh_robot_is_the_dh_chain_of_its_table() -> None:
    data = tomllib.loads(DH)
    p0 = _flange_free_panda_position(data["start"]["q"])
    data["path"]["center"] = [p0[0] - 0.1, p0[1], p0[2]]  # the xz-plane through the start
    experiment = parse_experiment(data)
    arm = experiment.manipulator
    robot = data["robot"]
    expected = dh_chain(
        robot["table"], convention="modified", offsets=robot["offsets"], task=robot["task"]
    )
    assert arm.task_names == ("x", "y", "z", "wx", "wy") and arm.r == 2
    q = np.random.default_rng(0).uniform(-1.0, 1.0, (5, 7))
    np.testing.assert_allclose(arm.fk(q), expected.fk(q), rtol=0, atol=1e-15)
    assert isinstance(experiment.path, Circle) and experiment.path.dim == 3
    robot["flip"] = [True] + [False] * 6  # joint 1 reversed: −q1
    flipped = parse_experiment(data).manipulator
    start = np.array(data["start"]["q"])
    np.testing.assert_allclose(flipped.fk(q * [-1, 1, 1, 1, 1, 1, 1]), arm.fk(q), atol=1e-15)
    assert np.allclose(flipped.fk(start), arm.fk(start))  # q1 = 0 at the start


def _flange_free_panda_position(q: list[float]) -> np.ndarray:
    chain = dh_chain(tomllib.loads(DH)["robot"]["table"], convention="modified", task="position")
    shifted = np.array(q) + np.array([0, 0, 0, 0, 0, 0, 0.1])
    return chain.fk(shifted)


def test_iiwa14_takes_a_task() -> None:
    text = PANDA_POSITION.replace('kind = "panda"', 'kind = "iiwa14"')
    text = text.replace("-2.2, 0.0, 2.0, 0.785", "-1.2, 0.0, 1.0, 0.0")
    data = tomllib.loads(text)
    arm = parse_experiment(_with_polygon_at_start(data)).manipulator
    assert isinstance(arm, SerialChain) and arm.name == "iiwa14" and arm.r == 4


def _with_polygon_at_start(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with its polygon moved to start at the arm's f(q0)."""
    from repik.experiment.fields import Table
    from repik.experiment.robots import read_robot

    arm = read_robot(Table(data["robot"], "[robot]", "<dict>"))
    p0 = arm.fk(np.array(data["start"]["q"]))[:3]
    data["path"]["vertices"] = (p0 + np.array([[-0.1, 0.05, 0.05], [-0.1, -0.05, -0.05]])).tolist()
    return data


# --- URDF robots ---------------------------------------------------------------------------------

TOY_URDF = """<?xml version="1.0"?>
<robot name="toy3r">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tool"/>
  <link name="finger"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool"/>
    <origin xyz="1 0 0"/></joint>
  <joint name="finger_joint" type="prismatic"><parent link="l3"/><child link="finger"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/></joint>
</robot>
"""

URDF_EXPERIMENT = """
[robot]
kind = "urdf"
file = "robots/toy.urdf"
base = "base"
tip = "tool"
lock = { finger_joint = 0.02 }
task = ["x", "y"]

[start]
q = [0.2, 1.0, 0.8]

[path]
kind = "circle"
center = [0.6, 1.7]
cycles = 2

[[control]]
name = "pinv"
inverse = "pseudoinverse"

[[control]]
name = "keep-orientation"
inverse = "augmented"
h = "q1 + q2 + q3"
"""


@pytest.fixture
def toy_folder(tmp_path: Path) -> Path:
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "toy.urdf").write_text(TOY_URDF)
    (tmp_path / "toy.toml").write_text(URDF_EXPERIMENT)
    return tmp_path


def test_a_urdf_robot_is_read_relative_to_the_toml_file(
    toy_folder: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(toy_folder / "robots")  # not the TOML file's folder
    result = run_experiment(load_experiment(toy_folder / "toy.toml"))
    arm = result.experiment.manipulator
    assert isinstance(arm, SerialChain) and arm.joint_names == ("j1", "j2", "j3")
    assert arm.name == "toy3r" and arm.upper[2] == np.inf
    # The same arm as the planar 3R of the three-link example: the same drifts.
    planar = run_experiment(load_experiment(THREE_LINK).with_cycles(2))
    for name in ("pinv", "keep-orientation"):
        np.testing.assert_allclose(
            result.control(name).simulation.drift,
            planar.control(name).simulation.drift,
            rtol=1e-6,
            atol=1e-11,
        )
    assert isinstance(planar.experiment.manipulator, PlanarChain)
    # without base, the chain starts at the file's root link, "base"
    (toy_folder / "rooted.toml").write_text(URDF_EXPERIMENT.replace('base = "base"\n', ""))
    rooted = load_experiment(toy_folder / "rooted.toml").manipulator
    q = np.array([0.2, 1.0, 0.8])
    np.testing.assert_array_equal(rooted.fk(q), arm.fk(q))


def test_the_urdf_panda_runs_like_the_built_in_one(tmp_path: Path) -> None:
    files = importlib.metadata.files("example-robot-data") or []  # a test extra: required
    urdf = next(Path(str(f.locate())) for f in files if str(f).endswith("/panda.urdf"))
    data = tomllib.loads(PANDA_CIRCLE.read_text())
    data["robot"] = {
        "kind": "urdf",
        "file": str(urdf),
        "base": "panda_link0",
        "tip": "panda_link8",
        "lock": {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
    }
    experiment = parse_experiment(data, folder=tmp_path).with_cycles(1)
    arm = experiment.manipulator
    assert arm.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    q = np.random.default_rng(0).uniform(-1.0, 0.0, (10, 7))
    np.testing.assert_allclose(arm.jacobian(q), panda().jacobian(q), rtol=0, atol=1e-12)
    pinv = run_experiment(experiment).control("pinv").simulation.drift[0]
    built_in = load_experiment(PANDA_CIRCLE).with_cycles(1)
    assert pinv == pytest.approx(run_experiment(built_in).control("pinv").simulation.drift[0])


# --- bad files -----------------------------------------------------------------------------------

PANDA_TEXT = PANDA_CIRCLE.read_text()
CENTER = "center = [0.373724040111762, 0.0, 0.515513206152051]"
NORMAL = "normal = [0.0, 0.0, 1.0]"
PANDA_KIND = 'kind = "panda"\ntask = "pose"'
START_Q = "q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]"
DH_TASK = 'task = ["x", "y", "z", "wx", "wy"]'
ROW5 = "[-0.0825, -1.5707963267948966, 0.384, 0.0], "
DH_SIX = (
    DH.replace(ROW5, "")
    .replace('joints = "RRRRRRR"', 'joints = "RRRRRR"')
    .replace("offsets = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1]\n", "")
)


def _edit(base: str, old: str, new: str) -> str:
    assert base.count(old) == 1, old
    return base.replace(old, new)


def _case(base: str, old: str, new: str, key: str, *also: str) -> Any:
    change = new.splitlines()[-1] if new else f"without {old.splitlines()[0]}"
    return pytest.param(_edit(base, old, new), key, also, id=f"{key} {change}"[:70])


def _urdf(old: str, new: str, key: str, *also: str) -> Any:
    return _case(URDF_EXPERIMENT, old, new, key, *also)


BAD = [
    # built-ins and tasks
    _case(
        PANDA_TEXT,
        PANDA_KIND,
        'kind = "franka"',
        "[robot].kind",
        "valid choices: planar, ppr, urdf, dh, panda, iiwa14",
    ),
    _case(
        PANDA_TEXT,
        PANDA_KIND,
        PANDA_KIND + '\njoints = "RRRRRRR"',
        "[robot].joints",
        "for a panda robot",
        "valid keys: kind, limits, task, velocity_limits",
    ),
    _case(
        PANDA_TEXT,
        'task = "pose"',
        'task = "orientation"',
        "[robot].task",
        "valid choices: pose, position",
    ),
    _case(PANDA_TEXT, 'task = "pose"', 'task = ["x", "y", "q"]', "[robot].task", "components"),
    _case(PANDA_TEXT, 'task = "pose"', 'task = ["y", "x", "z"]', "[robot].task", "in the order"),
    _case(PANDA_TEXT, 'task = "pose"', "task = 6", "[robot].task", "must be 'pose' or"),
    _case(PANDA_TEXT, 'task = "pose"', "task = []", "[robot].task", "must be 'pose' or"),
    _case(
        PANDA_TEXT,
        'task = "pose"',
        'task = ["z", "wx", "wy", "wz"]',
        "[robot].task",
        "selects 1 position component(s)",
    ),
    _case(
        DH,
        'joints = "RRRRRRR"',
        'joints = "RRRRRR"',
        "[robot].table",
        "6 rows",
        "got shape (7, 4)",
    ),
    _case(DH, ROW5, "", "[robot].table", "7 rows"),
    _case(
        _edit(DH, ROW5, ""),
        'joints = "RRRRRRR"',
        'joints = "RRRRRR"',
        "[robot].offsets",
        "6 numbers",
    ),
    _case(DH_SIX, DH_TASK, 'task = "pose"', "[robot].task", "not redundant"),
    _case(
        DH,
        'convention = "modified"',
        'convention = "craig"',
        "[robot].convention",
        "valid choices: modified, standard",
    ),
    _case(DH, 'convention = "modified"\n', "", "[robot].convention", "missing required key"),
    _case(DH, 'joints = "RRRRRRR"', 'joints = "RRRRRRX"', "[robot].joints", "'R' or 'P'"),
    _case(DH, "[0.0, 0.0, 0.333, 0.0]", "[0.0, 0.0, 0.333]", "[robot].table"),
    _case(DH, "[0.0, 0.0, 0.333, 0.0]", '[0.0, 0.0, "a", 0.0]', "[robot].table", "numbers"),
    _case(DH, DH_TASK, DH_TASK + "\nlimits = []", "[robot].limits", "rows [lower, upper]"),
    _case(DH, DH_TASK, DH_TASK + "\nflip = [true]", "[robot].flip", "must be 7 booleans"),
    # [start] and 3-D paths
    _case(
        PANDA_TEXT,
        START_Q,
        "q = [0.0, -0.3, 0.0, 0.1, 0.0, 2.0, 0.785]",
        "[start].q",
        "q4 = 0.1 is outside its joint limits [-3.0718, -0.0698]",
    ),
    _case(PANDA_TEXT, START_Q, "q = [0.0, -0.3, 0.0]", "[start].q", "7 numbers"),
    _case(PANDA_TEXT, CENTER, "center = [0.37, 0.0]", "[path].center", "3 numbers"),
    _case(PANDA_TEXT, NORMAL + "\n", "", "[path].normal", "missing required key"),
    _case(PANDA_TEXT, NORMAL, "normal = [0, 0]", "[path].normal", "3 numbers"),
    _case(PANDA_TEXT, NORMAL, "normal = [0, 0, 0]", "[path].normal", "nonzero"),
    _case(
        PANDA_TEXT,
        NORMAL,
        "normal = [1.0, 0.0, 0.0]",
        "[path].normal",
        "is not ⊥ start − centre",
    ),
    _case(
        PANDA_TEXT,
        CENTER,
        "center = [0.37, 0.0, 0.5]",
        "[path].normal",
        "lies 0.0155 m off the plane",
        "center = (0.37, 0, 0.515513206152)",
    ),
    _case(
        THREE_LINK.read_text(),
        "center = [0.6, 1.7]",
        "center = [0.6, 1.7]\nnormal = [0, 0, 1]",
        "[path].normal",
        "only for 3-D paths",
    ),
    _case(
        PANDA_TEXT,
        "0.515513206152051]    # m, checked against f(q)",
        "0.5155]",
        "[path].start",
        "distance",
    ),
    _case(
        PANDA_POSITION,
        "[0.373724040111762, -0.05, 0.465513206152051]",
        "[0.37, -0.05]",
        "[path].vertices",
    ),
    _case(
        PANDA_POSITION,
        "vertices = [[0.373724040111762, 0.05, 0.565513206152051],\n"
        "            [0.373724040111762, -0.05, 0.465513206152051]]",
        "vertices = [[0.3, 0.0]]",
        "[path].vertices",
        "[x, y, z] points",
    ),
    _case(
        PANDA_POSITION,
        "[[0.373724040111762, 0.05, 0.565513206152051],\n"
        "            [0.373724040111762, -0.05, 0.465513206152051]]",
        "[[0.373724040111762, 0.0, 0.515513206152051], [0.273724040111762, 0.0, "
        "0.515513206152051]]",
        "[path].vertices",
        "one line",
    ),
    _case(
        PANDA_POSITION, 'h = ["q3", "q5", "q6", "q7"]', 'h = ["q3", "q5"]', "control[2].h", "r = 4"
    ),
    _case(
        PANDA_POSITION,
        'h = ["q3", "q5", "q6", "q7"]',
        'h = ["q1", "q3", "q5", "q7"]',
        "control[2].h",
        "algorithmic singularity at the start",
    ),
]


@pytest.mark.parametrize(("text", "key", "also"), BAD)
def test_bad_spatial_files_name_the_key_in_one_line(
    text: str, key: str, also: tuple[str, ...]
) -> None:
    _expect(tomllib.loads(text), key, also, None)


URDF_BAD = [
    _urdf('file = "robots/toy.urdf"', 'file = "robots/nope.urdf"', "[robot].file", "cannot read"),
    _urdf('file = "robots/toy.urdf"\n', "", "[robot].file", "missing required key"),
    _urdf('file = "robots/toy.urdf"', 'file = "robots/evil.urdf"', "[robot].file", "refused"),
    _urdf('file = "robots/toy.urdf"', 'file = "robots/bad.urdf"', "[robot].file", "malformed"),
    _urdf('base = "base"', 'base = "world"', "[robot].base", "no base link 'world'; links: base"),
    _urdf('tip = "tool"', 'tip = "hand"', "[robot].tip", "no tip link 'hand'"),
    _urdf('tip = "tool"', 'tip = "base"', "[robot].tip", "same link"),
    _urdf('base = "base"', 'base = "finger"', "[robot].tip", "not a chain from base to tip"),
    _urdf("finger_joint = 0.02", "thumb = 0.02", "[robot].lock", "no joint 'thumb'; joints: j1"),
    _urdf("finger_joint = 0.02", "finger_joint = 0.5", "[robot].lock", "outside its limits"),
    _urdf("finger_joint = 0.02", "tool_joint = 0.0", "[robot].lock", "'tool_joint' is fixed"),
    _urdf("lock = { finger_joint = 0.02 }", "lock = 0.02", "[robot].lock", "must be a table"),
    _urdf("finger_joint = 0.02", 'finger_joint = "0"', "[robot].lock", "must be a table"),
    _urdf("lock = { finger_joint = 0.02 }", "lock = { j1 = 0.2 }", "[robot].task", "redundant"),
    _urdf('task = ["x", "y"]', 'task = ["x", "y", "z"]', "[robot].task", "redundant"),
    _urdf(
        'task = ["x", "y"]',
        'task = ["x", "y"]\nconvention = "standard"',
        "[robot].convention",
        "for a urdf robot",
    ),
]


@pytest.mark.parametrize(("text", "key", "also"), URDF_BAD)
def test_bad_urdf_robots_name_the_key_in_one_line(
    toy_folder: Path, text: str, key: str, also: tuple[str, ...]
) -> None:
    robots = toy_folder / "robots"
    (robots / "evil.urdf").write_text(
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa">]>' + TOY_URDF.split("?>", 1)[1]
    )
    (robots / "bad.urdf").write_text(TOY_URDF.replace('<parent link="l1"/>', ""))
    _expect(tomllib.loads(text), key, also, toy_folder)


def _expect(data: dict[str, Any], key: str, also: tuple[str, ...], folder: Path | None) -> None:
    with pytest.raises(ExperimentError) as info:
        parse_experiment(data, "case.toml", folder=folder)
    message = str(info.value)
    assert message.startswith(f"case.toml: {key}: "), message
    assert info.value.key == key and "\n" not in message
    for fragment in also:
        assert fragment in message, message


def test_a_centre_nearly_in_the_plane_is_projected_when_asked() -> None:
    """The Panda circle's centre raised 1e-6 m off the horizontal plane through f(q0):
    refused as it is (the message names the fix), moved back onto the plane, with a note,
    under in_plane = "project"; 1 m off is too far to project."""
    text = PANDA_CIRCLE.read_text(encoding="utf-8")
    exact = parse_experiment(tomllib.loads(text))
    raised = text.replace(
        "center = [0.373724040111762, 0.0, 0.515513206152051]",
        "center = [0.373724040111762, 0.0, 0.515514206152051]",
    )
    with pytest.raises(ExperimentError, match=r'in_plane = "project"'):
        parse_experiment(tomllib.loads(raised))
    asked = 'normal = [0.0, 0.0, 1.0]\nin_plane = "project"'
    projected = parse_experiment(tomllib.loads(raised.replace("normal = [0.0, 0.0, 1.0]", asked)))
    np.testing.assert_allclose(projected.path.center, exact.path.center, rtol=0, atol=1e-15)
    (note,) = projected.notes
    assert note.startswith("[path].center moved 1e-06 m onto the circle's plane")
    far = raised.replace("0.515514206152051]", "1.515513206152051]")
    far = far.replace("normal = [0.0, 0.0, 1.0]", asked)
    with pytest.raises(ExperimentError, match="is not ⊥ start − centre"):
        parse_experiment(tomllib.loads(far))
