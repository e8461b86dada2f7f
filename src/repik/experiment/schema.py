"""The annotated schemas of the input files, and a minimal example of each.

:func:`schema_text` gives the file behind ``repik schema KIND``: every key of an
experiment (``run``; ``drift`` reads the same files), design or check file with its
type, default and unit, alternatives as comments. Each schema is itself a valid file of
its kind, and :data:`MINIMAL` holds the smallest valid file of each, shown by the
commands' ``--help``; the tests parse both and hold the schemas to every key the
parsers accept.
"""

from __future__ import annotations

from importlib.resources import files

from repik.errors import UnknownNameError

KINDS = ("run", "drift", "design", "check")
DRIFT_NOTE = """\
# `repik drift` reads the experiment files of `repik run` (below). It integrates every
# start with a fixed-step method: give [integrator] method = "rk4" or "rk8" and
# steps_per_cycle, or the default, rk4 at 1000 steps per cycle, is used. The starts,
# their box and the mode are options of the command (repik drift --help).

"""
MINIMAL = {
    "run": """\
[robot]
kind = "planar"
joints = "RRR"
lengths = [1.0, 1.0, 1.0]

[start]
q = [0.2, 1.0, 0.8]

[path]
kind = "circle"
center_offset = [-0.33, -0.34]

[[control]]
name = "pinv"
inverse = "pseudoinverse"
""",
    "design": """\
[robot]
kind = "ppr"

[region]
lower = [0.0, 0.0, -0.26]
upper = [0.0, 0.0, 0.26]

[[basis]]
kind = "linear"

[[basis]]
kind = "polynomial"
joints = ["q3"]
degree = 5
""",
    "check": """\
[robot]
kind = "ppr"

[region]
lower = [0.0, 0.0, -0.26]
upper = [1.0, 1.0, 0.26]

[inverse]
inverse = "pseudoinverse"
""",
}
MINIMAL["drift"] = MINIMAL["run"]


def schema_text(kind: str) -> str:
    """The annotated schema of ``kind`` (one of :data:`KINDS`), as TOML text."""
    if kind not in KINDS:
        raise UnknownNameError("schema", kind, KINDS)
    name = "run" if kind == "drift" else kind
    text = (files("repik.experiment") / "schemas" / f"{name}.toml").read_text(encoding="utf-8")
    return DRIFT_NOTE + text if kind == "drift" else text
