"""Cyclic simulation: drift of the pseudoinverse, repeatability of augmented inverses,
closed-form references, integrator accuracy, singularities and input checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from repik.errors import (
    AlgorithmicSingularityError,
    InputError,
    KinematicSingularityError,
    PathError,
    SingularityError,
    UnknownNameError,
)
from repik.inverses import AugmentedInverse, Pseudoinverse
from repik.manipulators import PlanarChain, ppr_arm
from repik.simulation.paths import Circle, Polygon, paper_square
from repik.simulation.simulate import SimulationResult, simulate

Q0_3R = np.array([0.2, 1.0, 0.8])


@pytest.fixture(scope="module")
def ppr_pinv() -> SimulationResult:
    return simulate(Pseudoinverse(ppr_arm()), paper_square(), np.zeros(3), cycles=5)


@pytest.fixture(scope="module")
def ppr_direct() -> SimulationResult:
    inverse = AugmentedInverse(ppr_arm(), gradient=[0, -0.9, 1])  # eq. (34)
    return simulate(inverse, paper_square(), np.zeros(3), cycles=10)


def rrr_circle() -> Circle:
    """A circle through f(Q0_3R) about a centre 0.3 m from it, towards the base."""
    p0 = PlanarChain("RRR", [1, 1, 1]).fk(Q0_3R)
    return Circle(p0 - 0.3 * p0 / np.linalg.norm(p0), p0)


# --- closed-form references ----------------------------------------------------------


def gd(u: float | np.ndarray) -> np.ndarray:
    """The Gudermannian, the solution of dθ/du = cos θ with θ(0) = 0."""
    return np.asarray(2 * np.arctan(np.tanh(u / 2)))


def ppr_pinv_theta3(s: np.ndarray) -> np.ndarray:
    """θ₃(s) over the first ccw cycle from q = 0, solved by hand.

    J⁺'s third row is (−sin θ₃, cos θ₃)/2, so θ₃' = (−sin θ₃ ẋ + cos θ₃ ẏ)/2 with the
    edge's direction (ẋ, ẏ): A→B θ₃ = 0; B→C θ₃' = cos θ₃/2; C→D θ₃' = sin θ₃/2
    (tan(θ₃/2) grows like e^{σ/2}); D→A θ₃' = −cos θ₃/2 (θ₃ − π follows B→C's law).
    """
    theta_c = gd(np.float64(1.5))
    theta_d = 2 * np.arctan(np.tan(theta_c / 2) * np.exp(1.5))
    phi_d = theta_d - np.pi
    sigma = [np.clip(s - a, 0, 3) for a in (0, 3, 6, 9)]
    return np.select(
        [s <= 3, s <= 6, s <= 9],
        [
            np.zeros_like(s),
            gd(sigma[1] / 2),
            2 * np.arctan(np.tan(theta_c / 2) * np.exp(sigma[2] / 2)),
        ],
        np.pi + gd(2 * np.arctanh(np.tan(phi_d / 2)) + sigma[3] / 2),
    )


def test_pinv_first_cycle_matches_the_closed_form(ppr_pinv: SimulationResult) -> None:
    first = ppr_pinv.first_cycle
    s, q, x = ppr_pinv.s[first], ppr_pinv.q[first], ppr_pinv.x_desired[first]
    theta = ppr_pinv_theta3(s)
    expected = np.stack([x[:, 0] - np.cos(theta), x[:, 1] - np.sin(theta), theta], axis=-1)
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-9)


def test_pinv_along_ab_slides_d1_only(ppr_pinv: SimulationResult) -> None:
    # At θ₃ = 0, J⁺ = [[1, 0], [0, ½], [0, ½]], so J⁺(1, 0) = (1, 0, 0): θ₃ stays 0.
    on_ab = ppr_pinv.first_cycle & (ppr_pinv.piece_index == 0)
    s, q = ppr_pinv.s[on_ab], ppr_pinv.q[on_ab]
    np.testing.assert_allclose(q[:, 0], s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(ppr_pinv.joint_velocity[on_ab], [[1, 0, 0]] * len(s), atol=1e-12)


def test_direct_design_corners_match_the_stable_surface(ppr_direct: SimulationResult) -> None:
    # On h = θ₃ − 0.9 d₂ = 0: d₂ = θ₃/0.9 and y = d₂ + sin θ₃ fix θ₃ at every corner.
    for corner, (x, y) in zip(ppr_direct.corners, paper_square().corners, strict=True):
        theta = brentq(lambda t, y=y: t / 0.9 + np.sin(t) - y, -1.0, 3.0)
        expected = [x - np.cos(theta), theta / 0.9, theta]
        np.testing.assert_allclose(corner, expected, atol=1e-10)


# --- drift and repeatability on the paper's square ---------------------------------------


def test_pinv_drifts_along_the_fibre(ppr_pinv: SimulationResult) -> None:
    drift = ppr_pinv.drift
    assert drift.shape == (5,)
    assert drift[0] > 1e-3
    assert drift[-1] > drift[0] and drift[2] > drift[1]
    np.testing.assert_allclose(ppr_arm().fk(ppr_pinv.end_of_cycle), [[1, 0]] * 5, atol=1e-9)
    assert ppr_pinv.max_tracking_error <= 1e-8


def test_direct_design_is_repeatable(ppr_direct: SimulationResult) -> None:
    assert ppr_direct.drift.shape == (10,)
    assert ppr_direct.drift.max() <= 1e-9
    assert ppr_direct.max_tracking_error <= 1e-8
    assert ppr_direct.h is not None and ppr_direct.h.shape == (len(ppr_direct.s), 1)
    variation = ppr_direct.h_variation
    assert variation is not None and variation[0] <= 1e-9


def test_result_layout(ppr_direct: SimulationResult) -> None:
    K = 10 * 4 * 200
    assert ppr_direct.q.shape == (K, 3) and ppr_direct.x.shape == (K, 2)
    assert ppr_direct.s.shape == ppr_direct.t.shape == ppr_direct.joint_speed.shape == (K,)
    assert ppr_direct.corners.shape == (5, 3) and ppr_direct.end_of_cycle.shape == (10, 3)
    assert ppr_direct.s[0] == 0.0 and ppr_direct.s[-1] == pytest.approx(120.0, abs=1e-12)
    assert np.all(np.diff(ppr_direct.s) >= 0)
    np.testing.assert_array_equal(np.unique(ppr_direct.cycle_index), np.arange(10))
    np.testing.assert_allclose(
        ppr_direct.s_in_cycle[ppr_direct.cycle_index == 3][[0, -1]], [0, 12]
    )
    np.testing.assert_array_equal(ppr_direct.corners[0], np.zeros(3))
    np.testing.assert_allclose(ppr_direct.corners[1], [3, 0, 0], atol=1e-12)
    assert ppr_direct.q.dtype == np.float64 and not ppr_direct.q.flags.writeable
    assert ppr_direct.max_joint_speed == ppr_direct.joint_speed[ppr_direct.first_cycle].max()


def test_cw_square_is_repeatable_too() -> None:
    inverse = AugmentedInverse(ppr_arm(), gradient=[0, -0.9, 1])
    result = simulate(inverse, paper_square("cw"), np.zeros(3), cycles=2)
    assert result.drift.max() <= 1e-9
    np.testing.assert_allclose(result.x[:, 1][result.piece_index == 0][-1], 3.0, atol=1e-10)


# --- a planar 3R arm on a circle -------------------------------------------------------------


def test_3r_circle_pinv_drifts_and_augmented_returns() -> None:
    arm, circle = PlanarChain("RRR", [1, 1, 1]), rrr_circle()
    drifting = simulate(Pseudoinverse(arm), circle, Q0_3R)
    assert drifting.drift[0] > 1e-4
    returning = simulate(AugmentedInverse(arm, "q1 + q2 + q3"), circle, Q0_3R, cycles=2)
    assert returning.drift.max() <= 1e-9
    for result in (drifting, returning):
        assert result.max_tracking_error <= 1e-8
    np.testing.assert_allclose(returning.q.sum(axis=-1), Q0_3R.sum(), atol=1e-9)


def test_pose_task_holds_the_orientation() -> None:
    arm = PlanarChain("RRRR", [1, 1, 1, 1], task="pose")
    q0 = np.array([0.3, 0.9, 0.8, 0.6])
    p0 = arm.fk(q0)[:2]
    circle = Circle(p0 - 0.2 * p0 / np.linalg.norm(p0), p0, "cw")  # towards the base
    result = simulate(Pseudoinverse(arm), circle, q0)
    assert result.drift[0] > 1e-6
    np.testing.assert_allclose(result.x[:, 2], q0.sum(), atol=1e-9)
    np.testing.assert_array_equal(result.x_desired[:, 2], arm.fk(q0)[2])
    assert result.max_tracking_error <= 1e-8


# --- integrator --------------------------------------------------------------------------------


def test_accuracy_scales_with_the_tolerance() -> None:
    inverse, square = Pseudoinverse(ppr_arm()), paper_square()
    tight = simulate(inverse, square, np.zeros(3), rtol=1e-12, atol=1e-12)
    loose = simulate(inverse, square, np.zeros(3), rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(loose.end_of_cycle, tight.end_of_cycle, atol=1e-7)
    assert not np.array_equal(loose.end_of_cycle, tight.end_of_cycle)
    assert tight.max_tracking_error <= 1e-10
    assert 1e-11 < loose.max_tracking_error <= 1e-6
    assert loose.nfev < tight.nfev


def test_other_methods_agree() -> None:
    inverse, square = Pseudoinverse(ppr_arm()), paper_square()
    reference = simulate(inverse, square, np.zeros(3), samples_per_segment=3)
    other = simulate(inverse, square, np.zeros(3), method="RK45", rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(other.end_of_cycle, reference.end_of_cycle, atol=1e-7)
    assert other.method == "RK45" and reference.q.shape == (12, 3)


def test_speed_rescales_time_not_the_path() -> None:
    inverse, circle = Pseudoinverse(PlanarChain("RRR", [1, 1, 1])), rrr_circle()
    slow = simulate(inverse, circle, Q0_3R, samples_per_segment=50)
    fast = simulate(inverse, circle, Q0_3R, speed=2.5, samples_per_segment=50)
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-9)
    np.testing.assert_allclose(fast.t, slow.t / 2.5, rtol=1e-15)
    np.testing.assert_allclose(fast.joint_speed, 2.5 * slow.joint_speed, rtol=1e-7)


# --- singularities -------------------------------------------------------------------------------


def outward_polygon() -> Polygon:
    """From f(Q0_3R) radially out to radius 3.5 (beyond the 3 m reach), and back."""
    p0 = PlanarChain("RRR", [1, 1, 1]).fk(Q0_3R)
    u = p0 / np.linalg.norm(p0)
    return Polygon.from_vertices(p0, [3.5 * u, 3.5 * u + 0.5 * np.array([-u[1], u[0]])])


def test_stretching_the_3r_arm_is_a_kinematic_singularity() -> None:
    arm = PlanarChain("RRR", [1, 1, 1])
    with pytest.raises(KinematicSingularityError) as info:
        simulate(Pseudoinverse(arm), outward_polygon(), Q0_3R)
    error = info.value
    reach = 3 - np.linalg.norm(arm.fk(Q0_3R))  # the arclength to full stretch
    assert error.s == pytest.approx(reach, abs=1e-6)
    assert np.linalg.norm(np.asarray(error.q)[1:]) < 1e-5  # q2 = q3 = 0: stretched
    message = str(error)
    assert "\n" not in message and f"s = {error.s:.9g} m" in message and "q = [" in message


def test_ppr_direct_design_beyond_r_1_hits_an_algorithmic_singularity() -> None:
    # v = (0, −1.2, 1): Δ = 1 + 1.2 cos θ₃ vanishes; on h = 0, y = θ₃/1.2 + sin θ₃
    # turns back at cos θ₃ = −1/1.2, reached on B→C at y* = θ*/1.2 + sin θ*.
    theta_star = np.arccos(-1 / 1.2)
    s_star = 3 + theta_star / 1.2 + np.sin(theta_star)
    inverse = AugmentedInverse(ppr_arm(), gradient=[0, -1.2, 1])
    with pytest.raises(AlgorithmicSingularityError) as info:
        simulate(inverse, paper_square(), np.zeros(3))
    assert info.value.s == pytest.approx(s_star, abs=1e-6)
    assert np.asarray(info.value.q)[2] == pytest.approx(theta_star, abs=1e-3)
    assert "cycle 1" in str(info.value)


def test_the_margin_event_stops_at_singularity_tol() -> None:
    inverse = Pseudoinverse(PlanarChain("RRR", [1, 1, 1]))
    inverse.singularity_tol = 0.05  # reached transversally: the terminal event fires
    with pytest.raises(KinematicSingularityError, match="margin below singularity_tol") as info:
        simulate(inverse, outward_polygon(), Q0_3R)
    assert float(inverse.margin(np.asarray(info.value.q))) == pytest.approx(0.05, rel=1e-6)


class _FenceInverse(Pseudoinverse):
    """J⁺ with a made-up algorithmic margin, zero for ``θ₃ ≥ 4.5`` (reached in cycle 2)."""

    def algorithmic_margin(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(np.clip(4.5 - q[..., 2], 0.0, None))


def test_singularity_in_a_later_cycle_names_the_cycle() -> None:
    with pytest.raises(
        AlgorithmicSingularityError, match=r"cycle 2, s = [\d.]+ m into it"
    ) as info:
        simulate(_FenceInverse(ppr_arm()), paper_square(), np.zeros(3), cycles=3)
    # θ₃ is 3.84 after cycle 1 and 5.33 after cycle 2
    assert info.value.s is not None and 12.0 < info.value.s < 24.0
    assert np.asarray(info.value.q)[2] == pytest.approx(4.5, abs=1e-6)


class _NanInverse(Pseudoinverse):
    """J⁺ that returns NaN once d₁ > 1.5: the simulation must not return NaN."""

    def _evaluate(self, q: np.ndarray) -> np.ndarray:
        G = super()._evaluate(q)
        return np.where(q[..., :1, None] > 1.5, np.nan, G)


def test_nan_is_never_returned_silently() -> None:
    with pytest.raises(SingularityError) as info:
        simulate(_NanInverse(ppr_arm()), paper_square(), np.zeros(3))
    assert info.value.s == pytest.approx(1.5, abs=1e-3)


def test_singular_start() -> None:
    path = Polygon([[3, 0], [2, 1], [2, 0]])
    with pytest.raises(KinematicSingularityError, match="start configuration") as info:
        simulate(Pseudoinverse(PlanarChain("RRR", [1, 1, 1])), path, np.zeros(3))
    assert info.value.s == 0.0


# --- input checks ------------------------------------------------------------


def test_start_off_the_path_names_both_points() -> None:
    with pytest.raises(PathError, match=r"at \[1\. 0\.\] but the path starts at \[1\.1 0\. \]"):
        path = Polygon([[1.1, 0.0], [4.0, 0.0], [4.0, 3.0]])
        simulate(Pseudoinverse(ppr_arm()), path, np.zeros(3))


def test_start_tolerance() -> None:
    inverse, path = Pseudoinverse(ppr_arm()), Polygon([[1 + 1e-7, 0.0], [4.0, 0.0], [4.0, 3.0]])
    result = simulate(inverse, path, np.zeros(3), start_tol=1e-6, samples_per_segment=2)
    assert result.max_tracking_error <= 2e-7


def test_unknown_method_lists_the_choices() -> None:
    with pytest.raises(UnknownNameError, match="valid choices: BDF, DOP853, LSODA, RK23, RK45"):
        simulate(Pseudoinverse(ppr_arm()), paper_square(), np.zeros(3), method="Euler")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"cycles": 0}, "cycles must be an integer in 1…10000"),
        ({"cycles": 10**9}, "cycles must be an integer in 1…10000, got 1000000000"),
        ({"cycles": 1.5}, "cycles must be an integer"),
        ({"speed": -1.0}, "speed must be positive"),
        ({"rtol": 0.0}, "rtol must be positive"),
        ({"samples_per_segment": 1}, "samples_per_segment must be an integer in 2…1000000"),
        ({"samples_per_segment": 10**9}, "samples_per_segment must be an integer in 2…1000000"),
        ({"q0": np.zeros(4)}, r"q0 must have shape \(3,\)"),
        ({"q0": [0, 0, np.nan]}, "q0 contains NaN"),
        ({"path": Polygon([[1, 0, 0], [4, 0, 0], [4, 3, 0]])}, "path is 3-D"),
        ({"path": "square"}, "path must be a Path"),
        ({"inverse": ppr_arm()}, "inverse must be a GeneralizedInverse"),
    ],
)
def test_bad_arguments(kwargs: dict[str, object], match: str) -> None:
    arguments: dict[str, object] = {
        "inverse": Pseudoinverse(ppr_arm()),
        "path": paper_square(),
        "q0": np.zeros(3),
    }
    arguments.update(kwargs)
    with pytest.raises(InputError, match=match):
        simulate(**arguments)  # type: ignore[arg-type]


def test_stable_surface_values_are_none_on_a_singular_leaf() -> None:
    """Method 1 for a region about π/2 has k* = ±∞; its h has a pole on θ₃ = 0, a leaf itself."""
    from repik.design.method1 import design_method1

    design = design_method1((np.pi / 2 - 0.2, np.pi / 2 + 0.2))
    assert design.k_star_is_infinite
    result = simulate(design.inverse, paper_square(), np.zeros(3), cycles=1)
    assert result.h is None and result.drift[0] < 1e-9


def test_an_inverse_undefined_along_the_path_names_where() -> None:
    """``h = q2·sqrt(q1 − 0.19)³ + q3`` from ``q1 = 0.2``: the circle takes ``q1`` below 0.19,
    where the gradient (finite up to there) is NaN; the error names the arclength and a
    ``q`` with ``q1`` at
    0.19 (to the solver's last step), not "q contains NaN"."""
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    q0 = np.array([0.2, 1.0, 0.8])
    inverse = AugmentedInverse(arm, "q2*sqrt(q1 - 0.19)**3 + q3")
    path = Circle([0.6, 1.7], arm.fk(q0))
    with pytest.raises(
        SingularityError, match=r"G\(q\)ẋ is not finite at or just after s = .*sqrt"
    ) as info:
        simulate(inverse, path, q0)
    q_stop = np.asarray(info.value.q)
    assert info.value.s is not None and 0 < info.value.s < path.length
    assert q_stop[0] == pytest.approx(0.19, abs=1e-2)


def test_the_fixed_step_and_sampling_sizes_are_bounded_before_any_allocation() -> None:
    from repik.limits import MAX_CYCLES, MAX_STARTS, MAX_STEPS_PER_CYCLE
    from repik.simulation import integrate_batch, sample_box, simulate_fixed

    inverse, path, q0 = Pseudoinverse(ppr_arm()), paper_square(), np.zeros(3)
    with pytest.raises(
        InputError, match=rf"steps_per_cycle must be an integer in 4…{MAX_STEPS_PER_CYCLE}"
    ):
        integrate_batch(inverse, path, q0[None], steps_per_cycle=10**11)
    with pytest.raises(InputError, match=rf"cycles must be an integer in 1…{MAX_CYCLES}"):
        integrate_batch(inverse, path, q0[None], cycles=10**9)
    with pytest.raises(InputError, match=rf"cycles must be an integer in 1…{MAX_CYCLES}"):
        simulate_fixed(inverse, path, q0, cycles=10**9)
    with pytest.raises(InputError, match=rf"count must be an integer in 1…{MAX_STARTS}"):
        sample_box(q0, 0.1, 10**12)
