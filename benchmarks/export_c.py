"""The exported C's ``P_velocity`` per call against ``repik.fast``'s compiled step, one run.

Exports the Panda pseudoinverse and the designed inverse of :mod:`benchmarks.drift_map`
(119 product terms, r = 1) with :func:`repik.export.export_c`, compiles each with the
flags of the tests (``cc -std=c99 -O2``) together with a C timing loop
(``clock_gettime`` around ``calls`` calls cycling over 64 configurations near the
start), and times ``compiled(inverse).velocity(q, ẋ)`` (the Python call of the Numba
kernel) in the same process. The augmented inverse with nonlinear ``h`` (:data:`H`,
``∇h`` printed by SymPy's C printer), which :mod:`repik.fast` does not compile, is
timed against its NumPy ``inverse.apply(q, ẋ)`` instead. The extended Jacobian with
joint centering about the start (:data:`CENTERING`, ``∇h`` from the twist columns) is
timed against ``compiled(inverse).velocity``. Prints the median and range over the
repeats and the ratio.

The region test of a design adds to the call: a box is ``2 n`` comparisons, a tube
(:class:`repik.design.tube.Tube`) at most ``2 + n²`` candidate distances per segment of
its centre line (:mod:`repik.export.region` skips the segments that are certainly far).
The last section times the same design certified on a tube of radius 0.05 rad around
its own cycle of ``examples/panda_circle.toml`` (RK4 with ``K`` steps, so ``K``
segments), once at configurations within half the radius of the centre line, between
its samples (status 0), and once 0.2 rad off it (status 3).
"""

from __future__ import annotations

import argparse
import ctypes
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from benchmarks._common import START, machine, summary, timed
from benchmarks.drift_map import designed_inverse
from repik.design.designed import DesignedInverse
from repik.design.tube import Tube
from repik.experiment import load_experiment
from repik.export import export_c
from repik.fast import compiled
from repik.inverses import AugmentedInverse, Pseudoinverse
from repik.inverses.extended import ExtendedJacobianInverse
from repik.manipulators import panda
from repik.simulation import integrate_batch

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
H = "q3 + 0.2*sin(q1)*q5 + 0.1*q2**2 - 0.05*exp(q4)*cos(q6 - pi/4) + sqrt(q7)"
CENTERING = "-0.5*(" + " + ".join(f"(q{j + 1} - ({float(c)!r}))**2" for j, c in enumerate(START))
CENTERING += ")"  # φ = −½‖q − q0‖², joint centering about the start

LOOP = """\
#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "{P}.h"

/* ns per call of {P}_velocity over `calls` calls cycling through the K rows of Q. */
double loop(const double *Q, int K, const double *x, long calls, double *sink)
{{
    struct timespec a, b;
    double qdot[{P}_N], acc = 0.0;
    long i;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (i = 0; i < calls; ++i) {{
        acc += {P}_velocity(Q + (i % K) * {P}_N, x, qdot) + qdot[0];
    }}
    clock_gettime(CLOCK_MONOTONIC, &b);
    *sink = acc;
    return ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (double)calls;
}}
"""


def c_loop(inverse: object, prefix: str, folder: Path) -> ctypes.CDLL:
    exported = export_c(inverse, prefix)  # type: ignore[arg-type]
    (folder / f"{prefix}.h").write_text(exported.header, encoding="utf-8")
    (folder / f"{prefix}.c").write_text(exported.source, encoding="utf-8")
    (folder / f"{prefix}_loop.c").write_text(LOOP.format(P=prefix), encoding="utf-8")
    flags = ["-std=c99", "-O2", "-shared", "-fPIC"]
    files = [f"{prefix}.c", f"{prefix}_loop.c"]
    subprocess.run(["cc", *flags, *files, "-o", f"lib{prefix}.so", "-lm"], cwd=folder, check=True)
    lib = ctypes.CDLL(str(folder / f"lib{prefix}.so"))
    lib.loop.restype = ctypes.c_double
    return lib


