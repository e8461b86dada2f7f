"""Batched fixed-step integration: convergence order against DOP853, corner-aligned steps,
batch invariance, singular starts flagged without touching the others, relative paths,
the compiled backend's contract, and input checks."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

import repik.simulation.batch as batch_module
from repik.errors import (
    AlgorithmicSingularityError,
    InputError,
    KinematicSingularityError,
    PathError,
    SingularityError,
    UnknownNameError,
)
from repik.experiment import Experiment, load_experiment
from repik.fast import compiled
from repik.inverses import AugmentedInverse, NullSpaceInverse, Pseudoinverse
from repik.inverses.base import GeneralizedInverse
from repik.manipulators import PlanarChain, ppr_arm
from repik.simulation import (
    TABLEAUS,
    Circle,
    integrate_batch,
    paper_square,
    project_starts,
    sample_box,
    simulate,
    simulate_fixed,
    translated,
)
from repik.simulation.batch import step_grid
from repik.simulation.explicit_rk import explicit_rk_numpy

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
REF = {"rtol": 1e-13, "atol": 1e-14}  # DOP853 reference, well below the errors measured


@cache
def example(name: str) -> Experiment:
    return load_experiment(EXAMPLES / f"{name}.toml")


@cache
def reference(name: str, control: int) -> np.ndarray:
    e = example(name)
    sim = simulate(e.controls[control].inverse, e.path, e.q0, speed=e.speed, **REF)
    return sim.end_of_cycle[0]


def end_error(name: str, control: int, steps: int, method: str) -> float:
    e = example(name)
    batch = integrate_batch(
        e.controls[control].inverse,
        e.path,
        e.q0[None],
        speed=e.speed,
        steps_per_cycle=steps,
        method=method,
        backend="numpy",
    )
    return float(np.linalg.norm(batch.end_of_cycle[0, 0] - reference(name, control)))


def observed_order(errors: list[float], steps: list[int]) -> float:
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    return float(-slope)


# --- accuracy --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "control"),
    [("three_link_circle", 0), ("three_link_circle", 1), ("panda_circle", 0)],
)
def test_rk4_converges_at_order_four_to_dop853(name: str, control: int) -> None:
    steps = [50, 100, 200]
    errors = [end_error(name, control, n, "rk4") for n in steps]
    assert errors[0] > errors[1] > errors[2] > 1e-12
    assert 3.5 <= observed_order(errors, steps) <= 4.5


@pytest.mark.parametrize(("name", "control"), [("three_link_circle", 0), ("panda_circle", 0)])
def test_rk8_converges_at_order_eight(name: str, control: int) -> None:
    steps = [10, 20]  # errors ~1e-9 → 1e-11, clear of the reference's 1e-13
    errors = [end_error(name, control, n, "rk8") for n in steps]
    assert 7.0 <= observed_order(errors, steps) <= 9.0
    assert end_error(name, control, 80, "rk8") < 1e-12


@pytest.mark.parametrize("name", list(TABLEAUS))
def test_tableaus_are_explicit_and_consistent(name: str) -> None:
    t = TABLEAUS[name]
    assert np.allclose(np.triu(t.a), 0.0)
    assert abs(t.b.sum() - 1.0) < 1e-14
    assert np.allclose(t.a.sum(axis=1), t.c, atol=1e-14)
    assert abs(t.b @ t.c - 0.5) < 1e-14 and abs(t.b @ t.c**2 - 1 / 3) < 1e-14  # order ≥ 3


def test_steps_align_with_the_corners() -> None:
    square = paper_square()
    grid = step_grid(square, 10)
    assert grid.offsets.tolist() == [0, 3, 6, 8, 10]  # 2.5 steps per edge: largest remainders
    s_nodes = np.append(grid.s, square.length)
    assert set(square.breakpoints.tolist()) <= set(s_nodes.tolist())
    assert np.all(grid.piece == np.repeat(np.arange(4), np.diff(grid.offsets)))
    assert step_grid(square, 4).offsets.tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(InputError, match="steps_per_cycle"):
        step_grid(square, 3)


@pytest.mark.parametrize(
    "inverse",
    [Pseudoinverse(ppr_arm()), AugmentedInverse(ppr_arm(), gradient=[0.0, -0.9, 1.0])],
    ids=["pseudoinverse", "direct eq. (34)"],
)
def test_the_papers_square_agrees_with_dop853(inverse: GeneralizedInverse) -> None:
    q0 = np.zeros(3)
    ref = simulate(inverse, paper_square(), q0, cycles=2, rtol=1e-12, atol=1e-12)
    batch = integrate_batch(
        inverse,
        paper_square(),
        q0[None],
        cycles=2,
        steps_per_cycle=400,
        method="rk8",
        backend="numpy",
    )
    assert np.max(np.abs(batch.end_of_cycle[0] - ref.end_of_cycle)) < 1e-10
    np.testing.assert_allclose(batch.drift[0], ref.drift, rtol=1e-9, atol=1e-11)


# --- batches ---------------------------------------------------------------------------


def panda_starts(count: int) -> np.ndarray:
    e = example("panda_circle")
    return sample_box(e.q0, 0.2, count, seed=1)


def test_a_batch_of_one_gives_the_same_bits_as_a_batch_of_many() -> None:
    e = example("panda_circle")
    q = panda_starts(5)
    for control in e.controls:
        kwargs = {"speed": e.speed, "steps_per_cycle": 40, "relative": True, "cycles": 2}
        many = integrate_batch(control.inverse, e.path, q, backend="numpy", **kwargs)
        for i in (0, 3):
            one = integrate_batch(control.inverse, e.path, q[i : i + 1], backend="numpy", **kwargs)
            np.testing.assert_array_equal(one.end_of_cycle[0], many.end_of_cycle[i])


def test_per_start_drift_on_the_panda_matches_simulate() -> None:
    e = example("panda_circle")
    projection = project_starts(e.manipulator, panda_starts(3), e.q0)
    assert projection.converged.all()
    pinv = e.control("pinv").inverse
    batch = integrate_batch(
        pinv,
        e.path,
        projection.q,
        cycles=2,
        speed=e.speed,
        steps_per_cycle=100,
        method="rk8",
        backend="numpy",
    )
    for i, q0 in enumerate(projection.q):
        sim = simulate(pinv, e.path, q0, cycles=2, speed=e.speed)
        np.testing.assert_allclose(batch.drift[i], sim.drift, rtol=1e-8)
        assert np.max(np.abs(batch.end_of_cycle[i] - sim.end_of_cycle)) < 1e-9


def three_link() -> tuple[PlanarChain, Circle, np.ndarray]:
    arm = PlanarChain("RRR", [1.0, 1.0, 1.0])
    q0 = np.array([0.2, 1.0, 0.8])
    p0 = arm.fk(q0)
    return arm, Circle(p0 - 0.3 * p0 / np.linalg.norm(p0), p0), q0


@pytest.mark.parametrize(
    ("make", "error"),
    [
        (Pseudoinverse, KinematicSingularityError),
        (lambda arm: AugmentedInverse(arm, "q1 + q2 + q3"), AlgorithmicSingularityError),
    ],
    ids=["pseudoinverse", "augmented"],
)
def test_a_singular_start_is_flagged_and_the_others_run_as_alone(make, error) -> None:  # type: ignore[no-untyped-def]
    arm, circle, q0 = three_link()
    inverse = make(arm)
    near = q0 + np.array([0.01, -0.02, 0.03])
    starts = np.array([q0, [0.3, 0.0, 0.0], near])  # the middle one stretched
    batch = integrate_batch(inverse, circle, starts, cycles=2, steps_per_cycle=60, relative=True)
    assert batch.singular.tolist() == [False, True, False]
    assert batch.s_stop[1] == 0.0 and np.isnan(batch.s_stop[[0, 2]]).all()
    assert isinstance(batch.errors[1], error) and "at the start configuration" in str(
        batch.errors[1]
    )
    assert np.isnan(batch.drift[1]).all() and np.isfinite(batch.drift[[0, 2]]).all()
    np.testing.assert_array_equal(batch.q_final[1], starts[1])
    for i in (0, 2):
        alone = integrate_batch(
            inverse, circle, starts[i : i + 1], cycles=2, steps_per_cycle=60, relative=True
        )
        np.testing.assert_array_equal(alone.end_of_cycle[0], batch.end_of_cycle[i])


def test_a_start_whose_path_leaves_the_workspace_is_flagged() -> None:
    """The translated circle passes the reach of the arm: the adaptive run stops at a
    singularity; the fixed steps jump it, and the end-of-cycle check flags the start."""
    arm, circle, q0 = three_link()
    stretched = np.array([0.0, 0.25, 0.25])
    with pytest.raises(KinematicSingularityError):
        simulate(Pseudoinverse(arm), translated(circle, arm.fk(stretched) - arm.fk(q0)), stretched)
    batch = integrate_batch(
        Pseudoinverse(arm), circle, np.array([q0, stretched]), steps_per_cycle=200, relative=True
    )
    assert batch.singular.tolist() == [False, True]
    assert batch.kinds == (None, "lost") and "lost the path in cycle 1" in str(batch.errors[1])


class FlakyInverse(Pseudoinverse):
    """The pseudoinverse, but its batched evaluation raises where ``q1 > 1`` (a stand-in
    for a LAPACK failure at one row), although the margin there looks fine."""

    def _evaluate(self, q: np.ndarray) -> np.ndarray:
        if np.any(q[..., 0] > 1.0):
            raise np.linalg.LinAlgError("Singular matrix")
        return super()._evaluate(q)


def test_a_row_that_breaks_the_batched_call_does_not_break_the_others() -> None:
    arm, circle, q0 = three_link()
    starts = q0 + np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.02, 0.0, 0.0]])
    flaky, pinv = FlakyInverse(arm), Pseudoinverse(arm)
    batch = integrate_batch(flaky, circle, starts, steps_per_cycle=50, relative=True)
    good = integrate_batch(
        pinv, circle, starts[[0, 2]], steps_per_cycle=50, relative=True, backend="numpy"
    )
    assert batch.singular.tolist() == [False, True, False]
    assert "fixed step 0" in str(batch.errors[1])
    np.testing.assert_array_equal(batch.end_of_cycle[[0, 2]], good.end_of_cycle)


def test_relative_paths_follow_the_path_moved_to_each_start() -> None:
    arm, circle, q0 = three_link()
    other = q0 + np.array([0.05, -0.1, 0.08])
    pinv = Pseudoinverse(arm)
    batch = integrate_batch(
        pinv,
        circle,
        np.array([q0, other]),
        cycles=2,
        steps_per_cycle=100,
        method="rk8",
        relative=True,
    )
    moved = translated(circle, arm.fk(other) - arm.fk(q0))
    assert np.allclose(moved.tangent(np.linspace(0, 1, 7)), circle.tangent(np.linspace(0, 1, 7)))
    sim = simulate(pinv, moved, other, cycles=2)
    assert np.max(np.abs(batch.end_of_cycle[1] - sim.end_of_cycle)) < 1e-10
    nominal = integrate_batch(pinv, circle, q0[None], cycles=2, steps_per_cycle=100, method="rk8")
    np.testing.assert_array_equal(nominal.end_of_cycle[0], batch.end_of_cycle[0])


def test_simulate_fixed_samples_every_step_like_simulate() -> None:
    arm, circle, q0 = three_link()
    pinv = Pseudoinverse(arm)
    sim = simulate_fixed(pinv, circle, q0, cycles=2, steps_per_cycle=60)
    batch = integrate_batch(pinv, circle, q0[None], cycles=2, steps_per_cycle=60)
    np.testing.assert_array_equal(sim.end_of_cycle, batch.end_of_cycle[0])
    assert len(sim.s) == 2 * 61 and sim.method == "rk4" and sim.nfev == 2 * 60 * 4
    assert sim.max_tracking_error < 1e-6
    square = simulate_fixed(
        Pseudoinverse(ppr_arm()), paper_square(), np.zeros(3), steps_per_cycle=400
    )
    at_corners = np.diff(square.s, prepend=-1.0) == 0.0  # each piece's samples hold both ends
    np.testing.assert_array_equal(square.s[at_corners], paper_square().breakpoints[1:-1])
    assert np.allclose(square.x[at_corners], paper_square().corners[1:-1], atol=1e-9)
    with pytest.raises(SingularityError, match="at the start configuration"):
        simulate_fixed(pinv, circle.__class__(center=[2.5, 0.0], start=[3.0, 0.0]), np.zeros(3))


# --- backends and input checks -----------------------------------------------------------


@pytest.mark.parametrize("control", [0, 1])
def test_the_compiled_kernel_agrees_with_numpy(control: int) -> None:
    e = example("panda_circle")
    inverse = e.controls[control].inverse
    assert compiled(inverse) is not None  # both Panda controls compile
    q = panda_starts(4)
    kwargs = {"speed": e.speed, "steps_per_cycle": 50, "relative": True, "cycles": 2}
    fast = integrate_batch(inverse, e.path, q, backend="compiled", **kwargs)
    slow = integrate_batch(inverse, e.path, q, backend="numpy", **kwargs)
    assert fast.backend == "compiled" and slow.backend == "numpy"
    np.testing.assert_allclose(fast.end_of_cycle, slow.end_of_cycle, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fast.singular, slow.singular)


@pytest.mark.parametrize("control", [0, 1])
def test_a_recorded_compiled_batch_keeps_each_steps_first_stage(control: int) -> None:
    """``qdot_steps[:, k]`` is ``G(q_steps[:, k]) ẋ + b`` at ``xdot_steps[k]``, the path's
    ``ẋ`` at the start of step ``k`` (``s`` of the step grid), to the bit of the compiled
    velocities; the NumPy backend records none; a singular start's rows are NaN."""
    e = example("panda_circle")
    inverse = e.controls[control].inverse
    q = np.concatenate([panda_starts(5), np.zeros((1, 7))])  # the last one stretched
    kwargs = {"speed": e.speed, "steps_per_cycle": 30, "relative": True, "cycles": 2}
    batch = integrate_batch(inverse, e.path, q, backend="compiled", record_steps=True, **kwargs)
    assert batch.qdot_steps is not None and batch.xdot_steps is not None
    assert batch.q_steps is not None and batch.qdot_steps.shape == (6, 60, 7)
    grid = step_grid(e.path, 30)
    xdot = e.path.task_velocity(np.tile(grid.s, 2), e.speed, 6, np.tile(grid.piece, 2))
    np.testing.assert_array_equal(batch.xdot_steps, xdot)
    c = compiled(inverse)
    assert c is not None
    for k in range(60):
        again = c.velocities(batch.q_steps[:5, k], batch.xdot_steps[k])
        assert np.array_equal(batch.qdot_steps[:5, k], again)
    assert batch.singular.tolist() == [False] * 5 + [True]
    assert np.all(np.isnan(batch.qdot_steps[5]))
    slow = integrate_batch(inverse, e.path, q, backend="numpy", record_steps=True, **kwargs)
    assert slow.qdot_steps is None and slow.xdot_steps is None
    plain = integrate_batch(inverse, e.path, q, backend="compiled", **kwargs)
    assert plain.qdot_steps is None
    np.testing.assert_array_equal(plain.end_of_cycle, batch.end_of_cycle)


