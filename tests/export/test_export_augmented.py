"""The C export of augmented inverses with nonlinear ``h`` against repik's NumPy inverse.

``∇h`` is printed by SymPy's C99 printer (:func:`repik.export.field.expression_body`);
each export is compiled once per module with the system C compiler under
``-std=c99 -O2 -Wall -Wextra -Werror -pedantic`` and called through ctypes on 10⁴ random
configurations of a planar 3R arm and the Panda. The references: repik's
:class:`AugmentedInverse` (``np.linalg.solve`` of ``[J; ∇hᵀ]``, where the C projects with
an LDLᵀ of ``J Jᵀ``), hand-written ``h`` differentiated by central differences, and a
hand-written 3R Jacobian whose augmented determinant is solved for its root.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq

from c_build import batch, build, check_augmented, check_standalone
from repik.errors import AlgorithmicSingularityError
from repik.export import export_c, refusal
from repik.export.field import Unprintable, expression_body
from repik.inverses import AugmentedInverse
from repik.manipulators import panda
from repik.manipulators.planar import PlanarChain

PANDA = panda()
PLANAR = PlanarChain("RRR", [1.0, 1.0, 1.0], task="position")
B = 10_000
REGULAR = 0.02
H_PLANAR = "q1 + q2*q3"
H_PANDA = "q3 + 0.2*sin(q1)*q5 + 0.1*q2**2 - 0.05*exp(q4)*cos(q6 - pi/4) + sqrt(q7)"
H_ROOT = "q1 + sqrt(q2)"  # ∇h = (1, 1/(2√q2), 0): infinite at q2 = 0, NaN below


def h_planar(q: np.ndarray) -> np.ndarray:
    return q[..., 0] + q[..., 1] * q[..., 2]


def h_panda(q: np.ndarray) -> np.ndarray:
    q1, q2, _, q4, q5, q6, q7 = np.moveaxis(q, -1, 0)
    return (
        q[..., 2]
        + 0.2 * np.sin(q1) * q5
        + 0.1 * q2**2
        - 0.05 * np.exp(q4) * np.cos(q6 - np.pi / 4)
        + np.sqrt(q7)
    )


def planar_jacobian(q: np.ndarray) -> np.ndarray:
    """The 3R (unit links) position Jacobian, by hand."""
    a = np.cumsum(q, axis=-1)
    s, c = np.sin(a), np.cos(a)
    Jx = -np.flip(np.cumsum(np.flip(s, -1), -1), -1)
    Jy = np.flip(np.cumsum(np.flip(c, -1), -1), -1)
    return np.stack([Jx, Jy], axis=-2)


@pytest.fixture(scope="module")
def libraries(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[object, ctypes.CDLL]]:
    """The compiled exports, shared by the tests of this module."""
    made: dict[str, tuple[object, ctypes.CDLL]] = {}
    for key, arm, h in (("planar", PLANAR, H_PLANAR), ("panda", PANDA, H_PANDA)):
        inverse = AugmentedInverse(arm, h=h)
        made[key] = (inverse, build(export_c(inverse, key), tmp_path_factory.mktemp(key)))
    root = AugmentedInverse(PLANAR, h=H_ROOT)
    made["root"] = (root, build(export_c(root, "root"), tmp_path_factory.mktemp("root")))
    return made


def sample(arm, seed: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (B, arm.n))
    if arm is PANDA:  # q7 > 0: inside the domain of sqrt(q7)
        Q[:, 6] = rng.uniform(0.1, 2.5, B)
    return Q, rng.normal(size=(B, arm.m))


@pytest.mark.parametrize(
    ("key", "arm", "h"), [("planar", PLANAR, h_planar), ("panda", PANDA, h_panda)]
)
def test_the_c_matches_numpy_on_random_regular_configurations(
    libraries: dict[str, tuple[object, ctypes.CDLL]], key: str, arm, h
) -> None:  # type: ignore[no-untyped-def]
    inverse, lib = libraries[key]
    assert isinstance(inverse, AugmentedInverse)
    Q, X = sample(arm, 3)
    assert check_augmented(inverse, lib, Q, X, h) > B // 4  # independently of SymPy: h


def test_an_algorithmic_singularity_found_by_hand_gives_status_2(
    libraries: dict[str, tuple[object, ctypes.CDLL]],
) -> None:
    inverse, lib = libraries["planar"]
    assert isinstance(inverse, AugmentedInverse)

    def det(q3: float) -> float:  # det [J; ∇hᵀ], ∇h = (1, q3, q2), at q1 = 0.3, q2 = 0.7
        q = np.array([0.3, 0.7, q3])
        J_v = np.vstack([planar_jacobian(q), [1.0, q3, q[1]]])
        return float(np.linalg.det(J_v))

    grid = np.linspace(-np.pi, np.pi, 64)
    signs = np.sign([det(t) for t in grid])
    k = int(np.flatnonzero(signs[:-1] != signs[1:])[0])
    q3 = brentq(det, grid[k], grid[k + 1], xtol=1e-15, rtol=1e-15)
    at = np.array([[0.3, 0.7, q3], [0.3, 0.7, q3 + 0.05]])
    sigma = np.linalg.svd(planar_jacobian(at[0]), compute_uv=False)
    assert sigma[-1] / sigma[0] > REGULAR  # J itself is regular there
    got = batch(lib, 3, 2, at, np.ones((2, 2)))
    assert got["status"].tolist() == [2, 0]
    assert np.all(np.isnan(got["qdot"][0])) and got["margin"][0] < 1e-9
    with pytest.raises(AlgorithmicSingularityError):
        inverse.apply(at[:1], np.ones((1, 2)))
    np.testing.assert_allclose(got["qdot"][1], inverse.apply(at[1], np.ones(2)), rtol=1e-10)


def test_where_grad_h_is_not_finite_the_status_is_algorithmic_as_in_python(
    libraries: dict[str, tuple[object, ctypes.CDLL]],
) -> None:
    inverse, lib = libraries["root"]
    assert isinstance(inverse, AugmentedInverse)
    Q = np.array([[0.3, 0.0, 0.8], [0.3, -0.4, 0.8], [0.3, 0.7, 0.8]])  # ∇h: inf, NaN, finite
    got = batch(lib, 3, 2, Q, np.ones((3, 2)))
    assert got["status"].tolist() == [2, 2, 0]
    assert np.all(np.isnan(got["qdot"][:2]))
    with np.errstate(all="ignore"):
        python_margin = inverse.margin(Q[:2])
        for q in Q[:2]:
            with pytest.raises(AlgorithmicSingularityError):
                inverse.apply(q, np.ones(2))
    np.testing.assert_array_equal(python_margin, [0.0, 0.0])
    np.testing.assert_array_equal(got["margin"][:2], [0.0, 0.0])
    np.testing.assert_allclose(got["qdot"][2], inverse.apply(Q[2], np.ones(2)), rtol=1e-10)


def test_the_source_is_libm_only_without_macros_and_compiles_as_cplusplus(
    tmp_path: Path,
) -> None:
    exported = export_c(AugmentedInverse(PANDA, h=H_PANDA + " + atan(q1*q2) + abs(q4)"), "nl")
    assert "pow(" in exported.source and "exp(" in exported.source  # SymPy's printing
    check_standalone(exported, tmp_path)


def test_what_the_printer_cannot_print_is_refused_in_one_line() -> None:
    q1, q3 = sp.symbols("q1 q3", real=True)
    bessel = AugmentedInverse(PLANAR, h=sp.besselj(0, q1) + q3)
    why = refusal(bessel)
    assert why is not None and "\n" not in why
    assert "C99 printer cannot print" in why and "besselj" in why and "h = " in why
    with pytest.raises(Unprintable, match="infinite, undefined or complex"):
        expression_body(sp.Matrix([[sp.zoo], [1]]))
    assert refusal(AugmentedInverse(PLANAR, h="q1*q2 + sin(q3)")) is None
