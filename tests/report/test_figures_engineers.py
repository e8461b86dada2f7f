"""Figures for engineers (issue 22): units on every axis, limit bands, singularity
margins, 3-D paths face-on, arm snapshots, legends and markers that stay legible."""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import numpy as np
import pytest

from repik.inverses import AugmentedInverse, Pseudoinverse
from repik.manipulators import PlanarChain, panda
from repik.report._style import check_controls
from repik.report.face_on import face_on
from repik.report.figures_joints import LIMIT_GID, joints_figure
from repik.report.figures_margins import margins_figure
from repik.report.figures_run import FIGURES, RunNames
from repik.report.figures_snapshots import SNAPSHOTS, arm_snapshots_figure, has_arm_skeleton
from repik.simulation import Circle, SimulationResult, simulate

UNIT = re.compile(r"\((?=[^()]*\b(?:rad|m|s|unitless|1)\b)[^()]*\)")
TILT = np.pi / 4  # the circle's normal (0, −sin, cos): 45° from z
RADIUS = 0.06


def labelled_axes(fig: Any) -> list[Any]:
    """The figure's axes, colourbars included, that carry an x or y label."""
    return [ax for ax in fig.axes if ax.get_xlabel() or ax.get_ylabel()]


def assert_units(fig: Any) -> None:
    """Every x and y label names a unit in parentheses (or 'cycle', a count)."""
    labels = [t for ax in labelled_axes(fig) for t in (ax.get_xlabel(), ax.get_ylabel()) if t]
    assert labels
    for label in labels:
        assert UNIT.search(label) or label.startswith(("cycle", "starts")), label


@pytest.fixture(scope="module")
def tilted() -> SimulationResult:
    """The Panda's position task on a circle tilted 45° about x (n = 7, m = 3)."""
    arm = panda("position")
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    p0 = arm.fk(q0)
    normal = [0.0, -np.sin(TILT), np.cos(TILT)]
    circle = Circle(center=p0 + np.array([-RADIUS, 0.0, 0.0]), start=p0, normal=normal)
    return simulate(Pseudoinverse(arm), circle, q0, speed=0.2, samples_per_segment=48)


@pytest.fixture(scope="module")
def planar() -> dict[str, tuple[str, SimulationResult]]:
    """A 4R arm on a small circle, one pseudoinverse and one augmented control."""
    arm, q0 = PlanarChain("RRRR", [1, 1, 1, 0.5]), np.array([0.3, 0.8, 0.6, 0.4])
    p0 = arm.fk(q0)[:2]
    path = Circle(p0 - 0.3 * p0 / np.linalg.norm(p0), p0)
    run = {"cycles": 2, "samples_per_segment": 12, "rtol": 1e-8, "atol": 1e-8}
    augmented = AugmentedInverse(arm, gradient=[[0, 0, 1, 0], [0, 0, 0, 1]])
    return {
        "pinv": ("Pseudoinverse", simulate(Pseudoinverse(arm), path, q0, **run)),
        "aug": ("Augmented", simulate(augmented, path, q0, **run)),
    }


def test_a_tilted_circle_is_drawn_round(tilted: SimulationResult) -> None:
    entries = check_controls({"pinv": ("pinv", tilted)})
    names = RunNames(tilted.inverse.manipulator.joint_names, ("x", "y", "z"))
    fig = FIGURES["task_space_path"](entries, names)
    (ax,) = fig.axes
    desired = next(line for line in ax.get_lines() if line.get_label() == "desired path")
    extent = np.ptp(np.asarray(desired.get_xydata()), axis=0)
    # Independent: a circle of radius ρ projected onto its own plane spans 2ρ both ways;
    # seen along z (the old view) it spans 2ρ by 2ρ cos 45°.
    np.testing.assert_allclose(extent, 2 * RADIUS, rtol=2e-3)
    points = tilted.path.position(np.linspace(0.0, tilted.path.length, 400))
    along_z = np.ptp(points[:, :2], axis=0)
    assert along_z.min() / along_z.max() == pytest.approx(np.cos(TILT), rel=2e-3)
    assert ax.get_aspect() == 1.0
    assert_units(fig)


