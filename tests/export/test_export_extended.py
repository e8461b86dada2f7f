"""The C export of the extended Jacobian (``r = 1``) against repik's NumPy inverse.

``∇h`` (``h = n_J·∇φ``) is written by :func:`repik.export.field.stationarity_body` from
the six-row twist columns; each export is compiled once per module with the system C
compiler under ``-std=c99 -O2 -Wall -Wextra -Werror -pedantic`` and called through
ctypes on 10⁴ random configurations of the Panda (pose task) and a planar 3R arm
(position task), for joint centering and for an objective with sin, cos, exp, sqrt,
log and atan. The references: :class:`ExtendedJacobianInverse` (``∇h`` from
``∂J/∂q`` by ``einsum``, ``n_J`` from cofactors, ``np.linalg.solve`` of ``[J; ∇hᵀ]``),
the NumPy Jacobian, central differences of ``inverse.constraint``, and, for the
algorithmic singularity, a hand-written 3R Jacobian and ``h``.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq

from c_build import batch, build, central_gradient, check_augmented, check_standalone
from repik.cli import main
from repik.errors import AlgorithmicSingularityError, InputError, KinematicSingularityError
from repik.experiment import load_experiment
from repik.export import ExportedC, Provenance, export_c, refusal
from repik.fast.compiled import unsupported
from repik.inverses.extended import ExtendedJacobianInverse
from repik.manipulators import panda
from repik.manipulators.planar import PlanarChain

ROOT = Path(__file__).parents[2]
EXTENDED = ROOT / "examples" / "panda_extended.toml"
CIRCLE = ROOT / "examples" / "three_link_circle.toml"
PANDA = panda()
PLANAR = PlanarChain("RRR", [1.0, 1.0, 1.0], task="position")
B = 10_000
WELL = 0.1  # margin above which the C agrees with NumPy to 1e-12 relative
REGULAR = 0.02
REST = 0.3
TRANSCENDENTAL = (
    "sin(q1)*cos(q2) + sqrt(2 + q3**2) + exp(0.3*q1)/(1 + q2**2) + log(3 + q3)*atan(q1)"
)


def centering(n: int) -> str:
    """``φ = −½‖q − q_rest‖²`` with ``q_rest = (0.3, …, 0.3)``."""
    return "-0.5*(" + " + ".join(f"(q{j + 1} - {REST})**2" for j in range(n)) + ")"


CASES = [
    ("panda_centering", PANDA, centering(7)),
    ("panda_transcendental", PANDA, TRANSCENDENTAL),
    ("planar_centering", PLANAR, centering(3)),
    ("planar_transcendental", PLANAR, TRANSCENDENTAL),
]
Built = dict[str, tuple[ExtendedJacobianInverse, ctypes.CDLL]]


@pytest.fixture(scope="module")
def libraries(tmp_path_factory: pytest.TempPathFactory) -> Built:
    """The compiled exports of :data:`CASES`, shared by the tests of this module."""
    made: Built = {}
    for key, arm, objective in CASES:
        inverse = ExtendedJacobianInverse(arm, objective)
        made[key] = (inverse, build(export_c(inverse, key), tmp_path_factory.mktemp(key)))
    return made


def sample(arm, seed: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (B, arm.n))
    Q[:, 2] = rng.uniform(-2.5, np.pi, B)  # inside the domain of log(3 + q3)
    return Q, rng.normal(size=(B, arm.m))


@pytest.mark.parametrize("key", [key for key, _, _ in CASES])
def test_the_c_matches_numpy_on_random_regular_configurations(libraries: Built, key: str) -> None:
    inverse, lib = libraries[key]
    arm = inverse.manipulator
    Q, X = sample(arm, 7)
    got = batch(lib, arm.n, arm.m, Q, X)
    np.testing.assert_allclose(got["J"], arm.jacobian(Q), rtol=0, atol=1e-13)
    # n_J by Householder and y by LDLᵀ (the C) against cofactors and LU (NumPy)
    assert check_augmented(inverse, lib, Q, X, lambda q: inverse.constraint(q)[..., 0]) > B // 2


@pytest.mark.parametrize("joints", ["RRRR", "RPRR"])
def test_planar_pose_tasks_and_prismatic_joints_match_numpy(joints: str, tmp_path: Path) -> None:
    """The heading row (ω_z of the z-aligned chain model) and a prismatic joint's twist."""
    arm = PlanarChain(joints, [1.0, 0.7, 0.6, 0.5], task="pose")
    inverse = ExtendedJacobianInverse(arm, "sin(q1)*q2 + exp(0.2*q3)*q4**2 - 0.5*q2**2")
    lib = build(export_c(inverse, "pose"), tmp_path)
    rng = np.random.default_rng(1)
    Q, X = rng.uniform(-np.pi, np.pi, (2000, 4)), rng.normal(size=(2000, 3))
    got = batch(lib, 4, 3, Q, X)
    margin = inverse.margin(Q)
    np.testing.assert_allclose(got["margin"], margin, rtol=1e-10, atol=1e-13)
    well = margin > WELL
    assert well.sum() > 500 and np.all(got["status"][well] == 0)
    expected = inverse.apply(Q[well], X[well])
    scale = np.linalg.norm(expected, axis=-1, keepdims=True)
    assert np.all(np.abs(got["qdot"][well] - expected) <= 1e-12 * scale)