def c_ns(lib: ctypes.CDLL, Q: np.ndarray, x: np.ndarray, calls: int, repeats: int) -> np.ndarray:
    """ns per call of the library's loop over the rows of ``Q``, one figure a repeat."""
    Q = np.ascontiguousarray(Q)
    sink = ctypes.c_double()
    return np.array(
        [
            lib.loop(
                ctypes.c_void_p(Q.ctypes.data),
                ctypes.c_int(Q.shape[0]),
                ctypes.c_void_p(x.ctypes.data),
                ctypes.c_long(calls),
                ctypes.byref(sink),
            )
            for _ in range(repeats)
        ]
    )


def tube_section(design: DesignedInverse, folder: Path, x: np.ndarray, args: object) -> None:
    """The tube's cost per call (module docstring)."""
    e = load_experiment(EXAMPLES / "panda_circle.toml")
    calls, repeats = args.calls // 20, args.repeats  # type: ignore[attr-defined]
    print("  designed inverse (119 terms) certified on a tube of radius 0.05 rad:")
    for K in (100, 1000):
        run = integrate_batch(
            design, e.path, e.q0[None], speed=e.speed, steps_per_cycle=K, record_steps=True
        )
        assert run.q_steps is not None
        line = run.q_steps[0, :-1]
        tube = Tube.around([line], 0.05)
        inverse = DesignedInverse(design.manipulator, design.basis, design.coefficients, tube)
        sub = folder / f"tube{K}"
        sub.mkdir()
        lib = c_loop(inverse, "bench", sub)
        k = np.linspace(0, K - 2, 64).astype(int)
        rng = np.random.default_rng(1)
        on = 0.5 * (line[k] + line[k + 1]) + rng.uniform(-0.025, 0.025, (64, 7))
        off = on + 0.2
        assert not np.any(tube.distance(on) > 1.0) and np.all(tube.distance(off) > 1.0)
        for where, rows in (("within ρ/2 of the line", on), ("0.2 rad off it", off)):
            ns = c_ns(lib, rows, x, calls, repeats)
            print(f"    {K} segments, {where}:".ljust(44) + summary(ns, 1.0, "ns"))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--calls", type=int, default=200_000, help="C calls per repeat")
    parser.add_argument("--python-calls", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    print(machine())
    Q = START + 0.1 * np.random.default_rng(0).uniform(-1, 1, (64, 7))
    x = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    sink = ctypes.c_double()
    print("P_velocity per call, Panda flange, pose task (C loop vs repik.fast's Python call)")
    with tempfile.TemporaryDirectory() as tmp:
        for label, inverse in (
            ("pseudoinverse", Pseudoinverse(panda())),
            ("designed inverse (119 terms)", designed_inverse()),
            ("augmented, nonlinear h", AugmentedInverse(panda(), h=H)),
            ("extended Jacobian, centering", ExtendedJacobianInverse(panda(), CENTERING)),
        ):
            folder = Path(tmp) / label.split()[0]
            folder.mkdir()
            lib = c_loop(inverse, "bench", folder)
            c_ns = np.array(
                [
                    lib.loop(
                        ctypes.c_void_p(Q.ctypes.data),
                        ctypes.c_int(64),
                        ctypes.c_void_p(x.ctypes.data),
                        ctypes.c_long(args.calls),
                        ctypes.byref(sink),
                    )
                    for _ in range(args.repeats)
                ]
            )
            fast = compiled(inverse)  # type: ignore[arg-type]
            count = args.python_calls if fast else args.python_calls // 100  # NumPy: ~3 ms
            rows = [Q[k % 64] for k in range(count)]
            step = inverse.apply if fast is None else fast.velocity  # type: ignore[attr-defined]
            peer = "repik.fast compiled velocity" if fast else "NumPy inverse.apply".ljust(28)

            def calls(step=step, rows=rows) -> None:  # type: ignore[no-untyped-def]
                for q in rows:
                    step(q, x)

            py_ns = timed(calls, args.repeats) / count * 1e9
            print(f"  {label}:")
            print(f"    exported C, C loop:            {summary(c_ns, 1.0, 'ns')}")
            print(f"    {peer}:  {summary(py_ns, 1.0, 'ns')}")
            print(f"    ratio: C is {np.median(py_ns) / np.median(c_ns):.1f}× faster per call")
        tube_section(designed_inverse(), Path(tmp), x, args)  # type: ignore[arg-type]


if __name__ == "__main__":
    main()
