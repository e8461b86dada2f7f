"""Joint limits watched by the adaptive simulator, against a reference built here.

The reference integrates the three-link arm's pseudoinverse ODE with its own
kinematics and circle formulas, samples the dense output every 1e-5 s and takes the
first sample beyond a bound; the crossing the simulator reports lies in the last
sampling step before it and agrees with the reference's refined root to 1e-9 s.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from repik.errors import InputError
from repik.inverses import AugmentedInverse, Pseudoinverse
from repik.manipulators import PlanarChain
from repik.simulation import Circle, Polygon, simulate
from repik.simulation.watch import LimitReport

LENGTHS = np.array([1.0, 1.0, 1.0])
Q0 = np.array([0.2, 1.0, 0.8])
CENTER = np.array([0.6, 1.7])
POSITION = [[-1.0, 1.0], [0.9, 2.0], [-0.5, 2.0]]  # q2 reaches 0.9 in cycle 3
VELOCITY = [2.0, 2.0, 0.65]  # |q̇3| passes 0.65 in cycle 1
STEP = 1e-5  # s, the brute-force sampling step


def tip(q: np.ndarray) -> np.ndarray:
    angles = np.cumsum(q)
    return np.array([LENGTHS @ np.cos(angles), LENGTHS @ np.sin(angles)])


def jacobian(q: np.ndarray) -> np.ndarray:
    angles = np.cumsum(q)
    xs, ys = LENGTHS * np.cos(angles), LENGTHS * np.sin(angles)
    return np.array([-np.cumsum(ys[::-1])[::-1], np.cumsum(xs[::-1])[::-1]])


def reference(cycles: int):  # type: ignore[no-untyped-def]
    """The pseudoinverse's trajectory ``q(t)`` on the ccw circle at 1 m/s, and ``q̇(t, q)``."""
    p0 = tip(Q0)
    radius = float(np.linalg.norm(p0 - CENTER))
    u = (p0 - CENTER) / radius
    v = np.array([-u[1], u[0]])

    def qdot(t: float, q: np.ndarray) -> np.ndarray:
        xdot = -np.sin(t / radius) * u + np.cos(t / radius) * v
        return np.asarray(np.linalg.pinv(jacobian(q)) @ xdot)

    period = 2 * np.pi * radius
    sol = solve_ivp(
        qdot, (0, cycles * period), Q0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True
    )
    return sol.sol, qdot, period


