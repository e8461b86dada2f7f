"""The margin certificate of a design: the algorithmic margin proven on the region, and
observed where the optimiser never looked.

The optimiser imposes ``|n_J·v|/‖v‖ ≥ ε`` at the quadrature nodes and at
:func:`constraint_sample` (``r > 1``: ``det(VᵀN_J)/√det(VᵀV) ≥ ε``);
:func:`certify_margin` then evaluates the designed inverse's own ``algorithmic_margin``
(``σ_min(N_Jᵀ V̂)``, ``V̂`` the column-normalised ``V``; ``|n_J·v|/‖v‖`` for ``r = 1``) on
:func:`dense_sample`, independent of both, and refuses the design if ``det(VᵀN_J)``
changes sign there (an algorithmic singularity between the nodes), refines the
smallest value by local minimisation (:func:`refine_minimum`: the honest
``observed_min``), and :func:`with_proof` adds the proof of :mod:`repik.design.proof`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from repik._validation import FloatArray
from repik.design.proof import MarginProof, prove_margin
from repik.design.span import GradientSpan
from repik.errors import DesignError, InputError
from repik.inverses.augmented import AugmentedInverse
from repik.region import Box

CERTIFY_POINTS = 2**14  # dense independent sample for the margin (Sobol, other seed)
CERTIFY_SEED = 7919
CONSTRAINT_POINTS = 2**12  # where the margin is imposed besides the nodes (another seed)
CONSTRAINT_SEED = 104729
MEETS_RTOL = 1e-6  # the observed margin meets ε unless below ε(1 − MEETS_RTOL)
REFINE_STARTS = 8  # local minimisations of the margin from the worst points
VERTEX_DIM = 10  # all 2^d vertices up to this many free joints, a sample beyond
VERTEX_SAMPLE = 1024


@dataclass(frozen=True)
class MarginCertificate:
    """The algorithmic margin of the design: ``|n_J·v|/‖v‖`` for ``r = 1``; for ``r > 1``
    the smallest principal cosine ``σ_min(N_Jᵀ Q)`` between ``span V`` and the null
    space (:func:`principal_margin`, independent of how ``A`` spans ``V``).

    ``proof``: the branch-and-bound proof (:mod:`repik.design.proof`); ``certified`` is
    its lower bound when proven, else ``None`` — only a proof certifies.
    ``observed_min`` and ``observed_at``: the smallest margin found, a sample of
    ``sample_size`` points (``sample_min`` at ``sample_at``) together with the region's
    vertices (a sample of them beyond ``VERTEX_DIM`` free joints) and face centres,
    refined by bounded local minimisation from the worst of them; an upper bound of the
    true minimum, never below ``certified``. ``node_margin``: the smallest at the nodes;
    ``safety_*``: the sampled margin on the larger ``safety_region`` (not proven);
    ``meets_epsilon``: whether ``observed_min ≥ ε`` (to ``MEETS_RTOL``).
    """

    epsilon: float
    observed_min: float
    observed_at: FloatArray
    sample_min: float
    sample_at: FloatArray
    sample_size: int
    node_margin: float
    safety_region: Box | None = None
    safety_margin: float | None = None
    safety_at: FloatArray | None = None
    proof: MarginProof | None = None

    @property
    def certified(self) -> float | None:
        """The proven lower bound on the whole region, or ``None`` (not proven)."""
        return self.proof.bound if self.proof is not None and self.proof.proven else None

    @property
    def meets_epsilon(self) -> bool:
        return self.observed_min >= self.epsilon * (1 - MEETS_RTOL)


def certify_margin(
    span: GradientSpan,
    A: FloatArray,
    sign: int,
    epsilon: float,
    safety_region: Box | None,
    inverse: AugmentedInverse,
) -> MarginCertificate:
    """Sample and refine the margin (no proof yet: :func:`with_proof`); see
    :class:`MarginCertificate`.

    Raises :class:`DesignError` if ``det(VᵀN_J)`` changes sign (an algorithmic
    singularity between the nodes).
    """
    node = float(np.min(principal_margin(span, A, span.nodes)))
    margin, at, size = _sample_margin(span, A, sign, span.region, inverse)
    observed, observed_at = refine_minimum(span, A, span.region, at)
    if observed > margin:  # the same point, evaluated by another route (an ulp apart)
        observed, observed_at = margin, at
    safety_margin = safety_at = None
    if safety_region is not None:
        if safety_region.n != span.region.n:
            raise InputError(f"safety region bounds {safety_region.n} joints, not {span.region.n}")
        safety_margin, safety_at, _ = _sample_margin(span, A, sign, safety_region, inverse)
    return MarginCertificate(
        epsilon,
        observed,
        observed_at,
        margin,
        at,
        size,
        node,
        safety_region,
        safety_margin,
        safety_at,
    )


def with_proof(
    certificate: MarginCertificate,
    span: GradientSpan,
    A: FloatArray,
    seconds: float,
    progress: Callable[[str], None] | None = None,
) -> MarginCertificate:
    """``certificate`` with the proof of ``margin ≥ ε`` on the region (a refuting
    configuration also lowers ``observed_min``); ``progress`` hears the proof's."""
    proof = prove_margin(
        span.manipulator,
        span.basis,
        A[:, 0],
        span.region,
        certificate.epsilon,
        seconds=seconds,
        progress=progress,
    )
    out = replace(certificate, proof=proof)
    value = proof.counterexample_margin
    if value is not None and proof.counterexample is not None and value < out.observed_min:
        out = replace(out, observed_min=value, observed_at=proof.counterexample)
    return out