def test_a_start_stopped_midway_keeps_its_first_stages_before_the_stop() -> None:
    """A start the compiled kernel flags midway (its states rerun in NumPy): its first
    stages before the stop are ``velocities`` of its recorded states, bit for bit; NaN
    from the stop on."""
    arm, circle, q0 = three_link()
    inverse = Pseudoinverse(arm)
    inverse.singularity_tol = 0.2  # the start below comes within it in its first cycle
    starts = np.array([q0, [-0.157, 0.514, 0.734]])
    batch = integrate_batch(
        inverse, circle, starts, cycles=2, steps_per_cycle=60, relative=True, record_steps=True
    )
    assert batch.kinds == (None, "kinematic") and batch.s_stop[1] > 0.0
    assert batch.q_steps is not None and batch.qdot_steps is not None
    assert batch.xdot_steps is not None
    stop = int(np.flatnonzero(np.isnan(batch.q_steps[1]).any(axis=-1))[0]) - 1
    assert 0 < stop < 60
    c = compiled(inverse)
    assert c is not None
    for b, rows in [(0, 120), (1, stop)]:
        again = c.velocities(batch.q_steps[b, :rows], batch.xdot_steps[:rows])
        assert np.array_equal(batch.qdot_steps[b, :rows], again)
    assert np.all(np.isnan(batch.qdot_steps[1, stop:]))


