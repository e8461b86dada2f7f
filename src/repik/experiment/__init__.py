"""Experiment files: one TOML file describes a robot, a start, a cyclic path and the controls.

:func:`load_experiment` (or :func:`parse_experiment` for an already parsed mapping)
validates the whole file and builds every object; :func:`run_experiment` simulates
each control and returns an :class:`ExperimentResult` whose
:meth:`~ExperimentResult.results_dict` is the JSON results file.

Schema
------
Every key not listed is an error; so are wrong types and lengths. Units: m, rad, s.

``[robot]`` (required)
    ``kind``: ``"planar"`` or ``"ppr"``. ``"ppr"`` is the paper's arm (eqs. (17)–(18))
    and takes no other key. ``"planar"`` takes

    - ``joints`` (string, required): one letter per joint, ``R`` (revolute) or ``P``
      (prismatic);
    - ``lengths`` (n numbers ≥ 0, required): link lengths in m;
    - ``offsets`` (n numbers, default zeros): fixed heading offsets in rad;
    - ``task`` (``"position"`` for ``(x, y)``, default, or ``"pose"`` for ``(x, y, φ)``);
      the task must be redundant (more joints than task coordinates).

``[start]`` (required)
    ``q`` (n numbers, required): the start configuration, rad for R and m for P
    joints; ``J(q)`` must have full rank.

``[path]`` (required)
    ``kind``: ``"circle"`` or ``"polygon"``. The path starts and ends at the start
    point ``p₀``, the position part of ``f(q)``; a pose task holds ``φ`` at its start
    value.

    - circle: ``center`` (``[x, y]``, required, ≠ ``p₀``), the circle about it through
      ``p₀``; ``direction`` (``"ccw"``, default, or ``"cw"``).
    - polygon: ``vertices`` (list of ``[x, y]``, required): the corners after ``p₀``,
      not repeating it (the polygon closes back to ``p₀`` by itself); no zero-length
      edge, and ``p₀`` with the vertices must not all lie on one line.
    - ``start`` (``[x, y]``, optional): ``p₀`` written out as a check; it must equal
      the position part of ``f(q)`` within 1e-9 m.
    - ``speed`` (number > 0, default 1.0): m/s along the path.
    - ``cycles`` (integer ≥ 1, default 1).

``[integrator]`` (optional)
    ``method`` (one of ``BDF, DOP853, LSODA, RK23, RK45, Radau``, default ``"DOP853"``),
    ``rtol`` and ``atol`` (numbers > 0, default 1e-12), passed to ``solve_ivp``.

``[[control]]`` (one or more)
    - ``name`` (string, required, unique): 1–64 letters, digits and ``_ . + -``,
      starting with a letter or digit;
    - ``inverse`` (required): ``"pseudoinverse"`` (no other key),
      ``"weighted_pseudoinverse"`` with ``weights`` (required: the n diagonal entries
      of ``W``, or the full symmetric positive definite n×n ``W``), or ``"augmented"``
      with exactly one of ``h`` (an expression in ``q1 … qn``, or a list of r of them
      for r redundant degrees; parsed by :mod:`repik.expressions`, never evaluated)
      or ``gradient`` (a constant ``∇h``: n numbers, or r lists of n);
    - the control must be regular at the start (no algorithmic singularity there).

Errors are :class:`ExperimentError` (an :class:`~repik.errors.InputError`) with one
line ``source: key: problem``, the key written ``[path].kind`` or
``control[2].weights`` (controls count from 1), with the valid choices where they are
a finite set; errors of the constructors behind a key carry that key in front.

Results
-------
``results_dict()`` is ``{"repik_version", "experiment": the file as read,
"controls": {name: {"end_of_cycle": [[q per joint] per cycle], "drift": [‖q_end − q0‖
per cycle], "max_joint_speed", "max_tracking_error", "lbc_residual"}}}`` in plain
JSON floats. ``lbc_residual`` is the numeric Lie bracket residual (eq. (4)) maximised
over 64 random points (seed 0) of the box ``q0 ± 0.1`` in every joint.
"""

from repik.experiment.controls import PARAMETERS, ControlSpec
from repik.experiment.fields import ExperimentError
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
