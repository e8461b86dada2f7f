"""An affine enclosure of a null vector of ``J`` over boxes (``r = 1``), preconditioned.

For each box take, from the floating-point ``J₀`` at its centre, a unit vector ``n₀``
near the null space, a matrix ``N₀`` (``n × m``) near its orthogonal complement and
``C ≈ (J₀N₀)⁻¹``; none of them needs to be exact, they only make the enclosure tight.
Then, for every ``q`` of the box,

    n(q) = n₀ + N₀ y,   y = −(J N₀)⁻¹ J n₀

is a null vector of ``J(q)``, and ``y = −M⁻¹ b`` with ``M = C J N₀ = I + E`` and
``b = C J n₀`` (both affine forms, ``E`` and ``b`` first order in the box's size). In
the weighted norm ``‖x‖_w = max_i |x_i|/w_i`` (any ``w > 0``; here near the Perron
vector of the bound of ``|E|``, so that ``‖E‖_w`` is near its spectral radius), where
``‖E‖_w < 1`` (so ``M``, ``J N₀`` and ``C`` are invertible and ``J`` has full rank)
the Neumann series gives ``‖y + b‖_w ≤ ‖E‖_w ‖b‖_w / (1 − ‖E‖_w)``, so ``y = −b`` with
``w_i`` times that added to each remainder: second order, with the small constants of
a well-conditioned system, where expanding ``det`` of the minors of ``J`` (the
cofactor vector) piles up the remainders of hundreds of products. Where
``‖E‖_w ≥ 1`` the remainder is ``∞``.
``n ≠ 0`` is not assumed: the margin divides by ``‖n‖``, whose enclosure must exclude 0.

:class:`NullVector` keeps ``n₀``, ``N₀`` and ``y`` apart, so that ``n·v`` and ``‖n‖²``
(:meth:`NullVector.dot`, :meth:`NullVector.norm2`) see the remainder of ``y`` only
through the part of ``v`` off ``n₀`` and through ``‖y‖²`` (``n₀ ⊥ N₀`` to rounding):
summing the squares of the components of ``n`` would count it at first order, twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray
from repik.design.affine import EPS, AffineForm, combine, stack, up

Rows = list[list[AffineForm]]  # m rows of n forms, each of the boxes' shape (B,)


@dataclass(frozen=True, eq=False)
class NullVector:
    """``n = n₀ + N₀ y``: ``n₀ (B, n)``, ``N₀ (B, n, m)`` floats, ``y`` forms ``(B, m)``."""

    n0: FloatArray
    N0: FloatArray
    y: AffineForm
    reach: FloatArray  # Σ_ij |∂E_ij/∂ε_k| (B, d): how much each joint moves the system

    def components(self) -> list[AffineForm]:
        """``n_k``, ``k = 1 … n``: forms ``(B,)``."""
        return [combine(self.y, self.N0[..., k, :]) + self.n0[..., k] for k in range(self.n)]

    @property
    def n(self) -> int:
        return int(self.N0.shape[-2])

    def dot(self, v: list[AffineForm]) -> AffineForm:
        """``n·v = n₀·v + y·(N₀ᵀv)``: the remainder of ``y`` is weighted by the part of
        ``v`` off ``n₀`` only."""
        values = stack(v)
        off = stack([combine(values, self.N0[..., j]) for j in range(self.N0.shape[-1])])
        return combine(values, self.n0) + _sum_forms(self.y * off)

    def norm2(self) -> AffineForm:
        """``‖n‖² = n₀·n₀ + 2 y·(N₀ᵀn₀) + yᵀ(N₀ᵀN₀)y`` (the constants enclosed with their
        rounding): second order in the remainder of ``y``."""
        m = self.N0.shape[-1]
        n0 = _constant(self.n0, self.y)
        frame = [_constant(self.N0[..., j], self.y) for j in range(m)]
        cross = stack([combine(n0, self.N0[..., j]) for j in range(m)])
        out = combine(n0, self.n0) + _sum_forms(self.y * cross) * 2.0
        for i in range(m):
            gram = stack([combine(frame[i], self.N0[..., j]) for j in range(m)])  # row i
            out = out + _sum_forms(self.y * gram) * _item(self.y, i)
        return out


def _item(x: AffineForm, i: int) -> AffineForm:
    return AffineForm(x.x0[..., i], x.g[..., i, :], x.r[..., i])


def _sum_forms(x: AffineForm) -> AffineForm:
    """``Σ`` over the last value axis."""
    return combine(x, np.ones(x.x0.shape))


def _constant(values: FloatArray, like: AffineForm) -> AffineForm:
    """Exact constants ``values (B, k)`` as forms in the noise symbols of ``like``."""
    d = like.g.shape[-1]
    return AffineForm(values, np.zeros((*values.shape, d)), np.zeros(values.shape))


def null_vector(J: Rows) -> NullVector:
    """``n(q) = n₀ + N₀ y`` (module docstring), a null vector of ``J(q)`` for every ``q``
    of each box where the remainder of ``y`` is finite."""
    m = len(J)
    J0 = np.stack([np.stack([x.x0 for x in row], axis=-1) for row in J], axis=-2)  # (B, m, n)
    n0, N0, C = preconditioner(J0)
    rows = [stack(row) for row in J]  # (B, n) each
    JN = [stack([combine(rows[a], N0[..., j]) for a in range(m)]) for j in range(m)]
    b_all = stack([combine(rows[a], n0) for a in range(m)])  # J n₀, (B, m)
    b = [combine(b_all, C[..., i, :]) for i in range(m)]
    E = [[combine(JN[j], C[..., i, :]) - float(i == j) for j in range(m)] for i in range(m)]
    bound_E = np.stack([np.stack([_magnitude(e) for e in row], axis=-1) for row in E], axis=-2)
    w = _perron(bound_E)
    norm_E = np.max(up(_sum_up_last(up(bound_E * w[..., None, :])) / w), axis=-1)
    norm_b = np.max(up(np.stack([_magnitude(x) for x in b], axis=-1) / w), axis=-1)
    rho = up(_neumann_remainder(norm_E, norm_b)[..., None] * w)  # (B, m)
    y = stack([AffineForm(-x.x0, -x.g, up(x.r + rho[..., i])) for i, x in enumerate(b)])
    reach = sum(np.abs(e.g) for row in E for e in row)
    return NullVector(n0, N0, y, np.asarray(reach))


def preconditioner(J0: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``n₀ (B, n)``, ``N₀ (B, n, m)``, ``C (B, m, m)`` from the SVD of the centres'
    ``J₀ (B, m, n)``, as :func:`null_vector` takes them (non-finite centres give an
    identity-like guess; their enclosure is then ∞)."""
    finite = np.all(np.isfinite(J0), axis=(-2, -1))
    safe = np.where(finite[..., None, None], J0, np.eye(*J0.shape[-2:]))
    _, _, Vt = np.linalg.svd(safe)
    n0 = Vt[..., -1, :]
    N0 = np.swapaxes(Vt[..., :-1, :], -1, -2)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        C = np.linalg.pinv(safe @ N0)
    C = np.where(np.isfinite(C), C, 0.0)
    return n0, N0, C


