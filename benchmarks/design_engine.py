"""The design engine on the Panda (issue 5): about 100 basis functions, 10⁴ nodes.

Designs the repeatable inverse nearest to the pseudoinverse for the Panda flange, 6-D
pose task, over a box of ±0.3 rad around the working configuration of
``examples/panda_circle.toml``, with the gradients of every polynomial of total degree
≤ 3 in the seven joints (7 + 112 = 119 functions) on 16384 scrambled Sobol nodes, and
prints the time of each stage, the time per cost-and-gradient evaluation (the
optimiser's inner loop), and the design's cost, margin and verification.

    python -m benchmarks.design_engine [--points P] [--degree D] [--repeats R]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from collections.abc import Sequence

import numpy as np

from benchmarks._common import START, machine, summary, timed
from repik.design import GradientSpan, VerifyOptions, build_basis, design_inverse
from repik.design.progress import Heartbeat
from repik.manipulators import panda
from repik.region import Box

PERIODIC = ("cost evaluations", "boxes examined", "still: ")  # within-stage progress lines


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=16384, help="Sobol nodes (default 16384)")
    parser.add_argument("--degree", type=int, default=3, help="polynomial degree (default 3)")
    parser.add_argument("--repeats", type=int, default=20, help="cost evaluations timed")
    args = parser.parse_args(argv)
    print(machine())
    arm = panda()
    region = Box(START - 0.3, START + 0.3)
    families = [{"kind": "linear"}, {"kind": "polynomial", "degree": args.degree}]
    basis = build_basis(families, arm.n, region=region, manipulator=arm)
    print(
        f"design engine: Panda pose task, {basis.size} basis functions, "
        f"{args.points} Sobol nodes, ε = 0.05"
    )
    began = time.perf_counter()
    stages: dict[str, float] = {}
    last = [began]

    def progress(message: str) -> None:
        now = time.perf_counter()
        print(f"  … {now - began:6.1f} s  {message}", file=sys.stderr, flush=True)
        if not any(periodic in message for periodic in PERIODIC):
            stages[message] = now  # a stage starts; periodic lines report within one
            last[0] = now

    with Heartbeat(progress) as say:
        result = design_inverse(
            arm,
            basis,
            region,
            epsilon=0.05,
            rule="sobol",
            points=args.points,
            starts=1,
            verify=VerifyOptions(start=START, radius=0.1, cycles=5),
            progress=say,
        )
    total = time.perf_counter() - began
    marks = [*stages.items(), ("done", began + total)]
    for (name, t0), (_, t1) in itertools.pairwise(marks):
        print(f"  {name:<55} {t1 - t0:7.2f} s")
    print(f"  total {total:.1f} s (target: under 60 s)")
    span: GradientSpan = result.span
    a = result.coefficients[:, 0]
    times = timed(lambda: span.cost_and_gradient(a), args.repeats)
    print(
        f"  cost and gradient, {span.nodes.shape[0]} nodes × {span.size} functions: "
        f"{summary(times, 1e3, 'ms')}"
    )
    v = result.verification
    assert v is not None and v.drift is not None
    finite = {k: c for k, c in v.baselines.items() if c is not None}
    best = min(finite, key=lambda k: finite[k])
    print(
        f"  cost {result.cost:.6e} (± {result.cost_error:.1e}); best baseline {best}: "
        f"{finite[best]:.6e} ({finite[best] / result.cost:.2f}× the design)"
    )
    print(
        f"  certified margin {result.margin.certified} "
        f"({result.margin.proof and result.margin.proof.status}), "
        f"observed_min {result.margin.observed_min:.4f}"
    )
    print(
        f"  Lie bracket residual {v.lbc_residual:.1e}; drift over 5 cycles of the 0.1 m "
        f"circle {np.max(v.drift):.1e} (pseudoinverse: {v.desired_drift[0]:.3f} rad in one); "
        f"max ‖q − q_pinv‖ over cycle 1: {v.max_distance_to_desired:.3f} rad"
    )


if __name__ == "__main__":
    main()