def refine_minimum(
    span: GradientSpan, coefficients: FloatArray, region: Box, worst: FloatArray
) -> tuple[float, FloatArray]:
    """The smallest margin from ``worst``, the region's vertices and face centres and
    the worst sample points, refined by L-BFGS-B within the box: ``(value, q)``."""
    free = list(region.free)
    if not free:
        return float(principal_margin(span, coefficients, region.lower[None])[0]), region.lower
    worst_sample = worst_points(span, coefficients, region, REFINE_STARTS)
    starts = np.concatenate([worst[None], region_corners(region), worst_sample])
    values = principal_margin(span, coefficients, starts)
    best_value, best_q = float(values.min()), starts[int(np.argmin(values))]
    bounds = list(zip(region.lower[free], region.upper[free], strict=True))
    for k in np.argsort(values)[:REFINE_STARTS]:
        q = starts[k].copy()

        def f(x: FloatArray, q: FloatArray = q) -> float:
            q[free] = x
            return float(principal_margin(span, coefficients, q[None])[0])

        result = minimize(f, starts[k][free], method="L-BFGS-B", bounds=bounds)
        point = starts[k].copy()
        point[free] = np.clip(result.x, region.lower[free], region.upper[free])
        value = float(principal_margin(span, coefficients, point[None])[0])
        if value < best_value:
            best_value, best_q = value, point
    return best_value, best_q


def region_corners(region: Box) -> FloatArray:
    """The vertices of the box over its free joints (``VERTEX_SAMPLE`` random ones beyond
    ``VERTEX_DIM`` free joints) and the centres of its faces: ``(k, n)``."""
    free = list(region.free)
    d = len(free)
    if d <= VERTEX_DIM:
        bits = np.array(list(itertools.product((0, 1), repeat=d)), dtype=float)
    else:
        bits = np.random.default_rng(CERTIFY_SEED).integers(0, 2, (VERTEX_SAMPLE, d)).astype(float)
    vertices = np.tile(region.lower, (bits.shape[0], 1))
    vertices[:, free] = region.lower[free] + bits * (region.upper - region.lower)[free]
    faces = np.tile(region.center, (2 * d, 1))
    for i, j in enumerate(free):
        faces[2 * i, j], faces[2 * i + 1, j] = region.lower[j], region.upper[j]
    return np.concatenate([vertices, faces])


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
    from repik.design.span import null_space_basis_for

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
    values = principal_margin(span, A, sample)
    return sample[np.argsort(values)[:count]]
