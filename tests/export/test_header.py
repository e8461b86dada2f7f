"""The exported header from C++17: its ``extern "C"`` guards link a C++ caller to the C
object, and the source itself compiles as C++17 too, warning-free."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from c_build import FLAGS, compiler, cplusplus, write
from repik.experiment.design_store import load_design
from repik.export import export_c
from repik.inverses import Pseudoinverse
from repik.manipulators import panda

CXX_FLAGS = ["-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
Q = [0.1, -0.4, 0.2, -2.1, 0.15, 2.1, 0.7]
XDOT = [0.1, -0.05, 0.02, 0.3, -0.1, 0.2]

CALLER = """\
#include <array>
#include <cstdio>

#include "pv.h"
#include "dz.h"

int main()
{
    const std::array<double, pv_N> q = {%(q)s};
    const std::array<double, pv_M> xdot = {%(xdot)s};
    std::array<double, pv_N> a{}, b{};
    const int sa = pv_velocity(q.data(), xdot.data(), a.data());
    const int sb = dz_velocity(q.data(), xdot.data(), b.data());
    std::printf("%%d %%d %%.17g\\n", sa, sb, dz_margin(q.data()));
    for (int j = 0; j < pv_N; ++j) {
        std::printf("%%.17g %%.17g\\n", a[j], b[j]);
    }
    return 0;
}
"""


def run(folder: Path, objects_as: str) -> list[list[float]]:
    """Compile the two exports (as C, or as C++ with ``objects_as="c++"``), the C++
    caller, link and run it; its printed rows."""
    objects = []
    for prefix in ("pv", "dz"):
        if objects_as == "c":
            command = [compiler(), *FLAGS, "-c", f"{prefix}.c", "-o", f"{prefix}.o"]
        else:
            command = [cplusplus(), *CXX_FLAGS, "-x", "c++", "-c", f"{prefix}.c"]
            command += ["-o", f"{prefix}.o"]
        done = subprocess.run(command, cwd=folder, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        objects.append(f"{prefix}.o")
    source = CALLER % {"q": ", ".join(map(repr, Q)), "xdot": ", ".join(map(repr, XDOT))}
    (folder / "main.cpp").write_text(source, encoding="utf-8")
    link = [cplusplus(), *CXX_FLAGS, "main.cpp", *objects, "-o", "main", "-lm"]
    done = subprocess.run(link, cwd=folder, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    out = subprocess.run(["./main"], cwd=folder, capture_output=True, text=True, check=True)
    return [[float(v) for v in line.split()] for line in out.stdout.splitlines()]


@pytest.mark.parametrize("objects_as", ["c", "c++"])
def test_a_cplusplus_caller_gets_the_python_velocity(
    objects_as: str, small_design: Path, tmp_path: Path
) -> None:
    pinv, design = Pseudoinverse(panda()), load_design(str(small_design)).inverse
    write(export_c(pinv, "pv"), tmp_path)
    write(export_c(design, "dz"), tmp_path)
    rows = run(tmp_path, objects_as)
    assert rows[0][:2] == [0.0, 0.0]
    np.testing.assert_allclose(rows[0][2], design.margin(np.array(Q)), rtol=1e-12)
    got = np.array(rows[1:])
    np.testing.assert_allclose(got[:, 0], pinv.apply(np.array(Q), XDOT), rtol=1e-12)
    np.testing.assert_allclose(got[:, 1], design.apply(np.array(Q), XDOT), rtol=1e-12)
