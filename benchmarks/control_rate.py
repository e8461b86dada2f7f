"""Control rate: ``q̇ = G(q) ẋ`` for one Panda configuration per call (pseudoinverse).

Compares ``repik.fast.compiled(inverse).velocity`` with Pinocchio + NumPy
(``computeJointJacobians``, ``getFrameJacobian``, ``J.T @ solve(J Jᵀ, ẋ)``) and repik's
NumPy ``inverse.apply``, and the compiled designed inverse of
:mod:`benchmarks.drift_map`. Then ``apply`` on the NumPy path for each inverse class
(pseudoinverse, weighted, augmented, posture, damped, extended Jacobian, designed), each
against the same Pinocchio + NumPy peer. Prints the median and range over repeated
batches of calls.
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks._common import START, machine, summary, timed
from benchmarks.drift_map import designed_inverse, pinocchio_panda
from repik.fast import compiled
from repik.inverses import (
    AugmentedInverse,
    DampedPseudoinverse,
    ExtendedJacobianInverse,
    PostureInverse,
    Pseudoinverse,
    WeightedPseudoinverse,
)
from repik.manipulators import panda


def per_call(fn: object, calls: int, repeats: int) -> np.ndarray:
    def batch() -> None:
        for _ in range(calls):
            fn()  # type: ignore[operator]

    return timed(batch, repeats) / calls


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--calls", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    print(machine())
    import pinocchio as pin

    inverse = Pseudoinverse(panda())
    c = compiled(inverse)
    d = compiled(designed_inverse())  # type: ignore[arg-type]
    assert c is not None and d is not None
    q, x = START.copy(), np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    model, data, frame = pinocchio_panda()

    def pinocchio() -> np.ndarray:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        return J.T @ np.linalg.solve(J @ J.T, x)

    print("control rate, Panda flange, pose task, one configuration per call (pinv unless named)")
    rows = {
        "repik compiled velocity": per_call(lambda: c.velocity(q, x), args.calls, args.repeats),
        "repik compiled velocity, designed inverse": per_call(
            lambda: d.velocity(q, x), args.calls, args.repeats
        ),
        "Pinocchio + NumPy": per_call(pinocchio, args.calls, args.repeats),
        "repik NumPy inverse.apply": per_call(
            lambda: inverse.apply(q, x), max(args.calls // 20, 100), args.repeats
        ),
    }
    peer = np.median(rows["Pinocchio + NumPy"])
    for label, t in rows.items():
        print(f"  {label}: {summary(t, 1e6, 'µs')}, {peer / np.median(t):.2f}× Pinocchio's rate")
    print(f"  max |compiled − Pinocchio| = {np.abs(c.velocity(q, x) - pinocchio()).max():.1e}")
    arm = inverse.manipulator
    numpy_path = {
        "pseudoinverse": inverse,
        "weighted pseudoinverse": WeightedPseudoinverse(arm, np.arange(1.0, 8.0)),
        "augmented, nonlinear h": AugmentedInverse(arm, "sin(q1)*q3 + q5**2 + q2 + 0.3*q7"),
        "posture (k = 2)": PostureInverse(arm, 2.0, START),
        "damped (λ = 0.05)": DampedPseudoinverse(arm, 0.05),
        "extended Jacobian": ExtendedJacobianInverse(arm, "cos(q1) + cos(q4)"),
        "designed": designed_inverse(),
    }
    print("NumPy path, inverse.apply(q, ẋ), one configuration per call")
    calls = max(args.calls // 20, 100)
    for label, inv in numpy_path.items():
        t = per_call(lambda inv=inv: inv.apply(q, x), calls, args.repeats)  # type: ignore[misc]
        print(f"  {label}: {summary(t, 1e6, 'µs')}, {np.median(t) / peer:.1f}× Pinocchio's time")


if __name__ == "__main__":
    main()
