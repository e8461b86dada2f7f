"""The optimal closed lift: closure, optimality against an independent optimiser, the floor."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from repik.design.lift import fourier, optimal_lift
from repik.errors import InputError
from repik.inverses import DampedPseudoinverse, Pseudoinverse
from repik.manipulators import PlanarChain
from repik.simulation import Circle

ARM = PlanarChain("RRR", [1.0, 0.8, 0.6])  # position task: n = 3, m = 2, r = 1
Q0 = np.array([0.3, 0.9, 0.7])


def circle(radius: float = 0.3) -> Circle:
    p0 = ARM.fk(Q0)
    return Circle(p0 - [radius, 0.0], p0)


def independent_closure(u: float, speed: float, path: Circle) -> np.ndarray:
    """q(T) − q₀ for a constant null-space speed ``u``, by NumPy formulas on J alone."""

    def rhs(t: float, q: np.ndarray) -> np.ndarray:
        J = ARM.jacobian(q)
        s = speed * t
        xdot = speed * path.tangent(np.asarray(s))
        n = np.array([np.linalg.det(np.delete(J, k, axis=1)) * (-1.0) ** k for k in range(3)])
        return np.linalg.pinv(J) @ xdot + u * n / np.linalg.norm(n)

    T = path.length / speed
    sol = solve_ivp(rhs, (0, T), Q0, method="DOP853", rtol=1e-12, atol=1e-12)
    return sol.y[:, -1] - Q0


def test_fourier_columns() -> None:
    F = fourier(np.array([0.0, 0.25]), 1.0, 2)
    np.testing.assert_allclose(F, [[1, 1, 0, 1, 0], [1, 0, 1, -1, 0]], atol=1e-15)


def test_the_lift_closes_and_is_at_least_as_good_as_the_best_constant_speed() -> None:
    path = circle()
    speed = path.length  # one cycle per second
    lift = optimal_lift(Pseudoinverse(ARM), path, Q0, speed, harmonics=2)
    assert lift.closure < 1e-9
    # The best constant null-space speed, found independently by root finding on the
    # closure along n_J(q₀): the lift optimises over a larger family (two harmonics), so
    # its excess ∫u² dt (T = 1 s) can only be lower, and on a smooth task not by much.
    J0 = ARM.jacobian(Q0)
    n0 = np.array([np.linalg.det(np.delete(J0, k, axis=1)) * (-1.0) ** k for k in range(3)])
    n0 /= np.linalg.norm(n0)
    guess = float(lift.coefficients[0, 0])
    u_const = brentq(
        lambda u: float(n0 @ independent_closure(u, speed, path)),
        guess - 0.5,
        guess + 0.5,
        xtol=1e-13,
    )
    assert np.linalg.norm(independent_closure(u_const, speed, path)) < 1e-8
    assert lift.excess <= u_const**2 + 1e-12
    assert lift.excess > 0.9 * u_const**2
    np.testing.assert_allclose(lift.weights.sum(), 1.0, rtol=1e-13)


def test_the_lift_velocity_tracks_the_task() -> None:
    path = circle()
    lift = optimal_lift(Pseudoinverse(ARM), path, Q0, path.length, harmonics=1)
    J = ARM.jacobian(lift.q)
    np.testing.assert_allclose(np.einsum("kmn,kn->km", J, lift.qdot), lift.xdot, atol=1e-12)
    # excess = ∫‖q̇ − J⁺ẋ‖² dt by the lift's own nodes, against the closed form cᵀQc
    e = lift.qdot - np.einsum("knm,km->kn", np.linalg.pinv(J), lift.xdot)
    np.testing.assert_allclose(lift.weights @ np.sum(e**2, axis=-1), lift.excess, rtol=1e-9)


def test_an_inexact_desired_inverse_is_refused() -> None:
    path = circle()
    with pytest.raises(InputError, match="not an exact inverse"):
        optimal_lift(DampedPseudoinverse(ARM, 0.1), path, Q0, path.length)


def test_the_lift_says_each_solve_and_its_excess_per_iteration(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import repik.design.progress

    monkeypatch.setattr(repik.design.progress, "EVERY_S", 0.0)  # say every iteration
    path = circle()
    speed = path.length  # T = 1 s
    said: list[str] = []
    lift = optimal_lift(Pseudoinverse(ARM), path, Q0, speed, harmonics=1, progress=said.append)
    assert said[0] == "the optimal closed lift with 1 harmonic(s)"
    reported = [line for line in said if line.startswith("the optimal closed lift with 1 ")]
    assert len(reported) >= 3 and ": iteration 1, cost " in reported[1]
    last = float(reported[-1].split("cost ")[1].split(" ")[0])
    # ∫₀ᵀ ‖u(t)‖² dt of the final coefficients by a dense trapezoid rule, T = 1 s.
    t = np.linspace(0.0, 1.0, 20001)
    u = fourier(t, 1.0, 1) @ lift.coefficients
    excess = float(np.trapezoid(np.sum(u**2, axis=1), t))
    assert last == pytest.approx(excess, rel=1e-4)  # said to 6 digits, at the last iterate
