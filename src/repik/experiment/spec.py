"""An experiment file parsed into built objects: :func:`load_experiment`, :func:`parse_experiment`.

Parsing validates everything and builds the manipulator, the path and every inverse,
so a file that parses runs (unless a control meets a singularity on the way).
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from repik._validation import FloatArray, count
from repik.errors import InputError
from repik.experiment.controls import ControlSpec, read_compare, read_controls
from repik.experiment.fields import Table, nesting_guarded, plain, read_toml
from repik.experiment.robots import read_robot
from repik.experiment.sections import (
    Integrator,
    read_integrator,
    read_limit_policy,
    read_path,
    read_start,
)
from repik.inverses.base import GeneralizedInverse
from repik.limits import MAX_CYCLES
from repik.manipulators.base import Manipulator
from repik.simulation.paths import Path

SECTIONS = ("robot", "start", "path", "integrator", "limits", "compare", "control")


@dataclass(frozen=True, eq=False)
class Experiment:
    """A validated experiment: the file as read (``raw``) and the objects built from it."""

    raw: dict[str, Any]  # the file as read, plain dicts and lists (for the results file)
    manipulator: Manipulator
    q0: FloatArray  # (n,)
    path: Path
    speed: float  # m/s
    cycles: int
    integrator: Integrator
    controls: tuple[ControlSpec, ...]
    source: str = "<dict>"
    notes: tuple[str, ...] = ()  # what parsing adjusted (a centre projected onto its plane)
    stop_at_limit: bool = True  # [limits] stop: a control's run ends at a position limit
    desired: GeneralizedInverse | None = None  # [compare] desired: G_d of the excess
    # effort (repik.simulation.measures); None for the pseudoinverse

    def __post_init__(self) -> None:
        self.q0.setflags(write=False)

    def control(self, name: str) -> ControlSpec:
        """The control called ``name``."""
        for control in self.controls:
            if control.name == name:
                return control
        names = ", ".join(c.name for c in self.controls)
        raise InputError(f"no control named {name!r}; valid choices: {names}")

    def with_cycles(self, cycles: int) -> Experiment:
        """The same experiment over ``cycles`` cycles, ``raw["path"]["cycles"]`` to match."""
        cycles = count(cycles, "cycles", 1, MAX_CYCLES)
        raw = plain(self.raw)
        raw["path"]["cycles"] = cycles
        return replace(self, raw=raw, cycles=cycles)


def load_experiment(path: str | os.PathLike[str]) -> Experiment:
    """Read and validate the TOML experiment file ``path``; see :mod:`repik.experiment`."""
    data, source, folder = read_toml(path)
    return parse_experiment(data, source, folder=folder)


@nesting_guarded
def parse_experiment(
    data: Mapping[str, Any],
    source: str = "<dict>",
    *,
    folder: str | os.PathLike[str] | None = None,
) -> Experiment:
    """Validate the experiment ``data`` (a parsed TOML document) and build its objects.

    Files the experiment names (a URDF ``file``) are relative to ``folder``, the TOML
    file's folder for :func:`load_experiment`; ``None`` means the working directory.
    """
    root = Table(data, "", source)
    root.only(SECTIONS)
    where = None if folder is None else pathlib.Path(folder)
    arm = read_robot(root.table("robot"), where)
    q0 = read_start(root.table("start"), arm)
    notes: list[str] = []
    path, speed, cycles = read_path(root.table("path"), arm, q0, notes, where)
    integrator = (
        read_integrator(root.table("integrator"), path.n_pieces)
        if "integrator" in root
        else Integrator()
    )
    stop = read_limit_policy(root.table("limits")) if "limits" in root else True
    controls = read_controls(root, arm, q0, where)
    desired = read_compare(root.table("compare"), arm, q0, where) if "compare" in root else None
    if integrator.fixed_step:
        for table, control in zip(root.tables("control"), controls, strict=True):
            if control.feedback:
                raise table.error(
                    "feedback",
                    f"task-space feedback needs an adaptive [integrator] method, not "
                    f"{integrator.method!r}",
                )
    return Experiment(
        plain(data),
        arm,
        q0,
        path,
        speed,
        cycles,
        integrator,
        controls,
        source,
        tuple(notes),
        stop,
        desired,
    )