def test_a_start_flagged_but_regular_in_numpy_gets_every_first_stage_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The compiled kernel flags a start (here forced, as a threshold case near the
    singularity tolerance would) that the NumPy rerun finds regular: its states are
    NumPy's, so all its first stages are ``velocities`` of them, none NaN."""
    arm, circle, q0 = three_link()
    inverse = Pseudoinverse(arm)
    real = batch_module._kernel

    def flagging(*args, **kwargs):  # type: ignore[no-untyped-def]
        name, kernel = real(*args, **kwargs)

        def flagged(*a, rates):  # type: ignore[no-untyped-def]
            states, stop = kernel(*a, rates=rates)
            stop = np.array(stop)
            stop[1] = 10  # as a flagged lane: NaN rates from its stop on
            if rates is not None:
                rates[1, 10:] = np.nan
            return states, stop

        return name, flagged

    monkeypatch.setattr(batch_module, "_kernel", flagging)
    starts = np.array([q0, q0 + 0.05])
    batch = integrate_batch(
        inverse, circle, starts, cycles=1, steps_per_cycle=40, relative=True, record_steps=True
    )
    assert batch.backend == "compiled" and not batch.singular.any()
    assert batch.q_steps is not None and batch.qdot_steps is not None
    assert batch.xdot_steps is not None
    c = compiled(inverse)
    assert c is not None
    again = c.velocities(batch.q_steps[1, :40], batch.xdot_steps)
    assert np.array_equal(batch.qdot_steps[1], again)