def _magnitude(x: AffineForm) -> FloatArray:
    """An upper bound of ``|x|`` on the box (NaN as ``∞``)."""
    out = up(np.abs(x.x0) + x.radius)
    return np.asarray(np.where(np.isnan(out), np.inf, out))


def _sum_up_last(x: FloatArray) -> FloatArray:
    """``Σ`` over the last axis of non-negative numbers, rounded up."""
    return up(np.sum(x, axis=-1) * (1 + x.shape[-1] * EPS))


def _perron(A: FloatArray, steps: int = 12) -> FloatArray:
    """Positive weights ``w (B, m)`` near the Perron vector of ``A ≥ 0 (B, m, m)``, so that
    ``max_i (Σ_j A_ij w_j)/w_i`` is near the spectral radius (any ``w > 0`` is valid)."""
    finite = np.where(np.isfinite(A), A, 0.0)
    w = np.ones(A.shape[:-1])
    for _ in range(steps):
        w = np.einsum("...ij,...j->...i", finite, w)
        w = w / np.maximum(np.max(w, axis=-1, keepdims=True), 1e-300)
        w = np.maximum(w, 1e-3)
    return w


def _neumann_remainder(norm_E: FloatArray, norm_b: FloatArray) -> FloatArray:
    """``‖E‖ ‖b‖ / (1 − ‖E‖)`` rounded up; ``∞`` where ``‖E‖ ≥ 1`` (or is not finite)."""
    gap = (1.0 - norm_E) * (1 - 4 * EPS)
    ok = np.isfinite(norm_E) & np.isfinite(norm_b) & (gap > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        value = up(up(norm_E * norm_b) / np.where(ok, gap, 1.0))
    return np.asarray(np.where(ok, value, np.inf))
