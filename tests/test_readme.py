"""The README's names against the code: every ``repik.…`` name it mentions resolves,
every keyword it passes in an inline call is a parameter of the function it names, and
its experiment and design files are valid (the experiment being the example file whose
numbers it quotes).

(The README's Python blocks are executed, with their printed numbers checked, in
``tests/test_api.py``.)
"""

from __future__ import annotations

import importlib
import inspect
import re
import tomllib
from pathlib import Path
from typing import Any

import repik
from repik.experiment.design_file import DesignSpec, parse_design_spec
from repik.experiment.design_store import LoadedDesign
from repik.experiment.spec import parse_experiment

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
PROSE = re.sub(r"```.*?```", "", README, flags=re.S)  # inline code only, no blocks
SPANS = re.findall(r"`([^`]+)`", PROSE)


def resolve(dotted: str) -> Any:
    """The object a dotted ``repik.…`` name denotes: its longest importable module
    prefix, then attributes. Raises ``AttributeError`` or ``ImportError`` if none."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attribute in parts[i:]:
            obj = getattr(obj, attribute)
        return obj
    raise ImportError(dotted)


def test_every_repik_name_in_the_readme_resolves() -> None:
    names = sorted(set(re.findall(r"repik(?:\.[A-Za-z_]\w*)+", README)))
    assert len(names) > 20  # the README names the API it documents
    missing = []
    for name in names:
        try:
            resolve(name)
        except (AttributeError, ImportError):
            missing.append(name)
    assert not missing, f"the README names what repik does not have: {missing}"


def callee(head: str) -> Any:
    """The function an inline call's head names: ``repik.x.y``, a name exported by
    ``repik`` (or ``repik.inverses``), or ``arm.method`` of a ``Manipulator``."""
    if head.startswith("repik."):
        return resolve(head)
    if head.startswith("arm."):
        return getattr(repik.Manipulator, head.removeprefix("arm."))
    for module in (repik, repik.inverses):
        if hasattr(module, head):
            return getattr(module, head)
    raise AssertionError(f"the README calls {head}(…), which repik does not export")


def test_every_keyword_the_readme_passes_is_a_parameter() -> None:
    calls = [
        (m.group(1), m.group(2))
        for span in SPANS
        if (m := re.fullmatch(r"([A-Za-z_][\w.]*)\((.*)\)", span, flags=re.S))
        and re.search(r"\b\w+=", m.group(2))
    ]
    assert len(calls) >= 5  # simulate, integrate_batch, for_arm (twice), dh_chain, …
    wrong = []
    for head, arguments in calls:
        parameters = inspect.signature(callee(head)).parameters
        keywords = re.findall(r"\b(\w+)=", arguments)
        wrong += [f"{head}({kw}=)" for kw in keywords if kw not in parameters]
    assert not wrong, f"keywords the README passes that the functions do not take: {wrong}"


def test_the_readme_api_names_it_describes_in_words() -> None:
    """Attributes and fields the README names without a ``repik.`` prefix."""
    assert "inverse" in LoadedDesign.__dataclass_fields__  # "a `LoadedDesign` whose `.inverse`"
    for attribute in ("position_limits", "velocity_limits", "with_limits", "jacobian"):
        assert hasattr(repik.Manipulator, attribute), attribute
    assert set(repik.simulation.LimitReport.__dataclass_fields__) == {
        "first_violation",
        "stopped_by",
        "min_position_margin",
        "max_velocity_ratio",
    }  # the README's `"limits"` JSON example, key for key
    assert "InputError" in dir(repik.errors)


TOML_BLOCKS = re.findall(r"```toml\n(.*?)```", README, flags=re.S)


def test_the_readme_experiment_file_is_the_example_it_reports_on() -> None:
    """The README's first TOML block is ``examples/three_link_circle.toml`` key for key
    (the drifts it quotes are that file's), and it is a valid experiment."""
    shown = tomllib.loads(TOML_BLOCKS[0])
    example = Path(__file__).resolve().parents[1] / "examples" / "three_link_circle.toml"
    assert shown == tomllib.loads(example.read_text(encoding="utf-8"))
    assert [c.name for c in parse_experiment(shown, "README.md").controls] == [
        "pinv",
        "wpinv",
        "keep-orientation",
    ]


def test_the_readme_design_file_is_valid() -> None:
    (block,) = [b for b in TOML_BLOCKS if "[margin]" in b and "[[basis]]" in b]
    assert isinstance(parse_design_spec(tomllib.loads(block), "README.md"), DesignSpec)
