"""A design's verification: where its path goes, against independent simulations."""

from __future__ import annotations

import numpy as np
import pytest

from repik.design.engine import design_inverse
from repik.design.verification import RADII, VerifyOptions, verification_circle
from repik.inverses import Pseudoinverse
from repik.manipulators import PlanarChain
from repik.region import Box
from repik.simulation import simulate

ARM = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.4])
Q0 = np.array([0.3, 0.9, 0.8, 0.7])
FAMILIES = [{"kind": "linear"}, {"kind": "polynomial", "degree": 2}]


def first_outside(q: np.ndarray, box: Box) -> int | None:
    """Index of the first row of ``q`` outside ``box`` (bounds widened by 1e-9)."""
    out = np.any((q < box.lower - 1e-9) | (q > box.upper + 1e-9), axis=1)
    return int(np.argmax(out)) if out.any() else None


def run(region: Box, radius: float | None):  # type: ignore[no-untyped-def]
    verify = VerifyOptions(start=Q0, radius=radius, cycles=1, lbc_samples=16, baselines=False)
    return design_inverse(ARM, FAMILIES, region, rule="sobol", points=512, verify=verify)


def test_a_path_that_leaves_the_region_says_where() -> None:
    region = Box(Q0 - 0.05, Q0 + 0.05)
    result = run(region, 0.2)
    v = result.verification
    assert v is not None and v.path is not None and v.left_region_at_s is not None
    again = simulate(result.inverse, verification_circle(ARM, Q0, 0.2), Q0, speed=0.2)
    k = first_outside(again.q, region)
    assert k is not None and v.left_region_at_s == pytest.approx(float(again.s[k]), abs=1e-6)
    leaving = again.q[k]
    out = (leaving < region.lower - 1e-9) | (leaving > region.upper + 1e-9)
    assert v.left_region_joint == ARM.joint_names[int(np.flatnonzero(out)[0])]
    margins = result.inverse.margin(again.q)
    assert v.path_margin == pytest.approx(float(margins.min()), rel=1e-6)
    # the first cycle's joint path, as the design figure draws it: from q0, its tip on
    # the circle, and back to q0 up to the first cycle's drift
    q = v.trajectory
    assert q is not None and v.drift is not None
    np.testing.assert_allclose(q[0], Q0, atol=1e-15)
    tip = ARM.fk(q)[:, :2] - v.path.center
    np.testing.assert_allclose(np.linalg.norm(tip, axis=-1), 0.2, atol=1e-8)
    assert np.linalg.norm(q[-1] - Q0) == pytest.approx(v.drift[0], rel=1e-9, abs=1e-12)


def test_the_default_circle_keeps_the_desired_inverse_inside() -> None:
    region = Box(Q0 - 0.03, Q0 + 0.03)  # the 0.05 m circle moves q1 by 0.048, 0.025 m by 0.024
    # the largest default circle takes the pseudoinverse out of this region
    big = simulate(Pseudoinverse(ARM), verification_circle(ARM, Q0, RADII[0]), Q0, speed=0.05)
    assert first_outside(big.q, region) is not None
    v = run(region, None).verification
    assert v is not None and v.path is not None and v.path.radius < RADII[0]
    chosen = int(np.argmin(np.abs(np.array(RADII) - v.path.radius)))
    assert v.path.radius == pytest.approx(RADII[chosen], rel=1e-12)
    desired = simulate(Pseudoinverse(ARM), v.path, Q0, speed=v.path.radius)
    assert first_outside(desired.q, region) is None
    larger = RADII[chosen - 1]
    wider = simulate(Pseudoinverse(ARM), verification_circle(ARM, Q0, larger), Q0, speed=larger)
    assert first_outside(wider.q, region) is not None  # the largest that fits was chosen
