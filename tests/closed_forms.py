"""Closed forms derived by hand, shared by the tests that check code against them."""

from __future__ import annotations

import numpy as np

from repik.repeatability.lie_bracket import ROUNDOFF_SHARE


def ppr_pseudoinverse_residual(theta: np.ndarray) -> np.ndarray:
    """The Lie bracket residual of the PPR arm's pseudoinverse at ``θ₃ = theta`` (≠ 0).

    ``JJᵀ`` has determinant 2, so ``g₁ = ½(1+c², sc, −s)``, ``g₂ = ½(sc, 1+s², c)``,
    functions of ``θ₃`` only, and ``P = n nᵀ`` with ``n = (s, −c, 1)/√2``. Then
    ``n·t = n·(∂g₂/∂θ₃)(−s/2) = s²/(2√2)`` and ``n·s = n·(∂g₁/∂θ₃)(c/2) = −c²/(2√2)``: the
    terms never cancel, ``ρ_a = |n_a|/(2√2) / (|n_a|/(2√2) + η (B (|∂g₁| + |∂g₂|))_a σ₃)``
    with ``B = I + |G||J|`` and ``σ₃ = Σ_l |G_3l|`` (only ``θ₃`` moves ``G``).
    """
    s, c = np.sin(theta), np.cos(theta)
    zero, one = np.zeros_like(theta), np.ones_like(theta)
    n = np.stack([s, -c, one], -1) / np.sqrt(2)
    G = 0.5 * np.stack(
        [np.stack([1 + c**2, s * c, -s], -1), np.stack([s * c, 1 + s**2, c], -1)], -1
    )
    J = np.stack([np.stack([one, zero, -s], -1), np.stack([zero, one, c], -1)], -2)
    dg1 = 0.5 * np.stack([-2 * s * c, c**2 - s**2, -c], -1)
    dg2 = 0.5 * np.stack([c**2 - s**2, 2 * s * c, -s], -1)
    B = np.eye(3) + np.abs(G) @ np.abs(J)
    sigma_3 = 0.5 * (np.abs(s) + np.abs(c))
    floor = ROUNDOFF_SHARE * np.einsum("...ab,...b->...a", B, np.abs(dg1) + np.abs(dg2))
    floor = floor * sigma_3[..., None]
    across = np.abs(n) / (2 * np.sqrt(2))  # (|n·t| + |n·s|) |n_a| = |n·(t − s)| |n_a|
    result: np.ndarray = (across / (across + floor)).max(-1)
    return result
