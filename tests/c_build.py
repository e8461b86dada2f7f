"""Compile an export with the system C compiler and call it through ctypes (test helper)."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np

from repik.export import ExportedC

FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
CXX_FLAGS = ["-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
# what an export may take from outside: libm (and the stack protector's hook)
LIBM = {
    "sin", "cos", "sincos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh",
    "tanh", "exp", "log", "sqrt", "pow", "fabs", "__stack_chk_fail",
}  # fmt: skip

DRIVER = """\
#include "{P}.h"

#include <math.h>

void batch(int B, const double *Q, const double *X, double *QD, int *ST, double *FK,
           double *JJ, double *MG)
{{
    int b;
    for (b = 0; b < B; ++b) {{
        ST[b] = {P}_velocity(Q + b * {P}_N, X + b * {P}_M, QD + b * {P}_N);
        {P}_fk(Q + b * {P}_N, FK + b * {P}_M);
        {P}_jacobian(Q + b * {P}_N, JJ + b * {P}_M * {P}_N);
        MG[b] = {P}_margin(Q + b * {P}_N);
    }}
}}

/* RK4 over one cycle of xdot(t) = a w (-sin wt, cos wt, 0, ...) in the first two task
   coordinates, w = 2 pi / T, S steps; the state after each step into Q (S x N). */
