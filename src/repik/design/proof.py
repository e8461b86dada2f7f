"""The margin proof: branch and bound over sub-boxes of the region.

:func:`prove_margin` proves ``|n_J·v|/‖v‖ ≥ ε`` at every configuration of a box region
(``r = 1``, product-term bases, planar and serial arms; :mod:`repik.design.enclosure`).
It keeps a stack of boxes, bounds the margin below on each
(:meth:`~repik.design.enclosure.MarginEnclosure.lower_bounds`), accepts the boxes
whose bound reaches the goal and bisects the others along the joint with the largest
reach (how far its noise symbol moves the null vector's linear system and the margin;
the widest joint where no joint has any), so it subdivides only where the bound is
too low. The goal is
``ε``; for ``ε = 0``, ``PROOF_FLOOR`` times the smallest margin seen at a box centre
(so that the margin is still proven positive). A box centre whose margin is
certainly below ``ε`` refutes ``ε`` (the configuration is named); a proof that has not
closed within ``PROOF_SECONDS`` or ``PROOF_BOXES`` says "not proven", with the
smallest box left open. The proven bound is the smallest bound of the accepted boxes.
With ``within``, the search drops the boxes it says hold no configuration that
matters (the parts of a tube's cover box outside the tube, :meth:`~repik.design.tube.
Tube.meets`): the proof is then of the region ∩ those configurations.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik.design.bases import GradientBasis
from repik.design.enclosure import METHOD, MarginEnclosure, unsupported
from repik.design.progress import EVERY_S
from repik.manipulators.base import Manipulator
from repik.region import Box

PROOF_SECONDS = 60.0  # budget of one proof
PROOF_BOXES = 2_000_000  # budget of boxes bounded
PROOF_FLOOR = 0.1  # for ε = 0: the goal is this fraction of the smallest centre margin
BATCH = 2048  # boxes bounded at once

PROVEN, NOT_PROVEN, REFUTED, UNSUPPORTED = "proven", "not proven", "refuted", "unsupported"


@dataclass(frozen=True)
class MarginProof:
    """The outcome of :func:`prove_margin`.

    ``status``: ``"proven"`` (``bound`` is a lower bound of ``|n_J·v|/‖v‖`` on the whole
    region, ``≥ ε``), ``"refuted"`` (``counterexample`` is a configuration whose margin,
    ``counterexample_margin``, is certainly below ``ε``), ``"not proven"`` (the budget
    ran out; ``unresolved`` is the smallest box left open, ``unresolved_bound`` its
    bound) or ``"unsupported"`` (no enclosure for this design; ``reason`` says why).
    ``boxes``: boxes bounded; ``seconds``: wall time; ``method``: how.
    """

    status: str
    epsilon: float
    bound: float | None
    boxes: int
    seconds: float
    method: str
    reason: str = ""
    unresolved: Box | None = None
    unresolved_bound: float | None = None
    counterexample: FloatArray | None = None
    counterexample_margin: float | None = None

    @property
    def proven(self) -> bool:
        return self.status == PROVEN


def prove_margin(
    manipulator: Manipulator,
    basis: GradientBasis,
    a: FloatArray,
    region: Box,
    epsilon: float,
    *,
    seconds: float = PROOF_SECONDS,
    max_boxes: int = PROOF_BOXES,
    progress: Callable[[str], None] | None = None,
    within: Callable[[FloatArray, FloatArray], NDArray[np.bool_]] | None = None,
) -> MarginProof:
    """Prove ``|n_J·v|/‖v‖ ≥ ε`` on ``region`` for ``v = B(q) a``; see the module
    docstring. ``progress`` hears the boxes closed and open every few seconds;
    ``within(lower, upper) (B,)`` is ``False`` for boxes ``(B, n)`` that need no proof."""
    began = time.perf_counter()
    said = began
    reason = unsupported(manipulator, basis)
    if reason is not None:
        return MarginProof(UNSUPPORTED, epsilon, None, 0, 0.0, "none", reason)
    enclosure = MarginEnclosure.build(manipulator, basis, a, region)
    search = _Search(enclosure, region, epsilon, within)
    while search.pending and search.boxes < max_boxes:
        now = time.perf_counter()
        if now - began > seconds:
            break
        if progress is not None and now - said >= EVERY_S:
            said = now
            progress(
                f"proving the margin: {search.boxes} boxes examined, {search.open_count} open, "
                f"{now - began:.0f} of {seconds:g} s"
            )
        found = search.step()
        if found is not None:
            q, value = found
            return MarginProof(
                REFUTED,
                epsilon,
                None,
                search.boxes,
                time.perf_counter() - began,
                METHOD,
                f"the margin is {value:.6g} < ε = {epsilon:g} at q = "
                f"{np.array2string(q, precision=6, separator=', ')}",
                counterexample=q,
                counterexample_margin=value,
            )
    elapsed = time.perf_counter() - began
    if not search.pending:
        return MarginProof(PROVEN, epsilon, search.proven, search.boxes, elapsed, METHOD)
    box, bound = search.smallest_open()
    return MarginProof(
        NOT_PROVEN,
        epsilon,
        None,
        search.boxes,
        elapsed,
        METHOD,
        f"the budget ({seconds:g} s, {max_boxes} boxes) ran out with {search.open_count} boxes "
        f"open",
        unresolved=box,
        unresolved_bound=bound,
    )


class _Search:
    """The stack of open boxes and what has been accepted."""

    def __init__(
        self,
        enclosure: MarginEnclosure,
        region: Box,
        epsilon: float,
        within: Callable[[FloatArray, FloatArray], NDArray[np.bool_]] | None = None,
    ) -> None:
        self.enclosure = enclosure
        self.within = within
        self.epsilon = epsilon
        self.free = list(region.free)
        self.pending: list[tuple[FloatArray, FloatArray]] = [
            (region.lower[None].copy(), region.upper[None].copy())
        ]
        # ε = 0: the goal waits for the first centres (a positive fraction of them).
        self.goal = epsilon if epsilon > 0 else np.inf
        self.proven = np.inf
        self.boxes = 0

    @property
    def open_count(self) -> int:
        return sum(lo.shape[0] for lo, _ in self.pending)

    def _take(self) -> tuple[FloatArray, FloatArray]:
        parts_lo, parts_hi, size = [], [], 0
        while self.pending and size < BATCH:
            lo, hi = self.pending.pop()
            if size + lo.shape[0] > BATCH:
                cut = BATCH - size
                self.pending.append((lo[cut:], hi[cut:]))
                lo, hi = lo[:cut], hi[:cut]
            parts_lo.append(lo)
            parts_hi.append(hi)
            size += lo.shape[0]
        return np.concatenate(parts_lo), np.concatenate(parts_hi)

    def step(self) -> tuple[FloatArray, float] | None:
        """Bound one batch; the refuting configuration and its margin, if one is found."""
        lo, hi = self._take()
        if self.within is not None:
            keep = self.within(lo, hi)
            lo, hi = lo[keep], hi[keep]
            if lo.shape[0] == 0:
                return None
        self.boxes += lo.shape[0]
        bound, reach = self.enclosure.lower_bounds(lo, hi)
        low = bound < self.goal
        if np.any(low):
            centre = (lo[low] + hi[low]) / 2
            c_lo, c_hi = self.enclosure.at_points(centre)
            if np.any(c_hi < self.epsilon):
                k = int(np.argmin(c_hi))
                return centre[k], float((c_lo[k] + c_hi[k]) / 2)
            if self.epsilon == 0.0:
                self.goal = min(self.goal, PROOF_FLOOR * max(float(c_lo.min()), 0.0))
            low = bound < self.goal
        accepted = bound[~low]
        if accepted.size:
            self.proven = min(self.proven, float(accepted.min()))
        if np.any(low):
            self.pending.append(self._split(lo[low], hi[low], reach[low]))
        return None

    def _split(
        self, lo: FloatArray, hi: FloatArray, reach: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Bisect each box along the free joint with the largest reach (the widest one
        where a reach is not finite or all reaches are 0)."""
        width = (hi - lo)[:, self.free]
        usable = np.all(np.isfinite(reach), axis=1) & np.any(reach > 0, axis=1)
        key = np.where(usable[:, None], reach, width)
        joint = np.asarray(self.free)[np.argmax(key, axis=1)]
        rows = np.arange(lo.shape[0])
        middle = (lo[rows, joint] + hi[rows, joint]) / 2
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[rows, joint] = middle
        right_lo[rows, joint] = middle
        return np.concatenate([lo, right_lo]), np.concatenate([left_hi, hi])

    def smallest_open(self) -> tuple[Box, float]:
        lo = np.concatenate([p[0] for p in self.pending])
        hi = np.concatenate([p[1] for p in self.pending])
        volume = np.prod((hi - lo)[:, self.free], axis=1)
        k = int(np.argmin(volume))
        bound, _ = self.enclosure.lower_bounds(lo[k : k + 1], hi[k : k + 1])
        return Box(lo[k], hi[k]), float(bound[0])
