"""Independent checks of a design: baselines, the Lie bracket residual and the drift.

:func:`verify_design` scores simple repeatable inverses on the design's own quadrature
(:func:`baseline_costs`: the best constant gradient and locking each set of ``r``
joints), runs the numeric Lie bracket test with analytic derivatives, and drives the
designed and the desired inverse around :func:`verification_circle` from a start in the
region (adaptive DOP853), reporting the drift per cycle, the largest joint-space
distance between the two over the first cycle, the smallest margin of the designed
inverse along its path, and where that path first leaves the region (the margin is
certified only inside). Without a given radius the circle is the largest of
:data:`RADII` along which the desired inverse's first cycle stays in the region.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from repik._validation import FloatArray, as_vector, count
from repik.design.bases import build_basis
from repik.design.certificate import dense_sample
from repik.design.span import GradientSpan
from repik.errors import DesignError, RepikError, SingularityError
from repik.inverses.augmented import AugmentedInverse
from repik.limits import MAX_CYCLES, MAX_POINTS
from repik.manipulators.base import Manipulator
from repik.repeatability.lie_bracket import check_lie_bracket
from repik.simulation.paths import Circle, Path
from repik.simulation.simulate import SimulationResult, simulate

Optimiser = Callable[[GradientSpan, float, int], tuple[FloatArray, object]]
RADII = (0.05, 0.025, 0.0125, 0.00625)  # m: the default circles, largest first


@dataclass(frozen=True)
class VerifyOptions:
    """What :func:`design_inverse` checks after optimising (see the module docstring, item 3).

    ``start``: the circle's start configuration (default: the region's centre);
    ``radius`` (m; ``None``: the largest of :data:`RADII` that keeps the desired
    inverse in the region) and ``cycles`` of the circle, in the plane of the first two
    position coordinates (normal ``+z`` for 3-D positions); ``lbc_samples`` random
    points of the region for the Lie bracket test; ``baselines`` and ``simulate``
    switch those parts. ``cycles`` ≤ :data:`~repik.limits.MAX_CYCLES` and ``lbc_samples``
    ≤ :data:`~repik.limits.MAX_POINTS`, checked when the options are made.
    """

    start: FloatArray | None = None
    radius: float | None = None
    cycles: int = 3
    lbc_samples: int = 128
    baselines: bool = True
    simulate: bool = True

    def __post_init__(self) -> None:
        count(self.cycles, "VerifyOptions.cycles", 1, MAX_CYCLES)
        count(self.lbc_samples, "VerifyOptions.lbc_samples", 1, MAX_POINTS)


@dataclass(frozen=True)
class Verification:
    """Independent checks of a design; see the module docstring (item 3).

    ``baselines``: name → cost (``None`` where that inverse is singular in the region);
    ``drift``: ``‖q_end,k − q_0‖`` per cycle of ``path`` from ``q0``;
    ``desired_drift`` the same for the desired inverse; ``max_distance_to_desired``:
    ``max_s ‖q_design(s) − q_desired(s)‖`` over the first cycle; ``path_margin`` the
    smallest ``margin(q)`` of the designed inverse along its path; ``left_region_at_s``
    (m) and ``left_region_joint`` where that path first leaves the region (``None``
    if it stays inside); ``trajectory: (k, n)`` the designed inverse's joint path over
    the first cycle.
    """

    baselines: Mapping[str, float | None]
    lbc_residual: float
    lbc_worst_at: FloatArray
    lbc_samples: int
    path: Path | None = None
    q0: FloatArray | None = None
    drift: FloatArray | None = None
    desired_drift: FloatArray | None = None
    max_distance_to_desired: float | None = None
    path_margin: float | None = None
    left_region_at_s: float | None = None
    left_region_joint: str | None = None
    trajectory: FloatArray | None = None
    note: str = ""


def verify_design(
    inverse: AugmentedInverse,
    span: GradientSpan,
    options: VerifyOptions,
    say: Callable[[str], None],
    optimise: Optimiser,
) -> Verification:
    """Baselines, Lie bracket residual and drift; see :class:`Verification`.

    ``optimise(span, epsilon, starts) → (A, report)`` finds the best constant gradient.
    """
    region = span.region
    if options.baselines:
        say("verifying: the baselines (the best constant gradient, and locked joints)")
    baselines = baseline_costs(span, optimise) if options.baselines else {}
    say(f"verifying: the Lie bracket residual at {options.lbc_samples} points")
    report = check_lie_bracket(inverse, region, samples=options.lbc_samples, seed=1)
    base = Verification(
        baselines, report.max_residual, report.worst_point, int(report.points.shape[0])
    )
    if not options.simulate:
        return base
    q0 = region.center if options.start is None else as_vector(options.start, "start", region.n)
    arm = inverse.manipulator
    if arm.position_dim < 2:
        return _replace(base, note="no drift check: the task has fewer than 2 positions")
    try:
        path, theirs = _desired_run(span, q0, options.radius, say)
        say(f"simulating {options.cycles} cycles of a {path.radius:g} m circle")
        mine = simulate(inverse, path, q0, cycles=options.cycles, speed=path.radius)
    except RepikError as exc:
        return _replace(base, q0=q0, note=f"drift check failed: {exc}")
    first, other = mine.first_cycle, theirs.first_cycle
    distance = float(np.linalg.norm(mine.q[first] - theirs.q[other], axis=-1).max())
    leaving = region.first_exit(mine.q)
    return _replace(
        base,
        path=path,
        q0=q0,
        drift=np.asarray(mine.drift),
        desired_drift=np.asarray(theirs.drift),
        max_distance_to_desired=distance,
        path_margin=float(np.min(inverse.margin(mine.q))),
        left_region_at_s=None if leaving is None else float(mine.s[leaving[0]]),
        left_region_joint=None if leaving is None else arm.joint_names[leaving[1]],
        trajectory=np.asarray(mine.q[first]),
    )


def _desired_run(
    span: GradientSpan, q0: FloatArray, radius: float | None, say: Callable[[str], None]
) -> tuple[Circle, SimulationResult]:
    """The verification circle and one cycle of the desired inverse along it: of
    ``radius``, or the largest of :data:`RADII` along which it stays in the region
    (the largest when none does)."""
    arm, region = span.manipulator, span.region
    runs = []
    failure: RepikError | None = None
    for candidate in RADII if radius is None else (radius,):
        path = verification_circle(arm, q0, candidate)
        try:
            run = simulate(span.desired, path, q0, cycles=1, speed=candidate)
        except SingularityError as exc:  # try a smaller circle, or report the first failure
            if radius is not None:
                raise
            failure = failure or exc
            say(f"the desired inverse fails on the {candidate:g} m circle: {exc}")
            continue
        runs.append((path, run))
        if radius is not None or region.first_exit(run.q) is None:
            return runs[-1]
        say(f"the desired inverse leaves the region on the {candidate:g} m circle")
    if not runs:
        assert failure is not None
        raise failure
    return runs[0]


def _replace(v: Verification, **changes: object) -> Verification:
    return replace(v, **changes)  # type: ignore[arg-type]  # (dataclass fields by name)


def verification_circle(arm: Manipulator, q0: ArrayLike, radius: float) -> Circle:
    """A circle of ``radius`` through the tip position at ``q0``, centred ``radius`` back
    along the first position axis, in the plane of the first two (normal ``+z`` in 3-D)."""
    p0 = arm.fk(q0)[: arm.position_dim]
    center = p0.copy()
    center[0] -= radius
    normal = np.array([0.0, 0.0, 1.0]) if arm.position_dim == 3 else None
    return Circle(center, p0, normal=normal)


def baseline_costs(span: GradientSpan, optimise: Optimiser) -> dict[str, float | None]:
    """The cost of simple repeatable inverses on the same quadrature: the best constant
    gradient (``None`` if it has a singularity in the region), and locking each set of
    ``r`` joints, ``h = (q_i, …)`` (``None`` where ``N_Jᵀ e_i`` vanishes on the region)."""
    arm, region = span.manipulator, span.region
    linear = build_basis([{"kind": "linear"}], arm.n, manipulator=arm)
    lin = GradientSpan.build(
        arm, linear, region, span.desired, quadrature=span.quadrature, check=False
    )
    out: dict[str, float | None] = {}
    try:
        A, _ = optimise(lin, 0.0, 2)
        margins = lin.margins_at(A, dense_sample(region))
        ok = np.all(margins > 0) or np.all(margins < 0)
        out["best constant gradient"] = lin.cost(A) if ok else None
    except (DesignError, np.linalg.LinAlgError):
        out["best constant gradient"] = None
    for joints in itertools.combinations(range(arm.n), arm.r):
        A = np.zeros((arm.n, arm.r))
        A[list(joints), range(arm.r)] = 1.0
        name = "lock " + ", ".join(arm.joint_names[j] for j in joints)
        margins = lin.margins(A)
        if not (np.all(margins > 1e-9) or np.all(margins < -1e-9)):
            out[name] = None
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            value = lin.cost(A)
        out[name] = value if np.isfinite(value) else None
    return out
