"""The task-aware design: at the floor, below the box design on the same task, closed,
certified on its tube."""

from __future__ import annotations

import numpy as np
import pytest

from repik.design.engine import design_inverse
from repik.design.task import Task, design_for_task
from repik.errors import InputError
from repik.inverses import DampedPseudoinverse
from repik.manipulators import PlanarChain
from repik.simulation import Circle, cycle_measures, simulate

ARM = PlanarChain("RRR", [1.0, 0.8, 0.6])  # position task: n = 3, m = 2, r = 1
Q0 = np.array([0.3, 0.9, 0.7])
FAMILIES = [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}]


def task() -> Task:
    p0 = ARM.fk(Q0)
    path = Circle(p0 - [0.3, 0.0], p0)
    return Task(path, Q0, path.length, name="circle")  # one cycle per second


@pytest.fixture(scope="module")
def designed():  # type: ignore[no-untyped-def]
    return design_for_task(ARM, FAMILIES, [task()], radius=0.05, epsilon=0.05, cycles=3)


def test_the_task_design_sits_at_the_floor_and_closes(designed) -> None:  # type: ignore[no-untyped-def]
    check = designed.checks[0]
    assert np.all(check.drift < 1e-9)
    assert np.all(check.excess >= check.floor * (1 - 1e-6))  # nothing closes below the floor
    assert check.excess[0] < 1.05 * check.floor
    assert check.left_tube_at_s is None and check.failure is None
    # in memory as when loaded from design.json, the inverse's region is the tube itself
    assert designed.inverse.region is designed.tube


def test_the_task_design_beats_the_box_design_on_the_task(designed) -> None:  # type: ignore[no-untyped-def]
    t = task()
    box = designed.tube.bounding_box()
    boxed = design_inverse(ARM, FAMILIES, box, epsilon=0.05, points=12, verify=None)
    # Both measured independently of the design code: adaptive simulation, shared measures.
    excess = {}
    for name, inverse in (("task", designed.inverse), ("box", boxed.inverse)):
        run = simulate(inverse, t.path, Q0, speed=t.speed, rtol=1e-10, atol=1e-10)
        excess[name] = cycle_measures(run).excess_effort
        assert np.linalg.norm(run.end_of_cycle[-1] - Q0) < 1e-8
    np.testing.assert_allclose(excess["task"], designed.checks[0].excess[:1], rtol=1e-5)
    assert excess["task"][0] <= excess["box"][0]


def test_the_margin_is_certified_on_the_tube(designed) -> None:  # type: ignore[no-untyped-def]
    margin = designed.margin
    assert margin.meets_epsilon
    assert margin.certified is not None and margin.certified >= 0.05
    # and observed independently at points of the tube the optimiser never saw
    points = designed.tube.sample(4000, seed=99)
    assert float(designed.inverse.algorithmic_margin(points).min()) >= margin.certified


def test_bad_task_designs_are_refused() -> None:
    with pytest.raises(InputError, match="at least one Task"):
        design_for_task(ARM, FAMILIES, [])
    with pytest.raises(InputError, match="not an exact inverse"):
        design_for_task(ARM, FAMILIES, [task()], desired=DampedPseudoinverse(ARM, 0.1))
    with pytest.raises(InputError, match="radius"):
        design_for_task(ARM, FAMILIES, [task()], radius=-1.0)


def test_a_refutation_outside_the_tube_refutes_nothing_there(designed) -> None:  # type: ignore[no-untyped-def]
    from repik.design.proof import NOT_PROVEN, REFUTED, MarginProof
    from repik.design.tube_check import read_for_tube

    tube = designed.tube
    far = tube.lines[0][0] + 3 * tube.radius  # in a cover box's corner, off the tube
    near = tube.lines[0][0]
    for q, status in ((far, NOT_PROVEN), (near, REFUTED)):
        proof = MarginProof(
            REFUTED, 0.05, None, 1, 0.0, "m", "r", counterexample=q, counterexample_margin=0.01
        )
        assert read_for_tube(tube, proof).status == status
