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


def null_space_basis(J: FloatArray) -> FloatArray:
    """Orthonormal basis ``N_J: (..., n, r)`` of the null space of ``J: (..., m, n)``.

    For ``r = 1`` this is ``n_J[..., None]`` (smooth sign convention); for ``r > 1``
    it comes from a complete QR of ``Jᵀ``.
    """
    m, n = J.shape[-2:]
    if n - m == 1:
        return null_vector(J)[..., None]
    Q, _ = np.linalg.qr(np.swapaxes(J, -1, -2), mode="complete")
    return Q[..., m:]