def test_auto_falls_back_to_numpy_where_repik_fast_has_no_kernel() -> None:
    """A null-space inverse with a callable ``w`` has no compiled form: ``"auto"`` runs it
    in NumPy, ``"compiled"`` refuses it."""
    arm, circle, q0 = three_link()
    inverse = NullSpaceInverse(arm, lambda q: np.zeros((*q.shape[:-1], 2)))
    assert compiled(inverse) is None
    auto = integrate_batch(inverse, circle, q0[None], steps_per_cycle=40)
    slow = integrate_batch(inverse, circle, q0[None], steps_per_cycle=40, backend="numpy")
    assert auto.backend == "numpy"
    np.testing.assert_array_equal(auto.end_of_cycle, slow.end_of_cycle)
    with pytest.raises(InputError, match="backend 'compiled': no compiled kernel"):
        integrate_batch(inverse, circle, q0[None], steps_per_cycle=40, backend="compiled")


def test_explicit_rk_numpy_keeps_the_contract() -> None:
    arm, _, q0 = three_link()
    pinv = Pseudoinverse(arm)
    t = TABLEAUS["rk4"]
    q = np.array([q0, [0.3, 0.0, 0.0]])
    xdot = np.zeros((6, 4, 2))
    xdot[..., 0] = 0.1
    states, stop = explicit_rk_numpy(
        pinv, q, xdot, np.full(6, 0.1), t.a, t.b, np.array([1, 5], dtype=np.int64)
    )
    assert states.shape == (2, 2, 3) and stop.dtype == np.int64 and stop.tolist() == [-1, 0]
    np.testing.assert_array_equal(states[1], [q[1], q[1]])  # frozen where it stopped
    assert np.allclose(arm.fk(states[0, 1]) - arm.fk(q0), [0.06, 0.0], atol=1e-12)


def test_bad_input_names_the_argument() -> None:
    arm, circle, q0 = three_link()
    pinv = Pseudoinverse(arm)
    with pytest.raises(UnknownNameError, match="rk5"):
        integrate_batch(pinv, circle, q0[None], method="rk5")
    with pytest.raises(UnknownNameError, match="backend"):
        integrate_batch(pinv, circle, q0[None], backend="gpu")
    with pytest.raises(InputError, match="q0s"):
        integrate_batch(pinv, circle, q0)
    with pytest.raises(PathError, match=r"q0s\[1\]"):
        integrate_batch(pinv, circle, np.array([q0, q0 + 0.1]))
    with pytest.raises(InputError, match="track_tol"):
        integrate_batch(pinv, circle, q0[None], track_tol=0.0)
    if compiled(pinv) is None:
        with pytest.raises(InputError, match="backend 'compiled'"):
            integrate_batch(pinv, circle, q0[None], backend="compiled")