def test_face_on_axes_are_orthonormal_and_in_the_plane() -> None:
    rng = np.random.default_rng(4)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    t = rng.uniform(0, 2 * np.pi, 50)
    points = 0.3 * (np.cos(t)[:, None] * a + np.sin(t)[:, None] * b) + [1.0, 2.0, 3.0]
    view = face_on(points, ("x", "y", "z"))
    np.testing.assert_allclose(view.axes @ view.axes.T, np.eye(2), atol=1e-12)
    assert view.normal is not None
    np.testing.assert_allclose(abs(view.normal @ normal), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(*view.axes), view.normal, atol=1e-12)
    projected = view.project(points - [1.0, 2.0, 3.0])  # about the centre
    np.testing.assert_allclose(np.linalg.norm(projected, axis=1), 0.3, rtol=1e-12)
    flat = face_on(np.c_[points[:, :2], np.full(50, 0.5)], ("x", "y", "z"))
    assert flat.labels == ("x (m)", "y (m)")


def test_the_skeleton_is_rigid_and_ends_at_the_tip(tilted: SimulationResult) -> None:
    arm = tilted.inverse.manipulator
    q = tilted.q[::40]
    bones = arm.skeleton(q)  # type: ignore[attr-defined]
    assert bones.shape == (len(q), arm.n + 2, 3)
    np.testing.assert_allclose(bones[:, -1], arm.fk(q), atol=1e-12)
    np.testing.assert_allclose(bones[:, 0], 0.0, atol=1e-15)
    lengths = np.linalg.norm(np.diff(bones, axis=1), axis=-1)  # revolute joints: rigid links
    np.testing.assert_allclose(lengths, np.broadcast_to(lengths[0], lengths.shape), atol=1e-12)


def test_arm_snapshots_show_the_arm_on_the_plane(tilted: SimulationResult) -> None:
    entries = check_controls({"pinv": ("pinv", tilted)})
    assert has_arm_skeleton(entries)
    fig = arm_snapshots_figure(entries, ("x", "y", "z"))
    _, edge = fig.axes
    arms = [line for line in edge.get_lines() if str(line.get_label()).startswith("arm at")]
    assert len(arms) == SNAPSHOTS
    normal = np.array([0.0, -np.sin(TILT), np.cos(TILT)])
    offset = normal @ tilted.path.position(0.0)  # the plane n·p = n·c, independently
    for line in arms:
        data = np.asarray(line.get_xydata())
        assert len(data) == tilted.inverse.manipulator.n + 2
        assert data[-1, 1] == pytest.approx(offset, abs=1e-6)  # the tip lies on the plane
    assert_units(fig)
    assert not has_arm_skeleton(check_controls({"p": ("p", next(iter(_planar_result())))}))


def _planar_result() -> list[SimulationResult]:
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    q0 = np.array([0.2, 1.0, 0.8])
    path = Circle([0.6, 1.7], arm.fk(q0))
    return [simulate(Pseudoinverse(arm), path, q0, samples_per_segment=8)]


def band_ranges(ax: Any) -> list[tuple[float, float]]:
    """The data y-ranges of the limit bands of ``ax``."""
    inverse = ax.transData.inverted()
    out = []
    for patch in ax.patches:
        if patch.get_gid() == LIMIT_GID:
            box = patch.get_window_extent()
            y = inverse.transform([[0, box.y0], [0, box.y1]])[:, 1]
            out.append((float(y.min()), float(y.max())))
    return out


