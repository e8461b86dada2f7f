"""``repik inspect``: what an experiment file builds, before anything is simulated.

:func:`inspect_table` names the arm and its task, the start ``q0`` and ``f(q0)``, the
conditioning of ``J`` there (``σ_min`` and ``σ_min/σ_max``), the joint limits (and
whether ``q0`` is inside them), the path with its closed length and the time a cycle
takes, the integrator, and each control's margin at ``q0`` (and its task-space
feedback gain, where it has one).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from repik.experiment.robots import joint_limits
from repik.inverses.base import kinematic_margin

if TYPE_CHECKING:
    from repik.experiment.spec import Experiment


def inspect_table(experiment: Experiment) -> str:
    """The summary of the module docstring, as text."""
    arm, q0 = experiment.manipulator, experiment.q0
    J = arm.jacobian(q0)
    sigma = np.linalg.svd(J, compute_uv=False)
    pairs = zip(arm.joint_names, arm.joint_kinds, strict=True)
    joints = ", ".join(f"{name} ({kind})" for name, kind in pairs)
    lines = [
        f"{arm.name}: n = {arm.n}, m = {arm.m}, r = {arm.r}; joints {joints}",
        f"task ({', '.join(arm.task_names)}); the first {arm.position_dim} are positions (m)",
        f"q0    = {_vector(q0)}",
        f"f(q0) = {_vector(arm.fk(q0))}",
        f"J at q0: σ_min = {sigma[-1]:.4g}, σ_min/σ_max = {float(kinematic_margin(J)):.4g}",
    ]
    limits = joint_limits(arm)
    if limits:
        outside = [name for (name, lo, hi), q in zip(limits, q0, strict=True) if not lo <= q <= hi]
        lines.append(
            "joint limits: " + ", ".join(f"{n} ∈ [{lo:.4g}, {hi:.4g}]" for n, lo, hi in limits)
        )
        if outside:
            lines.append(f"WARNING: q0 is outside the limits of {', '.join(outside)}")
    else:
        lines.append("joint limits: none")
    speeds = arm.velocity_limits
    if speeds is not None:
        pairs = zip(arm.joint_names, speeds, strict=True)
        lines.append("speed limits: " + ", ".join(f"{n} ≤ {v:.4g}" for n, v in pairs))
    path, speed = experiment.path, experiment.speed
    lines += [
        f"path: {path!r}, closed, {path.length:.6g} m long; {speed:g} m/s, "
        f"{path.length / speed:.4g} s a cycle, {experiment.cycles} cycle(s)",
        f"integrator: {_integrator(experiment)}",
        "at a position limit: "
        + ("each control stops ([limits] stop = true)" if experiment.stop_at_limit else "run on"),
        "controls (margin at q0: 0 where G does not exist):",
    ]
    for control in experiment.controls:
        margin = float(control.inverse.margin(q0))
        gain = f", feedback {control.feedback:g} 1/s" if control.feedback else ""
        lines.append(f"  {control.name:<20} {control.inverse.name:<24} margin {margin:.4g}{gain}")
    lines += [f"note: {note}" for note in experiment.notes]
    return "\n".join(lines)


def _integrator(experiment: Experiment) -> str:
    settings = experiment.integrator
    if settings.fixed_step:
        return f"{settings.method}, {settings.steps_per_cycle} fixed steps per cycle"
    return f"{settings.method}, rtol = {settings.rtol:g}, atol = {settings.atol:g}"


def _vector(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"
