"""Closed paths: arclength parametrisation, corners and orders, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from repik.errors import PathError, UnknownNameError
from repik.simulation.paths import Circle, Path, Polygon, paper_square

FD = 1e-6


def fd_derivative(path: Path, s: np.ndarray) -> np.ndarray:
    return (path.position(s + FD) - path.position(s - FD)) / (2 * FD)


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.asarray(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])


def interior_samples(path: Path, per_piece: int = 7) -> np.ndarray:
    """Arclengths strictly inside every piece (away from the corners)."""
    b = path.breakpoints
    fractions = np.linspace(0.05, 0.95, per_piece)
    return np.concatenate([b[i] + fractions * (b[i + 1] - b[i]) for i in range(len(b) - 1)])


# --- the paper's square ---------------------------------------------------------------


def test_square_ccw_corners_and_length() -> None:
    square = paper_square()
    assert square.dim == 2
    assert square.length == 12.0
    np.testing.assert_array_equal(square.breakpoints, [0, 3, 6, 9, 12])
    np.testing.assert_array_equal(square.corners, [[1, 0], [4, 0], [4, 3], [1, 3], [1, 0]])
    assert square.corner_labels == ("A", "B", "C", "D", "A")
    np.testing.assert_array_equal(square.start, [1, 0])


def test_square_cw_keeps_labels_with_points() -> None:
    square = paper_square("cw")
    np.testing.assert_array_equal(square.corners, [[1, 0], [1, 3], [4, 3], [4, 0], [1, 0]])
    assert square.corner_labels == ("A", "D", "C", "B", "A")


@pytest.mark.parametrize("orientation", ["ccw", "cw"])
def test_positions_at_breakpoints_are_the_corners(orientation: str) -> None:
    square = paper_square(orientation)
    np.testing.assert_array_equal(square.position(square.breakpoints), square.corners)


def test_square_positions_and_tangents_by_hand() -> None:
    square = paper_square()
    np.testing.assert_allclose(
        square.position([1.5, 4.5, 7.5, 10.5]), [[2.5, 0], [4, 1.5], [2.5, 3], [1, 1.5]]
    )
    np.testing.assert_array_equal(
        square.tangent([1.5, 4.5, 7.5, 10.5]), [[1, 0], [0, 1], [-1, 0], [0, -1]]
    )


def test_tangent_at_a_corner_is_outgoing_unless_the_piece_is_named() -> None:
    square = paper_square()
    np.testing.assert_array_equal(square.tangent(3.0), [0, 1])
    np.testing.assert_array_equal(square.tangent(3.0, piece=0), [1, 0])
    np.testing.assert_allclose(square.position(12.0, piece=3), [1, 0], atol=1e-15)


def test_positions_are_periodic() -> None:
    square = paper_square()
    s = np.linspace(0, 12, 25)
    np.testing.assert_allclose(square.position(s + 24.0), square.position(s), atol=1e-13)
    np.testing.assert_allclose(square.position(s - 12.0), square.position(s), atol=1e-13)


def test_batch_shapes() -> None:
    square = paper_square()
    s = np.linspace(0, 12, 12).reshape(3, 4)
    assert square.position(s).shape == (3, 4, 2)
    assert square.tangent(s).shape == (3, 4, 2)
    assert square.piece_index(s).shape == (3, 4)


# --- arclength parametrisation -----------------------------------------------------------


def _paths() -> list[Path]:
    return [
        paper_square(),
        paper_square("cw"),
        Polygon([[0.0, 0.0], [2.0, 0.5], [1.0, 2.0], [-0.5, 1.0]]),
        Circle([0.3, -0.2], [1.1, 0.4]),
        Circle([0.3, -0.2], [1.1, 0.4], "cw"),
        Polygon([[0, 0, 0], [1, 0, 0], [1, 1, 1]]),
        Circle([0, 0, 1], [0, 2, 1], normal=[1, 0, 0]),
    ]


@pytest.mark.parametrize("path", _paths(), ids=repr)
def test_unit_speed_and_tangent_match_finite_differences(path: Path) -> None:
    s = interior_samples(path)
    derivative = fd_derivative(path, s)
    np.testing.assert_allclose(np.linalg.norm(derivative, axis=-1), 1.0, atol=1e-8)
    np.testing.assert_allclose(path.tangent(s), derivative, atol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(path.tangent(s), axis=-1), 1.0, atol=1e-14)


@pytest.mark.parametrize("path", _paths(), ids=repr)
def test_closed(path: Path) -> None:
    np.testing.assert_allclose(
        path.position(path.length, piece=path.n_pieces - 1), path.start, atol=1e-12
    )
    np.testing.assert_array_equal(path.corners[-1], path.corners[0])


@given(
    st.lists(
        st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=3, max_size=7, unique=True
    ).filter(
        lambda v: (
            min(np.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(v, v[1:] + v[:1], strict=True))
            > 1e-3
        )
    )
)
def test_random_polygons_are_arclength_parametrised(vertices: list[tuple[float, float]]) -> None:
    polygon = Polygon(vertices)
    V = np.array(vertices)
    perimeter = np.linalg.norm(np.roll(V, -1, axis=0) - V, axis=-1).sum()
    assert polygon.length == pytest.approx(perimeter, rel=1e-13)
    np.testing.assert_allclose(polygon.position(polygon.breakpoints[:-1]), V, atol=1e-12)
    s = np.linspace(0, polygon.length, 50)
    steps = np.linalg.norm(np.diff(polygon.position(s), axis=0), axis=-1)
    assert np.all(steps <= np.diff(s) * (1 + 1e-9) + 1e-12)  # 1-Lipschitz: unit speed


def test_circle_geometry() -> None:
    c, p0 = np.array([0.3, -0.2]), np.array([1.1, 0.4])
    R = np.linalg.norm(p0 - c)
    ccw, cw = Circle(c, p0), Circle(c, p0, "cw")
    assert ccw.length == pytest.approx(2 * np.pi * R, rel=1e-15)
    np.testing.assert_array_equal(ccw.breakpoints, [0, 2 * np.pi * R])
    s = np.linspace(0, ccw.length, 33)
    np.testing.assert_allclose(np.linalg.norm(ccw.position(s) - c, axis=-1), R, rtol=1e-14)
    np.testing.assert_allclose(ccw.position(np.pi * R), 2 * c - p0, atol=1e-14)
    np.testing.assert_allclose(ccw.start, p0, atol=1e-15)
    radial = ccw.position(s) - c
    assert np.all(cross2(radial, ccw.tangent(s)) > 0)
    assert np.all(cross2(cw.position(s) - c, cw.tangent(s)) < 0)
    assert ccw.corner_labels == ("A", "A")


def test_3d_circle_about_z_matches_the_planar_one() -> None:
    planar = Circle([0.3, -0.2], [1.1, 0.4])
    spatial = Circle([0.3, -0.2, 2.0], [1.1, 0.4, 2.0], normal=[0, 0, 5])
    s = np.linspace(0, planar.length, 17)
    np.testing.assert_allclose(spatial.position(s)[:, :2], planar.position(s), atol=1e-14)
    np.testing.assert_allclose(spatial.position(s)[:, 2], 2.0)


def test_from_vertices_starts_and_ends_at_the_start() -> None:
    path = Polygon.from_vertices([1, 0], [[4, 0], [4, 3], [1, 3]], labels="ABCD")
    np.testing.assert_array_equal(path.corners, paper_square().corners)
    assert path.corner_labels == ("A", "B", "C", "D", "A")


# --- validation -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("vertices", "match"),
    [
        ([[0, 0], [1, 0]], "at least 3 distinct"),
        ([[0, 0], [1, 0], [0, 0]], "at least 3 distinct"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], r"edge 1 → 2 has zero length"),
        ([[0, 0], [1, 0], [0, 1], [0, 0]], "do not repeat the first vertex"),
        ([0, 1, 2], r"shape \(k, d\)"),
        ([[0], [1], [2]], r"shape \(k, d\)"),
    ],
)
def test_bad_polygons(vertices: list[list[float]], match: str) -> None:
    with pytest.raises(PathError, match=match):
        Polygon(vertices)


def test_from_vertices_rejects_a_repeated_start() -> None:
    with pytest.raises(PathError, match="last vertex equals the start"):
        Polygon.from_vertices([1, 0], [[4, 0], [4, 3], [1, 0]])
    with pytest.raises(PathError, match=r"shape \(k, 2\)"):
        Polygon.from_vertices([1, 0], [[4, 0, 0], [4, 3, 0]])


def test_labels_must_match_the_vertices() -> None:
    with pytest.raises(PathError, match="labels must name the 3 vertices"):
        Polygon([[0, 0], [1, 0], [0, 1]], labels=["A", "B"])


def test_bad_circles() -> None:
    with pytest.raises(PathError, match="radius is zero"):
        Circle([1, 2], [1, 2])
    with pytest.raises(UnknownNameError, match="valid choices: ccw, cw"):
        Circle([0, 0], [1, 0], "clockwise")
    with pytest.raises(PathError, match="only for circles in 3-D"):
        Circle([0, 0], [1, 0], normal=[0, 0, 1])
    with pytest.raises(PathError, match="needs d = 2, or d = 3 with a normal"):
        Circle([0, 0, 0], [1, 0, 0])
    with pytest.raises(PathError, match="⊥ start − center"):
        Circle([0, 0, 0], [1, 0, 0], normal=[1, 1, 0])


def test_unknown_orientation_lists_the_choices() -> None:
    with pytest.raises(UnknownNameError, match="unknown orientation 'up'; valid choices: ccw, cw"):
        paper_square("up")


def test_piece_must_be_a_valid_index() -> None:
    with pytest.raises(PathError, match=r"piece must be integers in \[0, 3\]"):
        paper_square().tangent(1.0, piece=4)
    with pytest.raises(PathError, match="piece must be integers"):
        paper_square().tangent(1.0, piece=0.5)


def test_messages_are_one_line() -> None:
    for call in (lambda: Polygon([[0, 0], [1, 0]]), lambda: Circle([0, 0], [0, 0])):
        with pytest.raises(PathError) as info:
            call()
        assert "\n" not in str(info.value)


def test_task_values_equal_task_value_per_hold_to_the_bit() -> None:
    """One held orientation per row: each row is ``task_value`` with that hold, exactly:
    the circle's position and the hold."""
    rng = np.random.default_rng(3)
    holds = rng.uniform(-1.0, 1.0, (5, 3))
    circle = Circle([0.3, 0.0, 0.5], [0.4, 0.0, 0.5], "ccw", normal=[0.0, 0.0, 1.0])
    s = np.linspace(0.0, circle.length, 37)
    piece = np.zeros(37, dtype=np.intp)
    got = circle.task_values(s, holds, piece)
    assert got.shape == (5, 37, 6)
    for b, hold in enumerate(holds):
        expected = circle.task_value(s, hold, piece)
        assert got[b].tobytes() == expected.tobytes()
        assert np.array_equal(got[b, :, :3], circle.position(s, piece))
        assert np.all(got[b, :, 3:] == hold)
    with pytest.raises(PathError, match="holds must have shape"):
        circle.task_values(s, holds[0], piece)