def test_the_joint_figure_shades_limits_near_the_motion(
    planar: dict[str, tuple[str, SimulationResult]],
) -> None:
    pinv = planar["pinv"][1]
    q, qdot = pinv.q, pinv.joint_velocity
    span = np.ptp(q, axis=0)
    lower = q.min(axis=0) - 0.2 * span  # near: a band from here down
    upper = q.max(axis=0) + 10 * span  # far: named in a note instead
    speed = 1.1 * np.abs(qdot).max(axis=0)
    arm = pinv.inverse.manipulator.with_limits(np.c_[lower, upper], speed)
    limited = dataclasses.replace(pinv, inverse=Pseudoinverse(arm))
    names = ("q1", "q2", "q3", "q4")
    fig = joints_figure(check_controls({"pinv": ("pinv", limited)}), names)
    axes = np.array(fig.axes).reshape(4, 2)
    for i, (left, right) in enumerate(axes):
        (band,) = band_ranges(left)
        assert band[1] == pytest.approx(lower[i], abs=1e-9 * max(1, abs(lower[i])))
        assert band[0] <= left.get_ylim()[0] + 1e-12
        notes = " ".join(t.get_text() for t in left.texts)
        assert "upper limit" in notes and "off the panel" in notes
        speeds = sorted(band_ranges(right))
        assert len(speeds) == 2
        assert speeds[0][1] == pytest.approx(-speed[i]) and speeds[1][0] == pytest.approx(speed[i])
    assert_units(fig)
    free = joints_figure(check_controls({"pinv": ("pinv", pinv)}), names)
    assert not any(band_ranges(ax) for ax in free.axes)  # the 4R arm has no limits


def test_the_margins_figure_draws_sigma_min_and_the_algorithmic_margin(
    planar: dict[str, tuple[str, SimulationResult]],
) -> None:
    fig = margins_figure(check_controls(planar))
    top, _, algorithmic = fig.axes[:3]
    pinv = planar["pinv"][1]
    line = next(line for line in top.get_lines() if line.get_label() == "Pseudoinverse")
    # Independent: σ_min of a 2×4 Jacobian is the square root of the smaller eigenvalue of J Jᵀ.
    J = pinv.inverse.manipulator.jacobian(pinv.q)
    expected = np.sqrt(np.linalg.eigvalsh(J @ np.swapaxes(J, -1, -2))[:, 0])
    np.testing.assert_allclose(np.asarray(line.get_ydata()), expected, rtol=1e-10)
    curves = [line for line in algorithmic.get_lines() if len(line.get_xdata()) > 2]
    assert len(curves) == 1  # only the augmented control has an algorithmic margin
    assert "m/rad" in top.get_ylabel()
    assert_units(fig)


@pytest.fixture(scope="module")
def design() -> Any:
    from repik.experiment.design_file import parse_design_spec, run_design

    data = {
        "robot": {"kind": "planar", "joints": "RRR", "lengths": [1.0, 1.0, 1.0]},
        "region": {"lower": [0.1, 0.9, 0.7], "upper": [0.3, 1.1, 0.9]},
        "basis": [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}],
        "quadrature": {"rule": "gauss-legendre", "points": 6},
        "verify": {"simulate": False, "baselines": True},
        "figures": {"sweep": True},
    }
    return run_design(parse_design_spec(data, "rrr.toml"))


def test_the_design_figures_carry_units(design: Any) -> None:
    from repik.report.figures_design import cost_vs_size_figure, margin_map_figure

    cost = cost_vs_size_figure(design)
    (ax,) = cost.axes
    # G maps m/s to rad/s: entries in rad/m, squared, over three revolute joints (rad³)
    assert "G² in rad²/m², dq in rad³" in ax.get_ylabel()
    assert_units(margin_map_figure(design))


def test_the_worst_point_star_overlaps_no_text(design: Any) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from repik.report.figures_design import margin_map_figure

    fig = margin_map_figure(design)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    ax = fig.axes[0]
    (star,) = [c for c in ax.collections if c.get_label() == "smallest observed margin"]
    centre = ax.transData.transform(star.get_offsets()[0])
    half = np.sqrt(star.get_sizes()[0]) / 2 * fig.dpi / 72  # marker size s is in points²
    box = (centre[0] - half, centre[1] - half, centre[0] + half, centre[1] + half)
    texts = [t for t in fig.findobj(lambda a: hasattr(a, "get_text")) if t.get_text().strip()]
    assert len(texts) > 10  # titles, labels, ticks, the legend
    for text in texts:
        if not text.get_visible():
            continue
        other = text.get_window_extent(renderer)
        apart = (
            other.x1 <= box[0] or other.x0 >= box[2] or other.y1 <= box[1] or other.y0 >= box[3]
        )
        assert apart, f"the star overlaps {text.get_text()!r}"
    # and it lies inside the axes, not on their edge
    frame = ax.get_window_extent(renderer)
    assert frame.x0 < box[0] and box[2] < frame.x1 and frame.y0 < box[1] and box[3] < frame.y1
