"""The span of augmenting gradients ``v = Σ a_i ∇h_i`` and its cost, eqs. (9)–(16).

For an ``r = 1`` arm, augmenting ``J`` with ``v(q) = B(q) a`` (``B = [∇h_1 … ∇h_N]``,
n×N) gives the repeatable ``G_r = G_d + n_J wᵀ`` with ``w = −G_dᵀv/(n_J·v)``
(eq. (15)) and ``‖G_r − G_d‖²_F = ‖G_dᵀv‖²/(n_J·v)²`` (eq. (16)). With Gauss–Legendre
nodes ``q_p`` and weights ``w_p`` over a box Ω, :class:`GradientSpan` precomputes
``B_p``, ``K_p = G_dᵀB_p`` (m×N, so ``A_p = K_pᵀK_p = B_pᵀG_dG_dᵀB_p``) and
``b_p = B_pᵀn_J``, so that

    C(a) = Σ_p w_p aᵀA_p a/(b_p·a)²,
    ∇C(a) = Σ_p w_p [2A_p a/(b_p·a)² − 2(aᵀA_p a) b_p/(b_p·a)³],

a ratio of quadratics, invariant to scaling ``a``. :class:`SpanConstraints` is the
feasible set of ``a`` (normalisation, norm bounds, algorithmic-singularity margin).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from repik._validation import FloatArray, as_vector
from repik.errors import DesignError, InputError
from repik.expressions import parse_expression
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse, kinematic_margin
from repik.inverses.nullspace import null_vector
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.manipulators.base import Manipulator
from repik.region import Box
from repik.scalar import ScalarFunction

BasisLike = Sequence[ScalarFunction | sp.Expr | str]
NormBound = tuple[Sequence[int], float]
IntArray = NDArray[np.intp]
DEGENERATE_TOL = 1e-10


def linear_basis(n: int) -> tuple[ScalarFunction, ...]:
    """``h_i = q_i`` (constant gradients ``e_i``), ``i = 1 … n``: the basis of eq. (29)."""
    return tuple(ScalarFunction.linear(np.eye(n)[i]) for i in range(n))


def as_basis(basis: BasisLike, n: int) -> tuple[ScalarFunction, ...]:
    """``basis`` as ScalarFunctions of ``q1 … qn`` (strings and SymPy expressions parsed)."""
    if isinstance(basis, str | ScalarFunction) or len(basis) == 0:
        raise InputError("basis must be a non-empty sequence of scalar functions h_i(q)")
    functions = []
    for i, item in enumerate(basis):
        if isinstance(item, str):
            item = ScalarFunction(parse_expression(item, n), n)
        elif not isinstance(item, ScalarFunction):
            item = ScalarFunction(item, n)
        if item.n != n:
            raise InputError(f"basis[{i}] is a function of {item.n} joints, the arm has {n}")
        functions.append(item)
    return tuple(functions)


def gradient_matrix(basis: Sequence[ScalarFunction], q: FloatArray) -> FloatArray:
    """``B(q) = [∇h_1 … ∇h_N]``: ``(..., n) → (..., n, N)``."""
    return np.stack([f.gradient(q) for f in basis], axis=-1)


@dataclass(frozen=True)
class GradientSpan:
    """The cost (16) over ``v = B(q) a`` at the quadrature nodes; see the module docstring.

    Shapes: ``nodes (P, n)``, ``weights (P,)``, ``B (P, n, N)``, ``K (P, m, N)``, ``b (P, N)``.
    """

    manipulator: Manipulator
    basis: tuple[ScalarFunction, ...]
    desired: GeneralizedInverse
    region: Box
    quadrature_points: int
    nodes: FloatArray
    weights: FloatArray
    B: FloatArray
    K: FloatArray
    b: FloatArray

    @classmethod
    def build(
        cls,
        manipulator: Manipulator,
        basis: BasisLike,
        region: Box,
        desired: GeneralizedInverse | None = None,
        quadrature_points: int = 64,
    ) -> GradientSpan:
        """Validate the inputs and precompute the node arrays (see the class docstring)."""
        _check_setting(manipulator, region, desired, quadrature_points)
        functions = as_basis(basis, manipulator.n)
        G_d = Pseudoinverse(manipulator) if desired is None else desired
        nodes, weights = region.gauss_legendre(quadrature_points)
        J = manipulator._jacobian(nodes)
        kin = kinematic_margin(J)
        if np.any(kin < G_d.singularity_tol):
            where = np.array2string(nodes[int(np.argmin(kin))], precision=4)
            raise DesignError(f"region: J is singular at the quadrature node q = {where}")
        B = gradient_matrix(functions, nodes)
        K = np.swapaxes(G_d(nodes), -1, -2) @ B
        b = np.einsum("pnk,pn->pk", B, null_vector(J))
        span = cls(manipulator, functions, G_d, region, quadrature_points, nodes, weights, B, K, b)
        span._check_degenerate()
        return span

    @property
    def size(self) -> int:
        """``N``, the number of basis functions."""
        return len(self.basis)

    def check_coefficients(self, a: ArrayLike) -> FloatArray:
        """``a`` as a float vector of shape ``(N,)``."""
        return as_vector(a, "coefficients", self.size)

    def integrand(self, a: ArrayLike) -> FloatArray:
        """``‖G_dᵀv‖²/(n_J·v)²`` at the nodes (eq. (16)): ``(N,) → (P,)``."""
        a = self.check_coefficients(a)
        return np.asarray(np.sum((self.K @ a) ** 2, axis=-1) / (self.b @ a) ** 2)

    def cost(self, a: ArrayLike) -> float:
        """``C(a) = ∫_Ω ‖G_r − G_d‖²_F dq`` by the quadrature (eq. (16))."""
        return float(self.weights @ self.integrand(a))

    def cost_and_gradient(self, a: ArrayLike) -> tuple[float, FloatArray]:
        """``C(a)`` and its exact gradient ``∇C(a)`` of shape ``(N,)``."""
        a = self.check_coefficients(a)
        Ka = self.K @ a  # (P, m)
        num = np.sum(Ka**2, axis=-1)
        den = self.b @ a
        terms = 2 * np.einsum("pmk,pm->pk", self.K, Ka) / den[:, None] ** 2
        terms -= 2 * (num / den**3)[:, None] * self.b
        return float(self.weights @ (num / den**2)), np.asarray(self.weights @ terms)

    def margins(self, a: ArrayLike) -> FloatArray:
        """Signed algorithmic margin ``n_J·v/‖v‖`` at the nodes: ``(N,) → (P,)``."""
        a = self.check_coefficients(a)
        return _ratio(self.b @ a, np.linalg.norm(self.B @ a, axis=-1))

    def margins_at(self, a: ArrayLike, q: FloatArray) -> FloatArray:
        """``n_J·v/‖v‖`` at any configurations ``q (k, n) → (k,)``."""
        a = self.check_coefficients(a)
        v = gradient_matrix(self.basis, q) @ a
        n_J = null_vector(self.manipulator._jacobian(q))
        return _ratio(np.sum(n_J * v, axis=-1), np.linalg.norm(v, axis=-1))

    def inverse(self, a: ArrayLike) -> AugmentedInverse:
        """``G_r`` for ``v = Σ a_i ∇h_i`` (a constant gradient when every ``h_i`` is linear)."""
        a = self.check_coefficients(a)
        if all(f.is_linear for f in self.basis):
            return AugmentedInverse(self.manipulator, gradient=self.B[0] @ a)
        return AugmentedInverse(self.manipulator, ScalarFunction.combination(list(a), self.basis))

    def _check_degenerate(self) -> None:
        scale = np.linalg.norm(self.B, axis=1).max(axis=0)  # (N,)
        for i, f in enumerate(self.basis):
            if scale[i] == 0 or np.abs(self.b[:, i]).max() <= DEGENERATE_TOL * scale[i]:
                raise InputError(
                    f"basis[{i}] = {f}: its gradient lies in the row space of J at every node "
                    "(n_J·∇h ≡ 0), so it makes [J; vᵀ] singular; drop it from the basis"
                )
        stacked = self.B.reshape(-1, self.size)
        if np.linalg.matrix_rank(stacked, tol=DEGENERATE_TOL * scale.max()) < self.size:
            raise InputError("basis: the gradients are linearly dependent on the region")


def _check_setting(
    manipulator: Manipulator,
    region: Box,
    desired: GeneralizedInverse | None,
    quadrature_points: int,
) -> None:
    if manipulator.r != 1:
        raise InputError(
            f"the direct method needs r = 1 (one redundant degree), {manipulator.name} has "
            f"r = {manipulator.r}"
        )
    if region.n != manipulator.n:
        raise InputError(
            f"region bounds {region.n} joints, {manipulator.name} has {manipulator.n}"
        )
    if desired is not None and (desired.n, desired.m) != (manipulator.n, manipulator.m):
        raise InputError(
            f"desired is an inverse of an arm with n = {desired.n}, m = {desired.m}; "
            f"{manipulator.name} has n = {manipulator.n}, m = {manipulator.m}"
        )
    if not isinstance(quadrature_points, int) or quadrature_points < 1:
        raise InputError(
            f"quadrature_points must be a positive integer, got {quadrature_points!r}"
        )


def _ratio(dot: FloatArray, norm: FloatArray) -> FloatArray:
    """``dot/norm``, zero where ``v = 0`` (then ``n_J·v = 0`` too: a singularity)."""
    return np.asarray(dot / np.maximum(norm, np.finfo(float).tiny))


@dataclass(frozen=True)
class SpanConstraints:
    """The feasible coefficients of the direct method, in the free variables ``x``.

    Normalisation: ``a[fixed] = template[fixed]`` (``free`` are the other indices), or
    ``‖a‖ = 1`` when ``unit_norm``. Inequalities: ``‖a[group]‖ ≤ bound`` for each of
    ``bounds`` and the margin cones ``σ(b_p·a) ≥ ε‖B_p a‖`` at every node (``σ = ±1``).
    """

    span: GradientSpan
    free: IntArray
    template: FloatArray
    unit_norm: bool
    bounds: tuple[tuple[IntArray, float], ...]
    margin: float

    @classmethod
    def build(
        cls,
        span: GradientSpan,
        fixed: Mapping[int, float] | None,
        norm_bounds: Sequence[NormBound],
        margin: float,
    ) -> SpanConstraints:
        """Validate ``fixed``, ``norm_bounds`` and ``margin`` (see ``design_direct``)."""
        N = span.size
        template = np.zeros(N)
        if fixed is not None:
            if not fixed or any(not (isinstance(i, int) and 0 <= i < N) for i in fixed):
                raise InputError(f"fixed must map coefficient indices in 0..{N - 1} to values")
            template[list(fixed)] = [float(value) for value in fixed.values()]
            if not np.all(np.isfinite(template)) or not np.any(template) or len(fixed) >= N:
                raise InputError(
                    f"fixed: finite values, at least one nonzero, at most {N - 1} of {N} entries"
                )
        free = np.array([i for i in range(N) if fixed is None or i not in fixed], dtype=np.intp)
        bounds = tuple(_norm_bound(group, bound, N) for group, bound in norm_bounds)
        if not (isinstance(margin, int | float) and 0.0 <= margin < 1.0):
            raise InputError(f"margin must be in [0, 1) (|n_J·v|/‖v‖ ≤ 1), got {margin!r}")
        return cls(span, free, template, fixed is None, bounds, float(margin))

    def embed(self, x: FloatArray) -> FloatArray:
        """The coefficients ``a (N,)`` of the free variables ``x``."""
        a = self.template.copy()
        a[self.free] = x
        return a

    def start(self, a: FloatArray) -> FloatArray:
        """``a`` rescaled to the normalisation (least squares on the fixed entries), as ``x``."""
        if self.unit_norm:
            return a / np.linalg.norm(a)
        fixed = self.template != 0
        scale = (self.template[fixed] @ a[fixed]) / max(a[fixed] @ a[fixed], 1e-300)
        return np.asarray((scale * a)[self.free])

    def margin_values(self, a: FloatArray, sign: int) -> tuple[FloatArray, FloatArray]:
        """``σ(b_p·a) − ε‖B_p a‖`` at the nodes ``(P,)`` and its gradient in ``a``, ``(P, N)``."""
        Ba = self.span.B @ a
        norm = np.maximum(np.linalg.norm(Ba, axis=-1), np.finfo(float).tiny)
        values = sign * (self.span.b @ a) - self.margin * norm
        BtBa = np.einsum("pnk,pn->pk", self.span.B, Ba)
        return values, sign * self.span.b - self.margin * BtBa / norm[:, None]

    def slsqp(self, sign: int, nodes: IntArray) -> list[dict[str, Any]]:
        """SciPy ``minimize`` constraints (margins at ``nodes`` only), exact Jacobians in ``x``."""
        cons: list[dict[str, Any]] = [
            {
                "type": "ineq",
                "fun": lambda x: self.margin_values(self.embed(x), sign)[0][nodes],
                "jac": lambda x: self.margin_values(self.embed(x), sign)[1][
                    np.ix_(nodes, self.free)
                ],
            }
        ]
        for group, bound in self.bounds:
            mask = np.isin(self.free, group)
            cons.append(
                {
                    "type": "ineq",
                    "fun": lambda x, g=group, r=bound: r**2 - np.sum(self.embed(x)[g] ** 2),
                    "jac": lambda x, m=mask: np.where(m, -2 * x, 0.0),
                }
            )
        if self.unit_norm:
            cons.append({"type": "eq", "fun": lambda x: x @ x - 1, "jac": lambda x: 2 * x})
        return cons

    def violation(self, a: FloatArray, sign: int) -> float:
        """Largest constraint violation at ``a`` (0 when feasible), margins relative to ``‖a‖``."""
        worst = max(0.0, -float(self.margin_values(a, sign)[0].min() / np.linalg.norm(a)))
        for group, bound in self.bounds:
            worst = max(worst, float(np.linalg.norm(a[group])) - bound)
        return worst


def _norm_bound(group: Sequence[int], bound: float, N: int) -> tuple[IntArray, float]:
    indices = sorted({int(i) for i in group})
    if not indices or indices[0] < 0 or indices[-1] >= N:
        raise InputError(f"norm_bounds: index groups must be non-empty subsets of 0..{N - 1}")
    if not (isinstance(bound, int | float) and np.isfinite(bound) and bound > 0):
        raise InputError(f"norm_bounds: each bound must be positive and finite, got {bound!r}")
    return np.array(indices, dtype=np.intp), float(bound)
