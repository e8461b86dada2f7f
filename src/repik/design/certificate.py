"""The margin certificate of a design: the algorithmic margin checked where the optimiser
never looked.

The optimiser imposes ``|n_J·v|/‖v‖ ≥ ε`` at the quadrature nodes and at
:func:`constraint_sample` (``r > 1``: ``det(VᵀN_J)/√det(VᵀV) ≥ ε``);
:func:`certify_margin` then evaluates the designed inverse's own ``algorithmic_margin``
(``σ_min(N_Jᵀ V̂)``, ``V̂`` the column-normalised ``V``; ``|n_J·v|/‖v‖`` for ``r = 1``) on
:func:`dense_sample`, disjoint from both, and refuses the design if ``det(VᵀN_J)``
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


@dataclass(frozen=True)
class MarginCertificate:
    """The algorithmic margin of the design, ``σ_min(N_Jᵀ V̂)`` (``|n_J·v|/‖v‖`` for r = 1).

    ``margin`` and ``at``: the smallest value on ``sample_size`` points of the region
    disjoint from the nodes and where it occurs; ``node_margin`` the smallest at the
    nodes; ``safety_*`` the same on the larger ``safety_region`` when one was given.
    """

    epsilon: float
    margin: float
    at: FloatArray
    sample_size: int
    node_margin: float
    safety_region: Box | None = None
    safety_margin: float | None = None
    safety_at: FloatArray | None = None


def certify_margin(
    span: GradientSpan,
    A: FloatArray,
    sign: int,
    epsilon: float,
    safety_region: Box | None,
    inverse: AugmentedInverse,
) -> MarginCertificate:
    """Check the margin on a dense sample disjoint from the nodes; see :class:`MarginCertificate`.

    Raises :class:`DesignError` if ``det(VᵀN_J)`` changes sign (an algorithmic
    singularity between the nodes).
    """
    coefficients = A if span.r > 1 else A[:, 0]
    node = float(np.min(inverse.algorithmic_margin(span.nodes)))
    margin, at, size = _sample_margin(span, coefficients, sign, span.region, inverse)
    safety_margin = safety_at = None
    if safety_region is not None:
        if safety_region.n != span.region.n:
            raise InputError(f"safety region bounds {safety_region.n} joints, not {span.region.n}")
        safety_margin, safety_at, _ = _sample_margin(
            span, coefficients, sign, safety_region, inverse
        )
    return MarginCertificate(
        epsilon, margin, at, size, node, safety_region, safety_margin, safety_at
    )


def _sample_margin(
    span: GradientSpan,
    coefficients: FloatArray,
    sign: int,
    region: Box,
    inverse: AugmentedInverse,
) -> tuple[float, FloatArray, int]:
    sample = dense_sample(region)
    signed = sign * span.margins_at(coefficients, sample)
    worst = int(np.argmin(signed))
    if signed[worst] <= 0:
        where = np.array2string(sample[worst], precision=4)
        raise DesignError(
            f"the design has an algorithmic singularity near q = {where} (det(VᵀN_J) changes "
            "sign between the quadrature nodes); raise epsilon or the quadrature points"
        )
    # r = 1: |n_J·v|/‖v‖ is the signed margin's magnitude, already computed.
    true = signed if span.r == 1 else inverse.algorithmic_margin(sample)
    worst = int(np.argmin(true))
    return float(true[worst]), sample[worst], int(sample.shape[0])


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
