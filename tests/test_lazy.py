"""Lazy package exports (repik._lazy): every public name resolves to its defining
module's object, and the CLI starts without the heavy libraries."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "repik"
LAZY = ["", "design", "experiment", "inverses", "manipulators", "simulation"]


def type_checking_imports(package: str) -> dict[str, str]:
    """``{name: module}`` of the ``if TYPE_CHECKING:`` imports of ``package``'s
    ``__init__``, read from its source (what a type checker sees)."""
    init = PACKAGE.joinpath(*package.split(".")[1:], "__init__.py")
    found: dict[str, str] = {}
    for node in ast.parse(init.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            for item in node.body:
                assert isinstance(item, ast.ImportFrom) and item.module is not None
                found.update({a.asname or a.name: item.module for a in item.names})
    return found


@pytest.mark.parametrize("sub", LAZY)
def test_every_public_name_is_its_modules_object(sub: str) -> None:
    package = "repik" + (f".{sub}" if sub else "")
    module = importlib.import_module(package)
    imports = type_checking_imports(package)
    assert imports, package
    assert set(imports) <= set(module.__all__)
    for name in module.__all__:
        value = getattr(module, name)
        if name in imports:
            assert value is getattr(importlib.import_module(imports[name]), name), name
    assert set(module.__all__) <= set(dir(module))
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        module.not_a_name  # noqa: B018


def test_names_that_are_also_submodules_stay_the_objects() -> None:
    from repik.simulation import simulate

    simulate_module = importlib.import_module("repik.simulation.simulate")
    assert callable(simulate) and simulate is simulate_module.simulate


def test_subpackages_are_attributes_of_the_package() -> None:
    code = "import repik; print(repik.simulation.integrate_batch.__module__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "repik.simulation.batch"


def test_the_cli_starts_without_the_heavy_libraries() -> None:
    code = (
        "import sys, repik, repik.cli; repik.cli.build_parser(); "
        "print(' '.join(m for m in ('sympy', 'scipy', 'matplotlib', 'numba', "
        "'repik.experiment.drift', 'repik.design.engine') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
