"""Effort, excess effort, cycle change and tracking per cycle: closed forms on an arm with a
constant Jacobian, an independent quadrature (the integrals as extra ODE states), and the
batched measures against single fixed-step runs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from repik.errors import InputError
from repik.inverses import Pseudoinverse, WeightedPseudoinverse
from repik.manipulators import PlanarChain
from repik.simulation import integrate_batch, simulate_fixed
from repik.simulation.measures import batch_measures, cycle_measures
from repik.simulation.paths import Circle, Path, Polygon
from repik.simulation.simulate import SimulationResult, simulate

W = np.diag([1.0, 2.0, 3.0])
Q0_3R = np.array([0.2, 1.0, 0.8])


def ppp_arm() -> PlanarChain:
    """Three prismatic joints along x, y and the diagonal: J = [[1, 0, c], [0, 1, c]]."""
    return PlanarChain("PPP", [0.0, 0.0, 0.0], [0.0, np.pi / 2, -np.pi / 4])


def pinv(J: np.ndarray) -> np.ndarray:
    return J.T @ np.linalg.inv(J @ J.T)


def wpinv(J: np.ndarray) -> np.ndarray:
    Wi = np.linalg.inv(W)
    return Wi @ J.T @ np.linalg.inv(J @ Wi @ J.T)


def rrr() -> tuple[PlanarChain, Circle, Polygon]:
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    p0 = arm.fk(Q0_3R)
    square = Polygon.from_vertices(p0, p0 + np.array([[0.3, 0.0], [0.3, -0.3], [0.0, -0.3]]))
    return arm, Circle(p0 - 0.3 * p0 / np.linalg.norm(p0), p0), square


# --- closed forms ------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["circle", "polygon"])
def test_a_constant_jacobian_gives_the_closed_forms(kind: str) -> None:
    """With J constant, q̇ = G ẋ with G constant: over a circle ∮‖Gẋ‖² dt = v L tr(GᵀG)/2
    (the mean of t̂t̂ᵀ is I/2), over a polygon v Σ ℓₑ êᵀGᵀGê."""
    arm, q0, v = ppp_arm(), np.array([0.1, -0.2, 0.3]), 0.7
    p0 = arm.fk(q0)
    path: Path = (
        Circle(p0 + np.array([0.2, 0.1]), p0)
        if kind == "circle"
        else Polygon.from_vertices(p0, p0 + np.array([[0.4, 0.0], [0.1, 0.3]]))
    )
    J = arm.jacobian(q0)
    G, G_w = pinv(J), wpinv(J)

    def closed_form(M: np.ndarray) -> float:
        if kind == "circle":
            return v * path.length * np.trace(M) / 2
        V = path.vertices
        edges = np.diff(np.vstack([V, V[:1]]), axis=0)
        return v * sum(e @ M @ e / np.linalg.norm(e) for e in edges)

    cycles = 2
    plain = cycle_measures(simulate(Pseudoinverse(arm), path, q0, cycles=cycles, speed=v))
    # the control is the desired inverse: no excess (later cycles recompute ẋ at
    # s − k L, which differs from the simulator's arclength by round-off)
    assert plain.excess_effort[0] == 0.0 and plain.excess_effort[1] < 1e-28
    np.testing.assert_allclose(plain.effort, closed_form(G.T @ G), rtol=1e-13)
    weighted = cycle_measures(simulate(WeightedPseudoinverse(arm, W), path, q0, speed=v))
    np.testing.assert_allclose(weighted.effort, closed_form(G_w.T @ G_w), rtol=1e-13)
    D = G_w - G
    np.testing.assert_allclose(weighted.excess_effort, closed_form(D.T @ D), rtol=1e-12)


# --- against an independent quadrature ---------------------------------------------------


def reference(arm: PlanarChain, path: Path, cycles: int, speed: float) -> np.ndarray:
    """``(cycles, 2)``: E and X of the weighted pseudoinverse against the pseudoinverse,
    integrated as two extra ODE states ``Ė = ‖G_w ẋ‖²``, ``Ẋ = ‖(G_w − J⁺) ẋ‖²``, piece
    by piece, with the inverses' textbook formulas."""
    q, out = Q0_3R.copy(), np.zeros((cycles, 2))
    for k in range(cycles):
        for piece in range(path.n_pieces):
            a, b = path.breakpoints[piece], path.breakpoints[piece + 1]

            def rhs(t: float, y: np.ndarray, a: float = a, piece: int = piece) -> np.ndarray:
                xdot = path.task_velocity(a + speed * t, speed, 2, piece)
                J = arm.jacobian(y[:3])
                qdot = wpinv(J) @ xdot
                excess = qdot - pinv(J) @ xdot
                return np.concatenate([qdot, [qdot @ qdot, excess @ excess]])

            y0 = np.concatenate([q, [0.0, 0.0]])
            sol = solve_ivp(rhs, (0, (b - a) / speed), y0, "DOP853", rtol=1e-13, atol=1e-14)
            q, out[k] = sol.y[:3, -1], out[k] + sol.y[3:, -1]
    return out


