"""Figures: the files each front door writes, the level-set solver, input checks, laziness."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
import sympy as sp

from repik._symbolic import joint_symbols
from repik.errors import InputError
from repik.inverses import AugmentedInverse, NullSpaceInverse, Pseudoinverse
from repik.manipulators import PlanarChain, ppr_arm
from repik.report._level_set import level_set
from repik.report._style import DPI, format_angle, pretty
from repik.report.figures_paper import paper_figures
from repik.report.figures_run import run_figures
from repik.scalar import ScalarFunction
from repik.simulation import Circle, SimulationResult, paper_square, simulate

PAPER_NAMES = [
    "fig2_path",
    "fig3_joint_space_3d",
    "fig4_orthogonal_views",
    "fig5_theta3",
    "fig6_joint_speed",
    "fig7_drift_per_cycle",
]
RUN_NAMES = [
    "joints_along_path",
    "drift_per_cycle",
    "tracking_error",
    "task_space_path",
    "measures_per_cycle",
    "margins_along_path",
]
Controls = dict[str, tuple[str, SimulationResult]]


def method1_h() -> ScalarFunction:
    """The stable surface of ``w = (sin θ₃/√2, 0)``: ``d₂ − 2 log(sec θ₃ + tan θ₃) + sin θ₃``."""
    _, q2, q3 = joint_symbols(3)
    return ScalarFunction(q2 - 2 * sp.log(sp.sec(q3) + sp.tan(q3)) + sp.sin(q3), 3)


def method1_inverse() -> NullSpaceInverse:
    q3 = joint_symbols(3)[2]
    w = sp.Matrix([sp.sin(q3) / sp.sqrt(2), 0])
    return NullSpaceInverse(ppr_arm(), w, stable_surface=method1_h())


def _run(inverse: object, path: object, q0: object, cycles: int = 2) -> SimulationResult:
    return simulate(inverse, path, q0, cycles=cycles, samples_per_segment=12, rtol=1e-9, atol=1e-9)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def paper_controls() -> Controls:
    arm, path, q0 = ppr_arm(), paper_square(), np.zeros(3)
    return {
        "pseudoinverse": ("Pseudoinverse", _run(Pseudoinverse(arm), path, q0)),
        "optimal_repeatable": ("Optimal repeatable (method 1)", _run(method1_inverse(), path, q0)),
        "direct": (
            "Approximate optimal (direct method)",
            _run(AugmentedInverse(arm, gradient=[0, -0.9, 1]), path, q0),
        ),
    }


@pytest.fixture(scope="module")
def rrrr_controls() -> Controls:
    """A 4R arm (r = 2) on a small circle: any n, any keys."""
    arm, q0 = PlanarChain("RRRR", [1, 1, 1, 0.5]), np.array([0.3, 0.8, 0.6, 0.4])
    p0 = arm.fk(q0)[:2]
    path = Circle(p0 - 0.3 * p0 / np.linalg.norm(p0), p0)
    augmented = AugmentedInverse(arm, gradient=[[0, 0, 1, 0], [0, 0, 0, 1]])
    return {
        "pinv": ("Pseudoinverse", _run(Pseudoinverse(arm), path, q0)),
        "aug": ("Augmented", _run(augmented, path, q0)),
    }


def check_written(files: list[Path], out_dir: Path, names: list[str]) -> None:
    """PNG then SVG per name, non-empty, the PNG readable and as large as the SVG at DPI."""
    assert files == [out_dir / f"{n}.{ext}" for n in names for ext in ("png", "svg")]
    for png, svg in zip(files[::2], files[1::2], strict=True):
        assert png.stat().st_size > 1000 and svg.stat().st_size > 1000
        image = mpimg.imread(png)
        header = svg.read_text()[:2000]
        size = re.search(r'width="([\d.]+)pt" height="([\d.]+)pt"', header)
        assert size is not None
        width, height = (float(v) for v in size.groups())
        assert image.shape[:2] == (round(height * DPI / 72), round(width * DPI / 72))
        assert image.shape[1] >= 600 and image.ndim == 3


class TestPaperFigures:
    def test_writes_every_figure(self, paper_controls: Controls, tmp_path: Path) -> None:
        files = paper_figures(paper_controls, tmp_path / "new" / "dir")
        check_written(files, tmp_path / "new" / "dir", PAPER_NAMES)

    def test_the_worker_process_draws_the_same_bytes(
        self, paper_controls: Controls, tmp_path: Path
    ) -> None:
        """Half the figures come from a forked worker: each file is the one drawn here."""
        worker = paper_figures(paper_controls, tmp_path / "worker", parallel=True)
        here = paper_figures(paper_controls, tmp_path / "here", parallel=False)
        assert [f.name for f in worker] == [f.name for f in here]
        for a, b in zip(worker, here, strict=True):
            assert a.read_bytes() == b.read_bytes(), a.name

    def test_without_region_and_a_subset_of_controls(
        self, paper_controls: Controls, tmp_path: Path
    ) -> None:
        subset = {k: paper_controls[k] for k in ("direct", "pseudoinverse")}
        check_written(paper_figures(subset, tmp_path, region=None), tmp_path, PAPER_NAMES)

    @pytest.mark.parametrize("region", [(0.3, 0.1), (0.0, np.inf), "ab", (1.0,)])
    def test_bad_region(self, paper_controls: Controls, tmp_path: Path, region: object) -> None:
        with pytest.raises(InputError, match="region"):
            paper_figures(paper_controls, tmp_path, region=region)  # type: ignore[arg-type]

    def test_other_arm_is_refused(self, rrrr_controls: Controls, tmp_path: Path) -> None:
        with pytest.raises(InputError, match="PPR"):
            paper_figures(rrrr_controls, tmp_path)

    def test_other_path_is_refused(self, paper_controls: Controls, tmp_path: Path) -> None:
        cw = _run(Pseudoinverse(ppr_arm()), paper_square("cw"), np.zeros(3), cycles=1)
        mixed = {**paper_controls, "cw": ("Clockwise", cw)}
        with pytest.raises(InputError, match="another path"):
            paper_figures(mixed, tmp_path)


class TestRunFigures:
    def test_paper_arm(self, paper_controls: Controls, tmp_path: Path) -> None:
        files = run_figures(
            paper_controls, tmp_path, joint_names=("d1", "d2", "theta3"), task_names=("x", "y")
        )
        check_written(files, tmp_path, RUN_NAMES)

    def test_four_joints_two_redundant(self, rrrr_controls: Controls, tmp_path: Path) -> None:
        names = ("q1", "q2", "q3", "q4")
        files = run_figures(rrrr_controls, tmp_path, joint_names=names, task_names=("x", "y"))
        check_written(files, tmp_path, RUN_NAMES)

    @pytest.mark.parametrize(
        ("joints", "tasks"),
        [(("a", "b"), ("x", "y")), (("a", "b", "c"), "xy"), (("a", "b", "c"), ("x", 1))],
    )
    def test_bad_names(
        self, paper_controls: Controls, tmp_path: Path, joints: object, tasks: object
    ) -> None:
        with pytest.raises(InputError, match="names"):
            run_figures(paper_controls, tmp_path, joint_names=joints, task_names=tasks)  # type: ignore[arg-type]


@pytest.mark.parametrize("draw", ["paper", "run"])
class TestBadInput:
    @staticmethod
    def call(draw: str, controls: object, out_dir: object) -> None:
        if draw == "paper":
            paper_figures(controls, out_dir)  # type: ignore[arg-type]
        else:
            run_figures(controls, out_dir, joint_names=("a", "b", "c"), task_names=("x", "y"))  # type: ignore[arg-type]

    def test_empty_controls(self, draw: str, tmp_path: Path) -> None:
        with pytest.raises(InputError, match="non-empty mapping"):
            self.call(draw, {}, tmp_path)

    def test_out_dir_is_a_file(self, draw: str, paper_controls: Controls, tmp_path: Path) -> None:
        file = tmp_path / "taken"
        file.write_text("not a folder")
        with pytest.raises(InputError, match="not a directory"):
            self.call(draw, paper_controls, file)

    @pytest.mark.parametrize(
        "make",
        [
            lambda r: [("a", r)],
            lambda r: {"a": "label"},
            lambda r: {"a": ("label", 3.0)},
            lambda r: {"a": (1, r)},
            lambda r: {"a": ("label", r, "extra")},
        ],
        ids=["list", "no-pair", "no-result", "bad-label", "triple"],
    )
    def test_malformed_controls(
        self,
        draw: str,
        make: Callable[[SimulationResult], object],
        paper_controls: Controls,
        tmp_path: Path,
    ) -> None:
        with pytest.raises(InputError, match="controls"):
            self.call(draw, make(paper_controls["direct"][1]), tmp_path)


class TestLevelSet:
    """Points of the computed surfaces satisfy h(q) = h(q₀), checked by an independent lambdify."""

    @staticmethod
    def h_numeric(h: ScalarFunction) -> object:
        return sp.lambdify(joint_symbols(3), h.expr, modules="numpy")

    @pytest.mark.parametrize(
        ("h", "q0", "axis"),
        [
            (method1_h(), np.zeros(3), 1),
            (method1_h(), np.array([0.4, -0.3, 0.7]), 2),  # ∂h/∂θ₃ = −2 sec θ₃ + cos θ₃ dominates
            (ScalarFunction.linear([0, -0.9, 1]), np.zeros(3), 2),
            (
                ScalarFunction(sp.Symbol("q1", real=True) ** 2 + sp.Symbol("q3", real=True), 3),
                np.array([1.0, 0, 0]),
                0,
            ),
        ],
        ids=["method1-d2", "method1-theta3", "direct-plane", "parabola"],
    )
    def test_points_are_on_the_level_set(
        self, h: ScalarFunction, q0: np.ndarray, axis: int
    ) -> None:
        lower, upper = np.array([-1.0, -1.0, -1.2]), np.array([4.0, 4.0, 3.0])
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            surface = level_set(h, q0, lower, upper, grid=30)
        assert surface.axis == axis
        points = surface.points[surface.valid]
        assert len(points) > 100
        assert np.all((points >= lower) & (points <= upper))
        f = self.h_numeric(h)
        residual = np.abs(f(*points.T) - f(*q0))  # type: ignore[operator]
        assert residual.max() <= 1e-8

    def test_pole_is_masked_and_only_the_leaf_through_q0_is_kept(self) -> None:
        """θ₃ ∈ [−1, 8]: method 1's leaves repeat past the vertical leaves cos θ₃ = 0."""
        h = method1_h()
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            surface = level_set(h, np.zeros(3), [-1.0, -3.0, -1.0], [4.0, 3.0, 8.0], grid=40)
        theta = surface.points[surface.valid][:, 2]
        assert len(theta) > 100 and np.all(np.abs(theta) < np.pi / 2)
        assert not surface.valid.all()

    def test_degenerate_input(self) -> None:
        with pytest.raises(InputError):
            level_set(ScalarFunction.linear([0, 0, 1]), np.zeros(3), np.ones(3), np.zeros(3))
        q1 = joint_symbols(3)[0]
        with pytest.raises(InputError, match="regular level set"):
            level_set(ScalarFunction(q1**2, 3), np.zeros(3), -np.ones(3), np.ones(3))


