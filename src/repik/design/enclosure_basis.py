"""Affine enclosures of ``v(q) = Σ_t a_t ∇h_t(q)`` over boxes, for product-term bases.

Each term is ``h_t = Π_j φ_tj(q_j)`` (:mod:`repik.design.terms`): Legendre factors
``P_k(u_j)`` with ``u_j = (q_j − c_j)/s_j`` by the three-term recurrences of ``P`` and
``P'``, and ``cos(k q_j)``, ``sin(k q_j)``, each as an
:class:`~repik.design.affine.AffineForm` of the box's noise symbols. Then

    v_j = Σ_t a_t φ'_tj Π_{i≠j} φ_ti

(prefix and suffix products, so no factor is divided out), the sum over ``t`` taken
on the affine forms, so the cancellations between terms are kept.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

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
    F, D = [], []
    for j in range(terms.n):
        values, slopes = _factors(terms, j, q[j])
        F.append(values)
        D.append(slopes)
    n = terms.n
    prefix: list[AffineForm | None] = [None] * n
    suffix: list[AffineForm | None] = [None] * n
    for j in range(1, n):
        prefix[j] = _times(prefix[j - 1], F[j - 1])
        back = n - 1 - j
        suffix[back] = _times(suffix[back + 1], F[back + 1])
    out = []
    for j in range(n):
        product = D[j]
        for part in (prefix[j], suffix[j]):
            if part is not None:
                product = product * part
        out.append(combine(product, a))
    return out


def _times(x: AffineForm | None, y: AffineForm) -> AffineForm:
    return y if x is None else x * y


def _factors(terms: ProductTerms, j: int, q: AffineForm) -> tuple[AffineForm, AffineForm]:
    """Every term's factor in joint ``j`` and its derivative: two forms ``(B, T)``."""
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
    keys = list(zip(kinds.tolist(), orders.tolist(), strict=True))
    return stack([table[key][0] for key in keys]), stack([table[key][1] for key in keys])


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
