"""Drift map throughput: 10⁴ Panda starts, one cycle of the 0.1 m circle, 1000 RK4 steps.

Times the compiled kernel (``repik.fast.compiled(inverse).explicit_rk``), the user-facing
``repik.simulation.batch.integrate_batch(backend="compiled")`` when it exists, and a
Python loop over Pinocchio doing the same RK4 on a subset, for the pseudoinverse and a
designed-like repeatable inverse (augmented, ``v(q) = ∇q3`` plus 99 small Legendre
product terms: a stand-in until the design engine provides one).
"""

from __future__ import annotations

import argparse
import importlib.metadata
from pathlib import Path

import numpy as np
from benchmarks._common import RK4_A, RK4_B, START, circle_schedule, machine, summary, timed

from repik.fast import compiled
from repik.inverses import AugmentedInverse, Pseudoinverse
from repik.manipulators import panda


class DesignedLike(AugmentedInverse):
    """``h = q3`` plus small product-term corrections, exposed as a ``gradient_field``."""

    def __init__(self, terms: object, coefficients: np.ndarray) -> None:
        super().__init__(panda(), gradient=[0, 0, 1.0, 0, 0, 0, 0])
        self.gradient_field = (terms, coefficients)


def designed_like(count: int = 100, seed: int = 0) -> DesignedLike:
    from repik.design.terms import ProductTerms

    rng = np.random.default_rng(seed)
    kinds = np.zeros((count, 7), dtype=np.int8)
    orders = np.zeros((count, 7), dtype=np.intp)
    orders[0, 2] = 1  # P1(u3) = (q3 − c3)/s3: the gradient of q3 up to scale
    for t in range(1, count):
        joints = rng.choice(7, size=2, replace=False)
        orders[t, joints] = rng.integers(1, 4, size=2)
    terms = ProductTerms(kinds, orders, START.copy(), np.full(7, 0.3))
    coefficients = np.zeros((count, 1))
    coefficients[0, 0] = 0.3
    coefficients[1:, 0] = 1e-3 * rng.normal(size=count - 1)
    return DesignedLike(terms, coefficients)


def pinocchio_rk4(q0: np.ndarray, xdot: np.ndarray, h: np.ndarray, weights: object) -> np.ndarray:
    """The same RK4 with Pinocchio's Jacobian and ``np.linalg.solve(J Jᵀ, ẋ)`` (pinv only)."""
    import pinocchio as pin

    model, data, frame = weights  # type: ignore[misc]

    def G_xdot(q: np.ndarray, x: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        return J.T @ np.linalg.solve(J @ J.T, x)

    q = q0.copy()
    for k in range(h.shape[0]):
        K = []
        for i in range(4):
            y = q + h[k] * sum(RK4_A[i, j] * K[j] for j in range(i))
            K.append(G_xdot(y, xdot[k, i]))
        q = q + h[k] * sum(RK4_B[i] * K[i] for i in range(4))
    return q


def pinocchio_panda() -> tuple[object, object, int]:
    import pinocchio as pin

    for file in importlib.metadata.files("example-robot-data") or ():
        if file.as_posix().endswith("panda_description/urdf/panda.urdf"):
            full = pin.buildModelFromUrdf(str(Path(str(file.locate()))))
            locked = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
            model = pin.buildReducedModel(full, locked, pin.neutral(full))
            return model, model.createData(), model.getFrameId("panda_link8")
    raise FileNotFoundError("panda.urdf of example-robot-data")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--starts", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--pinocchio-starts", type=int, default=20)
    args = parser.parse_args(argv)
    print(machine())
    rng = np.random.default_rng(0)
    q0 = START + rng.uniform(-0.2, 0.2, (args.starts, 7))
    xdot, h = circle_schedule(args.steps)
    save = np.array([args.steps - 1])
    print(f"drift map: {args.starts} starts, {args.steps} RK4 steps, one cycle, Panda pose task")
    pin_setup = pinocchio_panda()
    sub = q0[: args.pinocchio_starts]
    t_pin = timed(lambda: [pinocchio_rk4(q, xdot, h, pin_setup) for q in sub], 1)
    per_pin = np.median(t_pin) / sub.shape[0]
    print(f"  Pinocchio loop, pinv: {per_pin * 1e3:.1f} ms per start ({sub.shape[0]} starts)")
    reference = np.array([pinocchio_rk4(q, xdot, h, pin_setup) for q in sub[:3]])
    arm = panda()
    for label, inverse in (("pinv", Pseudoinverse(arm)), ("designed-like", designed_like())):
        c = compiled(inverse)
        assert c is not None
        run = lambda c=c: c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, save)  # noqa: E731
        times = timed(run, args.repeats)
        states, singular = run()
        per = np.median(times) / args.starts
        print(f"  compiled {label}: {summary(times)} for {args.starts} starts, "
              f"{per * 1e6:.1f} µs per start, {per_pin / per:.0f}× the Pinocchio loop per start; "
              f"singular starts: {int(np.sum(singular >= 0))}")  # fmt: skip
        if label == "pinv":
            err = np.abs(states[:3, -1] - reference).max()
            print(f"    max |compiled − Pinocchio| after one cycle (3 starts): {err:.1e} rad")
        try:
            from repik.simulation.batch import integrate_batch  # type: ignore[attr-defined]
        except ImportError:
            print("    repik.simulation.batch.integrate_batch: not available yet")
            continue
        print(f"    integrate_batch exists ({integrate_batch.__name__}); time it via its own API")


if __name__ == "__main__":
    main()
