"""The margin certificate of a design: the algorithmic margin checked where the optimiser
never looked.

The optimiser imposes ``|n_J·v|/‖v‖ ≥ ε`` at the quadrature nodes and at
:func:`constraint_sample` (``r > 1``: ``det(VᵀN_J)/√det(VᵀV) ≥ ε``);
:func:`certify_margin` then evaluates the designed inverse's own ``algorithmic_margin``
(``σ_min(N_Jᵀ V̂)``, ``V̂`` the column-normalised ``V``; ``|n_J·v|/‖v‖`` for ``r = 1``) on
:func:`dense_sample`, independent of both, and refuses the design if ``det(VᵀN_J)``
changes sign there (an algorithmic singularity between the nodes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repik._validation import FloatArray
from repik.design.basis import GradientSpan
from repik.errors import DesignError, InputError
from repik.inverses.augmented import AugmentedInverse
from repik.region import Box

CERTIFY_POINTS = 2**14  # dense independent sample for the margin (Sobol, other seed)
CERTIFY_SEED = 7919
CONSTRAINT_POINTS = 2**12  # where the margin is imposed besides the nodes (another seed)
CONSTRAINT_SEED = 104729
MEETS_RTOL = 1e-6  # the certified margin meets ε unless below ε(1 − MEETS_RTOL)


@dataclass(frozen=True)
class MarginCertificate:
    """The algorithmic margin of the design: ``|n_J·v|/‖v‖`` for ``r = 1``; for ``r > 1``
    the smallest principal cosine ``σ_min(N_Jᵀ Q)`` between ``span V`` and the null
    space (:func:`principal_margin`, independent of how ``A`` spans ``V``).

    ``margin`` and ``at``: the smallest value on ``sample_size`` points of the region
    independent of the nodes and where it occurs; ``node_margin`` the smallest at the
    nodes; ``safety_*`` the same on the larger ``safety_region`` when one was given;
    ``meets_epsilon``: whether ``margin ≥ ε`` (to ``MEETS_RTOL``) — the optimiser imposes
    ε only at its constraint points, so the certificate says whether it holds between.
    """

    epsilon: float
    margin: float
    at: FloatArray
    sample_size: int
    node_margin: float
    safety_region: Box | None = None
    safety_margin: float | None = None
    safety_at: FloatArray | None = None
    meets_epsilon: bool = True


def certify_margin(
    span: GradientSpan,
    A: FloatArray,
    sign: int,
    epsilon: float,
    safety_region: Box | None,
    inverse: AugmentedInverse,
) -> MarginCertificate:
    """Check the margin on a dense sample independent of the nodes; see :class:`MarginCertificate`.

    Raises :class:`DesignError` if ``det(VᵀN_J)`` changes sign (an algorithmic
    singularity between the nodes).
    """
    coefficients = A if span.r > 1 else A[:, 0]
    node = float(np.min(principal_margin(span, coefficients, span.nodes)))
    margin, at, size = _sample_margin(span, coefficients, sign, span.region, inverse)
    safety_margin = safety_at = None
    if safety_region is not None:
        if safety_region.n != span.region.n:
            raise InputError(f"safety region bounds {safety_region.n} joints, not {span.region.n}")
        safety_margin, safety_at, _ = _sample_margin(
            span, coefficients, sign, safety_region, inverse
        )
    return MarginCertificate(
        epsilon, margin, at, size, node, safety_region, safety_margin, safety_at,
        meets_epsilon=margin >= epsilon * (1 - MEETS_RTOL),
    )  # fmt: skip


def _sample_margin(
    span: GradientSpan,
    coefficients: FloatArray,
    sign: int,
    region: Box,
    inverse: AugmentedInverse,
) -> tuple[float, FloatArray, int]:
    sample = dense_sample(region)
    signed = sign * span.margins_at(coefficients, sample)
    if not np.all(np.isfinite(signed)):
        bad = sample[int(np.flatnonzero(~np.isfinite(signed))[0])]
        raise DesignError(
            f"the design's gradient is not finite at q = {np.array2string(bad, precision=4)} "
            "in the region (a basis function is undefined or singular there)"
        )
    worst = int(np.argmin(signed))
    if signed[worst] <= 0:
        where = np.array2string(sample[worst], precision=4)
        raise DesignError(
            f"the design has an algorithmic singularity near q = {where} (det(VᵀN_J) changes "
            "sign between the quadrature nodes); raise epsilon or the quadrature points"
        )
    # r = 1: |n_J·v|/‖v‖ is the signed margin's magnitude, already computed.
    true = signed if span.r == 1 else principal_margin(span, coefficients, sample)
    worst = int(np.argmin(true))
    return float(true[worst]), sample[worst], int(sample.shape[0])


def principal_margin(span: GradientSpan, A: FloatArray, q: FloatArray) -> FloatArray:
    """``σ_min(N_Jᵀ Q)``, ``Q`` an orthonormal basis of ``span V`` (``V = B(q) A``): the
    cosine of the largest principal angle between ``span V`` and the null space of
    ``J``, invariant under ``A → AR`` and ``|n_J·v|/‖v‖`` for ``r = 1``: ``(k,)``."""
    from repik.design.basis import null_space_basis_for

    V = span.basis.gradients(q) @ A.reshape(span.size, -1)
    Q, _ = np.linalg.qr(V)
    N = null_space_basis_for(span.manipulator, span.region, q)
    sigma = np.linalg.svd(np.swapaxes(N, -1, -2) @ Q, compute_uv=False)
    return np.asarray(sigma[..., -1])


def dense_sample(region: Box) -> FloatArray:
    """``CERTIFY_POINTS`` points of ``region`` independent of the design nodes: a grid over
    up to 3 free joints (including the faces) plus scrambled Sobol points of another seed."""
    d = len(region.free)
    if d == 0:
        return region.lower[None].copy()
    parts = [region.sobol(CERTIFY_POINTS, seed=CERTIFY_SEED)[0]]
    if d <= 3:
        parts.append(region.grid(max(2, round((CERTIFY_POINTS / 2) ** (1 / d)))))
    return np.concatenate(parts)


def constraint_sample(region: Box) -> FloatArray:
    """Points besides the nodes where the optimiser imposes the margin: Sobol points of
    their own seed, plus (up to 3 free joints) a grid including the faces of the box."""
    d = len(region.free)
    if d == 0:
        return region.lower[None].copy()
    parts = [region.sobol(CONSTRAINT_POINTS, seed=CONSTRAINT_SEED)[0]]
    if d <= 3:
        parts.append(region.grid(max(2, round((CONSTRAINT_POINTS / 4) ** (1 / d)))))
    return np.concatenate(parts)


def worst_points(span: GradientSpan, A: FloatArray, region: Box, count: int) -> FloatArray:
    """The ``count`` points of :func:`dense_sample` with the smallest margin: ``(count, n)``."""
    sample = dense_sample(region)
    values = principal_margin(span, A if span.r > 1 else A[:, 0], sample)
    return sample[np.argsort(values)[:count]]
