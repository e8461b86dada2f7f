"""The extended Jacobian: ``J G = I``, ``∇hᵀG = 0``, ``∇h`` and ``∂G`` against finite
differences, bad input, and the constraint ``h = N_Jᵀ∇φ`` held along the Panda circle of
``examples/panda_circle.toml``, checked against independent Pinocchio + SciPy references
(the projection formula of the constraint, and the posture task at a large gain)."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from repik.errors import AlgorithmicSingularityError, InputError, SymbolicError
from repik.fast import compiled
from repik.inverses import ExtendedJacobianInverse, make_inverse, null_space_basis, null_vector
from repik.manipulators import PlanarChain, panda, ppr_arm
from repik.manipulators.base import Manipulator
from repik.scalar import ScalarFunction
from repik.simulation import Circle, simulate
from repik.simulation.result import SimulationResult

Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])  # examples/panda_circle.toml
Q0_4R = np.array([0.3, 0.9, 0.7, -0.5])
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def centering(q_rest: np.ndarray) -> str:
    """``φ = −½‖q − q_rest‖²`` as text for the safe parser."""
    terms = " + ".join(f"(q{i + 1} - ({float(v)!r}))**2" for i, v in enumerate(q_rest))
    return f"-0.5*({terms})"


def cases() -> list[tuple[Manipulator, str, np.ndarray | None, np.ndarray]]:
    """(arm, objective, reference, a configuration): r = 1, 4 and 2."""
    rich = "sin(q1)*cos(q3) + q2*q4**2 + exp(q4/3) - 0.5*(q2 + 0.3)**2"
    four = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.5])
    return [
        (panda(), centering(Q0 + 0.05), None, Q0),
        (panda(), rich + " + q5*q6*q7", None, Q0),
        (panda("position"), rich + " + q5*q6*q7", Q0, Q0),
        (four, "sin(q1)*q2 + cos(q3 + q4) - 0.3*q4**2", Q0_4R, Q0_4R),
    ]


IDS = ["panda-centering", "panda-rich", "panda-position-r4", "planar-4R-r2"]


@pytest.mark.parametrize("case", range(4), ids=IDS)
def test_J_G_is_identity_and_G_moves_along_the_level_sets_of_h(case: int) -> None:
    arm, objective, reference, q_c = cases()[case]
    inverse = ExtendedJacobianInverse(arm, objective, reference=reference)
    q = q_c + 0.1 * np.random.default_rng(case).normal(size=(3, arm.n))
    G, V = inverse(q), inverse.gradients(q)
    assert G.shape == (3, arm.n, arm.m) and V.shape == (3, arm.n, arm.r)
    np.testing.assert_allclose(
        arm.jacobian(q) @ G, np.broadcast_to(np.eye(arm.m), (3,) * 1 + (arm.m,) * 2), atol=1e-12
    )
    np.testing.assert_allclose(np.swapaxes(V, -1, -2) @ G, 0.0, atol=1e-12 * np.abs(V).max())
    N = inverse.null_basis(q)
    np.testing.assert_allclose(arm.jacobian(q) @ N, 0.0, atol=1e-12)
    np.testing.assert_allclose(
        np.swapaxes(N, -1, -2) @ N, np.broadcast_to(np.eye(arm.r), (3, arm.r, arm.r)), atol=1e-12
    )


@pytest.mark.parametrize("case", range(4), ids=IDS)
def test_gradient_of_h_against_central_differences(case: int) -> None:
    arm, objective, reference, q_c = cases()[case]
    inverse = ExtendedJacobianInverse(arm, objective, reference=reference)
    q = q_c + 0.1 * np.random.default_rng(10 + case).normal(size=arm.n)
    step = 1e-6  # truncation ~1e-12 · h''', round-off ~1e-10
    columns = [
        (inverse.constraint(q + e) - inverse.constraint(q - e)) / (2 * step)
        for e in step * np.eye(arm.n)
    ]
    numeric = np.stack(columns, axis=0)  # (n, r)
    np.testing.assert_allclose(
        inverse.gradients(q), numeric, atol=2e-9 * max(1.0, np.abs(numeric).max())
    )
    (h,) = inverse.functions[:1]
    np.testing.assert_allclose(
        h.gradient(q), numeric[:, 0], atol=2e-9 * max(1.0, np.abs(numeric).max())
    )
    np.testing.assert_allclose(h.value(q), inverse.constraint(q)[0], rtol=0, atol=0)


@pytest.mark.parametrize("case", range(4), ids=IDS)
def test_derivative_against_finite_differences(case: int) -> None:
    """Analytic ``∂G`` (Hessians of ``h`` by differences of the analytic ``∇h``) against
    fourth-order differences of ``G`` at step 3e-4 (truncation ~1e-15 · G⁽⁵⁾)."""
    arm, objective, reference, q_c = cases()[case]
    inverse = ExtendedJacobianInverse(arm, objective, reference=reference)
    q = q_c + 0.1 * np.random.default_rng(20 + case).normal(size=arm.n)
    D = inverse.derivative(q)
    assert D.shape == (arm.n, arm.m, arm.n)
    np.testing.assert_allclose(D, inverse.finite_difference(q, 3e-4), atol=1e-7 * np.abs(D).max())
    H = inverse.hessians(q)
    np.testing.assert_allclose(H, np.swapaxes(H, -1, -2), atol=0)


def test_the_bases_are_n_J_and_the_lowdin_basis_of_the_reference() -> None:
    arm, objective, reference, _ = cases()[2]
    inverse = ExtendedJacobianInverse(arm, objective, reference=reference)
    E = null_space_basis(arm.jacobian(Q0))
    np.testing.assert_allclose(inverse.null_basis(Q0), E, atol=1e-12)  # Löwdin of E is E
    q = Q0 + 0.05
    np.testing.assert_allclose(inverse.null_basis(q), null_space_basis(arm.jacobian(q), E))
    r1 = ExtendedJacobianInverse(panda(), "q1*q2 + q3")
    np.testing.assert_allclose(r1.null_basis(q)[:, 0], null_vector(panda().jacobian(q)))
    grad = ScalarFunction("q1*q2 + q3", 7).gradient(q)
    np.testing.assert_allclose(r1.constraint(q), [null_vector(panda().jacobian(q)) @ grad])


def test_algorithmic_singularity_where_n_J_dot_grad_h_vanishes() -> None:
    """PPR, ``φ = q1²/2``: with ``n_J = (s, −c, 1)/√2``, ``h = q1 s/√2``,
    ``∇h = (s, 0, q1 c)/√2`` and ``n_J·∇h = (s² + q1 c)/2``: singular where
    ``q1 = −s²/c``, e.g. ``(−1/√2, 0, π/4)``, though ``∇h ≠ 0`` there."""
    inverse = ExtendedJacobianInverse(ppr_arm(), "q1**2/2")
    q1, theta = np.array([0.4, -0.2]), np.array([0.3, 1.1])
    q = np.stack([q1, np.zeros(2), theta], axis=-1)
    s, c = np.sin(theta), np.cos(theta)
    np.testing.assert_allclose(inverse.constraint(q)[:, 0], q1 * s / np.sqrt(2))
    expected = np.abs(s**2 + q1 * c) / np.sqrt(2 * (s**2 + (q1 * c) ** 2))
    np.testing.assert_allclose(inverse.algorithmic_margin(q), expected, rtol=1e-12)
    singular = [-1 / np.sqrt(2), 0.0, np.pi / 4]
    assert inverse.margin(singular) < 1e-12
    with pytest.raises(AlgorithmicSingularityError):
        inverse(singular)


def test_registry_symbolic_forms_and_the_compiled_engine() -> None:
    inverse = make_inverse("extended_jacobian", panda(), objective="q1*q2")
    assert isinstance(inverse, ExtendedJacobianInverse) and "φ = q1*q2" in repr(inverse)
    assert compiled(inverse) is not None  # r = 1: tests/fast/test_compiled_extended.py
    (h,) = inverse.stable_surface_functions()
    assert h.expr == sp.Function("h1")(*panda().symbols) and not h.is_linear
    with pytest.raises(SymbolicError):
        inverse.symbolic()
    with pytest.raises(SymbolicError):
        inverse.symbolic_null_vector()


@pytest.mark.parametrize(
    ("arm", "objective", "reference", "message"),
    [
        (panda(), "a*q1", None, "name 'a' is not allowed"),
        (panda(), "q9", None, "name 'q9' is not allowed"),
        (panda(), "2.5", None, "must depend on q1..q7"),
        (panda(), 3.0, None, "objective must be an expression"),
        (panda(), ScalarFunction("q1", 3), None, "function of 3 joints, the arm has 7"),
        (panda(), "q1", Q0, "reference is used only for r > 1"),
        (panda("position"), "q1", None, "give reference"),
        (panda("position"), "q1", Q0[:3], r"reference must have shape \(7,\)"),
        (panda("position"), "q1", [np.nan] * 7, "reference contains NaN"),
    ],
)
def test_bad_input_is_one_line(
    arm: Manipulator, objective: object, reference: object, message: str
) -> None:
    with pytest.raises(InputError, match=message) as error:
        ExtendedJacobianInverse(arm, objective, reference=reference)  # type: ignore[arg-type]
    assert "\n" not in str(error.value)


# --- the Panda circle ------------------------------------------------------------------


def panda_circle() -> Circle:
    p0 = panda().fk(Q0)[:3]
    return Circle(center=p0 - [0.1, 0.0, 0.0], start=p0, normal=[0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def centred() -> SimulationResult:
    """Joint centering about the start, three cycles of the 0.1 m circle at 0.1 m/s."""
    inverse = ExtendedJacobianInverse(panda(), centering(Q0))
    return simulate(inverse, panda_circle(), Q0, cycles=3, speed=0.1, rtol=1e-12, atol=1e-12)


def test_the_constraint_is_held_and_the_cycle_closes(centred: SimulationResult) -> None:
    assert centred.h is not None and centred.h_variation is not None
    assert centred.h_variation[0] < 1e-10
    assert np.all(centred.drift < 1e-9)
    assert np.max(np.abs(centred.x - centred.x_desired)) < 1e-9
    # started at rest: n_J·(q − q_rest) = −h = 0 along the whole path
    n = null_vector(panda().jacobian(centred.q))
    assert np.abs(np.einsum("ka,ka->k", n, centred.q - Q0)).max() < 1e-10


def pinocchio_panda() -> tuple[pin.Model, pin.Data, int]:
    for file in importlib.metadata.files("example-robot-data") or ():
        if file.as_posix().endswith("panda_description/urdf/panda.urdf"):
            full = pin.buildModelFromUrdf(str(Path(str(file.locate()))))
            locked = [full.getJointId(name) for name in FINGERS]
            model = pin.buildReducedModel(full, locked, pin.neutral(full))
            return model, model.createData(), model.getFrameId("panda_link8")
    raise FileNotFoundError("example-robot-data does not list panda_description/urdf/panda.urdf")


def circle_twist(t: float) -> np.ndarray:
    """``[v; ω]`` of the circle of radius 0.1 m at 0.1 m/s (1 rad/s), orientation held."""
    return np.array([-0.1 * np.sin(t), 0.1 * np.cos(t), 0.0, 0.0, 0.0, 0.0])


def reference_path(times: np.ndarray, gain: float | None = None) -> np.ndarray:
    """The first cycle by Pinocchio + SciPy, sampled at ``times``.

    ``gain=None``, the projection formula: ``q̇ = J⁺ẋ + n u`` with ``u`` keeping
    ``d/dt[n·(q − q_rest)] = 0``. With ``ṅ = −J⁺J̇n`` (``n`` unit, from the SVD; ``u``
    does not depend on its sign) and ``J̇`` linear in ``q̇``,
    ``u = dᵀJ⁺J̇(J⁺ẋ)n / (1 − dᵀJ⁺J̇(n)n)``, ``d = q − q_rest``. A gain ``k``: the
    posture task ``q̇ = J⁺ẋ + k(I − J⁺J)(q_rest − q)`` (stiff: LSODA).
    """
    model, data, frame = pinocchio_panda()
    world = pin.LOCAL_WORLD_ALIGNED

    def jacobian_rate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        return pin.getFrameJacobianTimeVariation(model, data, frame, world)

    def rhs(t: float, q: np.ndarray) -> np.ndarray:
        J = pin.computeFrameJacobian(model, data, q, frame, world)
        J_pinv = np.linalg.pinv(J)
        qdot = J_pinv @ circle_twist(t)
        if gain is not None:
            return qdot + gain * (np.eye(7) - J_pinv @ J) @ (Q0 - q)
        n = np.linalg.svd(J)[2][-1]
        d = J_pinv.T @ (q - Q0)
        u = d @ jacobian_rate(q, qdot) @ n / (1 - d @ jacobian_rate(q, n) @ n)
        return qdot + u * n

    method = "DOP853" if gain is None else "LSODA"
    solution = solve_ivp(
        rhs, (0.0, times[-1]), Q0, method=method, rtol=1e-11, atol=1e-12, dense_output=True
    )
    return np.asarray(solution.sol(times).T)


def test_the_path_matches_the_projection_formula(centred: SimulationResult) -> None:
    first = centred.first_cycle
    t, q = centred.t[first], centred.q[first]
    assert abs(t[-1] - 2 * np.pi) < 1e-12
    np.testing.assert_allclose(q, reference_path(t), atol=1e-9)  # measured 7e-12


def test_it_is_the_large_gain_limit_of_the_posture_task(centred: SimulationResult) -> None:
    """The posture path lags the extended Jacobian's by ``O(1/k)``: measured
    ``k · max|Δq| = 0.0349`` at ``k = 10³`` and ``10⁴``."""
    first = centred.first_cycle
    t, q = centred.t[first], centred.q[first]
    lag = [k * np.abs(reference_path(t, k) - q).max() for k in (1000.0, 4000.0)]
    assert lag[0] < 0.04  # max|Δq| < 4e-5 at k = 1000 /s
    assert abs(lag[1] - lag[0]) < 1e-3 * lag[0]


# --- r > 1 -----------------------------------------------------------------------------


def test_two_redundant_joints_hold_both_constraints() -> None:
    arm = PlanarChain("RRRR", [1.0, 0.8, 0.6, 0.5])
    objective = (
        "-0.5*((q1 - 0.3)**2 + (q2 - 0.9)**2 + (q3 - 0.7)**2 + (q4 + 0.5)**2) + 0.2*sin(q2)"
    )
    inverse = ExtendedJacobianInverse(arm, objective, reference=Q0_4R)
    p0 = arm.fk(Q0_4R)
    result = simulate(
        inverse, Circle(center=p0 - 0.2 * p0 / np.linalg.norm(p0), start=p0), Q0_4R, cycles=3
    )
    assert result.h is not None and result.h.shape[1] == 2
    assert np.all(result.h_variation < 1e-10)
    assert np.all(result.drift < 1e-9)
    np.testing.assert_allclose(
        arm.jacobian(result.q) @ inverse(result.q),
        np.broadcast_to(np.eye(2), (len(result.q), 2, 2)),
        atol=1e-12,
    )