class TestLabels:
    def test_pretty_names(self) -> None:
        assert [pretty(n) for n in ("d1", "theta3", "q12", "x", "phi")] == [
            "d₁",
            "θ₃",
            "q₁₂",
            "x",
            "φ",
        ]

    def test_angles(self) -> None:
        assert format_angle(-np.pi / 12) == "−π/12"
        assert format_angle(3 * np.pi / 4) == "3π/4"
        assert format_angle(np.pi) == "π"
        assert format_angle(0.3) == "0.3"


def test_import_is_lazy_and_drawing_never_loads_pyplot(tmp_path: Path) -> None:
    """Importing the figure modules loads no matplotlib; drawing loads no pyplot (no GUI)."""
    code = (
        "import sys\n"
        "import repik.report.figures_paper, repik.report.figures_run\n"
        "print('matplotlib' in sys.modules)\n"
        "from repik.report._style import new_figure, save\n"
        "fig = new_figure(2, 2); fig.add_subplot().plot([0, 1])\n"
        f"save(fig, __import__('pathlib').Path({str(tmp_path)!r}), 'x')\n"
        "print('matplotlib.pyplot' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_a_spatial_pose_task_gets_the_tool_path_with_its_frames(tmp_path: Path) -> None:
    from repik.manipulators import panda
    from repik.report._style import check_controls
    from repik.report.figures_tool_path import FRAMES, has_tool_frames, tool_path_figure

    arm = panda()
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    p0 = arm.fk(q0)[:3]
    circle = Circle(center=p0 + np.array([-0.05, 0.0, 0.0]), start=p0, normal=[0.0, 0.0, 1.0])
    run = simulate(Pseudoinverse(arm), circle, q0, speed=0.1, samples_per_segment=48)
    entries = check_controls({"pinv": ("pinv", run)})
    assert has_tool_frames(entries)
    fig = tool_path_figure(entries, arm.task_names)
    (ax,) = fig.axes
    arrows = [c for c in ax.collections if c.__class__.__name__ == "Line3DCollection"]
    assert len(arrows) == 3  # x, y and z axes of the tool
    # each x arrow's shaft joins a sampled tip position p to p + c·(the tool's x axis)
    tips, poses = np.asarray(arm.fk(run.q)[:, :3]), arm.pose(run.q)
    for shaft in arrows[0]._segments3d[:FRAMES]:
        ends = np.asarray(shaft)[[0, -1]]
        gaps = np.linalg.norm(tips[None] - ends[:, None], axis=-1)  # (2, samples)
        which = int(np.argmin(gaps.min(axis=1)))
        tail, head, k = ends[which], ends[1 - which], int(np.argmin(gaps[which]))
        assert np.linalg.norm(tips[k] - tail) < 1e-12
        direction = (head - tail) / np.linalg.norm(head - tail)
        np.testing.assert_allclose(direction, poses[k, :3, 0], atol=1e-9)
    files = run_figures(
        {"pinv": ("pinv", run)}, tmp_path, joint_names=arm.joint_names, task_names=arm.task_names
    )
    assert {"tool_path_3d.png", "tool_path_3d.svg"} <= {f.name for f in files}
    planar = PlanarChain("RRR", [1.0, 1.0, 1.0])
    flat = simulate(
        Pseudoinverse(planar),
        Circle(center=[0.6, 1.7], start=planar.fk(np.array([0.2, 1.0, 0.8]))),
        np.array([0.2, 1.0, 0.8]),
    )
    assert not has_tool_frames(check_controls({"p": ("p", flat)}))
