"""Factor tables of :class:`~repik.design.terms.ProductTerms` for :mod:`repik.fast._terms`."""

from __future__ import annotations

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
    legendre = kinds == LEGENDRE
    lmax = np.where(legendre, orders, -1).max(axis=0)
    lmax = np.where(legendre.any(axis=0), np.maximum(lmax, 0), -1)
    kmax = np.where(~legendre, orders, 0).max(axis=0)
    sizes = (lmax + 1) + 2 * kmax
    toff = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    tptr, fslot, fjoint = [0], [], []
    for t in range(T):
        for j in range(n):
            kind, k = int(kinds[t, j]), int(orders[t, j])
            if kind == LEGENDRE and k == 0:
                continue
            if kind == LEGENDRE:
                slot = toff[j] + k
            else:
                slot = toff[j] + lmax[j] + 1 + (k - 1) + (kmax[j] if kind == SIN else 0)
            fslot.append(slot)
            fjoint.append(j)
        tptr.append(len(fslot))
    counts = np.diff(tptr)
    return Field(
        v0=np.zeros((n, coefficients.shape[1])),
        coef=coefficients,
        tables={
            "lmax": lmax.astype(np.int64),
            "kmax": kmax.astype(np.int64),
            "toff": toff,
            "tptr": np.array(tptr, dtype=np.int64),
            "fslot": np.array(fslot, dtype=np.int64),
            "fjoint": np.array(fjoint, dtype=np.int64),
        },
        center=np.asarray(terms.center, dtype=np.float64),
        scale=np.asarray(terms.scale, dtype=np.float64),
        ntab=int(sizes.sum()),
        pmax=int(counts.max()) if counts.size else 0,
    )