def hand_jacobian(q: np.ndarray) -> np.ndarray:
    """The 3R (unit links) position Jacobian, by hand."""
    a = np.cumsum(q, axis=-1)
    s, c = np.sin(a), np.cos(a)
    Jx = -np.flip(np.cumsum(np.flip(s, -1), -1), -1)
    Jy = np.flip(np.cumsum(np.flip(c, -1), -1), -1)
    return np.stack([Jx, Jy], axis=-2)


def hand_h(q: np.ndarray) -> np.ndarray:
    """``h = n·∇φ`` for the centering ``φ``: ``n = J_x × J_y / ‖·‖`` (a smooth unit null
    vector of the hand Jacobian; its sign does not move the singularities)."""
    J = hand_jacobian(q)
    n = np.cross(J[..., 0, :], J[..., 1, :])
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    return np.einsum("...j,...j->...", n, REST - q)


def test_an_algorithmic_singularity_found_numerically_gives_status_2(
    libraries: Built,
) -> None:
    inverse, lib = libraries["planar_centering"]

    def det(q3: float, gradient=None) -> float:  # type: ignore[no-untyped-def]
        """``det [J; ∇hᵀ]`` at ``(0.3, 0.7, q3)``; ``∇h`` NumPy's analytic one, or the
        central differences of :func:`hand_h`."""
        q = np.array([0.3, 0.7, q3])
        v = inverse.gradients(q)[:, 0] if gradient is None else gradient(hand_h, q, 1e-5)
        return float(np.linalg.det(np.vstack([hand_jacobian(q), v])))

    grid = np.linspace(-np.pi, np.pi, 64)
    signs = np.sign([det(t) for t in grid])
    k = int(np.flatnonzero(signs[:-1] != signs[1:])[0])
    # the hand-written h changes sign in the same cell
    assert det(grid[k], central_gradient) * det(grid[k + 1], central_gradient) < 0
    q3 = brentq(det, grid[k], grid[k + 1], xtol=1e-15, rtol=1e-15)
    at = np.array([[0.3, 0.7, q3], [0.3, 0.7, q3 + 0.05]])
    sigma = np.linalg.svd(hand_jacobian(at[0]), compute_uv=False)
    assert sigma[-1] / sigma[0] > REGULAR  # J itself is regular there
    got = batch(lib, 3, 2, at, np.ones((2, 2)))
    assert got["status"].tolist() == [2, 0]
    assert np.all(np.isnan(got["qdot"][0])) and got["margin"][0] < 1e-9
    with pytest.raises(AlgorithmicSingularityError):
        inverse.apply(at[:1], np.ones((1, 2)))
    np.testing.assert_allclose(got["qdot"][1], inverse.apply(at[1], np.ones(2)), rtol=1e-10)


@pytest.mark.parametrize(
    ("key", "q"),
    [
        ("planar_centering", [0.4, 0.0, 0.0]),  # stretched out
        ("panda_centering", [0.0] * 7),  # axes 1, 3, 5 and 7 in a vertical line
    ],
)
def test_a_kinematic_singularity_gives_status_1(libraries: Built, key: str, q: list) -> None:  # type: ignore[type-arg]
    inverse, lib = libraries[key]
    arm = inverse.manipulator
    at = np.array([q])
    sigma = np.linalg.svd(arm.jacobian(at[0]), compute_uv=False)
    assert sigma[-1] / sigma[0] < 1e-12
    got = batch(lib, arm.n, arm.m, at, np.ones((1, arm.m)))
    assert got["status"].tolist() == [1]
    assert np.all(np.isnan(got["qdot"][0])) and got["margin"][0] < 1e-9
    with pytest.raises(KinematicSingularityError):
        inverse.apply(at[0], np.ones(arm.m))


