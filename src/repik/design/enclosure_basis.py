"""Affine enclosures of ``v(q) = Σ_t a_t ∇h_t(q)`` over boxes, for product-term bases.

Each term is ``h_t = Π_j φ_tj(q_j)`` (:mod:`repik.design.terms`): Legendre factors
``P_k(u_j)`` with ``u_j = (q_j − c_j)/s_j`` by the three-term recurrences of ``P`` and
``P'``, and ``cos(k q_j)``, ``sin(k q_j)``, each as an
:class:`~repik.design.affine.AffineForm` of the box's noise symbols. Then

    v_j = Σ_t a_t φ'_tj Π_{i≠j} φ_ti

over the non-constant factors of each term only (``P₀ = 1`` is exact and
``P₀' = 0``): the terms' factors are laid out in slots, one per non-constant factor,
and multiplied by prefix and suffix products over the slots (so no factor is divided
out); the sum over ``t`` is taken on the affine forms, so the cancellations between
terms are kept.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik.design.affine import AffineForm, combine, stack, variables
from repik.design.terms import COS, LEGENDRE, ProductTerms


def gradient_forms(
    terms: ProductTerms,
    a: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    free: Sequence[int],
) -> list[AffineForm]:
    """``v_j``, ``j = 1 … n``, over boxes ``lower, upper (B, n)``: ``n`` forms ``(B,)``."""
    q = variables(lower, upper, free)
    tables = [_factors(terms, j, q[j]) for j in range(terms.n)]
    slots = _slots(terms)
    one, zero = _constant(q[0], 1.0), _constant(q[0], 0.0)
    F, D = [], []
    for column in slots.T:
        pairs = [
            tables[j][_key(terms, t, j)] if j >= 0 else (one, zero)
            for t, j in enumerate(column.tolist())
        ]
        F.append(stack([p[0] for p in pairs]))
        D.append(stack([p[1] for p in pairs]))
    count = len(F)
    prefix: list[AffineForm | None] = [None] * count
    suffix: list[AffineForm | None] = [None] * count
    for s in range(1, count):
        prefix[s] = _times(prefix[s - 1], F[s - 1])
        back = count - 1 - s
        suffix[back] = _times(suffix[back + 1], F[back + 1])
    parts = []
    for s in range(count):
        product = D[s]
        for part in (prefix[s], suffix[s]):
            if part is not None:
                product = product * part
        parts.append(product)
    return [_gradient(parts, slots, a, j, zero) for j in range(terms.n)]


def _slots(terms: ProductTerms) -> NDArray[np.intp]:
    """``(T, S)``: the joints of each term's non-constant factors (``−1`` pads), ``S`` the
    most any term has; constant factors (``P₀ = 1``) are left out of the products."""
    active = (terms.kinds != LEGENDRE) | (terms.orders > 0)
    width = max(1, int(active.sum(axis=1).max()))
    out = np.full((terms.size, width), -1, dtype=np.intp)
    for t, row in enumerate(active):
        joints = np.flatnonzero(row)
        out[t, : joints.size] = joints
    return out


def _key(terms: ProductTerms, t: int, j: int) -> tuple[int, int]:
    return int(terms.kinds[t, j]), int(terms.orders[t, j])


def _gradient(
    parts: list[AffineForm], slots: NDArray[np.intp], a: FloatArray, j: int, zero: AffineForm
) -> AffineForm:
    """``v_j = Σ_s Σ_{t: slot s of t is j} a_t φ'_tj Π_{other slots} φ_t``."""
    out = zero
    for s, part in enumerate(parts):
        rows = np.flatnonzero(slots[:, s] == j)
        if rows.size:
            picked = AffineForm(part.x0[..., rows], part.g[..., rows, :], part.r[..., rows])
            out = out + combine(picked, a[rows])
    return out


def _times(x: AffineForm | None, y: AffineForm) -> AffineForm:
    return y if x is None else x * y


def _factors(
    terms: ProductTerms, j: int, q: AffineForm
) -> dict[tuple[int, int], tuple[AffineForm, AffineForm]]:
    """Each factor in joint ``j`` that some term uses, and its derivative, by
    ``(kind, order)``: forms of the boxes' shape ``(B,)``."""
    kinds, orders = terms.kinds[:, j], terms.orders[:, j]
    table: dict[tuple[int, int], tuple[AffineForm, AffineForm]] = {}
    legendre = kinds == LEGENDRE
    if np.any(legendre):
        # u = (q − c)/s: 1/s is not exact, so divide as forms (the reciprocal of a constant).
        inverse_scale = _constant(q, float(terms.scale[j])).reciprocal()
        u = (q - float(terms.center[j])) * inverse_scale
        P, dP = _legendre(u, int(orders[legendre].max()), q)
        for k in set(orders[legendre].tolist()):
            table[LEGENDRE, k] = (P[k], dP[k] * inverse_scale)
    for kind, k in {(int(x), int(y)) for x, y in zip(kinds, orders, strict=True)}:
        if kind != LEGENDRE:
            angle = q * float(k)
            c, s = angle.cos(), angle.sin()
            table[kind, k] = (c, s * float(-k)) if kind == COS else (s, c * float(k))
    return table


def _constant(like: AffineForm, value: float) -> AffineForm:
    return AffineForm(
        np.full(like.x0.shape, value), np.zeros(like.g.shape), np.zeros(like.r.shape)
    )


def _legendre(
    u: AffineForm, degree: int, like: AffineForm
) -> tuple[list[AffineForm], list[AffineForm]]:
    """``P_k(u)`` and ``P'_k(u)``, ``k = 0 … degree``:
    ``(k+1)P_{k+1} = (2k+1)uP_k − kP_{k−1}``, ``P'_{k+1} = P'_{k−1} + (2k+1)P_k``."""
    one, zero = _constant(like, 1.0), _constant(like, 0.0)
    P, dP = [one], [zero]
    if degree >= 1:
        P.append(u)
        dP.append(one)
    for k in range(1, degree):
        step = _constant(like, float(k + 1)).reciprocal()
        P.append((u * P[k] * float(2 * k + 1) - P[k - 1] * float(k)) * step)
        dP.append(dP[k - 1] + P[k] * float(2 * k + 1))
    return P, dP
