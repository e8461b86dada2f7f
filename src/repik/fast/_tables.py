"""The gradient field of :class:`~repik.design.terms.ProductTerms` as tables for the kernels.

``V(q) = terms.gradients(q) @ C`` is rewritten, once, as sums of products of one-joint
*values* (no derivatives at run time). Per joint ``j`` a value table holds
``P_0 … P_K(u_j)`` (``K = lmax[j]``, ``u_j = (q_j − c_j)/s_j``) and ``cos kq_j``,
``sin kq_j`` (``k = 1 … kmax[j]``) at slots ``toff[j] …``. The derivative of a factor is
a combination of values of the same joint:

- ``d P_d(u)/dq = (1/s) Σ_{e = d−1, d−3, … ≥ 0} (2e + 1) P_e(u)``;
- ``d cos kq/dq = −k sin kq``, ``d sin kq/dq = k cos kq``;

so ``∂h_t/∂q_i = φ'_ti Π_{k≠i} φ_tk`` expands into weighted *monomials*, products of
table slots. Equal monomials of all terms are merged: ``V_ci = v0_ci + Σ_e w_e M_{μ_e}``.
A polynomial basis of degree ``d`` in ``n`` joints gives at most the number of
polynomials of degree ``d − 1``: 36 monomials for the 119 cubic terms of a 7-joint arm.

Arrays (:class:`repik.fast._pack.Field`): ``lmax, kmax, toff``; monomial ``k`` (two or
more factors) lives at value slot ``ntab + k``, its factors ``mslot[mptr[k]:mptr[k+1]]``;
output ``o = c n + i`` sums ``ocoef[e] · value[oidx[e]]`` for ``e`` in
``optr[o]:optr[o+1]`` (one-factor monomials point at their table slot directly).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from repik._validation import FloatArray
from repik.errors import InputError
from repik.fast._pack import Field

LEGENDRE, COS, SIN = 0, 1, 2


def product_field(terms: Any, coefficients: FloatArray) -> Field:
    """The :class:`Field` of ``V(q) = terms.gradients(q) @ coefficients`` (``(T, r)``)."""
    kinds, orders = np.asarray(terms.kinds), np.asarray(terms.orders, dtype=np.int64)
    T, n = kinds.shape
    if coefficients.ndim != 2 or coefficients.shape[0] != T:
        raise InputError(f"gradient_field coefficients must have shape ({T}, r)")
    r = coefficients.shape[1]
    legendre = kinds == LEGENDRE
    lmax = np.where(legendre, orders, -1).max(axis=0)
    lmax = np.where(legendre.any(axis=0), np.maximum(lmax, 0), -1)
    kmax = np.where(~legendre, orders, 0).max(axis=0)
    sizes = (lmax + 1) + 2 * kmax
    toff = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    ntab = int(sizes.sum())
    scale = np.asarray(terms.scale, dtype=np.float64)

    def slot(j: int, kind: int, k: int) -> int:
        if kind == LEGENDRE:
            return int(toff[j] + k)
        return int(toff[j] + lmax[j] + k + (kmax[j] if kind == SIN else 0))

    def derivative(j: int, kind: int, k: int) -> list[tuple[int | None, float]]:
        """``dφ/dq_j`` as ``(slot or None for the constant 1, weight)`` pairs."""
        if kind == LEGENDRE:
            return [
                (slot(j, LEGENDRE, e) if e else None, (2 * e + 1) / scale[j])
                for e in range(k - 1, -1, -2)
            ]
        if kind == COS:
            return [(slot(j, SIN, k), -float(k))]
        return [(slot(j, COS, k), float(k))]

    weights: dict[tuple[int, tuple[int, ...]], float] = defaultdict(float)
    for t in range(T):
        factors = [
            (j, int(kinds[t, j]), int(orders[t, j]))
            for j in range(n)
            if not (kinds[t, j] == LEGENDRE and orders[t, j] == 0)
        ]
        for i, (j, kind, k) in enumerate(factors):
            others = [slot(*f) for f in factors[:i] + factors[i + 1 :]]
            for s, alpha in derivative(j, kind, k):
                key = tuple(sorted(others + ([] if s is None else [s])))
                for c in range(r):
                    if coefficients[t, c] != 0.0:
                        weights[(c * n + j, key)] += coefficients[t, c] * alpha
    v0 = np.zeros((n, r))
    monomials: dict[tuple[int, ...], int] = {}
    entries: list[list[tuple[int, float]]] = [[] for _ in range(r * n)]
    for (o, key), w in weights.items():
        if len(key) == 0:
            v0[o % n, o // n] += w
            continue
        one = len(key) == 1  # a single factor: its table slot itself
        index = key[0] if one else ntab + monomials.setdefault(key, len(monomials))
        entries[o].append((index, w))
    mptr, mslot = [0], list[int]()
    for key in monomials:  # insertion order: the index of each
        mslot.extend(key)
        mptr.append(len(mslot))
    optr, oidx, ocoef = [0], list[int](), list[float]()
    for row in entries:
        for index, w in sorted(row):
            oidx.append(index)
            ocoef.append(w)
        optr.append(len(oidx))
    return Field(
        v0=v0,
        coef=np.array(ocoef, dtype=np.float64),
        tables={
            "lmax": lmax.astype(np.int64),
            "kmax": kmax.astype(np.int64),
            "toff": toff,
            "mptr": np.array(mptr, dtype=np.int64),
            "mslot": np.array(mslot, dtype=np.int64),
            "optr": np.array(optr, dtype=np.int64),
            "oidx": np.array(oidx, dtype=np.int64),
        },
        center=np.asarray(terms.center, dtype=np.float64),
        scale=scale,
        ntab=ntab,
        nmon=len(monomials),
    )
