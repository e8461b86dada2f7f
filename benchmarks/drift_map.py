"""Drift map throughput: 10⁴ Panda starts, one cycle of the 0.1 m circle, 1000 RK4 steps.

Times the compiled kernel (``repik.fast.compiled(inverse).explicit_rk``), the user-facing
``repik.simulation.integrate_batch(backend="compiled")`` on the same problem, and a
Python loop over Pinocchio doing the same RK4 on a subset, for the pseudoinverse and a
designed repeatable inverse (``repik.design_inverse``: linear + cubic polynomial basis on
the ±0.3 rad box about the start; its coefficients are cached in ``benchmarks/`` as
``designed-<hash of the inputs>.npz``, the design itself takes about 30 s).

Then the command a user runs, as a whole process: ``repik drift
examples/panda_circle.toml --starts N --cycles 1 --control pinv`` (with its integrator
set to the same fixed RK4 steps, its start projection, measures, ``results.json``,
``drift.npz`` and figures), its wall and CPU time (the child's user + system) against the
Pinocchio loop's time for the same ``N`` starts (its per-start time × ``N``).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._common import (
    CENTER,
    RADIUS,
    RK4_A,
    RK4_B,
    SPEED,
    START,
    circle_schedule,
    machine,
    summary,
    timed,
)
from repik.fast import compiled
from repik.inverses import Pseudoinverse
from repik.manipulators import panda

FAMILIES: list[dict[str, object]] = [{"kind": "linear"}, {"kind": "polynomial", "degree": 3}]
DESIGN = {"epsilon": 0.05, "rule": "sobol", "points": 4096, "starts": 1}


def designed_inverse() -> object:
    """The designed inverse of the module docstring, from the cache when it is there."""
    from repik.design import design_inverse
    from repik.design.bases import build_basis
    from repik.design.designed import DesignedInverse
    from repik.region import Box

    arm = panda()
    region = Box(START - 0.3, START + 0.3)
    inputs = json.dumps([FAMILIES, DESIGN, START.tolist(), importlib.metadata.version("repik")])
    key = hashlib.sha256(inputs.encode()).hexdigest()[:16]
    cache = Path(__file__).with_name(f"designed-{key}.npz")
    if cache.exists():
        coefficients = np.load(cache)["coefficients"]
        basis = build_basis(FAMILIES, arm.n, region=region, manipulator=arm)
        return DesignedInverse(arm, basis, coefficients)
    result = design_inverse(arm, FAMILIES, region, verify=None, **DESIGN)  # type: ignore[arg-type]
    np.savez(cache, coefficients=result.coefficients)
    return result.inverse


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
    parser.add_argument(
        "--whole-only", action="store_true", help="only the Pinocchio loop and the command"
    )
    parser.add_argument("--command-repeats", type=int, default=3)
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
    if args.command_repeats > 0:  # 0: the kernels alone
        whole_process(args.starts, args.steps, args.command_repeats, per_pin)
    if args.whole_only:
        return
    reference = np.array([pinocchio_rk4(q, xdot, h, pin_setup) for q in sub[:3]])
    arm = panda()
    designed = designed_inverse()
    field = getattr(designed, "gradient_field", None)
    terms = "?" if field is None else field[0].size
    for label, inverse in (("pinv", Pseudoinverse(arm)), (f"designed ({terms} terms)", designed)):
        c = compiled(inverse)  # type: ignore[arg-type]
        assert c is not None
        run = lambda c=c: c.explicit_rk(q0, xdot, h, RK4_A, RK4_B, save)  # noqa: E731
        times = timed(run, args.repeats)
        states, singular = run()
        per = np.median(times) / args.starts
        print(
            f"  compiled {label}: {summary(times)} for {args.starts} starts, "
            f"{per * 1e6:.1f} µs per start, {per_pin / per:.0f}× the Pinocchio loop per start; "
            f"singular starts: {int(np.sum(singular >= 0))}"
        )
        if label == "pinv":
            work = FLOPS_PER_EVALUATION * 4 * args.steps * args.starts
            achieved = work / float(np.median(times)) / 1e9
            peak = dgemm_gflops()
            print(
                f"    ≈ {achieved:.1f} GFLOP/s at ~{FLOPS_PER_EVALUATION} flops per G(q)ẋ "
                f"(an estimate of the arithmetic, not a count of the kernel's instructions); "
                f"DGEMM on this machine, same run: {peak:.1f} GFLOP/s, so {achieved / peak:.0%} "
                "of it"
            )
            err = np.abs(states[:3, -1] - reference).max()
            print(f"    max |compiled − Pinocchio| after one cycle (3 starts): {err:.1e} rad")
        t_user = timed(lambda inverse=inverse: user_facing(inverse, q0, args.steps), args.repeats)
        print(
            f"    integrate_batch(backend='compiled'): {summary(t_user)}, "
            f"{np.median(t_user) / np.median(times):.2f}× explicit_rk"
        )


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "panda_circle.toml"
FLOPS_PER_EVALUATION = 850  # kinematics, J, J Jᵀ, its LDLᵀ, two solves (issue 19's estimate)


def dgemm_gflops(size: int = 2048, repeats: int = 3) -> float:
    """The machine's measured floating-point rate: NumPy's BLAS DGEMM of two ``size``²
    float64 matrices on every core, ``2 size³`` flops, best of ``repeats``."""
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal((size, size)), rng.standard_normal((size, size))
    best = float(timed(lambda: a @ b, repeats).min())  # timed warms the BLAS threads first
    return 2.0 * size**3 / best / 1e9


def whole_process(starts: int, steps: int, repeats: int, per_pin: float) -> None:
    """Time ``repik drift`` (see the module) ``repeats`` times in child processes."""
    text = EXAMPLE.read_text(encoding="utf-8")
    fixed = f'[integrator]\nmethod = "rk4"\nsteps_per_cycle = {steps}\n\n'
    text, count = re.subn(r"\[integrator\][^\[]*", fixed, text, count=1)
    assert count == 1, "examples/panda_circle.toml has no [integrator] section"
    walls, cpus = [], []
    with tempfile.TemporaryDirectory(prefix="repik-bench-") as tmp:
        experiment = Path(tmp) / "panda_circle_rk4.toml"
        experiment.write_text(text, encoding="utf-8")
        src = str(Path(__file__).resolve().parents[1] / "src")
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]),
        }
        for repeat in range(repeats):
            out = Path(tmp) / f"out{repeat}"
            command = [sys.executable, "-m", "repik", "drift", str(experiment), "--starts",
                       str(starts), "--cycles", "1", "--control", "pinv", "--out", str(out),
                       "--quiet"]  # fmt: skip
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            clock = time.perf_counter()
            subprocess.run(command, check=True, env=env)
            walls.append(time.perf_counter() - clock)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    wall, cpu = np.array(walls), np.array(cpus)
    pin_total = per_pin * starts
    print(
        f"  repik drift, whole process ({starts} starts, pinv, with figures): {summary(wall)} "
        f"wall, CPU {summary(cpu)}; the Pinocchio loop for {starts} starts ≈ {pin_total:.0f} s: "
        f"{pin_total / np.median(wall):.0f}× faster"
    )


def user_facing(inverse: object, q0: np.ndarray, steps: int) -> object:
    """``repik.simulation.integrate_batch`` on the same circle (each start its own copy)."""
    from repik.simulation import integrate_batch
    from repik.simulation.paths import Circle

    start = CENTER + np.array([RADIUS, 0.0, 0.0])  # f(START): the flange position
    path = Circle(CENTER, start, "ccw", normal=[0.0, 0.0, 1.0])
    return integrate_batch(
        inverse,
        path,
        q0,
        speed=SPEED,
        steps_per_cycle=steps,  # type: ignore[arg-type]
        backend="compiled",
        relative=True,
    )


if __name__ == "__main__":
    main()
