"""The base class's shared kinematics: one pass over the arm per call, overrides kept."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from repik.errors import AlgorithmicSingularityError
from repik.inverses import (
    AugmentedInverse,
    DampedPseudoinverse,
    ExtendedJacobianInverse,
    GeneralizedInverse,
    NullSpaceInverse,
    PostureInverse,
    Pseudoinverse,
    WeightedPseudoinverse,
)
from repik.manipulators import panda
from repik.manipulators.spatial import SerialChain

Q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
XDOT = np.array([0.1, -0.05, 0.02, 0.0, 0.1, -0.1])

INVERSES: dict[str, Callable[[SerialChain], GeneralizedInverse]] = {
    "pinv": Pseudoinverse,
    "weighted": lambda arm: WeightedPseudoinverse(arm, np.arange(1.0, 8.0)),
    "augmented": lambda arm: AugmentedInverse(arm, "sin(q1)*q3 + q5**2 + 0.5*q1 + q2 + 0.3*q7"),
    "posture": lambda arm: PostureInverse(arm, 2.0, Q + 0.1),
    "damped": lambda arm: DampedPseudoinverse(arm, 0.05),
    "extended": lambda arm: ExtendedJacobianInverse(arm, "cos(q1) + cos(q4)"),
    "null_space": lambda arm: NullSpaceInverse(arm, lambda q: 0.1 * np.ones((*q.shape[:-1], 6))),
}


def _count_frames(arm: SerialChain, monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    counts = {"frames": 0}
    original = arm._frames

    def counted(q: np.ndarray) -> object:
        counts["frames"] += 1
        return original(q)

    monkeypatch.setattr(arm, "_frames", counted)
    return counts


@pytest.mark.parametrize("name", INVERSES)
def test_one_call_evaluates_the_arm_once(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    arm = panda()
    inverse = INVERSES[name](arm)
    counts = _count_frames(arm, monkeypatch)
    qs = Q + np.random.default_rng(0).uniform(-0.1, 0.1, (3, 7))
    for call in (
        lambda: inverse.apply(Q, XDOT),
        lambda: inverse(qs),
        lambda: inverse.margin(qs),
        lambda: inverse._velocity(qs, XDOT),
    ):
        counts["frames"] = 0
        call()
        assert counts["frames"] == 1


def test_apply_is_the_least_squares_velocity() -> None:
    """``J⁺ẋ`` by NumPy's SVD pseudoinverse of the arm's ``J``, an independent formula."""
    arm = panda()
    expected = np.linalg.pinv(arm.jacobian(Q)) @ XDOT
    assert np.allclose(Pseudoinverse(arm).apply(Q, XDOT), expected, rtol=0, atol=1e-13)


class _Overridden(Pseudoinverse):
    """Overrides the ``q`` hooks only: every public call must see them."""

    def _evaluate(self, q: np.ndarray) -> np.ndarray:
        return 2.0 * super()._evaluate(q)

    def algorithmic_margin(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(np.clip(1.0 - q[..., 0], 0.0, None))


def test_overriding_a_q_hook_alone_keeps_its_effect() -> None:
    arm = panda()
    inverse = _Overridden(arm)
    G = np.linalg.pinv(arm.jacobian(Q))
    assert np.allclose(inverse(Q), 2.0 * G, atol=1e-13)
    assert np.allclose(inverse.apply(Q, XDOT), 2.0 * G @ XDOT, atol=1e-13)
    assert np.allclose(inverse._velocity(Q, XDOT), 2.0 * G @ XDOT, atol=1e-13)
    assert float(inverse.margin(Q + 0.95 * np.eye(7)[0])) == pytest.approx(0.05)
    with pytest.raises(AlgorithmicSingularityError, match="algorithmic singularity at q"):
        inverse.apply(Q + 1.5 * np.eye(7)[0], XDOT)


def test_a_subclass_that_overrides_check_regular_alone_keeps_its_check() -> None:
    from repik.errors import SingularityError

    class Strict(Pseudoinverse):
        def check_regular(self, q):  # type: ignore[no-untyped-def]
            raise SingularityError("strict: refused", q=q)

    inverse = Strict(panda())
    for call in (lambda: inverse(Q), lambda: inverse.apply(Q, XDOT), lambda: inverse.bias(Q)):
        with pytest.raises(SingularityError, match="strict: refused"):
            call()
