"""The span of augmenting gradients ``v = Σ a_i ∇h_i`` and its cost, eqs. (9)–(16).

For an ``r = 1`` arm, augmenting ``J`` with ``v(q) = B(q) a`` (``B = [∇h_1 … ∇h_N]``,
n×N) gives the repeatable ``G_r = G_d + n_J wᵀ`` with ``w = −G_dᵀv/(n_J·v)``
(eq. (15)) and ``‖G_r − G_d‖²_F = ‖G_dᵀv‖²/(n_J·v)²`` (eq. (16)). With Gauss–Legendre
nodes ``q_p`` and weights ``w_p`` over a box Ω, :class:`GradientSpan` precomputes
``B_p``, ``K_p = G_dᵀB_p`` (m×N, so ``A_p = K_pᵀK_p = B_pᵀG_dG_dᵀB_p``) and
``b_p = B_pᵀn_J``, so that

    C(a) = Σ_p w_p aᵀA_p a/(b_p·a)²,
    ∇C(a) = Σ_p w_p [2A_p a/(b_p·a)² − 2(aᵀA_p a) b_p/(b_p·a)³],

a ratio of quadratics, invariant to scaling ``a``. For ``r > 1`` redundant degrees,
``V = B A`` (``A``: N×r) and ``G_r = G_d + N_J Wᵀ`` with ``Wᵀ = −(VᵀN_J)⁻¹VᵀG_d``, so

    C(A) = Σ_p w_p ‖X_p‖²_F,   X_p = M_p⁻¹AᵀK_pᵀ,   M_p = VᵀN_J = (N_JᵀB_p A)ᵀ,
    ∇C(A) = 2 Σ_p w_p (K_pᵀ − B_pᵀN_J X_p) X_pᵀ M_p⁻¹,

invariant under ``A → AR`` for any invertible ``R`` (the same span, the same control).
(The transpose matters: ``(N_JᵀV)⁻¹VᵀG_d`` is not invariant and is not ``Wᵀ``.)
Nodes and weights come from any :class:`~repik.region.Quadrature`.
:class:`SpanConstraints` is the feasible set of ``a`` for ``r = 1`` (normalisation,
norm bounds, algorithmic-singularity margin).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from repik._validation import FloatArray, as_float_array
from repik.design.bases import GradientBasis, check_span, from_functions
from repik.design.designed import DesignedInverse
from repik.errors import DesignError, InputError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse, kinematic_margin
from repik.inverses.nullspace import null_space_basis, null_vector
from repik.inverses.pseudoinverse import Pseudoinverse
from repik.manipulators.base import Manipulator
from repik.region import Box, Quadrature
from repik.scalar import ScalarFunction

BasisLike = Sequence[ScalarFunction | sp.Expr | str] | GradientBasis
NormBound = tuple[Sequence[int], float]
IntArray = NDArray[np.intp]


def linear_basis(n: int) -> tuple[ScalarFunction, ...]:
    """``h_i = q_i`` (constant gradients ``e_i``), ``i = 1 … n``: the basis of eq. (29)."""
    return tuple(ScalarFunction.linear(np.eye(n)[i]) for i in range(n))


def as_basis(basis: BasisLike, n: int) -> GradientBasis:
    """``basis`` as a :class:`GradientBasis` of ``q1 … qn`` (strings and SymPy parsed)."""
    if isinstance(basis, GradientBasis):
        if basis.n != n:
            raise InputError(f"basis is a basis in {basis.n} joints, the arm has {n}")
        return basis
    return from_functions(basis, n)


@dataclass(frozen=True, eq=False)
class GradientSpan:
    """The cost over ``V = B(q) A`` at the quadrature nodes; see the module docstring.

    Shapes: ``nodes (P, n)``, ``weights (P,)``, ``B (P, n, N)``, ``K (P, m, N)``,
    ``Nb (P, r, N)`` (``N_JᵀB``, ``N_J`` the null-space basis: ``n_J`` for ``r = 1``, the
    Löwdin basis of :func:`~repik.inverses.nullspace.null_space_basis` from the region's
    centre for ``r > 1``). For ``r = 1`` the coefficients are ``a (N,)`` and ``b = Nb[:, 0]``.

    Every method taking coefficients accepts ``A (N, r)`` for any ``r`` and, for
    ``r = 1``, the vector ``a (N,)`` too: ``(N, 1)`` and ``(N,)`` give identical results
    (:meth:`check_coefficients`). :meth:`subspace_cost` and
    :meth:`subspace_cost_and_gradient` evaluate the ``r > 1`` form of the cost on
    ``A (N, r)`` for every ``r``, ``r = 1`` included (equal to eq. (16) to round-off).
    """

    manipulator: Manipulator
    basis: GradientBasis
    desired: GeneralizedInverse
    region: Box
    quadrature: Quadrature
    B: FloatArray
    K: FloatArray
    Nb: FloatArray
    constraint_points: FloatArray
    C_B: FloatArray
    C_Nb: FloatArray

    @classmethod
    def build(
        cls,
        manipulator: Manipulator,
        basis: BasisLike,
        region: Box,
        desired: GeneralizedInverse | None = None,
        quadrature_points: int = 64,
        *,
        quadrature: Quadrature | None = None,
        check: bool = True,
        extra_constraint_points: FloatArray | None = None,
        targets: FloatArray | None = None,
        progress: Callable[[str], None] | None = None,
    ) -> GradientSpan:
        """Validate the inputs and precompute the node arrays (see the class docstring).

        ``quadrature`` (any rule over ``region``) overrides ``quadrature_points``
        (Gauss–Legendre points per free joint); ``check=False`` skips refusing
        gradients in the row space of ``J`` (for scoring fixed baselines). The margin
        constraints hold at the nodes and at ``extra_constraint_points (Q, n)``, which
        also serve :func:`~repik.design.bases.check_span` as the independent sample.
        ``targets (P, n, m)``: the joint velocities ``T_p`` whose change by ``G_r`` the cost
        measures, ``C = Σ_p w_p ‖(G_r J − I) T_p‖²_F`` (``K_p = T_pᵀB_p``); the default
        ``T_p = G_d(q_p)`` is eq. (16), since ``(G_r J − I) G_d = G_r − G_d``.
        ``progress`` hears each of the longer steps as it starts.
        """
        say = progress or (lambda message: None)
        _check_setting(manipulator, region, desired, quadrature_points)
        functions = as_basis(basis, manipulator.n)
        G_d = Pseudoinverse(manipulator) if desired is None else desired
        if quadrature is None:
            nodes, weights = region.gauss_legendre(quadrature_points)
            quadrature = Quadrature(nodes, weights, "gauss-legendre", quadrature_points)
        nodes = quadrature.nodes
        J = manipulator._jacobian(nodes)
        kin = kinematic_margin(J)
        if np.any(kin < G_d.singularity_tol):
            where = np.array2string(nodes[int(np.argmin(kin))], precision=4)
            raise DesignError(f"region: J is singular at the quadrature node q = {where}")
        say(f"evaluating {functions.size} basis gradients at {nodes.shape[0]} nodes")
        with np.errstate(all="ignore"):
            B = functions.gradients(nodes)
        _check_finite(B, nodes, functions.labels)
        T = G_d(nodes) if targets is None else as_float_array(targets, "targets")
        if T.shape != (nodes.shape[0], manipulator.n, manipulator.m):
            raise InputError(
                f"targets must have shape ({nodes.shape[0]}, {manipulator.n}, "
                f"{manipulator.m}), got {T.shape}"
            )
        K = np.swapaxes(T, -1, -2) @ B
        N_J = null_space_basis_for(manipulator, region, nodes)
        Nb = np.swapaxes(N_J, -1, -2) @ B
        points, C_B, C_Nb = nodes, B, Nb
        between = None
        if extra_constraint_points is not None:
            extra = as_float_array(extra_constraint_points, "extra_constraint_points")
            with np.errstate(all="ignore"):
                E_B = functions.gradients(extra)
            _check_finite(E_B, extra, functions.labels)
            E_Nb = np.swapaxes(null_space_basis_for(manipulator, region, extra), -1, -2) @ E_B
            between = (extra, E_B, E_Nb)
            points = np.concatenate([nodes, extra])
            C_B = np.concatenate([B, E_B])
            C_Nb = np.concatenate([Nb, E_Nb])
        if check:
            say(
                f"checking the span: the {functions.size} gradients independent, none in "
                "the row space of J"
            )
            check_span(B, Nb, functions.labels, between=between)
        return cls(manipulator, functions, G_d, region, quadrature, B, K, Nb, points, C_B, C_Nb)

    @property
    def nodes(self) -> FloatArray:
        return self.quadrature.nodes

    @property
    def weights(self) -> FloatArray:
        return self.quadrature.weights

    @property
    def quadrature_points(self) -> int:
        """Points per free joint (Gauss–Legendre) or in all (Sobol)."""
        return self.quadrature.points

    @cached_property
    def _K_flat(self) -> FloatArray:
        """``K`` as ``(P·m, N)``."""
        return self.K.reshape(-1, self.size)

    @property
    def r(self) -> int:
        return self.manipulator.r

    @property
    def b(self) -> FloatArray:
        """``b_p = B_pᵀ n_J`` for ``r = 1``: ``(P, N)``."""
        return self.Nb[:, 0, :]

    @property
    def size(self) -> int:
        """``N``, the number of basis functions."""
        return self.basis.size

    def check_coefficients(self, a: ArrayLike) -> FloatArray:
        """The coefficients in one form: for ``r = 1`` the vector ``a (N,)``, given as
        ``(N,)`` or ``(N, 1)``; for ``r > 1`` the matrix ``A (N, r)``. Any other shape,
        or entries that are not finite real numbers, is an :class:`InputError`."""
        A = self._as_matrix(a)
        return A.reshape(self.size) if self.r == 1 else A

    def _as_matrix(self, a: ArrayLike) -> FloatArray:
        """The coefficients as ``A (N, r)``; for ``r = 1`` a vector ``(N,)`` is ``(N, 1)``."""
        A = as_float_array(a, "coefficients")
        if self.r == 1 and A.shape == (self.size,):
            return A[:, None]
        if A.shape != (self.size, self.r):
            vector = f"({self.size},) or " if self.r == 1 else ""
            raise InputError(
                f"coefficients must have shape {vector}({self.size}, {self.r}), got {A.shape}"
            )
        return A

    def integrand(self, a: ArrayLike) -> FloatArray:
        """``‖G_r − G_d‖²_F`` at the nodes (eq. (16)): ``(P,)``."""
        a = self.check_coefficients(a)
        if self.r == 1:
            return np.asarray(np.sum((self.K @ a) ** 2, axis=-1) / (self.b @ a) ** 2)
        return self._subspace_integrand(a)

    def cost(self, a: ArrayLike) -> float:
        """``C = ∫_Ω ‖G_r − G_d‖²_F dq`` by the quadrature (eq. (16); for ``r > 1``
        ``C(A) = ∫ ‖(VᵀN_J)⁻¹VᵀG_d‖²_F``)."""
        return self.quadrature.integrate(self.integrand(a))

    def cost_and_gradient(self, a: ArrayLike) -> tuple[float, FloatArray]:
        """``C`` and its exact gradient, of the shape of the coefficients given."""
        coefficients = self.check_coefficients(a)
        if self.r > 1:
            return self._subspace_cost_and_gradient(coefficients)
        Ka = self.K @ coefficients  # (P, m)
        num = np.sum(Ka**2, axis=-1)
        den = self.b @ coefficients
        # Σ_p w_p [2 K_pᵀK_p a/den² − 2 num b_p/den³] as one matrix–vector product each.
        c = (self.weights / den**2)[:, None] * Ka
        grad = 2 * (self._K_flat.T @ c.ravel()) - 2 * (self.weights * num / den**3) @ self.b
        return float(self.weights @ (num / den**2)), np.asarray(grad).reshape(np.shape(a))

    def subspace_cost(self, A: ArrayLike) -> float:
        """``C(A) = Σ_p w_p ‖X_p‖²_F``, the ``r > 1`` form of the cost (module docstring),
        on ``A (N, r)`` for any ``r``; for ``r = 1`` the cost (16) to round-off."""
        return self.quadrature.integrate(self._subspace_integrand(self._as_matrix(A)))

    def subspace_cost_and_gradient(self, A: ArrayLike) -> tuple[float, FloatArray]:
        """:meth:`subspace_cost` and its exact gradient ``∇C(A)``, of the shape of ``A``."""
        value, grad = self._subspace_cost_and_gradient(self._as_matrix(A))
        return value, grad.reshape(np.shape(A))

    def _subspace_integrand(self, A: FloatArray) -> FloatArray:
        X, _ = self._subspace(A)
        return np.asarray(np.sum(X**2, axis=(-2, -1)))

    def _subspace_cost_and_gradient(self, A: FloatArray) -> tuple[float, FloatArray]:
        X, M = self._subspace(A)
        # dC = 2 Σ w ⟨(Kᵀ − NbᵀX) Xᵀ M⁻¹, dA⟩ with M = VᵀN_J = (Nb A)ᵀ.
        Y = np.swapaxes(np.linalg.solve(np.swapaxes(M, -1, -2), X), -1, -2)  # (P, m, r)
        grad = np.einsum("pmk,pms->pks", self.K, Y) - np.einsum("prk,prs->pks", self.Nb, X @ Y)
        value = float(self.weights @ np.sum(X**2, axis=(-2, -1)))
        return value, np.asarray(2 * np.einsum("p,pks->ks", self.weights, grad))

    def _subspace(self, A: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``X_p = M_p⁻¹ AᵀK_pᵀ (P, r, m)`` and ``M_p = VᵀN_J (P, r, r)``."""
        M = np.swapaxes(self.Nb @ A, -1, -2)
        KA_T = np.swapaxes(self.K @ A, -1, -2)
        X = np.asarray(np.linalg.solve(M, KA_T), dtype=np.float64)
        return X, M

    def margins(self, a: ArrayLike) -> FloatArray:
        """Signed algorithmic margin at the nodes: ``n_J·v/‖v‖`` for ``r = 1``; for
        ``r > 1`` ``det(N_JᵀV)/√det(VᵀV)`` (the product of the principal cosines, a lower
        bound on the smallest of them, with the sign of the orientation): ``(P,)``."""
        return self._margins(self.check_coefficients(a), self.B, self.Nb)

    def margins_at(self, a: ArrayLike, q: FloatArray) -> FloatArray:
        """The signed margin of :meth:`margins` at any configurations ``q (k, n) → (k,)``."""
        a = self.check_coefficients(a)
        B = self.basis.gradients(q)
        N_J = null_space_basis_for(self.manipulator, self.region, q)
        return self._margins(a, B, np.swapaxes(N_J, -1, -2) @ B)

    def _margins(self, a: FloatArray, B: FloatArray, Nb: FloatArray) -> FloatArray:
        if a.ndim == 1:
            return _ratio(Nb[:, 0, :] @ a, np.linalg.norm(B @ a, axis=-1))
        V = B @ a
        gram = np.linalg.det(np.swapaxes(V, -1, -2) @ V)
        return _ratio(np.linalg.det(Nb @ a), np.sqrt(np.maximum(gram, 0.0)))

    def inverse(self, a: ArrayLike) -> AugmentedInverse:
        """``G_r`` for ``V = B A`` (a constant gradient when every ``h_i`` is linear)."""
        a = self.check_coefficients(a)
        A = a.reshape(self.size, -1)
        if self.basis.is_linear:
            return AugmentedInverse(self.manipulator, gradient=(self.B[0] @ A).T)
        return DesignedInverse(self.manipulator, self.basis, A, self.region)


