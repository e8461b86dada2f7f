"""The layout of ``repik.design``: its modules import one another without a circle and
use only each other's public names.

Read from the source with :mod:`ast`: every ``from repik.design.X import …`` counts,
those under ``TYPE_CHECKING`` and inside functions too. The manipulators' and
inverses' kernel methods (``_jacobian``, ``_fk``, ``_jacobian_derivative``,
``_evaluate``) are a documented interface and are not counted as reach-ins.
"""

from __future__ import annotations

import ast
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

import repik.design

PACKAGE = Path(repik.design.__file__).parent
KERNEL = {"_jacobian", "_fk", "_jacobian_derivative", "_evaluate"}


def modules() -> dict[str, ast.Module]:
    return {path.stem: ast.parse(path.read_text()) for path in sorted(PACKAGE.glob("*.py"))}


def imports_from_repik(tree: ast.Module) -> list[ast.ImportFrom]:
    return [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("repik")
    ]


def test_the_design_modules_import_one_another_without_a_circle() -> None:
    graph = {
        name: {
            node.module.split(".")[2]
            for node in imports_from_repik(tree)
            if node.module and node.module.startswith("repik.design.")
        }
        - {name}
        for name, tree in modules().items()
    }
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError as error:
        raise AssertionError(f"an import circle in repik.design: {error.args[1]}") from None


def test_no_design_module_imports_a_private_name() -> None:
    private = [
        f"{name}: from {node.module} import {alias.name}"
        for name, tree in modules().items()
        for node in imports_from_repik(tree)
        for alias in node.names
        if alias.name.startswith("_")
    ]
    assert not private


def test_no_design_module_reads_another_objects_private_attribute() -> None:
    reach_ins = [
        f"{name}.py:{node.lineno}: {ast.unparse(node)}"
        for name, tree in modules().items()
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and node.attr.startswith("_")
        and not node.attr.startswith("__")
        and node.attr not in KERNEL
        and not (isinstance(node.value, ast.Name) and node.value.id in {"self", "cls"})
    ]
    assert not reach_ins
