"""Fuzzing the inputs: every generated document, expression, URDF tree, design file and
starts file is accepted or refused with exactly one line, within a time guard; through
the CLI a refusal is exit 2 with one line on stderr and nothing written.

Documents are mutations of the examples (keys deleted, values replaced by values of
any type and size, unknown keys, deep nesting); the time guard (``signal.alarm``) turns
a hang into a failure, it measures nothing.
"""

from __future__ import annotations

import copy
import io
import json
import signal
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from repik.cli import main
from repik.errors import RepikError
from repik.experiment.check import parse_check
from repik.experiment.design_file import parse_design_spec
from repik.experiment.design_store import load_design
from repik.experiment.drift import load_starts
from repik.experiment.spec import parse_experiment
from repik.expressions import parse_expression
from repik.manipulators.urdf import load_urdf

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {
    name: tomllib.loads((ROOT / "examples" / f"{name}.toml").read_text(encoding="utf-8"))
    for name in ("three_link_circle", "ppr_square", "panda_circle", "ppr_design", "ppr_check")
}
PARSERS: dict[str, Callable[..., object]] = {
    "three_link_circle": parse_experiment,
    "ppr_square": parse_experiment,
    "panda_circle": parse_experiment,
    "ppr_design": parse_design_spec,
    "ppr_check": parse_check,
}
GUARD_S = 60  # a hang guard, far above any single case (most take milliseconds)
FUZZ = settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@contextmanager
def hang_guard(seconds: int = GUARD_S) -> Iterator[None]:
    """Fail instead of hanging: SIGALRM raises after ``seconds``."""

    def expire(signum: int, frame: object) -> None:
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def one_line(exc: BaseException) -> None:
    text = str(exc)
    assert text and "\n" not in text and "Traceback" not in text, repr(text)


# --- values and mutations ------------------------------------------------------------

SCALARS = st.one_of(
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.booleans(),
    st.text(max_size=20),
    st.sampled_from(
        [
            "q1",
            "sin(q1)*q2",
            "q9",
            "__import__('os')",
            "1/0",
            "pseudoinverse",
            "circle",
            "polygon",
            "rk4",
            "RRR",
            "ppr",
            "urdf",
            "ccw",
        ]
    ),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.text(min_size=1, max_size=8), inner, max_size=3),
    ),
    max_leaves=12,
)