def _check_finite(B: FloatArray, q: FloatArray, labels: Sequence[str]) -> None:
    """Refuse a basis whose gradient is not finite somewhere in the region."""
    bad = ~np.all(np.isfinite(B), axis=1)  # (P, N)
    if np.any(bad):
        p, i = (int(k[0]) for k in np.nonzero(bad))
        where = np.array2string(q[p], precision=4)
        raise DesignError(
            f"basis function {i + 1} ({labels[i]}): its gradient is not finite at q = {where} "
            "in the region; choose functions defined and smooth on the whole region"
        )


def null_space_basis_for(manipulator: Manipulator, region: Box, q: FloatArray) -> FloatArray:
    """``N_J (..., n, r)`` at ``q``: ``n_J`` for ``r = 1``, else the Löwdin basis smooth over
    ``region`` (reference: the null space at the region's centre)."""
    J = manipulator._jacobian(q)
    if manipulator.r == 1:
        return null_vector(J)[..., None]
    reference = null_space_basis(manipulator._jacobian(region.center))
    return null_space_basis(J, reference)


def _check_setting(
    manipulator: Manipulator,
    region: Box,
    desired: GeneralizedInverse | None,
    quadrature_points: int,
) -> None:
    if manipulator.r < 1:
        raise InputError(f"{manipulator.name} is not redundant (r = {manipulator.r})")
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

    def margin_values(self, a: FloatArray, sign: int) -> FloatArray:
        """``σ(b_p·a) − ε‖B_p a‖`` at every constraint point: ``(Q,)``."""
        norm = np.linalg.norm(self.span.C_B @ a, axis=-1)
        return np.asarray(sign * (self.span.C_Nb[:, 0, :] @ a) - self.margin * norm)

    def margin_jacobian(self, a: FloatArray, sign: int, points: IntArray) -> FloatArray:
        """The gradient in ``a`` of :meth:`margin_values` at ``points``: ``(k, N)``."""
        B, b = self.span.C_B[points], self.span.C_Nb[points, 0, :]
        Ba = B @ a
        norm = np.maximum(np.linalg.norm(Ba, axis=-1), np.finfo(float).tiny)
        BtBa = np.matmul(Ba[:, None, :], B)[:, 0, :]
        return np.asarray(sign * b - self.margin * BtBa / norm[:, None])

    def slsqp(self, sign: int, nodes: IntArray) -> list[dict[str, Any]]:
        """SciPy ``minimize`` constraints (margins at the constraint points ``nodes`` only),
        exact Jacobians in ``x``."""
        B, b = self.span.C_B[nodes], self.span.C_Nb[nodes, 0, :]

        def values(x: FloatArray) -> FloatArray:
            a = self.embed(x)
            return np.asarray(sign * (b @ a) - self.margin * np.linalg.norm(B @ a, axis=-1))

        cons: list[dict[str, Any]] = [
            {
                "type": "ineq",
                "fun": values,
                "jac": lambda x: self.margin_jacobian(self.embed(x), sign, nodes)[:, self.free],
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
        worst = max(0.0, -float(self.margin_values(a, sign).min() / np.linalg.norm(a)))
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
