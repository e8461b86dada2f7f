"""Null vectors and null-space bases of Jacobians, batch-first.

Sign convention (r = 1). ``n_J`` is the normalised generalized cross product of the
rows of ``J``: ``(n_J)_k ∝ (−1)^{m+k} det(J without column k)`` (0-based ``k``), so
that ``det([J; n_Jᵀ]) > 0``. It is a smooth (polynomial, then normalised) function
of ``J`` wherever ``J`` has full rank, with no sign flips. For the PPR arm it gives
``n_J = (sin θ₃, −cos θ₃, 1)/√2`` as in math.md.

For ``r > 1``, :func:`null_space_basis` returns an orthonormal basis from a complete
QR factorisation of ``Jᵀ``; it spans the null space exactly but its columns are not
guaranteed to vary smoothly (only the projector ``N_J N_Jᵀ`` does).
"""

from __future__ import annotations

import numpy as np

from repik._validation import FloatArray


def cross_null_vector(J: FloatArray) -> FloatArray:
    """Unnormalised null vector of ``J: (..., m, m+1)`` by cofactors: ``(..., m+1)``."""
    m, n = J.shape[-2:]
    if n != m + 1:
        raise ValueError(f"cross_null_vector needs m×(m+1) Jacobians, got {J.shape}")
    minors = np.stack([np.linalg.det(np.delete(J, k, axis=-1)) for k in range(n)], axis=-1)
    signs = np.array([(-1.0) ** (m + k) for k in range(n)])
    c: FloatArray = minors * signs
    return c


def null_vector(J: FloatArray) -> FloatArray:
    """Unit null vector ``n_J`` of ``J: (..., m, m+1)`` with the sign convention above.

    Where ``J`` loses rank the cofactors all vanish and the result is the zero vector.
    """
    c = cross_null_vector(J)
    norm = np.linalg.norm(c, axis=-1, keepdims=True)
    unit: FloatArray = c / np.where(norm == 0.0, 1.0, norm)
    return unit


def null_space_basis(J: FloatArray, reference: FloatArray | None = None) -> FloatArray:
    """Orthonormal basis ``N_J: (..., n, r)`` of the null space of ``J: (..., m, n)``.

    - ``r = 1``: ``n_J[..., None]`` (smooth sign convention above).
    - ``r > 1`` with a constant ``reference`` ``E`` (n×r): the symmetric (Löwdin)
      orthonormalisation ``N_J = P E (Eᵀ P E)^(−1/2)`` of the projection of ``E`` onto
      the null space (``P = I − J⁺J``). It is smooth in ``q`` wherever ``P E`` has full
      rank and it is the orthonormal basis closest to ``P E``; use it when ``N_J`` must
      vary smoothly (the family ``G = J⁺ + N_J Wᵀ``).
    - ``r > 1`` without ``reference``: the last ``r`` columns of a complete QR of ``Jᵀ``.
      They span the null space exactly, but only the projector ``N_J N_Jᵀ`` is smooth.
    """
    m, n = J.shape[-2:]
    if n - m == 1 and reference is None:
        return null_vector(J)[..., None]
    if reference is None:
        Q, _ = np.linalg.qr(np.swapaxes(J, -1, -2), mode="complete")
        return Q[..., m:]
    Q, _ = np.linalg.qr(np.swapaxes(J, -1, -2))  # orthonormal basis of the row space
    PE = reference - Q @ (np.swapaxes(Q, -1, -2) @ reference)
    values, vectors = np.linalg.eigh(np.swapaxes(PE, -1, -2) @ PE)
    inv_sqrt = vectors @ (vectors / np.sqrt(np.maximum(values, 1e-300))[..., None, :]).mT
    N: FloatArray = PE @ inv_sqrt
    return N