def paths(document: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path into the nested dicts and lists of ``document``."""
    out = [prefix] if prefix else []
    if isinstance(document, dict):
        for key, value in document.items():
            out += paths(value, (*prefix, key))
    elif isinstance(document, list):
        for index, value in enumerate(document):
            out += paths(value, (*prefix, index))
    return out


@st.composite
def mutated(draw: st.DrawFn, name: str) -> dict[str, Any]:
    """The example ``name`` with one to three mutations."""
    document = copy.deepcopy(EXAMPLES[name])
    for _ in range(draw(st.integers(1, 3))):
        where = paths(document)
        path = draw(st.sampled_from(where)) if where else ()
        *head, last = path or ("robot",)
        parent = document
        for key in head:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "delete", "unknown", "nest"]))
        if action == "replace":
            parent[last] = draw(VALUES)
        elif action == "delete" and isinstance(parent, dict):
            del parent[last]
        elif action == "unknown" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(VALUES)
        else:
            depth = draw(st.integers(1, 200))
            value = parent[last]
            for _ in range(depth):
                value = [value]
            parent[last] = value
    return document


# --- the parsers ---------------------------------------------------------------------


@pytest.mark.parametrize("name", list(EXAMPLES))
@FUZZ
@given(data=st.data())
def test_mutated_documents_are_accepted_or_refused_in_one_line(name: str, data: Any) -> None:
    document = data.draw(mutated(name))
    with hang_guard():
        try:
            PARSERS[name](document, f"{name}.toml", folder=ROOT / "examples")
        except RepikError as exc:
            one_line(exc)


GRAMMAR = st.lists(
    st.sampled_from(
        [
            "q1",
            "q2",
            "q3",
            "q7",
            "pi",
            "e",
            "1",
            "0",
            "2.5",
            "1e308",
            "+",
            "-",
            "*",
            "/",
            "**",
            "(",
            ")",
            "sin",
            "cos",
            "sqrt",
            "log",
            "abs",
            "exp",
            "asin",
            ",",
            " ",
            "x",
            "lambda",
            ".",
            "[",
            "]",
            "__",
        ]
    ),
    max_size=40,
).map("".join)


@settings(max_examples=300, deadline=None)
@given(st.one_of(GRAMMAR, st.text(max_size=60)))
def test_random_expressions_parse_or_are_refused_in_one_line(text: str) -> None:
    with hang_guard():
        try:
            parse_expression(text, 3)
        except RepikError as exc:
            one_line(exc)


@st.composite
def urdf_trees(draw: st.DrawFn) -> tuple[str, str, str]:
    """A random tree of links (deep, wide or degenerate), its text, a base and a tip."""
    size = draw(st.integers(1, 80))
    parents = [draw(st.integers(0, max(0, k - 1))) for k in range(1, size)]
    kinds = ["revolute", "prismatic", "continuous", "fixed", "floating", "planar", "bogus"]
    links = "".join(f'<link name="l{k}"/>' for k in range(size))
    joints = []
    for k, parent in enumerate(parents, start=1):
        kind = draw(st.sampled_from(kinds))
        axis = draw(st.sampled_from(["0 0 1", "1 0 0", "0 0 0", "nan 0 1", "1 2", "a b c"]))
        xyz = draw(st.sampled_from(["0 0 0.1", "0.1 0 0", "1e308 0 0", "0 0"]))
        mimic = '<mimic joint="j1"/>' if draw(st.booleans()) and k > 1 else ""
        joints.append(
            f'<joint name="j{k}" type="{kind}"><parent link="l{parent}"/><child link="l{k}"/>'
            f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>{mimic}'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        )
    if draw(st.booleans()) and size > 2:  # a duplicate or a cycle
        joints.append(
            f'<joint name="j1" type="fixed"><parent link="l{size - 1}"/><child link="l0"/></joint>'
        )
    text = f'<robot name="fuzz">{links}{"".join(joints)}</robot>'
    base = draw(st.sampled_from(["l0", f"l{size // 2}", "nowhere"]))
    tip = draw(st.sampled_from([f"l{size - 1}", "l0", "nowhere"]))
    return text, base, tip


@FUZZ
@given(urdf_trees(), st.sampled_from(["pose", "position", ["x", "z"], "nonsense"]))
def test_random_urdf_trees_load_or_are_refused_in_one_line(
    tree: tuple[str, str, str], task: Any
) -> None:
    text, base, tip = tree
    with hang_guard():
        try:
            chain = load_urdf(text, base=base, tip=tip, task=task)
        except RepikError as exc:
            one_line(exc)
        else:
            assert np.all(np.isfinite(chain.fk(np.zeros(chain.n))))


@pytest.fixture(scope="module")
def design_json(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """A small real design.json (PPR, linear basis)."""
    out = tmp_path_factory.mktemp("fuzz-design")
    text = tomli_w.dumps(
        {
            "robot": {"kind": "ppr"},
            "region": {"lower": [0, 0, -0.2], "upper": [1, 1, 0.2]},
            "basis": [{"kind": "linear"}],
            "quadrature": {"points": 4},
            "verify": {"simulate": False, "baselines": False},
            "figures": {"sweep": False},
        }
    )
    (out / "d.toml").write_text(text, encoding="utf-8")
    assert main(["design", str(out / "d.toml"), "--out", str(out / "o"), "--quiet"]) == 0
    return (out / "o" / "design.json").read_bytes()


@FUZZ
@given(data=st.data())
def test_mutated_design_files_are_refused_in_one_line(
    design_json: bytes, tmp_path_factory: pytest.TempPathFactory, data: Any
) -> None:
    document = json.loads(design_json)
    kind = data.draw(st.sampled_from(["bytes", "value", "nest", "truncate"]))
    if kind == "bytes":
        raw = bytearray(design_json)
        for _ in range(data.draw(st.integers(1, 8))):
            raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
        payload = bytes(raw)
    elif kind == "value":
        where = paths(document)
        *head, last = data.draw(st.sampled_from(where))
        parent = document
        for key in head:
            parent = parent[key]
        parent[last] = data.draw(VALUES)
        payload = json.dumps(document, default=str).encode()
    elif kind == "nest":
        depth = data.draw(st.integers(1, 100_000))
        payload = ("[" * depth + "]" * depth).encode()
    else:
        payload = design_json[: data.draw(st.integers(0, len(design_json) - 1))]
    path = tmp_path_factory.mktemp("fuzz") / "design.json"
    path.write_bytes(payload)
    with hang_guard():
        try:
            load_design(path)
        except RepikError as exc:
            one_line(exc)
        else:  # only an unchanged document may load
            assert json.loads(payload) == json.loads(design_json)


@FUZZ
@given(data=st.data())
def test_random_starts_files_load_or_are_refused_in_one_line(
    tmp_path_factory: pytest.TempPathFactory, data: Any
) -> None:
    folder = tmp_path_factory.mktemp("starts")
    kind = data.draw(st.sampled_from(["npy", "csv", "bytes"]))
    if kind == "npy":
        dtype = data.draw(st.sampled_from(["f8", "f4", "i8", "c16", "U3", "bool", "f8,f8"]))
        shape = tuple(data.draw(st.lists(st.integers(0, 5), min_size=0, max_size=3)))
        buffer = io.BytesIO()
        np.save(buffer, np.zeros(shape, dtype=dtype), allow_pickle=False)
        raw = buffer.getvalue()
        if data.draw(st.booleans()):  # a header that claims far more rows than it holds
            raw = raw.replace(str(shape).encode(), b"(100000000000, 3)", 1)
        path = folder / "s.npy"
    elif kind == "csv":
        rows = data.draw(st.lists(st.lists(SCALARS.map(str), max_size=4), max_size=6))
        raw = "\n".join(",".join(row) for row in rows).encode()
        path = folder / "s.csv"
    else:
        raw = data.draw(st.binary(max_size=300))
        path = folder / data.draw(st.sampled_from(["s.npy", "s.csv"]))
    path.write_bytes(raw)
    with hang_guard():
        try:
            starts = load_starts(path, 3)
        except RepikError as exc:
            one_line(exc)
        else:
            assert starts.ndim == 2 and starts.shape[1] == 3 and np.all(np.isfinite(starts))


# --- through the CLI -----------------------------------------------------------------

COMMANDS = {
    "three_link_circle": "run",
    "ppr_square": "run",
    "ppr_design": "design",
    "ppr_check": "check",
}


@pytest.mark.parametrize("name", list(COMMANDS))
@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_refused_documents_through_the_cli_are_exit_2_one_line_nothing_written(
    name: str, data: Any, tmp_path_factory: pytest.TempPathFactory, capsys: Any
) -> None:
    document = data.draw(mutated(name))
    try:
        PARSERS[name](document, "x.toml", folder=ROOT / "examples")
    except RepikError:
        pass
    except Exception:  # the parser test reports it
        return
    else:
        return  # accepted documents are the parser test's; here only refusals
    folder = tmp_path_factory.mktemp("cli")
    try:
        text = tomli_w.dumps(document)
    except (TypeError, ValueError, RecursionError):  # not writable as TOML (None, depth, …)
        return
    (folder / "x.toml").write_text(text, encoding="utf-8")
    capsys.readouterr()
    with hang_guard():
        status = main([COMMANDS[name], str(folder / "x.toml"), "--out", str(folder / "o")])
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not (folder / "o").exists()


@pytest.mark.parametrize("value", [-(2**63) - 1, -(2**64), 10**400])
def test_an_integer_beyond_float64_or_int64_is_refused_in_one_line(value: int) -> None:
    """Found by the fuzz suite: ``rtol = -2⁶³ − 1`` reached ``np.isfinite`` as an int."""
    document = copy.deepcopy(EXAMPLES["three_link_circle"])
    document["integrator"]["rtol"] = value
    with pytest.raises(RepikError, match=r"integrator\]\.rtol: must be a positive finite"):
        parse_experiment(document, "x.toml", folder=ROOT / "examples")
