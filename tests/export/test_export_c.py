"""The exported C against repik's NumPy inverses and the compiled kernels.

Each export is compiled with the system C compiler (``c_build``) under
``-std=c99 -O2 -Wall -Wextra -Werror -pedantic`` and called through ctypes on random
configurations of the Panda (pose task) and a planar 3R arm (position task).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from c_build import FLAGS, batch, build, compiler, cycle, write
from repik.design.bases import build_basis
from repik.design.designed import DesignedInverse
from repik.errors import InputError
from repik.export import export_c, refusal
from repik.fast import compiled
from repik.inverses import AugmentedInverse, Pseudoinverse, WeightedPseudoinverse
from repik.inverses.damped import DampedPseudoinverse
from repik.inverses.extended import ExtendedJacobianInverse
from repik.inverses.posture import PostureInverse
from repik.manipulators import panda
from repik.manipulators.planar import PlanarChain
from repik.region import Box

PANDA = panda()
PLANAR = PlanarChain("RRR", [1.0, 1.0, 1.0], task="position")
B = 10_000  # random configurations per arm and inverse (the issue asks for 10⁴)
WELL = 0.1  # margin above which the C agrees with NumPy to 1e-12 relative
RK4_A = np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]])
RK4_B = np.array([1, 2, 2, 1]) / 6.0
START = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])


def design(arm, degree: int, center: np.ndarray, half: float, seed: int = 0) -> DesignedInverse:  # type: ignore[no-untyped-def]
    """A cubic (or other ``degree``) design on a box, dominated by ``P1`` of the last joint."""
    box = Box(center - half, center + half)
    families = [{"kind": "linear"}, {"kind": "polynomial", "degree": degree}]
    basis = build_basis(families, arm.n, region=box)
    A = 1e-2 * np.random.default_rng(seed).normal(size=(basis.size, arm.r))
    A[_term(basis, np.eye(arm.n, dtype=int)[-1])] = 1.0
    return DesignedInverse(arm, basis, A, box)


def _term(basis, orders: np.ndarray) -> int:  # type: ignore[no-untyped-def]
    """The index of the Legendre term of these per-joint ``orders``."""
    assert basis.terms is not None
    hits = np.flatnonzero(np.all(np.asarray(basis.terms.orders) == orders, axis=1))
    return int(hits[0])


def inverses(arm):  # type: ignore[no-untyped-def]
    n = arm.n
    W = np.diag(np.arange(1.0, n + 1.0))
    rest = np.linspace(-0.5, 0.5, n)
    center = START if n == 7 else np.array([0.2, 1.0, 0.8])
    return {
        "pinv": Pseudoinverse(arm),
        "weighted": WeightedPseudoinverse(arm, W),
        "damped": DampedPseudoinverse(arm, 0.05),
        "posture": PostureInverse(arm, 2.0, rest),
        "posture-weighted": PostureInverse(arm, 0.5, rest, weights=np.diag(W)),
        "augmented": AugmentedInverse(arm, gradient=np.ones(n)),
        "design": design(arm, 3, center, 0.6),
    }


CASES = [(name, arm) for arm in (PANDA, PLANAR) for name in inverses(arm)]


def configurations(arm, inverse, seed: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    region = getattr(inverse, "region", None)
    if region is not None:
        Q = rng.uniform(region.lower, region.upper, (B, arm.n))
    else:
        Q = rng.uniform(-np.pi, np.pi, (B, arm.n))
    return Q, rng.normal(size=(B, arm.m))


@pytest.mark.parametrize(("name", "arm"), CASES, ids=[f"{a.name}-{k}" for k, a in CASES])
def test_the_c_matches_numpy_and_the_compiled_kernels(name: str, arm, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    inverse = inverses(arm)[name]
    lib = build(export_c(inverse, "rk"), tmp_path)
    Q, X = configurations(arm, inverse, 1)
    got = batch(lib, arm.n, arm.m, Q, X)
    margin = inverse.margin(Q)
    np.testing.assert_allclose(got["margin"], margin, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(got["fk"], arm.fk(Q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(got["J"], arm.jacobian(Q), rtol=0, atol=1e-12)
    regular = margin > 0.02
    assert regular.sum() > B // 4
    assert np.all(got["status"][regular] == 0)
    expected = inverse.apply(Q[regular], X[regular])
    scale = np.linalg.norm(expected, axis=-1, keepdims=True)
    # NumPy solves by QR or LU, the C by LDLᵀ of J Jᵀ: round-off ε κ(J)² / margin² apart
    assert np.all(np.abs(got["qdot"][regular] - expected) <= 1e-10 * scale)
    well = margin[regular] > WELL
    assert well.sum() > B // 20
    assert np.all(np.abs(got["qdot"][regular] - expected)[well] <= 1e-12 * scale[well])
    fast = compiled(inverse)
    assert fast is not None
    same = fast.velocities(Q[regular], X[regular])  # the same arithmetic in Numba
    assert np.all(np.abs(got["qdot"][regular] - same)[well] <= 1e-12 * scale[well])


def test_statuses_at_singular_and_outside_configurations(tmp_path: Path) -> None:
    pinv = Pseudoinverse(PANDA)
    (tmp_path / "pv").mkdir()
    lib = build(export_c(pinv, "pv"), tmp_path / "pv")
    stretched = np.zeros((1, 7))  # joints 1, 3, 5, 7 in line: J loses rank
    assert pinv.margin(stretched)[0] < 1e-9
    got = batch(lib, 7, 6, stretched, np.ones((1, 6)))
    assert got["status"][0] == 1 and np.all(np.isnan(got["qdot"]))
    # a vanishing gradient: V ∝ P2'(u_1) e_1 = 0 at the centre of joint 1
    box = Box(START - 0.5, START + 0.5)
    basis = build_basis([{"kind": "polynomial", "joints": ["q1"], "degree": 2}], 7, region=box)
    A = np.zeros((basis.size, 1))
    A[_term(basis, 2 * np.eye(7, dtype=int)[0])] = 1.0
    vanishing = DesignedInverse(PANDA, basis, A, box)
    (tmp_path / "dv").mkdir()
    lib = build(export_c(vanishing, "dv"), tmp_path / "dv")
    at = START[None].copy()
    assert vanishing.margin(at)[0] == 0.0 and pinv.margin(at)[0] > 0.02
    got = batch(lib, 7, 6, at, np.ones((1, 6)))
    assert got["status"][0] == 2 and np.all(np.isnan(got["qdot"]))
    # outside the box: status 3, q̇ still that of G_r
    regular = design(PANDA, 3, START, 0.3)
    (tmp_path / "dr").mkdir()
    lib = build(export_c(regular, "dr"), tmp_path / "dr")
    Q = START + np.array([[0.0] * 7, [0.31] + [0.0] * 6, [0.0] * 6 + [-0.2999999]])
    assert [regular.region.first_exit(q[None]) is None for q in Q] == [True, False, True]
    got = batch(lib, 7, 6, Q, np.ones((3, 6)))
    assert got["status"].tolist() == [0, 3, 0]
    np.testing.assert_allclose(got["qdot"], regular.apply(Q, np.ones((3, 6))), rtol=1e-10)


@pytest.mark.parametrize("name", ["pinv", "design"])
def test_one_rk4_cycle_in_c_drifts_as_repik_fast(name: str, tmp_path: Path) -> None:
    inverse = inverses(PANDA)[name]
    lib = build(export_c(inverse, "cy"), tmp_path)
    a, T, S = 0.05, 2.0, 400
    states, status = cycle(lib, START, a, T, S)
    assert status == 0
    w, h = 2 * np.pi / T, T / S
    t = (np.arange(S)[:, None] + np.array([0.0, 0.5, 0.5, 1.0])) * h
    XD = np.zeros((S, 4, 6))
    XD[..., 0], XD[..., 1] = -a * w * np.sin(w * t), a * w * np.cos(w * t)
    fast = compiled(inverse)
    assert fast is not None
    ref, singular = fast.explicit_rk(START[None], XD, np.full(S, h), RK4_A, RK4_B, [S - 1])
    assert singular[0] == -1
    drift_c, drift_fast = states[-1] - START, ref[0, -1] - START
    if name == "pinv":  # the pseudoinverse drifts; the design (nearly repeatable) barely
        assert np.linalg.norm(drift_fast) > 1e-6
    np.testing.assert_allclose(drift_c, drift_fast, rtol=0, atol=1e-10)


def test_the_object_allocates_nothing_and_has_no_writable_data(tmp_path: Path) -> None:
    write(export_c(inverses(PANDA)["design"], "nm"), tmp_path)
    subprocess.run([compiler(), *FLAGS, "-c", "nm.c"], cwd=tmp_path, check=True)
    symbols = subprocess.run(
        ["nm", "nm.o"], cwd=tmp_path, check=True, capture_output=True, text=True
    ).stdout.split("\n")
    undefined = {line.split()[-1] for line in symbols if line.strip().startswith("U ")}
    assert undefined <= {"sin", "cos", "sincos", "sqrt", "atan2", "fabs", "__stack_chk_fail"}
    kinds = {line.split()[-2] for line in symbols if len(line.split()) == 3}
    assert not kinds & set("BbDdGgSsCV"), symbols  # no .data, .bss or common symbols
    assert "malloc" not in (tmp_path / "nm.c").read_text()


def test_refusals_say_why_in_one_line() -> None:
    class Custom(Pseudoinverse):
        name = "custom"

    why = refusal(Custom(PLANAR))
    assert why is not None and "\n" not in why and "does not support the custom" in why
    assert "supported: pseudoinverse" in why and "extended_jacobian" in why
    four = PlanarChain("RRRR", [1.0, 1.0, 1.0, 1.0], task="position")
    extended = ExtendedJacobianInverse(four, "q1**2 + q2**2", reference=[0.1, 0.2, 0.3, 0.4])
    assert "r = 1 only" in str(refusal(extended))  # r = 1: tests/export/test_export_extended.py
    with pytest.raises(InputError, match="C identifier"):
        export_c(Pseudoinverse(PLANAR), "1bad")
    # nonlinear h is exported (tests/export/test_export_augmented.py)
    assert refusal(AugmentedInverse(PLANAR, h="sin(q1) + q3")) is None