def sampled_speeds(t: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``q̇ = Jᵀ (J Jᵀ)⁻¹ ẋ(t)`` of :func:`reference` at many samples at once."""
    p0 = tip(Q0)
    radius = float(np.linalg.norm(p0 - CENTER))
    u = (p0 - CENTER) / radius
    v = np.array([-u[1], u[0]])
    xdot = -np.sin(t / radius)[:, None] * u + np.cos(t / radius)[:, None] * v
    angles = np.cumsum(Q, axis=1)
    xs, ys = LENGTHS * np.cos(angles), LENGTHS * np.sin(angles)
    J = np.stack(
        [-np.cumsum(ys[:, ::-1], axis=1)[:, ::-1], np.cumsum(xs[:, ::-1], axis=1)[:, ::-1]],
        axis=1,
    )
    y = np.linalg.solve(J @ np.swapaxes(J, 1, 2), xdot[..., None])
    return np.asarray((np.swapaxes(J, 1, 2) @ y)[..., 0])


def arm() -> PlanarChain:
    return PlanarChain("RRR", LENGTHS.tolist()).with_limits(POSITION, VELOCITY)


def circle() -> Circle:
    return Circle(CENTER, tip(Q0))


def first_sample(values: np.ndarray) -> int:
    index = np.flatnonzero(values)
    assert index.size, "the reference never crosses"
    return int(index[0])


def test_position_crossing_matches_dense_sampling_of_a_reference() -> None:
    result = simulate(Pseudoinverse(arm()), circle(), Q0, cycles=4)
    report = result.limits
    assert report is not None and report.stopped_by is not None
    hit = report.stopped_by
    assert (hit.joint, hit.bound, hit.kind, hit.cycle) == ("q2", "lower", "position", 3)
    trajectory, _, period = reference(3)
    t = np.arange(0.0, 3 * period, STEP)
    k = first_sample(trajectory(t)[1] < 0.9)
    assert t[k - 1] <= hit.time_s <= t[k]
    root = brentq(lambda s: trajectory(s)[1] - 0.9, t[k - 1], t[k], xtol=1e-14)
    assert abs(hit.time_s - root) < 1e-9
    assert hit.s == pytest.approx(hit.time_s)  # 1 m/s
    assert 2 * period < hit.time_s < 3 * period
    # The run ends there: two complete cycles, the last sample on the bound.
    assert result.cycles == 2 and result.end_of_cycle.shape == (2, 3)
    assert result.drift.shape == (2,)
    assert result.q[-1, 1] == pytest.approx(0.9, abs=1e-12)
    assert result.t[-1] == pytest.approx(hit.time_s, abs=1e-12)


def test_velocity_crossing_matches_dense_sampling_of_a_reference() -> None:
    result = simulate(Pseudoinverse(arm()), circle(), Q0, cycles=1)
    report = result.limits
    assert report is not None and report.first_violation is not None
    hit = report.first_violation
    assert (hit.joint, hit.kind, hit.cycle) == ("q3", "velocity", 1)
    trajectory, qdot, period = reference(1)
    t = np.arange(0.0, period, STEP)
    speeds = sampled_speeds(t, trajectory(t).T)
    some = slice(None, None, 5000)
    looped = [qdot(s, q) for s, q in zip(t[some], trajectory(t[some]).T, strict=True)]
    np.testing.assert_allclose(speeds[some], looped, rtol=0, atol=1e-12)
    k = first_sample(np.abs(speeds[:, 2]) > 0.65)
    assert t[k - 1] <= hit.time_s <= t[k]
    assert hit.bound == ("upper" if speeds[k, 2] > 0 else "lower")

    def excess(s: float) -> float:
        return float(abs(qdot(s, trajectory(s))[2]) - 0.65)

    assert abs(hit.time_s - brentq(excess, t[k - 1], t[k], xtol=1e-14)) < 1e-9
    # A speed limit never stops the run.
    assert result.cycles == 1 and report.stopped_by is None


def test_margin_and_speed_ratio_match_a_reference_over_the_samples() -> None:
    result = simulate(Pseudoinverse(arm()), circle(), Q0, cycles=4, stop_at_limit=False)
    report = result.limits
    assert report is not None and report.stopped_by is None
    low, high = np.array(POSITION).T
    margin = np.minimum(result.q - low, high - result.q).min()
    assert report.min_position_margin == pytest.approx(margin, abs=1e-15)
    assert report.min_position_margin < 0  # it ran on past q2's bound
    speeds = np.array([np.linalg.pinv(jacobian(q)) for q in result.q])
    assert np.allclose(speeds, np.linalg.pinv(arm().jacobian(result.q)), atol=1e-12)
    ratio = (np.abs(result.joint_velocity) / VELOCITY).max()
    assert report.max_velocity_ratio == pytest.approx(ratio, rel=1e-15)
    # Without the stop every cycle runs, and the first crossing is still the speed one.
    assert result.cycles == 4 and result.drift.shape == (4,)
    assert report.first_violation is not None and report.first_violation.kind == "velocity"
    summary = report.summary()
    keys = {"first_violation", "stopped_by", "min_position_margin", "max_velocity_ratio"}
    assert set(summary) == keys and summary["stopped_by"] is None  # it ran on
    assert set(summary["first_violation"]) == {"cycle", "time_s", "s", "joint", "bound", "kind"}


def test_stop_keeps_the_completed_cycles_of_the_run_on() -> None:
    stopped = simulate(Pseudoinverse(arm()), circle(), Q0, cycles=4)
    ran_on = simulate(Pseudoinverse(arm()), circle(), Q0, cycles=4, stop_at_limit=False)
    assert np.allclose(stopped.end_of_cycle, ran_on.end_of_cycle[:2], atol=1e-12)
    assert stopped.limits is not None and ran_on.limits is not None
    assert stopped.limits.stopped and not ran_on.limits.stopped


def test_a_stop_in_the_first_cycle_leaves_no_cycle() -> None:
    tight = PlanarChain("RRR", LENGTHS.tolist()).with_limits([[-1, 1], [0.9, 1.2], [-1, 2]])
    result = simulate(AugmentedInverse(tight, h="q1 + q2 + q3"), circle(), Q0, cycles=2)
    assert result.cycles == 0 and result.end_of_cycle.shape == (0, 3)
    assert result.drift.shape == (0,)
    assert result.limits is not None and result.limits.stopped_by is not None
    assert result.limits.stopped_by.cycle == 1


def test_a_speed_bound_crossed_at_a_corner_counts_at_the_corner() -> None:
    planar = PlanarChain("RRR", LENGTHS.tolist())
    p0 = tip(Q0)
    square = Polygon(p0 + np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 0.3], [0.0, 0.3]]))
    free = simulate(Pseudoinverse(planar), square, Q0)
    corner = free.path.breakpoints[1]
    before = np.abs(free.joint_velocity[free.piece_index == 0]).max(axis=0)  # to the corner
    after = np.abs(free.joint_velocity[free.piece_index == 1][0])
    j = int(np.argmax(after - before))
    assert after[j] > before[j]
    bound = np.full(3, np.inf)
    bound[j] = (before[j] + after[j]) / 2  # below the jump, above everything before it
    result = simulate(Pseudoinverse(planar.with_limits(velocity=bound)), square, Q0)
    assert result.limits is not None and result.limits.first_violation is not None
    hit = result.limits.first_violation
    assert hit.kind == "velocity" and hit.joint == f"q{j + 1}"
    assert hit.s == pytest.approx(corner, abs=1e-12)


def test_arms_without_limits_report_none() -> None:
    planar = PlanarChain("RRR", LENGTHS.tolist())
    result = simulate(Pseudoinverse(planar), circle(), Q0)
    assert result.limits == LimitReport(None, None, None)
    assert np.all(np.isinf(planar.position_limits)) and planar.velocity_limits is None


@pytest.mark.parametrize(
    ("position", "velocity", "message"),
    [
        ([[0, 1]] * 2, None, "limits for 2 joints"),
        ([[1, 0], [0, 1], [0, 1]], None, "not below"),
        (None, [1.0, 0.0, 1.0], "must be > 0"),
        (None, [1.0, 1.0], "3 numbers"),
    ],
)
def test_bad_limits_are_refused(position, velocity, message) -> None:  # type: ignore[no-untyped-def]
    planar = PlanarChain("RRR", LENGTHS.tolist())
    with pytest.raises(InputError, match="limit") as info:
        planar.with_limits(position, velocity)
    assert message in str(info.value)


def test_the_fixed_step_integrator_flags_the_step_of_the_crossing() -> None:
    from repik.simulation import integrate_batch

    limited = arm()
    starts = np.stack([Q0, Q0])
    batch = integrate_batch(
        Pseudoinverse(limited),
        circle(),
        starts,
        cycles=4,
        steps_per_cycle=400,
        backend="numpy",
        record_steps=True,
    )
    assert batch.limit_step is not None and batch.q_steps is not None
    low, high = np.array(POSITION).T
    beyond = np.any((batch.q_steps[:, 1:] < low) | (batch.q_steps[:, 1:] > high), axis=-1)
    expected = np.where(beyond.any(axis=1), np.argmax(beyond, axis=1), -1)
    np.testing.assert_array_equal(batch.limit_step, expected)
    assert np.all(batch.limit_cycle == 3)  # as the adaptive run: q2 crosses in cycle 3
    free = integrate_batch(Pseudoinverse(PlanarChain("RRR", LENGTHS.tolist())), circle(), starts)
    assert free.limit_step is None and free.limit_cycle is None


def test_fixed_steps_stop_at_the_step_beyond_the_limit() -> None:
    from repik.simulation import integrate_batch, simulate_fixed

    inverse = Pseudoinverse(arm())
    options = {"cycles": 4, "steps_per_cycle": 400, "backend": "numpy"}
    batch = integrate_batch(inverse, circle(), Q0[None], record_steps=True, **options)  # type: ignore[arg-type]
    assert batch.limit_step is not None and batch.q_steps is not None
    step = int(batch.limit_step[0])
    stopped = simulate_fixed(inverse, circle(), Q0, **options)  # type: ignore[arg-type]
    report = stopped.limits
    assert report is not None and report.stopped_by is not None
    assert (report.stopped_by.joint, report.stopped_by.bound) == ("q2", "lower")
    assert report.stopped_by.cycle == step // 400 + 1 == 3
    np.testing.assert_array_equal(stopped.q[-1], batch.q_steps[0, step + 1])
    assert stopped.cycles == 2 and stopped.drift.shape == (2,)
    ran_on = simulate_fixed(inverse, circle(), Q0, stop_at_limit=False, **options)  # type: ignore[arg-type]
    assert ran_on.cycles == 4 and ran_on.limits is not None
    assert ran_on.limits.stopped_by is None
    assert ran_on.limits.first_violation == report.first_violation
    adaptive = simulate(inverse, circle(), Q0, cycles=4)
    assert adaptive.limits is not None and adaptive.limits.stopped_by is not None
    assert (
        0 <= report.stopped_by.time_s - adaptive.limits.stopped_by.time_s < circle().length / 400
    )


def test_the_compiled_kernel_flags_the_same_step_as_numpy() -> None:
    """Every step is checked in both kernels: the crossing step is mid-cycle, not the
    end of a cycle, and equal to the NumPy kernel's and to the recorded states'."""
    from repik.manipulators import panda
    from repik.simulation import integrate_batch

    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    base = panda()
    bounds = base.limits.position.copy()
    bounds[1, 1] = 0.3  # q2 rises to about 0.35 mid-cycle and is back near −0.3 at its end
    arm = base.with_limits(position=bounds)
    p0 = arm.fk(q0)[:3]
    loop = Circle(center=p0 + np.array([0.1, 0.0, 0.0]), start=p0, normal=[0.0, 0.0, 1.0])
    starts = q0 + np.random.default_rng(1).uniform(-0.02, 0.02, (6, 7))
    options = {"cycles": 3, "speed": 0.1, "steps_per_cycle": 300, "relative": True}
    runs = {
        backend: integrate_batch(
            Pseudoinverse(arm), loop, starts, backend=backend, record_steps=True, **options
        )  # type: ignore[arg-type]
        for backend in ("numpy", "compiled")
    }
    assert runs["compiled"].backend == "compiled"
    steps = {name: run.limit_step for name, run in runs.items()}
    assert steps["numpy"] is not None and steps["compiled"] is not None
    np.testing.assert_array_equal(steps["compiled"], steps["numpy"])
    q = runs["compiled"].q_steps
    assert q is not None
    beyond = np.any((q[:, 1:] < bounds[:, 0]) | (q[:, 1:] > bounds[:, 1]), axis=-1)
    np.testing.assert_array_equal(steps["compiled"], np.where(beyond.any(1), beyond.argmax(1), -1))
    crossing = steps["compiled"]
    assert np.all(crossing >= 0) and np.all(crossing < 300)  # every start, in cycle 1
    ends = runs["compiled"].end_of_cycle
    assert np.all((ends >= bounds[:, 0]) & (ends <= bounds[:, 1]))  # the ends alone miss it
    unrecorded = integrate_batch(Pseudoinverse(arm), loop, starts, backend="compiled", **options)  # type: ignore[arg-type]
    assert unrecorded.limit_step is not None
    np.testing.assert_array_equal(unrecorded.limit_step, steps["numpy"])


def test_a_crossing_on_the_last_step_of_a_cycle_leaves_that_cycle_uncompleted() -> None:
    """As in the adaptive run, the cycle a control stops in is not a completed one, even
    when the fixed step that crosses the bound is the cycle's last."""
    from repik.simulation import integrate_batch, simulate_fixed

    options = {"steps_per_cycle": 400, "backend": "numpy"}
    free = integrate_batch(Pseudoinverse(arm()), circle(), Q0[None], record_steps=True, **options)  # type: ignore[arg-type]
    assert free.q_steps is not None
    q2 = free.q_steps[0, 1:401, 1]  # q2 after each step of cycle 1: smallest after the last
    assert int(np.argmin(q2)) == 399
    low = float(np.mean(np.sort(q2)[:2]))  # only the state after step 399 lies below it
    bounds = np.array(POSITION)
    bounds[1, 0] = low
    limited = Pseudoinverse(arm().with_limits(position=bounds))
    stopped = simulate_fixed(limited, circle(), Q0, cycles=2, **options)  # type: ignore[arg-type]
    report = stopped.limits
    assert report is not None and report.stopped_by is not None
    assert (report.stopped_by.joint, report.stopped_by.cycle) == ("q2", 1)
    assert stopped.cycles == 0 and stopped.drift.shape == (0,)
