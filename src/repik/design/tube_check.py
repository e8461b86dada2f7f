"""Designing on a tube and checking the result there: what the task-aware design
(:mod:`repik.design.task`) and the region objective on a tube
(:mod:`repik.design.tube_design`) share.

- :func:`optimise_on_tube`: the engine's span (:class:`~repik.design.span.GradientSpan`
  on the given nodes, weights and targets) minimised by
  :func:`~repik.design.engine.optimise_span` with the margin
  :func:`~repik.design.engine.imposed_margin` imposed at the nodes and at a tube
  sample; where the margin falls below ``ε`` at an independent tube sample, its worst
  points join the constraints and the span is optimised again (up to :data:`RECUT_ROUNDS` times).
- :func:`certify_on_tube`: the margin observed on the nodes and that sample, and proven
  box by box on :meth:`~repik.design.tube.Tube.cover` (``r = 1``), each proof read for
  the tube (:func:`read_for_tube`): a :class:`TubeCertificate`.
- :func:`check_on_tube`: the designed inverse driven around one cyclic task (rk8,
  fixed steps), measured per cycle, with the first arclength where its joints leave the
  tube ("left the design region" means farther than ``ρ`` from the centre lines,
  :meth:`~repik.design.tube.Tube.first_exit`): a :class:`TaskCheck`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from repik._validation import FloatArray
from repik.design.bases import GradientBasis
from repik.design.certificate import principal_margin
from repik.design.engine import OptimiserReport, imposed_margin, optimise_span
from repik.design.progress import Watch
from repik.design.proof import NOT_PROVEN, REFUTED, MarginProof, prove_margin
from repik.design.span import GradientSpan
from repik.design.tube import Tube
from repik.errors import RepikError
from repik.inverses.augmented import AugmentedInverse
from repik.inverses.base import GeneralizedInverse
from repik.manipulators.base import Manipulator
from repik.region import Quadrature
from repik.simulation.fixed import simulate_fixed
from repik.simulation.measures import cycle_measures
from repik.simulation.paths import Path

VERIFY_STEPS = 2000  # rk8 steps per cycle of the verification runs
RECUT_ROUNDS = 2
RECUT_POINTS = 256


@dataclass(frozen=True)
class TaskCheck:
    """The designed inverse simulated on one task (rk8, fixed steps) and measured by
    :func:`~repik.simulation.measures.cycle_measures`: per cycle ``drift``
    ``‖q_k − q₀‖``, ``cycle_change`` ``‖q_k − q_{k−1}‖`` and ``excess``
    ``∮‖q̇ − G_d ẋ‖² dt``; ``floor`` the lift's ``X*`` (NaN: none, the region objective);
    ``left_tube_at_s`` the first arclength where the joints leave the tube (``None``:
    never); ``failure`` why the run stopped (a singularity on the task; the lists are
    then NaN), else ``None``."""

    name: str
    drift: FloatArray
    cycle_change: FloatArray
    excess: FloatArray
    floor: float
    left_tube_at_s: float | None
    failure: str | None = None


@dataclass(frozen=True)
class TubeCertificate:
    """The algorithmic margin on the tube: ``observed_min`` (at ``observed_at``) over the
    nodes and ``sample_size`` tube points; ``proofs`` one per box of the tube's cover;
    ``certified`` the smallest proven bound when every box is proven, else ``None``."""

    epsilon: float
    observed_min: float
    observed_at: FloatArray
    sample_size: int
    proofs: tuple[MarginProof, ...]

    @property
    def certified(self) -> float | None:
        if not self.proofs or not all(p.proven for p in self.proofs):
            return None
        return min(float(p.bound) for p in self.proofs if p.bound is not None)

    @property
    def meets_epsilon(self) -> bool:
        return self.observed_min >= self.epsilon * (1 - 1e-6)


def optimise_on_tube(
    manipulator: Manipulator,
    basis: GradientBasis,
    tube: Tube,
    desired: GeneralizedInverse,
    quadrature: Quadrature,
    targets: FloatArray | None,
    constraints: FloatArray,
    sample: FloatArray,
    epsilon: float,
    starts: int,
    say: Callable[[str], None],
) -> tuple[GradientSpan, FloatArray, OptimiserReport, FloatArray]:
    """The span on ``quadrature``'s nodes (``targets (P, n, m)``, default ``G_d``) over
    the tube's bounding box, minimised with the margin imposed at the nodes and at
    ``constraints (Q, n)``, recut at the worst of ``sample (S, n)`` (module docstring):
    ``(span, A (N, r), report, margin at sample (S,))``."""
    box = tube.bounding_box()
    extra = constraints
    for _ in range(1 + RECUT_ROUNDS):
        span = GradientSpan.build(
            manipulator,
            basis,
            box,
            desired,
            quadrature=quadrature,
            extra_constraint_points=extra,
            targets=targets,
        )
        say(f"optimising {basis.size} coefficients on {quadrature.size} nodes")
        A, report = optimise_span(span, imposed_margin(epsilon), starts, Watch(say))
        values = principal_margin(span, A, sample)
        if values.min() >= epsilon:
            break
        extra = np.concatenate([extra, sample[np.argsort(values)[:RECUT_POINTS]]])
    return span, A, report, values


def certify_on_tube(
    span: GradientSpan,
    A: FloatArray,
    tube: Tube,
    sample: FloatArray,
    values: FloatArray,
    epsilon: float,
    seconds: float,
    say: Callable[[str], None],
) -> TubeCertificate:
    """Observed margin on the nodes and ``sample (S, n)`` (its margins ``values (S,)``);
    proofs on the tube's cover (``r = 1``), sharing ``seconds``: each box gets an equal
    share of what is left, so the time an easy box does not use goes to the boxes
    after it."""
    nodes = principal_margin(span, A, span.nodes)
    every = np.concatenate([nodes, values])
    points = np.concatenate([span.nodes, sample])
    worst = int(np.argmin(every))
    proofs: list[MarginProof] = []
    if span.r == 1:
        boxes = tube.cover()
        left = seconds
        for k, box in enumerate(boxes, 1):
            share = left / (len(boxes) - k + 1)  # with what the boxes before left unused
            say(f"proving the margin on box {k} of {len(boxes)} covering the tube ({share:.0f} s)")
            proof = prove_margin(
                span.manipulator,
                span.basis,
                A[:, 0],
                box,
                epsilon,
                seconds=share,
                within=tube.meets,
            )
            left = max(left - proof.seconds, 0.0)
            proofs.append(read_for_tube(tube, proof))
    return TubeCertificate(
        epsilon, float(every[worst]), points[worst], int(sample.shape[0]), tuple(proofs)
    )


def read_for_tube(tube: Tube, proof: MarginProof) -> MarginProof:
    """A cover box's proof, read for the tube: a box is larger than its part of the tube,
    so a refuting configuration outside the tube refutes nothing there (the box is then
    "not proven")."""
    q = proof.counterexample
    if proof.status != REFUTED or q is None or float(tube.distance(q)) <= 1.0:
        return proof
    return replace(
        proof,
        status=NOT_PROVEN,
        reason=f"{proof.reason}, outside the tube (distance {float(tube.distance(q)):.3g})",
        counterexample=None,
        counterexample_margin=None,
    )


def check_on_tube(
    inverse: AugmentedInverse,
    G_d: GeneralizedInverse,
    name: str,
    path: Path,
    q0: FloatArray,
    speed: float,
    tube: Tube,
    cycles: int,
    floor: float = float("nan"),
) -> TaskCheck:
    """Drive ``inverse`` around ``path`` from ``q0 (n,)`` at ``speed`` (rk8,
    :data:`VERIFY_STEPS` per cycle) and measure it per cycle; a run the design cannot
    finish (a singularity on the task) is recorded, not raised, so the design is kept."""
    try:
        result = simulate_fixed(
            inverse,
            path,
            q0,
            cycles=cycles,
            speed=speed,
            method="rk8",
            steps_per_cycle=VERIFY_STEPS,
            stop_at_limit=False,
        )
    except RepikError as exc:
        nan = np.full(cycles, np.nan)
        return TaskCheck(name, nan, nan, nan, floor, None, str(exc))
    measures = cycle_measures(result, G_d)
    leaving = tube.first_exit(result.q)
    return TaskCheck(
        name,
        measures.drift,
        measures.cycle_change,
        measures.excess_effort,
        floor,
        None if leaving is None else float(result.s[leaving[0]]),
    )
