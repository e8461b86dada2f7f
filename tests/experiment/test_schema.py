"""``repik schema``: every annotated schema is a valid file of its kind, names every key
its parser accepts, and each command's ``--help`` shows a minimal file that parses."""

from __future__ import annotations

import re
import textwrap
import tomllib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

import repik.design.bases
from repik.cli import main
from repik.experiment import load_experiment, parse_experiment
from repik.experiment.check import CHECK_KEYS, load_check, parse_check
from repik.experiment.check import SECTIONS as CHECK_SECTIONS
from repik.experiment.design_file import SECTIONS as DESIGN_SECTIONS
from repik.experiment.design_file import load_design_spec, parse_design_spec
from repik.experiment.design_task_file import OBJECTIVE_KEYS, TASK_SECTIONS
from repik.experiment.design_tube_file import TUBE_KEYS, TUBE_QUADRATURE_KEYS
from repik.experiment.fields import Table
from repik.experiment.inverse_keys import PARAMETERS
from repik.experiment.robots import ROBOT_KEYS
from repik.experiment.schema import KINDS, MINIMAL, schema_text
from repik.experiment.sections import INTEGRATOR_KEYS, PATH_KEYS
from repik.experiment.spec import SECTIONS as RUN_SECTIONS

PARSERS: dict[str, Callable[[Any], Any]] = {
    "run": parse_experiment,
    "drift": parse_experiment,
    "design": parse_design_spec,
    "check": parse_check,
}


@contextmanager
def accepted_keys(monkeypatch: pytest.MonkeyPatch) -> Iterator[set[str]]:
    """Every key the parsers allow while the block runs (``Table.only`` and the basis
    families' own check)."""
    keys: set[str] = set()
    only, family_only = Table.only, repik.design.bases._only

    def recording(self: Table, allowed: Sequence[str], context: str = "") -> None:
        keys.update(allowed)
        only(self, allowed, context)

    def recording_family(family: dict[str, Any], allowed: Sequence[str], where: str) -> None:
        keys.update(allowed)
        family_only(family, allowed, where)

    monkeypatch.setattr(Table, "only", recording)
    monkeypatch.setattr(repik.design.bases, "_only", recording_family)
    yield keys


def documented(text: str) -> set[str]:
    """The keys written ``key =`` (or ``{ key = … }``) in ``text``, commented or not,
    and the section names."""
    keys = set(re.findall(r"(?:^|#|\{|,)\s*([A-Za-z_][A-Za-z0-9_]*)\s*=", text, re.MULTILINE))
    return keys | set(re.findall(r"^\[\[?([a-z_]+)\]\]?", text, re.MULTILINE))


def every_variant(kind: str) -> set[str]:
    """Keys of the variants a single valid file cannot all hold at once."""
    inverse = {key for keys in PARAMETERS.values() for key in keys} | {"name", "inverse"}
    robot = {key for keys in ROBOT_KEYS.values() for key in keys} - {"lock"}  # lock: a table
    if kind in ("run", "drift"):
        paths = {key for keys in PATH_KEYS.values() for key in keys}
        steps = {key for keys in INTEGRATOR_KEYS.values() for key in keys}
        return set(RUN_SECTIONS) | robot | paths | steps | inverse
    # design and check files take [robot] exactly as experiment files do, and say so
    if kind == "design":
        task = set(TASK_SECTIONS) | set(OBJECTIVE_KEYS) | {"radius", "proof_seconds"}
        tube = set(TUBE_KEYS) | set(TUBE_QUADRATURE_KEYS)
        return set(DESIGN_SECTIONS) | task | tube | (inverse - {"name", "file"})
    return set(CHECK_SECTIONS) | set(CHECK_KEYS) | inverse


@pytest.mark.parametrize("kind", KINDS)
def test_the_schema_is_a_valid_file_naming_every_key(
    kind: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    text = schema_text(kind)
    with accepted_keys(monkeypatch) as keys:
        PARSERS[kind](tomllib.loads(text))
    if kind in ("design", "check"):
        assert "exactly as in experiment files (repik schema run)" in text
        keys -= {key for keys in ROBOT_KEYS.values() for key in keys}
    missing = (keys | every_variant(kind)) - documented(text)
    assert not missing, f"repik schema {kind} leaves out {sorted(missing)}"


def test_the_completeness_check_sees_a_missing_key(monkeypatch: pytest.MonkeyPatch) -> None:
    text = schema_text("check").replace("seed = 0", "")
    assert "seed" in every_variant("check") - documented(text)


@pytest.mark.parametrize("kind", KINDS)
def test_help_shows_a_minimal_file_that_parses(
    kind: str, capsys: pytest.CaptureFixture[str]
) -> None:
    PARSERS[kind](tomllib.loads(MINIMAL[kind]))
    with pytest.raises(SystemExit) as exit_:
        main([kind, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert MINIMAL[kind] in out and f"repik schema {kind}" in out


@pytest.mark.parametrize("kind", KINDS)
def test_repik_schema_prints_it(kind: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema", kind]) == 0
    assert capsys.readouterr().out == schema_text(kind)


LOADERS: dict[str, Callable[[Path], Any]] = {
    "run": load_experiment,
    "drift": load_experiment,
    "design": load_design_spec,
    "check": load_check,
}


@pytest.mark.parametrize("kind", KINDS)
def test_the_file_in_help_loads_through_the_commands_loader(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        main([kind, "--help"])
    shown = capsys.readouterr().out.split(f"repik schema {kind}):\n", 1)[1]
    example = tmp_path / f"{kind}.toml"
    example.write_text(textwrap.dedent(shown), encoding="utf-8")  # as copied from a terminal
    assert tomllib.loads(example.read_text(encoding="utf-8"))  # a file, not an empty one
    LOADERS[kind](example)


def test_an_unknown_schema_is_one_line_naming_the_choices(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["schema", "runn"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1
    assert "'runn'" in captured.err and all(kind in captured.err for kind in KINDS)