int cycle(const double *q0, double a, double T, int S, double *Q)
{{
    double q[{P}_N], y[{P}_N], k[4][{P}_N], x[{P}_M];
    const double h = T / S, w = 6.283185307179586 / T, c[4] = {{0.0, 0.5, 0.5, 1.0}};
    int s, i, j, status = 0;
    for (j = 0; j < {P}_N; ++j) {{ q[j] = q0[j]; }}
    for (s = 0; s < S; ++s) {{
        for (i = 0; i < 4; ++i) {{
            const double t = (s + c[i]) * h;
            for (j = 0; j < {P}_M; ++j) {{ x[j] = 0.0; }}
            x[0] = -a * w * sin(w * t);
            x[1] = a * w * cos(w * t);
            for (j = 0; j < {P}_N; ++j) {{
                y[j] = q[j] + (i == 0 ? 0.0 : c[i] * h * k[i - 1][j]);
            }}
            status |= {P}_velocity(y, x, k[i]);
        }}
        for (j = 0; j < {P}_N; ++j) {{
            q[j] += h / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
            Q[s * {P}_N + j] = q[j];
        }}
    }}
    return status;
}}
"""


def compiler() -> str:
    """The system C compiler; the tests fail (never skip) without one."""
    found = shutil.which("cc") or shutil.which("gcc")
    assert found, "no C compiler (cc or gcc) on PATH: .ci/run installs one"
    return found


def cplusplus() -> str:
    """The system C++ compiler (``g++``); the tests fail (never skip) without one."""
    found = shutil.which("g++")
    assert found, "no C++ compiler (g++) on PATH: .ci/run installs one"
    return found


def write(exported: ExportedC, folder: Path) -> None:
    (folder / f"{exported.prefix}.h").write_text(exported.header, encoding="utf-8")
    (folder / f"{exported.prefix}.c").write_text(exported.source, encoding="utf-8")


def build(exported: ExportedC, folder: Path) -> ctypes.CDLL:
    """The export and the test driver as a shared library in ``folder``."""
    write(exported, folder)
    P = exported.prefix
    (folder / "driver.c").write_text(DRIVER.format(P=P), encoding="utf-8")
    library = folder / f"lib{P}.so"
    done = subprocess.run(
        [compiler(), *FLAGS, "-shared", "-fPIC", f"{P}.c", "driver.c", "-o", library.name, "-lm"],
        cwd=folder,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    lib = ctypes.CDLL(str(library))
    return lib


def _ptr(a: np.ndarray) -> ctypes.c_void_p:
    return ctypes.c_void_p(a.ctypes.data)


def batch(lib: ctypes.CDLL, n: int, m: int, Q: np.ndarray, X: np.ndarray) -> dict[str, np.ndarray]:
    """``P_velocity``, ``P_fk``, ``P_jacobian`` and ``P_margin`` at every row of ``Q``."""
    B = Q.shape[0]
    Q, X = np.ascontiguousarray(Q, dtype=np.float64), np.ascontiguousarray(X, dtype=np.float64)
    out = {
        "qdot": np.empty((B, n)),
        "status": np.empty(B, dtype=np.int32),
        "fk": np.empty((B, m)),
        "J": np.empty((B, m, n)),
        "margin": np.empty(B),
    }
    lib.batch(
        ctypes.c_int(B),
        _ptr(Q),
        _ptr(X),
        *(_ptr(out[k]) for k in ("qdot", "status", "fk", "J", "margin")),
    )
    return out


def cycle(lib: ctypes.CDLL, q0: np.ndarray, a: float, T: float, S: int) -> tuple[np.ndarray, int]:
    """The C RK4 loop of :data:`DRIVER`: the states after each step ``(S, n)`` and the OR of
    the statuses."""
    q0 = np.ascontiguousarray(q0, dtype=np.float64)
    Q = np.empty((S, q0.shape[0]))
    lib.cycle.restype = ctypes.c_int
    status = lib.cycle(_ptr(q0), ctypes.c_double(a), ctypes.c_double(T), ctypes.c_int(S), _ptr(Q))
    return Q, int(status)


def check_standalone(exported: ExportedC, folder: Path) -> None:
    """``exported`` written to ``folder`` compiles under :data:`FLAGS` to an object that
    takes nothing but :data:`LIBM` and holds no writable data, and compiles as C++17."""
    write(exported, folder)
    P = exported.prefix
    assert "M_" not in exported.source and "malloc" not in exported.source
    subprocess.run([compiler(), *FLAGS, "-c", f"{P}.c"], cwd=folder, check=True)
    symbols = subprocess.run(
        ["nm", f"{P}.o"], cwd=folder, check=True, capture_output=True, text=True
    ).stdout.split("\n")
    undefined = {line.split()[-1] for line in symbols if line.strip().startswith("U ")}
    assert undefined <= LIBM, undefined
    kinds = {line.split()[-2] for line in symbols if len(line.split()) == 3}
    assert not kinds & set("BbDdGgSsCV"), symbols  # no .data, .bss or common symbols
    done = subprocess.run(
        [cplusplus(), *CXX_FLAGS, "-x", "c++", "-c", f"{P}.c", "-o", f"{P}_cc.o"],
        cwd=folder,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr


def central_gradient(h, q: np.ndarray, step: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    """``∇h`` at the rows of ``q`` by central differences of ``h: (..., n) → (...)``."""
    E = step * np.eye(q.shape[-1])
    return np.stack([(h(q + e) - h(q - e)) / (2 * step) for e in E], axis=-1)


def check_augmented(inverse, lib: ctypes.CDLL, Q: np.ndarray, X: np.ndarray, h) -> int:  # type: ignore[no-untyped-def]
    """The C of an augmented inverse (``h: (..., n) → (...)`` its function, written
    independently) against ``inverse`` at ``Q, X``: the margin; status 0 and ``q̇`` to
    1e-10 relative where the margin exceeds 0.02 (``G`` carries round-off of
    ``ε κ² / margin²``: NumPy solves ``[J; ∇hᵀ]`` by LU, the C projects with LDLᵀ of
    ``J Jᵀ``), to 1e-12 above 0.1; and, independently of both, ``J q̇ = ẋ`` and ``q̇``
    tangent to the level set of ``h`` by central differences. The regular count."""
    arm = inverse.manipulator
    got = batch(lib, arm.n, arm.m, Q, X)
    margin = inverse.margin(Q)
    np.testing.assert_allclose(got["margin"], margin, rtol=1e-10, atol=1e-13)
    regular = margin > 0.02
    assert np.all(got["status"][regular] == 0)
    qdot = got["qdot"][regular]
    expected = inverse.apply(Q[regular], X[regular])
    scale = np.linalg.norm(expected, axis=-1, keepdims=True)
    assert np.all(np.abs(qdot - expected) <= 1e-10 * scale)
    well = margin[regular] > 0.1
    assert well.sum() > Q.shape[0] // 20
    assert np.all(np.abs(qdot - expected)[well] <= 1e-12 * scale[well])
    task = np.einsum("bij,bj->bi", arm.jacobian(Q[regular]), qdot)
    assert np.all(np.abs(task - X[regular]) <= 1e-9 * scale)
    grad = central_gradient(h, Q[regular])
    along = np.einsum("bj,bj->b", grad, qdot) / np.linalg.norm(grad, axis=-1)
    assert np.all(np.abs(along) <= 1e-7 * scale[:, 0])
    return int(regular.sum())
