"""Method 1 (the PDE method) for the paper's PPR arm, eqs. (19)–(28).

With ``w = (w₁(θ₃), w₂(θ₃))`` the null vector of ``Gᵀ`` is ``n_G = (n₁, n₂, p)``
(eq. (19)), ``n₁ = w₁ − s/√2``, ``n₂ = w₂ + c/√2``, ``p = −w₁s + w₂c − 1/√2``, and the
integrability condition (8) reduces to the ODE ``n₂n₁' − n₁n₂' = 0``, whose solutions
``n₁ = k n₂`` give the class (20) ``w₁ = k w₂ + (s + kc)/√2`` (``k = ±∞``: ``n₂ ≡ 0``,
``w₂ = −c/√2``); :func:`derive_class` carries this out in SymPy.

Internally ``k = tan φ``, ``φ ∈ (−π/2, π/2]`` (``φ = π/2`` is ``k = ±∞``), and the
class constraint reads ``a_φ·w = β_φ`` with ``a_φ = (cos φ, −sin φ)``,
``β_φ = sin(θ₃ + φ)/√2``. The member closest to a desired inverse with
``w_d(θ₃) = G_dᵀn_J`` is the pointwise projection ``w = w_d + a_φ(β_φ − a_φ·w_d)``
(eqs. (22)–(23) for ``w_d = 0``), at cost
``C(φ) = ∫_a^b (β_φ − a_φ·w_d)² dθ₃ = vᵀMv``, ``v = (cos φ, sin φ)`` (eq. (25)), with
``M = ∫ (X, Y)ᵀ(X, Y) dθ₃``, ``X = s/√2 − w_d1``, ``Y = c/√2 + w_d2``: the optimal ``φ``
is the eigenvector of the smallest eigenvalue of ``M``, exactly (eq. (28) for ``w_d = 0``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, cached_property
from typing import NamedTuple

import numpy as np
import sympy as sp

from repik._symbolic import joint_symbols, nice_constant, simplify_expr
from repik._trig import trig_reduce
from repik._validation import FloatArray
from repik.errors import DesignError, InputError, SymbolicError
from repik.inverses.base import GeneralizedInverse
from repik.inverses.family import NullSpaceInverse, symbolic_unit_null_vector, w_of
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.limits import MAX_GAUSS_POINTS
from repik.manipulators.planar import ppr_arm
from repik.region import Box
from repik.repeatability.symbolic import curl_condition
from repik.scalar import ScalarFunction

PAPER_REGION = (-math.pi / 12, math.pi / 12)
QUADRATURE_POINTS = 64  # first Gauss–Legendre node count in θ₃ for a desired inverse
MAX_QUADRATURE_POINTS = MAX_GAUSS_POINTS
ANGLE_TOL = 1e-12  # |φ − π/2| below this is k = ±∞; |b − a − π| below this is non-unique
NONUNIQUE_RTOL = 1e-9  # relative eigenvalue gap of M below which φ* is not unique
_SQRT2 = sp.sqrt(2)


@dataclass(frozen=True)
class Method1Class:
    """The derivation of the class (20); all SymPy objects in ``θ₃ = q3``.

    ``n_G`` (3×1, eq. (19)) uses the undefined functions ``w = (w1(θ₃), w2(θ₃))``;
    ``condition`` is ``n_G·(∇×n_G)`` (eq. (8)) and equals ``reduced_condition``
    ``= n₂n₁' − n₁n₂'``; ``ode_solution`` is SymPy's ``n₁ = C₁n₂`` with ``C₁`` renamed ``k``.
    ``w1_class`` is eq. (20), ``w2_at_infinity`` the ``k = ±∞`` member, ``w_optimal``
    (2×1) eqs. (22)–(23).
    """

    theta: sp.Symbol
    k: sp.Symbol
    w: sp.Matrix
    n_G: sp.Matrix
    condition: sp.Expr
    reduced_condition: sp.Expr
    ode_solution: sp.Eq
    w1_class: sp.Expr
    w2_at_infinity: sp.Expr
    w_optimal: sp.Matrix


class OptimalK(NamedTuple):
    """``k* = tan φ*`` (``±inf`` allowed, reported as ``+inf``) and whether it is unique."""

    k: float
    phi: float
    unique: bool


@dataclass(frozen=True)
class Method1Result:
    """The method-1 design over ``θ₃ ∈ [a, b]`` (``region``).

    ``cost`` is ``∫_a^b ‖w − w_d‖² dθ₃`` at the optimum (eq. (25)); ``w`` (2×1) and
    ``h`` are SymPy expressions in ``q3`` (resp. ``q1 … q3``), ``None`` when the desired
    inverse has no symbolic form (resp. no closed-form stable surface is derived: only
    for the pseudoinverse). ``h`` is singular on the planes ``cos(θ₃ + φ*) = 0``,
    which are stable surfaces themselves.
    """

    region: tuple[float, float]
    desired: str
    k_star: float
    phi_star: float
    k_star_is_infinite: bool
    k_star_unique: bool
    cost: float
    w: sp.Matrix | None
    h: sp.Expr | None
    inverse: NullSpaceInverse

    @cached_property
    def derivation(self) -> Method1Class:
        """The SymPy derivation of the class (20) (:func:`derive_class`), derived on
        first access: the design itself does not need it."""
        return derive_class()


@cache
def derive_class() -> Method1Class:
    """Derive the class (20) from condition (8) with SymPy (see :class:`Method1Class`)."""
    arm = ppr_arm()
    q = arm.symbols
    theta, k = q[2], sp.Symbol("k", real=True)
    w = sp.Matrix([sp.Function("w1")(theta), sp.Function("w2")(theta)])
    n_G = arm.symbolic().J.T * w - symbolic_unit_null_vector(arm)  # eq. (19)
    condition = sp.expand(curl_condition(n_G, q))
    n1, n2 = n_G[0], n_G[1]
    reduced = sp.expand(n2 * n1.diff(theta) - n1 * n2.diff(theta))
    if sp.simplify(condition - reduced) != 0:
        raise SymbolicError("derive_class: n_G·curl n_G did not reduce to n2 n1' − n1 n2'")
    N1, N2 = sp.Function("n1")(theta), sp.Function("n2")(theta)
    ode = sp.dsolve(N2 * N1.diff(theta) - N1 * N2.diff(theta), N1)
    (constant,) = ode.rhs.free_symbols - {theta}
    ode = ode.subs(constant, k)
    w1_class = sp.expand(sp.solve(sp.Eq(n1, ode.rhs.subs(N2, n2)), w[0])[0])  # eq. (20)
    w2_at_infinity = sp.solve(n2, w[1])[0]
    x = sp.Symbol("x", real=True)  # w2 at one θ₃: minimise ‖w‖² on the line (20)
    pointwise = w1_class.subs(w[1], x) ** 2 + x**2
    w2_opt = sp.factor(sp.solve(pointwise.diff(x), x)[0])
    w_optimal = sp.Matrix([sp.factor(w1_class.subs(w[1], w2_opt)), w2_opt])
    return Method1Class(
        theta, k, w, n_G, condition, reduced, ode, w1_class, w2_at_infinity, w_optimal
    )


def cost(k: float, a: float, b: float) -> float:
    """``C(k) = ∫_a^b ‖w‖² dθ₃ = (b − a)/4 − cos(a + b + 2φ) sin(b − a)/4``, ``φ = arctan k``.

    Eqs. (24)–(25) for the pseudoinverse as desired inverse; ``k = ±inf`` allowed.
    """
    a, b = _interval(a, b, bounded=False)
    try:
        phi = math.atan(float(k))
    except (TypeError, ValueError):
        raise InputError(f"k must be a number or ±inf, got {k!r}") from None
    if math.isnan(phi):
        raise InputError("k must be a number or ±inf, got nan")
    return (b - a) / 4 - math.cos(a + b + 2 * phi) * math.sin(b - a) / 4


def optimal_k(a: float, b: float) -> OptimalK:
    """Eq. (28): ``k* = −tan((a+b)/2)`` if ``0 < b−a < π``, ``cot((a+b)/2)`` if ``π < b−a < 2π``.

    At ``b − a = π`` the cost is constant (``π/4``): the first branch, ``unique=False``.
    """
    a, b = _interval(a, b)
    middle = (a + b) / 2
    unique = abs(b - a - math.pi) > ANGLE_TOL
    phi = -middle if b - a <= math.pi + ANGLE_TOL else math.pi / 2 - middle
    return _from_angle(phi, unique)


def design_method1(
    region: tuple[float, float] | Box = PAPER_REGION, desired: GeneralizedInverse | None = None
) -> Method1Result:
    """The repeatable inverse of the class (20) closest to ``desired`` over ``θ₃ ∈ [a, b]``.

    ``region`` is ``(a, b)`` with ``0 < b − a < 2π`` (or a :class:`Box` in which only
    ``θ₃`` varies); ``desired`` is any inverse of the PPR arm whose ``w_d`` depends on
    ``θ₃`` only (default: the pseudoinverse, ``w_d = 0``, closed form (28)).
    """
    a, b = _region(region)
    if desired is None:
        best = optimal_k(a, b)
        value, w_d, label = cost(best.k, a, b), sp.zeros(2, 1), "pseudoinverse"
    else:
        best, value = _numeric_optimum(desired, a, b)
        w_d, label = _symbolic_w_d(desired), repr(desired)
    phi = _exact_angle(best)
    h = stable_surface(phi) if _is_pseudoinverse(desired) else None
    if w_d is not None:
        w: sp.Matrix | None = project(phi, w_d)
        inverse = _inverse(w, h)
    else:
        assert desired is not None
        w, inverse = None, _inverse(_numeric_w(desired, best.phi), h)
    return Method1Result(
        (a, b),
        label,
        best.k,
        best.phi,
        math.isinf(best.k),
        best.unique,
        value,
        w,
        h,
        inverse,
    )


def project(phi: sp.Expr, w_d: sp.Matrix) -> sp.Matrix:
    """``w = w_d + a_φ(β_φ − a_φ·w_d)``: the member ``φ`` of (20) closest to ``w_d`` (2×1)."""
    theta = joint_symbols(3)[2]
    a = sp.Matrix([sp.cos(phi), -sp.sin(phi)])
    beta = sp.sin(theta + phi) / _SQRT2
    return w_d + a * (beta - (a.T * w_d)[0, 0])


def stable_surface(phi: sp.Expr) -> sp.Expr:
    """``h = sin φ d₁ + cos φ d₂ + ∫ p/g dθ₃`` for the optimum ``w`` of (22)–(23).

    With ``u = θ₃ + φ``, ``n_G = g (sin φ, cos φ, p/g)``, ``g = cos(u)/√2`` and
    ``p/g = cos u − 2 sec u``; SymPy integrates and the real branch at ``u = 0`` is
    kept: ``h = sin φ d₁ + cos φ d₂ + ln(1 − sin u) − ln(1 + sin u) + sin u``.
    """
    q = joint_symbols(3)
    u = sp.Symbol("u", real=True)
    n_G = _n_G(project(phi, sp.zeros(2, 1)))
    g = sp.sin(phi) * n_G[0] + sp.cos(phi) * n_G[1]
    integrand = sp.expand(sp.expand_trig(sp.cancel(_in_u(n_G[2], phi, u) / _in_u(g, phi, u))))
    antiderivative = sp.integrate(integrand, u)
    real = antiderivative.replace(sp.log, lambda x: sp.log(-x if x.subs(u, 0).is_negative else x))
    if trig_reduce(real.diff(u) - integrand, (u,)) != 0:
        raise SymbolicError(f"stable_surface: SymPy's integral {antiderivative} does not check")
    return sp.sin(phi) * q[0] + sp.cos(phi) * q[1] + real.subs(u, q[2] + phi)


def _in_u(expr: sp.Expr, phi: sp.Expr, u: sp.Symbol) -> sp.Expr:
    reduced = trig_reduce(expr.subs(joint_symbols(3)[2], u - phi), (u,))
    if reduced is None:
        raise SymbolicError(f"stable_surface: cannot reduce {expr} to a function of u")
    return reduced


def _n_G(w: sp.Matrix) -> sp.Matrix:
    arm = ppr_arm()
    return arm.symbolic().J.T * w - symbolic_unit_null_vector(arm)  # eq. (6)


def _inverse(
    w: sp.Matrix | Callable[[FloatArray], FloatArray], h: sp.Expr | None
) -> NullSpaceInverse:
    surface = None if h is None else ScalarFunction(h, 3)
    label = "optimal repeatable (method 1)"
    return NullSpaceInverse(ppr_arm(), w, label=label, stable_surface=surface)


def _numeric_optimum(desired: GeneralizedInverse, a: float, b: float) -> tuple[OptimalK, float]:
    """The smallest eigenpair of ``M`` (module docstring) by Gauss–Legendre in ``θ₃``.

    The node count doubles from :data:`QUADRATURE_POINTS` until ``M`` changes by less
    than ``1e-12`` relative (at most :data:`~repik.limits.MAX_GAUSS_POINTS` nodes; beyond
    that a :class:`DesignError`).
    """
    points, previous = QUADRATURE_POINTS, None
    while True:
        M = _moment_matrix(desired, a, b, points)
        if previous is not None and np.abs(M - previous).max() <= 1e-12 * np.abs(M).max():
            break
        if points >= MAX_QUADRATURE_POINTS:
            raise DesignError(
                f"method 1: the cost integral of the desired inverse did not converge with "
                f"{points} Gauss–Legendre nodes on [{a}, {b}] (is w_d smooth there?)"
            )
        previous, points = M, 2 * points
    eigenvalues, eigenvectors = np.linalg.eigh(M)
    unique = eigenvalues[1] - eigenvalues[0] > NONUNIQUE_RTOL * max(eigenvalues[1], 1e-300)
    v = eigenvectors[:, 0]
    return _from_angle(math.atan2(v[1], v[0]), bool(unique)), max(float(eigenvalues[0]), 0.0)


def _moment_matrix(desired: GeneralizedInverse, a: float, b: float, points: int) -> FloatArray:
    """``M = ∫ XYᵀXY dθ₃`` with Gauss–Legendre on ``points`` nodes (module docstring)."""
    nodes, weights = Box.around(np.zeros(3), {2: (a, b)}).gauss_legendre(points)
    w_d = _checked_w_d(desired, nodes)
    theta = nodes[:, 2]
    XY = np.stack(
        [np.sin(theta) / math.sqrt(2) - w_d[:, 0], np.cos(theta) / math.sqrt(2) + w_d[:, 1]],
        axis=1,
    )
    M: FloatArray = XY.T @ (weights[:, None] * XY)
    return M


def _checked_w_d(desired: GeneralizedInverse, q: FloatArray) -> FloatArray:
    """``w_d = G_dᵀn_J`` at the nodes ``q`` (k, 3), after checking ``desired`` fits method 1."""
    if not isinstance(desired, GeneralizedInverse):
        raise InputError(f"desired must be a GeneralizedInverse, got {type(desired).__name__}")
    arm, probe = desired.manipulator, q[:: max(1, len(q) // 8)]
    shifted = probe + np.array([1.5, -0.5, 0.0])  # other d1, d2 at the same θ3
    if (arm.n, arm.m) != (3, 2) or not np.allclose(
        arm.jacobian(shifted), ppr_arm().jacobian(shifted), atol=1e-12
    ):
        raise InputError(f"desired must be an inverse of the PPR arm (eq. (18)), got {desired!r}")
    desired.check_regular(np.concatenate([q, shifted]))
    w_d = w_of(desired, q)
    if not np.allclose(w_d[:: max(1, len(q) // 8)], w_of(desired, shifted), atol=1e-9):
        raise InputError(f"desired: method 1 needs w_d depending on θ3 only, {desired!r} does not")
    return w_d


def _symbolic_w_d(desired: GeneralizedInverse) -> sp.Matrix | None:
    """``w_d = G_dᵀn_J`` (2×1 SymPy, in ``q3``); ``None`` if ``G_d`` has no symbolic form."""
    try:
        G_d = desired.symbolic()
    except SymbolicError:
        return None
    return (G_d.T * symbolic_unit_null_vector(ppr_arm())).applyfunc(simplify_expr)


def _numeric_w(desired: GeneralizedInverse, phi: float) -> Callable[[FloatArray], FloatArray]:
    a = np.array([math.cos(phi), -math.sin(phi)])

    def w(q: FloatArray) -> FloatArray:
        w_d = w_of(desired, q)
        beta = np.sin(q[..., 2] + phi) / math.sqrt(2)
        return np.asarray(w_d + a * (beta - w_d @ a)[..., None])

    return w


def _is_pseudoinverse(desired: GeneralizedInverse | None) -> bool:
    return desired is None or type(desired) is Pseudoinverse


def _from_angle(phi: float, unique: bool) -> OptimalK:
    """``φ`` wrapped into ``(−π/2, π/2]`` (``φ ≡ φ + π``), with ``k = tan φ`` or ``inf``."""
    phi = math.pi / 2 - (math.pi / 2 - phi) % math.pi
    if math.pi / 2 - abs(phi) < ANGLE_TOL:
        return OptimalK(math.inf, math.pi / 2, unique)
    return OptimalK(math.tan(phi), phi, unique)


def _exact_angle(best: OptimalK) -> sp.Expr:
    """``φ*`` as an exact SymPy number (a simple constant if it is one, else its decimal)."""
    if math.isinf(best.k):
        return sp.pi / 2
    guess = nice_constant(best.phi)
    return sp.Rational(repr(best.phi)) if isinstance(guess, sp.Float) else guess


def _region(region: tuple[float, float] | Box) -> tuple[float, float]:
    if isinstance(region, Box):
        if region.n != 3 or set(region.free) - {2}:
            raise InputError("region: a Box for method 1 may vary θ3 (joint index 2) only")
        return _interval(float(region.lower[2]), float(region.upper[2]))
    try:
        a, b = region
    except (TypeError, ValueError):
        raise InputError(f"region must be a pair (a, b) or a Box, got {region!r}") from None
    return _interval(a, b)


def _interval(a: float, b: float, bounded: bool = True) -> tuple[float, float]:
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        raise InputError(f"region bounds must be numbers, got ({a!r}, {b!r})") from None
    if not (math.isfinite(a) and math.isfinite(b) and b > a):
        raise InputError(f"region (a, b) must be finite with a < b, got ({a}, {b})")
    if bounded and b - a >= 2 * math.pi:
        raise InputError(f"region (a, b) must satisfy 0 < b − a < 2π, got b − a = {b - a}")
    return a, b