@pytest.fixture(scope="module")
def rrr_runs() -> dict[str, SimulationResult]:
    arm, circle, square = rrr()
    inverse = WeightedPseudoinverse(arm, W)
    return {
        "circle": simulate(inverse, circle, Q0_3R, cycles=2, speed=0.5),
        "polygon": simulate(inverse, square, Q0_3R, cycles=2, speed=0.5),
    }


@pytest.mark.parametrize("kind", ["circle", "polygon"])
def test_effort_and_excess_match_an_independent_quadrature(
    kind: str, rrr_runs: dict[str, SimulationResult]
) -> None:
    result = rrr_runs[kind]
    measures = cycle_measures(result)
    expected = reference(result.inverse.manipulator, result.path, 2, 0.5)
    assert measures.desired == "pseudoinverse"
    np.testing.assert_allclose(measures.effort, expected[:, 0], rtol=1e-10)
    np.testing.assert_allclose(measures.excess_effort, expected[:, 1], rtol=1e-9)


def test_cycle_change_drift_and_maxima_are_read_per_cycle(
    rrr_runs: dict[str, SimulationResult],
) -> None:
    result = rrr_runs["polygon"]
    measures = cycle_measures(result)
    ends = result.end_of_cycle
    expected = [np.linalg.norm(ends[0] - result.q0), np.linalg.norm(ends[1] - ends[0])]
    np.testing.assert_allclose(measures.cycle_change, expected, rtol=1e-15)
    np.testing.assert_array_equal(measures.drift, result.drift)
    for k in range(2):
        in_cycle = result.cycle_index == k
        assert measures.max_tracking_error[k] == result.tracking_error[in_cycle].max()
        assert measures.max_joint_speed[k] == result.joint_speed[in_cycle].max()
    assert set(measures.summary()) == {
        "effort",
        "excess_effort",
        "cycle_change",
        "max_tracking_error",
    }


def test_the_excess_compares_on_the_commanded_task_velocity() -> None:
    """With task feedback ẋ = ẋ_d + K e: the pseudoinverse against itself has no excess."""
    arm, circle, _ = rrr()
    result = simulate(Pseudoinverse(arm), circle, Q0_3R, feedback=5.0, rtol=1e-6, atol=1e-6)
    measures = cycle_measures(result)
    assert measures.excess_effort[0] < 1e-28 and measures.effort[0] > 0.1


def test_a_desired_inverse_of_another_arm_is_refused(
    rrr_runs: dict[str, SimulationResult],
) -> None:
    with pytest.raises(InputError, match="desired inverse"):
        cycle_measures(
            rrr_runs["circle"],
            Pseudoinverse(ppp_arm()).__class__(PlanarChain("RRRR", [1.0, 1.0, 1.0, 1.0])),
        )


# --- batches -----------------------------------------------------------------------------


def test_batched_measures_equal_single_fixed_step_runs() -> None:
    arm, _, square = rrr()
    inverse = WeightedPseudoinverse(arm, W)
    starts = Q0_3R + np.array([[0.0, 0.0, 0.0], [0.05, -0.1, 0.07]])
    batch = integrate_batch(
        inverse,
        square,
        starts,
        cycles=2,
        steps_per_cycle=160,
        backend="numpy",
        relative=True,
        record_steps=True,
    )
    measures = batch_measures(batch)
    sparse = batch_measures(batch, track_stride=10)
    for b, q0 in enumerate(starts):
        path = square if b == 0 else Polygon(square.vertices + arm.fk(q0) - square.start)
        single = cycle_measures(simulate_fixed(inverse, path, q0, cycles=2, steps_per_cycle=160))
        for key in ("effort", "excess_effort", "cycle_change", "max_joint_speed"):
            np.testing.assert_allclose(getattr(measures, key)[b], getattr(single, key), rtol=1e-10)
        np.testing.assert_allclose(
            measures.max_tracking_error[b], single.max_tracking_error, rtol=1e-6, atol=1e-13
        )
    assert np.all(sparse.max_tracking_error <= measures.max_tracking_error)
    with pytest.raises(InputError, match="record_steps"):
        batch_measures(integrate_batch(inverse, square, starts[:1], backend="numpy"))