def test_the_source_is_libm_only_and_compiles_as_cplusplus(tmp_path: Path) -> None:
    exported = export_c(ExtendedJacobianInverse(PANDA, TRANSCENDENTAL), "ej")
    assert "log(" in exported.source and "atan(" in exported.source  # SymPy's printing
    check_standalone(exported, tmp_path)


def test_the_header_documents_the_objective_and_h() -> None:
    exported = export_c(ExtendedJacobianInverse(PLANAR, centering(3)), "ej")
    assert "Inverse: extended_jacobian" in exported.header
    assert "objective phi = -(q1 - 3/10)**2/2" in exported.header
    assert "h = n_J . grad phi" in exported.header and "(r = 1)" in exported.header
    assert "#define ej_R 1" in exported.header


def test_an_experiments_extended_control_exports_through_the_cli(tmp_path: Path) -> None:
    out = tmp_path / "ej"
    args = ["export", str(EXTENDED), "--control", "centering", "--prefix", "ej"]
    assert main([*args, "--out", str(out)]) == 0
    header = (out / "ej.h").read_text(encoding="utf-8")
    assert "control 'centering'" in header and "objective phi = " in header
    exported = ExportedC("ej", header, (out / "ej.c").read_text(encoding="utf-8"))
    (tmp_path / "build").mkdir()
    lib = build(exported, tmp_path / "build")
    experiment = load_experiment(EXTENDED)
    inverse = experiment.control("centering").inverse
    Q = experiment.q0 + 0.2 * np.random.default_rng(5).uniform(-1, 1, (50, 7))
    X = np.random.default_rng(6).normal(size=(50, 6))
    got = batch(lib, 7, 6, Q, X)
    assert np.all(got["status"] == 0)
    expected = inverse.apply(Q, X)
    scale = np.linalg.norm(expected, axis=-1, keepdims=True)
    assert np.all(np.abs(got["qdot"] - expected) <= 1e-12 * scale)
    np.testing.assert_allclose(got["margin"], inverse.margin(Q), rtol=1e-10)


FOUR_LINK = """\
[robot]
kind = "planar"
joints = "RRRR"
lengths = [1.0, 0.8, 0.6, 0.4]
task = "position"

[start]
q = [0.3, 0.9, 0.7, 0.5]

[path]
kind = "circle"
center_offset = [-0.3, 0.0]
speed = 1.0
cycles = 1

[[control]]
name = "centering"
inverse = "extended_jacobian"
objective = "-0.5*(q1**2 + q2**2 + q3**2 + q4**2)"
"""


def test_r_above_1_is_refused_through_the_cli_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    experiment = tmp_path / "arm.toml"
    experiment.write_text(FOUR_LINK, encoding="utf-8")
    out = tmp_path / "out"
    args = ["export", str(experiment), "--control", "centering", "--prefix", "ej"]
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    needle = "C export supports the extended Jacobian for r = 1 only (planar-RRRR has r = 2)"
    assert err.count("\n") == 1 and needle in err, err
    assert not out.exists()
    # the same reason, in the same words, as repik.fast's
    inverse = load_experiment(experiment).control("centering").inverse
    assert "extended Jacobian for r = 1 only (planar-RRRR has r = 2)" in str(unsupported(inverse))


def test_an_unprintable_objective_is_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    q1, q3 = sp.symbols("q1 q3", real=True)
    bessel = ExtendedJacobianInverse(PLANAR, sp.besselj(0, q1) + q3**2)
    why = refusal(bessel)
    assert why is not None and "\n" not in why
    assert why.startswith("C export of the extended Jacobian with the objective ")
    assert "C99 printer cannot print" in why and "besselj" in why
    # |q1|: its Hessian holds DiracDelta(q1); the inverse itself refuses such an objective
    with pytest.raises(InputError, match=r"not twice differentiable .*DiracDelta\(q1\)"):
        ExtendedJacobianInverse(PLANAR, "abs(q1) + q2**2")
    # the CLI's handling of it: one line, exit 2, nothing written. (The experiment
    # grammar's functions all print; an objective with abs() fails earlier, at load.)
    monkeypatch.setattr(
        "repik.export.command.load_control", lambda file, control: (bessel, Provenance(file))
    )
    out = tmp_path / "out"
    assert main(["export", str(CIRCLE), "--prefix", "ej", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "besselj" in err, err
    assert not out.exists()
