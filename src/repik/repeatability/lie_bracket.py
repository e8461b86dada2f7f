"""The numeric Lie bracket condition (eq. (4), Frobenius' involutivity test).

Read the columns ``g₁ … g_m`` of ``G`` as vector fields on joint space. ``G`` is
repeatable on an open set iff every bracket ``[g_i, g_j] = (∂g_j/∂q) g_i − (∂g_i/∂q) g_j``
lies in ``span(G)`` (Shamir & Yomdin). The residual of a bracket is its component
orthogonal to ``span(G)``, normalised by ``‖g_i‖‖g_j‖`` so that it can be compared
across manipulators; for the pseudoinverse the fields are the columns of ``Jᵀ``
(same span, exact derivatives).

Accuracy. Inverses with analytic derivatives (pseudoinverse, weighted, augmented)
give residuals at round-off, ``O(1e-15)``; the default threshold is then ``1e-9``.
Others use central differences with step ``1e-5`` (truncation ``O(1e-10)``), and the
threshold is ``1e-6``.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, count
from repik.errors import InputError
from repik.inverses.base import GeneralizedInverse
from repik.region import Box

ANALYTIC_TOL = 1e-9
FINITE_DIFFERENCE_TOL = 1e-6


@dataclass(frozen=True)
class LieBracketReport:
    """Outcome of the numeric Lie bracket test over a set of configurations.

    ``residuals[k, p]`` is the normalised residual of pair ``pairs[p]`` at
    ``points[k]``; the verdict ``repeatable`` is ``max_residual ≤ tol``.
    """

    inverse: str
    points: FloatArray
    pairs: tuple[tuple[int, int], ...]
    residuals: FloatArray
    max_residual: float
    worst_point: FloatArray
    worst_pair: tuple[int, int] | None
    tol: float
    derivatives: str
    repeatable: bool

    @property
    def verdict(self) -> str:
        word = "repeatable" if self.repeatable else "NOT repeatable"
        return (
            f"{self.inverse}: {word} (max normalised bracket residual "
            f"{self.max_residual:.3e} vs tol {self.tol:.0e}, {self.derivatives} derivatives)"
        )


def bracket_residuals(inverse: GeneralizedInverse, q: ArrayLike) -> FloatArray:
    """Normalised residuals of every ``[g_i, g_j]``, ``i < j``: ``(..., n) → (..., m(m−1)/2)``."""
    q = inverse.manipulator.check_q(q)
    F, dF = inverse.distribution_fields(q)  # (..., n, m), (..., n, m, n)
    m = F.shape[-1]
    Q, _ = np.linalg.qr(F)
    norms = np.linalg.norm(F, axis=-2)
    out = []
    for i, j in combinations(range(m), 2):
        bracket = np.einsum("...ak,...k->...a", dF[..., :, j, :], F[..., :, i]) - np.einsum(
            "...ak,...k->...a", dF[..., :, i, :], F[..., :, j]
        )
        inside = np.einsum("...ab,...b->...a", Q, np.einsum("...ba,...b->...a", Q, bracket))
        residual = np.linalg.norm(bracket - inside, axis=-1)
        out.append(residual / (norms[..., i] * norms[..., j]))
    if not out:
        return np.zeros((*q.shape[:-1], 0))
    return np.stack(out, axis=-1)


def check_lie_bracket(
    inverse: GeneralizedInverse,
    where: Box | ArrayLike,
    *,
    samples: int = 256,
    seed: int | None = 0,
    tol: float | None = None,
) -> LieBracketReport:
    """The Lie bracket test at configurations ``where`` (``(k, n)`` or ``(n,)``) or at
    ``samples`` uniform random points of a :class:`~repik.region.Box`.

    Raises a :class:`~repik.errors.SingularityError` if a point is singular for ``G``.
    """
    if isinstance(where, Box):
        samples = count(samples, "samples")
        if where.n != inverse.n:
            raise InputError(f"region has {where.n} joints, the arm has {inverse.n}")
        points = where.sample(samples, seed) if where.free else where.lower[None]
    else:
        points = np.atleast_2d(inverse.manipulator.check_q(where, "where"))
        points = points.reshape(-1, inverse.n)
        if points.shape[0] == 0:
            raise InputError("where: give at least one configuration")
    inverse.check_regular(points)
    analytic = type(inverse).derivative is not GeneralizedInverse.derivative
    if tol is None:
        tol = ANALYTIC_TOL if analytic else FINITE_DIFFERENCE_TOL
    residuals = bracket_residuals(inverse, points)
    pairs = tuple(combinations(range(inverse.m), 2))
    if residuals.size:
        k, p = np.unravel_index(int(np.argmax(residuals)), residuals.shape)
        worst, worst_pair, max_residual = points[k], pairs[p], float(residuals[k, p])
    else:
        worst, worst_pair, max_residual = points[0], None, 0.0
    return LieBracketReport(
        inverse=getattr(inverse, "label", inverse.name),
        points=points,
        pairs=pairs,
        residuals=residuals,
        max_residual=max_residual,
        worst_point=worst,
        worst_pair=worst_pair,
        tol=tol,
        derivatives="analytic" if analytic else "central-difference",
        repeatable=max_residual <= tol,
    )