@pytest.mark.parametrize("desired", [None, "weighted"])
def test_recorded_first_stages_give_the_measures_of_the_evaluated_velocities(
    desired: str | None,
) -> None:
    """A compiled batch's measures from its recorded first stages (``qdot_steps``) equal,
    bit for bit, those that evaluate every sample's ``G(q) ẋ`` (the batch without them):
    on the square (piece ends, whose ``ẋ`` is not the next step's), two cycles, a
    singular start; and they do use the recorded values (altered ones change them)."""
    import dataclasses

    arm, _, square = rrr()
    inverse = Pseudoinverse(arm)
    G_d = None if desired is None else WeightedPseudoinverse(arm, W)
    starts = Q0_3R + np.array([[0.0, 0.0, 0.0], [0.05, -0.1, 0.07], [0.02, 0.03, -0.04]])
    starts = np.concatenate([starts, [[0.3, 0.0, 0.0]]])  # stretched: singular
    batch = integrate_batch(
        inverse,
        square,
        starts,
        cycles=2,
        steps_per_cycle=50,
        backend="compiled",
        relative=True,
        record_steps=True,
    )
    assert batch.backend == "compiled" and batch.qdot_steps is not None
    assert batch.singular.tolist() == [False, False, False, True]
    evaluated = dataclasses.replace(batch, qdot_steps=None, xdot_steps=None)
    got, want = batch_measures(batch, G_d), batch_measures(evaluated, G_d)
    for key in ("effort", "excess_effort", "max_joint_speed", "max_tracking_error"):
        assert np.array_equal(getattr(got, key), getattr(want, key), equal_nan=True), key
    assert np.isnan(got.effort[3]).all() and np.isfinite(got.effort[:3]).all()
    altered = dataclasses.replace(batch, qdot_steps=batch.qdot_steps * 1.5)
    assert np.all(batch_measures(altered, G_d).effort[:3] > 1.5 * got.effort[:3])


def test_compiled_tracking_of_a_panda_batch_matches_the_error_written_out() -> None:
    """The compiled tracking error (:mod:`repik.fast.task_error`) of a compiled batch
    against ``x_d`` written out here: the circle ``c + r(cos(s/r) u + sin(s/r) v)``
    moved to each start's tip, each start's orientation held; SciPy's angle."""
    from scipy.spatial.transform import Rotation

    from repik.manipulators import panda

    arm = panda()
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    starts = q0 + np.array([[0.0] * 7, [0.1, -0.05, 0.08, 0.1, -0.1, 0.05, 0.2]])
    tip = arm.fk(q0)[:3]
    center = tip - np.array([0.1, 0.0, 0.0])
    circle = Circle(center, tip, "ccw", normal=[0.0, 0.0, 1.0])
    steps, stride = 120, 10
    batch = integrate_batch(
        Pseudoinverse(arm),
        circle,
        starts,
        cycles=2,
        speed=0.1,
        steps_per_cycle=steps,
        backend="compiled",
        relative=True,
        record_steps=True,
    )
    assert batch.backend == "compiled" and batch.q_steps is not None
    measured = batch_measures(batch, track_stride=stride).max_tracking_error
    rows = np.arange(0, steps + 1, stride)  # the samples of a cycle (steps + 1 of them)
    s = rows * (circle.length / steps)
    x0 = arm.fk(starts)
    for b in range(len(starts)):
        p_d = center + 0.1 * (
            np.cos(s / 0.1)[:, None] * circle.u + np.sin(s / 0.1)[:, None] * circle.v
        )
        p_d = p_d + x0[b, :3] - tip
        for k in range(2):
            T = arm.pose(batch.q_steps[b, k * steps + rows])
            angle = (
                Rotation.from_rotvec(x0[b, 3:]).inv() * Rotation.from_matrix(T[:, :3, :3])
            ).magnitude()
            error = np.sqrt(np.sum((T[:, :3, 3] - p_d) ** 2, axis=-1) + angle**2)
            np.testing.assert_allclose(
                measured[b, k], error.max(), rtol=0, atol=1e-13
            )  # round-off
            assert error.max() > 1e-9  # an error the comparison resolves
