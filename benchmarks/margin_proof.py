"""The margin proof on the Panda example: proven bound or not, boxes, time, observed_min.

Run: ``PYTHONPATH=src python -m benchmarks.margin_proof`` (designs examples/panda_design.toml
without verification first, about a minute, then proves with the default budget).
"""

from __future__ import annotations

import time

from repik.design.engine import design_inverse
from repik.experiment.design_file import load_design_spec


def main() -> None:
    spec = load_design_spec("examples/panda_design.toml")
    began = time.perf_counter()
    result = design_inverse(
        spec.manipulator,
        list(spec.families),
        spec.region,
        epsilon=0.05,
        rule="sobol",
        points=16384,
        seed=0,
        verify=None,
    )
    m = result.margin
    proof = m.proof
    assert proof is not None
    print(f"design + certificate: {time.perf_counter() - began:.1f} s")
    print(
        f"proof: {proof.status}, bound {proof.bound}, {proof.boxes} boxes, {proof.seconds:.1f} s"
    )
    print(f"  {proof.reason}")
    if proof.unresolved is not None:
        print(f"  smallest open box {proof.unresolved}, its bound {proof.unresolved_bound}")
    print(f"observed_min {m.observed_min:.4f} at {m.observed_at}; sample_min {m.sample_min:.4f}")


if __name__ == "__main__":
    main()
