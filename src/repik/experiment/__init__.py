"""Experiment files: one TOML file describes a robot, a start, a cyclic path and the controls.

:func:`load_experiment` (or :func:`parse_experiment` for an already parsed mapping)
validates the whole file and builds every object; :func:`run_experiment` simulates
each control and returns an :class:`ExperimentResult` whose
:meth:`~ExperimentResult.results_dict` is the JSON results file.

Schema
------
Every key not listed is an error; so are wrong types and lengths. Units: m, rad, s.

``[robot]`` (required)
    ``kind``: ``"planar"``, ``"ppr"``, ``"urdf"``, ``"dh"``, ``"panda"`` or ``"iiwa14"``.
    ``"ppr"`` is the paper's arm (eqs. (17)–(18)) and takes no other key but the
    limits below. ``"planar"`` takes

    - ``joints`` (string, required): one letter per joint, ``R`` (revolute) or ``P``
      (prismatic);
    - ``lengths`` (n numbers ≥ 0, required): link lengths in m;
    - ``offsets`` (n numbers, default zeros): fixed heading offsets in rad;
    - ``task`` (``"position"`` for ``(x, y)``, default, or ``"pose"`` for ``(x, y, φ)``);
      the task must be redundant (more joints than task coordinates).

    The spatial kinds (:class:`~repik.manipulators.spatial.SerialChain`) take a
    ``task`` (default ``"pose"``): ``"pose"`` (``x, y, z`` and the orientation, m = 6),
    ``"position"`` (``x, y, z``) or a list of components from ``x, y, z, wx, wy, wz``
    in that order, at least two of them positions (the path runs in those); it must be
    redundant. A pose task's orientation components are held where the path starts.

    - ``"panda"`` (Franka Panda, flange frame) and ``"iiwa14"`` (KUKA LBR iiwa 14 R820):
      built in (:mod:`repik.manipulators.builtin`), joints ``q1 … q7`` with their
      limits; no other key but ``task`` and the limits below.
    - ``"urdf"``: ``file`` (string, required): the URDF file, relative to the folder of
      the TOML file (of the working directory for :func:`parse_experiment` without
      ``folder``); ``tip`` (string, required) and ``base`` (string, default the root
      link, the one that is no joint's child): the links the chain runs between;
      ``lock`` (table ``{joint = value}``, default none): joints held at a value (rad
      or m) within their limits, e.g. gripper fingers (see
      :func:`~repik.manipulators.urdf.load_urdf` for the rules; hostile XML is refused).
    - ``"dh"``: ``convention`` (``"standard"`` or ``"modified"``, required), ``joints``
      (string of ``R``/``P``, required), ``table`` (n rows ``[a, alpha, d, theta]`` in
      m and rad, required), ``offsets`` (n numbers added to the joint variables,
      default zeros), ``flip`` (n booleans, default all false: a true joint turns the
      other way, ``−q`` plus its offset); see :mod:`repik.manipulators.dh`. Joints
      are unlimited unless limited below.

    Every kind also takes ``limits`` (n rows ``[lower, upper]``, finite, ``lower <
    upper``, rad for R and m for P joints) and ``velocity_limits`` (n numbers > 0,
    rad/s or m/s): they replace the arm's own position and speed limits (a URDF's
    ``<limit>``, the built-in arms' published ones; planar, PPR and DH arms have none
    without them).

``[start]`` (required)
    ``q`` (n numbers, required): the start configuration, rad for R and m for P
    joints; ``J(q)`` must have full rank, and every joint must lie within its
    position limits.

``[path]`` (required)
    ``kind``: ``"circle"``, ``"polygon"``, ``"expression"``, ``"waypoints"`` or ``"file"``. The
    path starts and ends at the start point ``p₀``, the position part of ``f(q)`` (2-D
    for planar arms, 2- or 3-D for spatial ones); the other task coordinates are held
    at their start values unless an expression or waypoint path turns them.

    - circle: ``center`` (a point, ≠ ``p₀``), or ``center_offset`` (the centre minus
      ``p₀``, nonzero), exactly one of them: the circle about it through ``p₀``;
      ``direction`` (``"ccw"``, default, or ``"cw"``). A 3-D circle also needs
      ``normal`` (3 numbers, nonzero): the normal of its plane, which must hold both
      ``p₀`` and the centre (``normal ⊥ p₀ − center``, to 1e-9 in the cosine; the
      error proposes the centre moved into that plane, and ``in_plane = "project"``
      moves a centre at most 1e-3 off in the cosine onto it, with a note in
      ``Experiment.notes``); ``"ccw"`` is counterclockwise
      seen from the tip of the normal. ``normal`` is an error for 2-D paths.
    - polygon: ``vertices`` (list of points), or ``vertex_offsets`` (each corner minus
      ``p₀``), exactly one of them: the corners after ``p₀``,
      not repeating it (the polygon closes back to ``p₀`` by itself); no zero-length
      edge, and ``p₀`` with the vertices must not all lie on one line.
    - expression (:mod:`repik.simulation.expression_path`): ``period`` (number > 0,
      required): s per cycle, ``t = time/period`` runs from 0 to 1 each cycle;
      ``offset`` (list of strings, required): one expression of ``t`` per position row
      of the task (the tip minus ``p₀``, m); ``rotation`` (list of strings, optional,
      only for tasks with orientation rows): the world-frame rotation vector ``r(t)``
      (three expressions, rad) with ``R(t) = exp([r(t)]×) R₀`` for spatial tasks, or
      one expression, the heading offset, for a planar pose task; without it the
      orientation is held. The commanded twist is ``v = p'(t)/period``,
      ``ω = J_l(r) r'(t)/period`` (exact SymPy derivatives). Each expression must be 0
      at ``t = 0`` and ``t = 1`` to 1e-12 (the path starts at the start pose and
      closes), differentiable and finite on ``[0, 1]``, and name no symbol but ``t``.
      No ``speed``: the path's ``s`` is its arclength at the mean speed
      ``L/period``, which must lie in [1e-6, 1e3] m/s.
    - waypoints (:mod:`repik.simulation.waypoint_path`): ``positions`` (list of at
      least 2 points, required): the waypoints minus ``p₀``, the start not repeated;
      ``rotations`` (one world-frame rotation vector per waypoint, rad, below π; one
      number per waypoint for a planar pose) or ``quaternions`` (``[w, x, y, z]`` of
      each waypoint's rotation from the start orientation, unit to 1e-9), at most one,
      only for tasks with orientation rows; exactly one of ``period`` (s) and
      ``speed`` (the mean speed, m/s). A periodic cubic spline by cumulative chord
      length through the positions and through the rotation vectors
      (``R = exp([r]×) R₀``); every waypoint is a breakpoint. ``corners`` (boolean,
      default false): straight segments at constant speed instead, the orientation
      slerped along each (:mod:`repik.simulation.segment_path`).
    - file (:mod:`repik.experiment.trajectory_file`): ``file`` (string, required): a
      CSV file with a header, or a ``.npy`` array, relative to the experiment file's
      folder, one sampled cycle: ``t,x,y,z,qw,qx,qy,qz`` for a 6-D pose task (time in
      s, the absolute pose in the base frame, a unit quaternion scalar first), the
      task's position columns (and ``qw … qz``, or ``phi`` for a planar pose) for
      others. The first row must match ``f(q0)`` to 1e-6, the last closes the cycle
      (the first row's pose; its time less the first's is the period); periodic
      cubic splines interpolate the samples. A bad row is named in the message.
    - ``start`` (a point, optional): ``p₀`` written out as a check; it must equal
      the position part of ``f(q)`` within 1e-9 m.
    - ``speed`` (number > 0, default 1.0): m/s along the path (circles, polygons).
    - ``cycles`` (integer ≥ 1, default 1).

``[integrator]`` (optional)
    ``method`` (one of ``BDF, DOP853, LSODA, RK23, RK45, Radau``, default ``"DOP853"``),
    ``rtol`` and ``atol`` (numbers > 0, default 1e-12), passed to ``solve_ivp``; or a
    fixed-step method, ``"rk4"`` (classical, order 4) or ``"rk8"`` (DOP853's order-8
    formula), with ``steps_per_cycle`` (integer, at least one per piece of the path,
    default 1000) in place of ``rtol`` and ``atol``: the steps are split over the
    path's pieces by length (:mod:`repik.simulation.batch`).

``[limits]`` (optional)
    ``stop`` (boolean, default ``true``): each control's run ends at its first
    position-limit crossing, as a controller faults (its ``drift`` and
    ``end_of_cycle`` hold the completed cycles); ``false`` runs every cycle and only
    records the crossing.

``[compare]`` (optional)
    ``desired`` (table, required): the desired inverse ``G_d`` against which every
    control's excess effort is measured, with ``inverse`` and the keys that inverse
    takes in a ``[[control]]`` (below; no ``name`` or ``feedback``), e.g. ``desired =
    {inverse = "weighted_pseudoinverse", weights = [1, 2, 3]}``; default the
    pseudoinverse. It must be regular at the start.

``[[control]]`` (one or more)
    - ``name`` (string, required, unique): 1–64 letters, digits and ``_ . + -``,
      starting with a letter or digit;
    - ``inverse`` (required): ``"pseudoinverse"`` (no other key),
      ``"weighted_pseudoinverse"`` with ``weights`` (required: the n diagonal entries
      of ``W``, or the full symmetric positive definite n×n ``W``), or ``"augmented"``
      with exactly one of ``h`` (an expression in ``q1 … qn``, or a list of r of them
      for r redundant degrees; parsed by :mod:`repik.expressions`, never evaluated)
      or ``gradient`` (a constant ``∇h``: n numbers, or r lists of n), or
      ``"extended_jacobian"`` with ``objective`` (required: ``φ``, an expression in
      ``q1 … qn``; the control holds ``N_Jᵀ∇φ`` at its start value) and, for r > 1
      only, ``reference`` (n joint values anchoring the smooth ``N_J``; default the
      start); or the practitioners' controls: ``"damped_pseudoinverse"`` with
      ``damping`` (``λ``, in [1e-6, 100]; ``G = Jᵀ(JJᵀ + λ²I)⁻¹``, not exact), or
      ``"posture"`` with ``gain`` (``k`` in [1e-6, 1e6], 1/s), ``rest`` (n joint
      values, default the start) and optional ``weights``
      (``q̇ = G_d ẋ + k (I − G_d J)(q_rest − q)``, :class:`~repik.inverses.PostureInverse`);
    - ``feedback`` (number ≥ 0, default 0): the task-space gain ``K`` (1/s) of the
      closed-loop ``ẋ = ẋ_d + K e`` (:mod:`repik.simulation.feedback`); only with an
      adaptive ``[integrator]`` (``repik drift`` runs every control open loop);
    - the control must be regular at the start (no algorithmic singularity there).

Errors are :class:`ExperimentError` (an :class:`~repik.errors.InputError`) with one
line ``source: key: problem``, the key written ``[path].kind`` or
``control[2].weights`` (controls count from 1), with the valid choices where they are
a finite set; errors of the constructors behind a key carry that key in front.

Results
-------
``results_dict()`` is ``{"repik_version", "experiment": the file as read,
"controls": {name: {"end_of_cycle": [[q per joint] per cycle], "drift": [‖q_end − q0‖
per cycle], "max_joint_speed", "effort", "excess_effort", "cycle_change",
"max_tracking_error", "feedback", "lbc_residual", "left_design_region_at_s", "limits",
"error", "stopped_at_s"}}}`` in plain JSON floats. ``max_joint_speed`` is the largest
``‖q̇‖`` over the first cycle; ``effort`` (``∮‖q̇‖² dt``), ``excess_effort``
(``∮‖q̇ − G_d(q)ẋ‖² dt``, ``G_d`` of ``[compare]``; ``null`` for a cycle where ``G_d`` is
singular), ``cycle_change`` (``‖q_k − q_{k−1}‖``) and ``max_tracking_error`` are lists
with one value per completed cycle (:mod:`repik.simulation.measures`).
``feedback`` is the control's task-space gain ``K`` (1/s, 0 for open loop).
``lbc_residual`` is the numeric Lie bracket residual (eq. (4)) maximised over 64 random
points (seed 0) of the box ``q0 ± 0.1`` in every joint (``null`` if that box holds a
singular point); ``left_design_region_at_s`` is, for a designed inverse, the first
arclength where the joints leave its design region (``null`` if they never do, and for
every other inverse). A control that fails (a singularity, or an inverse undefined on
the way) does not stop the others: its ``error`` is the one-line message and
``stopped_at_s`` the arclength of the stop, its other values ``null``.
``limits`` is ``{"first_violation", "stopped_by", "min_position_margin",
"max_velocity_ratio"}`` (:class:`~repik.simulation.watch.LimitReport`): the first
crossing of a position or speed limit, ``null`` or ``{"cycle" (from 1), "time_s", "s"
(arclength summed over cycles), "joint" (the arm's joint name), "bound" ("lower" |
"upper"), "kind" ("position" | "velocity")}``; the position-limit crossing the run
stopped at, in the same form (``null`` if it did not stop); the smallest signed
distance to a position limit over the run (negative beyond one)
(``null`` without position limits); and the largest ``|q̇ᵢ| / v_max,i`` (``null``
without speed limits).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from repik._lazy import exports

if TYPE_CHECKING:
    from repik.experiment.controls import ControlSpec
    from repik.experiment.fields import ExperimentError
    from repik.experiment.inverse_keys import PARAMETERS
    from repik.experiment.run import (
        LBC_HALF_WIDTH,
        LBC_SAMPLES,
        LBC_SEED,
        ControlResult,
        ExperimentResult,
        lbc_region,
        run_experiment,
    )
    from repik.experiment.sections import Integrator
    from repik.experiment.spec import Experiment, load_experiment, parse_experiment

__all__ = [
    "LBC_HALF_WIDTH",
    "LBC_SAMPLES",
    "LBC_SEED",
    "PARAMETERS",
    "ControlResult",
    "ControlSpec",
    "Experiment",
    "ExperimentError",
    "ExperimentResult",
    "Integrator",
    "lbc_region",
    "load_experiment",
    "parse_experiment",
    "run_experiment",
]

# Each public name's module, imported on first use (repik._lazy).
__getattr__, __dir__ = exports(
    __name__,
    {
        "ControlSpec": "repik.experiment.controls",
        "ExperimentError": "repik.experiment.fields",
        "PARAMETERS": "repik.experiment.inverse_keys",
        "LBC_HALF_WIDTH": "repik.experiment.run",
        "LBC_SAMPLES": "repik.experiment.run",
        "LBC_SEED": "repik.experiment.run",
        "ControlResult": "repik.experiment.run",
        "ExperimentResult": "repik.experiment.run",
        "lbc_region": "repik.experiment.run",
        "run_experiment": "repik.experiment.run",
        "Integrator": "repik.experiment.sections",
        "Experiment": "repik.experiment.spec",
        "load_experiment": "repik.experiment.spec",
        "parse_experiment": "repik.experiment.spec",
    },
)
