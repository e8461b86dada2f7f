"""The joint-space tube: distance against brute force, the cover holds it, sampling stays in."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from repik.design.tube import Tube
from repik.errors import InputError

RNG = np.random.default_rng(3)
LINE = np.array([[0.0, 0.0, 0.0], [0.5, 0.1, -0.2], [0.9, 0.6, 0.1], [0.3, 0.8, 0.4]])
RADIUS = np.array([0.05, 0.1, 0.08])


def brute_distance(tube: Tube, q: np.ndarray) -> np.ndarray:
    """min over a fine resampling of the closed polyline of the scaled ∞-norm distance."""
    closed = np.concatenate([tube.lines[0], tube.lines[0][:1]])
    s = np.linspace(0.0, 1.0, 4001)[:, None]
    dense = np.concatenate([a + s * (b - a) for a, b in itertools.pairwise(closed)])
    return np.min(np.max(np.abs(q[:, None, :] - dense[None]) / tube.radius, axis=-1), axis=1)


def test_distance_matches_a_dense_resampling() -> None:
    tube = Tube.around([LINE], RADIUS)
    q = LINE.mean(axis=0) + RNG.uniform(-0.6, 0.6, (200, 3))
    exact = tube.distance(q)
    dense = brute_distance(tube, q)
    assert np.all(exact <= dense + 1e-12)  # the resampling can only overestimate
    np.testing.assert_allclose(exact, dense, atol=2e-3 * np.max(np.ptp(LINE, 0) / RADIUS))


def test_samples_lie_in_the_tube_and_the_cover_holds_them() -> None:
    tube = Tube.around([LINE], RADIUS)
    points = tube.sample(2000, seed=1)
    assert np.all(tube.distance(points) <= 1 + 1e-12)
    cover = tube.cover()
    inside = np.zeros(points.shape[0], dtype=bool)
    for box in cover:
        inside |= np.all((points >= box.lower) & (points <= box.upper), axis=1)
    assert inside.all()


def test_first_exit_names_the_row_and_the_joint() -> None:
    tube = Tube.around([LINE], RADIUS)
    q = np.array([LINE[1], LINE[1] + [0.0, 0.0, 0.2], LINE[2]])
    assert tube.first_exit(q) == (1, 2)
    assert tube.first_exit(LINE) is None


@pytest.mark.parametrize(
    ("lines", "radius", "message"),
    [
        ([], 0.1, "at least one centre line"),
        ([LINE[:1]], 0.1, "at least one centre line"),
        ([LINE], -0.1, "positive and finite"),
        ([LINE, LINE[:, :2]], 0.1, "3 joints"),
    ],
)
def test_bad_tubes_are_refused(lines: list[np.ndarray], radius: float, message: str) -> None:
    with pytest.raises(InputError, match=message):
        Tube.around(lines, radius)


def test_boxes_said_to_miss_the_tube_hold_no_point_of_it() -> None:
    """``meets`` is sound (a box it calls outside holds no point within distance 1 on a
    dense grid of the box, by the exact distance held to brute force above) and not
    vacuous (it calls outside
    most boxes whose centre is farther than 2 + the box's half-width in tube units)."""
    tube = Tube.around([LINE], RADIUS)
    centre = LINE.mean(axis=0) + RNG.uniform(-0.7, 0.7, (300, 3))
    half = RADIUS * RNG.uniform(0.05, 1.5, (300, 1))
    lower, upper = centre - half, centre + half
    meets = tube.meets(lower, upper)
    axes = np.linspace(-1.0, 1.0, 9)
    grid = np.stack(np.meshgrid(axes, axes, axes), -1).reshape(-1, 3)
    for k in np.flatnonzero(~meets):
        points = centre[k] + grid * half[k]
        assert tube.distance(points).min() > 1.0
    distance = tube.distance(centre)
    far = distance > 2 + np.max(half / RADIUS, axis=1)
    assert far.sum() > 50 and np.mean(~meets[far]) > 0.9
    near = distance <= 1.0  # a box whose centre is in the tube
    assert near.sum() >= 5 and np.all(meets[near])
