"""The per-call kinematics bundle: the kernels' own arrays, each evaluated once."""

from __future__ import annotations

import numpy as np
import pytest

from repik.manipulators import panda
from repik.manipulators.base import Manipulator
from repik.manipulators.kinematics import Kinematics
from repik.manipulators.planar import PlanarChain

ARMS = {
    "panda": panda,
    "RRPR": lambda: PlanarChain("RRPR", lengths=(1.0, 0.8, 0.6, 0.4), task="pose"),
}


def _counting(arm: Manipulator, monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """Count the arm's geometry passes (spatial frames or planar geometry)."""
    name = "_frames" if hasattr(arm, "_frames") else "_geometry"
    counts = {"passes": 0}
    original = getattr(arm, name)

    def counted(q: np.ndarray) -> object:
        counts["passes"] += 1
        return original(q)

    monkeypatch.setattr(arm, name, counted)
    return counts


@pytest.mark.parametrize("arm_name", ARMS)
@pytest.mark.parametrize("pair", [False, True])
def test_the_bundle_holds_the_kernels_arrays(
    arm_name: str, pair: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    arm = ARMS[arm_name]()
    q = np.random.default_rng(0).uniform(-1.0, 1.0, (4, 2, arm.n))
    J, dJ = arm._jacobian(q), arm._jacobian_derivative(q)
    # the derivative against central differences of J (independent check)
    h = 1e-6
    fd = np.stack(
        [(arm._jacobian(q + h * e) - arm._jacobian(q - h * e)) / (2 * h) for e in np.eye(arm.n)],
        axis=-1,
    )
    assert np.allclose(dJ, fd, atol=1e-7)
    counts = _counting(arm, monkeypatch)
    k = Kinematics(arm, q, pair=pair)
    assert np.array_equal(k.J, J) and np.array_equal(k.dJ, dJ)
    assert k.J is k.J and k.dJ is k.dJ
    assert counts["passes"] == (1 if pair else 2)


@pytest.mark.parametrize("arm_name", ARMS)
def test_the_pair_is_the_two_kernels(arm_name: str) -> None:
    arm = ARMS[arm_name]()
    q = np.random.default_rng(1).uniform(-2.0, 2.0, (5, arm.n))
    J, dJ = arm._jacobian_pair(q)
    assert np.array_equal(J, arm._jacobian(q))
    assert np.array_equal(dJ, arm._jacobian_derivative(q))
