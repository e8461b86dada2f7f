"""What ``repik export FILE`` exports: a control of an experiment file, or a design.json.

:func:`load_control` reads ``FILE`` as ``repik run`` or ``repik check`` would (a
``design.json`` when it ends in ``.json``, else a TOML experiment) and returns the
inverse with its :class:`~repik.export.header.Provenance`. A design file's certified
margin and checksum go into the header. :func:`load_task` gives the text of
``P_task.h`` (``--task``, :mod:`repik.export.task`) of an experiment file.
"""

from __future__ import annotations

import os

from repik.errors import InputError
from repik.experiment import load_experiment
from repik.experiment.design_store import load_design
from repik.export.header import Provenance
from repik.export.task import task_header
from repik.inverses.base import GeneralizedInverse


def load_control(
    file: str | os.PathLike[str], control: str | None
) -> tuple[GeneralizedInverse, Provenance]:
    """The inverse of control ``control`` of the experiment ``file``, or of the design in
    ``file`` (a ``.json``; ``control`` must then be ``None``)."""
    source = os.fspath(file)
    if source.endswith(".json"):
        if control is not None:
            raise InputError(
                f"--control {control!r}: {source} is a design file, which holds one control; "
                "leave --control out"
            )
        design = load_design(source)
        certified = design.document.get("margin")
        value = float(certified) if isinstance(certified, int | float) else None
        sha = str(design.document.get("sha256"))
        return design.inverse, Provenance(source, None, value, sha)
    experiment = load_experiment(source)
    if control is None:
        if len(experiment.controls) != 1:
            names = ", ".join(c.name for c in experiment.controls)
            raise InputError(f"{source} has several controls: choose one with --control ({names})")
        control = experiment.controls[0].name
    return experiment.control(control).inverse, Provenance(source, control)


def load_task(file: str | os.PathLike[str], prefix: str) -> str:
    """The text of ``{prefix}_task.h`` for the experiment ``file`` (not a design file,
    which holds no task)."""
    source = os.fspath(file)
    if source.endswith(".json"):
        raise InputError(
            f"--task: {source} is a design file, which holds no task; export the task "
            "from the experiment file"
        )
    return task_header(load_experiment(source), prefix)
