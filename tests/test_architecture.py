"""The package's shape: layers in the README's order, no import cycles, no private
names used across modules except a documented kernel interface.

The import graph is read from the source with :mod:`ast` (every ``import``, at module
level, inside functions and under ``TYPE_CHECKING``), so a function-local import that
hides a cycle, or a type-only import against the layer order, is caught as well.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = SRC / "repik"
FACADE = "repik"  # repik/__init__.py gathers the public API from every layer
# Private names of other libraries that have no public spelling.
FOREIGN_PRIVATE = {
    "_SubParsersAction": "argparse: the type add_subparsers() returns",
    "_exit": "os: how a forked child ends without running the parent's cleanup (repik._fork)",
}


@dataclass(frozen=True)
class Module:
    name: str  # dotted, e.g. repik.design.engine
    path: Path
    tree: ast.Module

    @property
    def is_package(self) -> bool:
        return self.path.name == "__init__.py"


@cache
def modules() -> dict[str, Module]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(SRC).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = Module(name, path, ast.parse(path.read_text(encoding="utf-8")))
    return found


def imported_from(module: Module, node: ast.ImportFrom) -> str:
    """The absolute module name an ``ImportFrom`` reads from."""
    if not node.level:
        return node.module or ""
    base = module.name.split(".")
    if not module.is_package:
        base = base[:-1]
    base = base[: len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


@cache
def edges() -> dict[str, frozenset[str]]:
    """Every repik module each module imports (a submodule where ``from P import m``
    names one)."""
    known = modules()
    graph: dict[str, frozenset[str]] = {}
    for name, module in known.items():
        targets: set[str] = set()
        for node in ast.walk(module.tree):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names if a.name.split(".")[0] == "repik"}
            elif isinstance(node, ast.ImportFrom):
                source = imported_from(module, node)
                if source.split(".")[0] != "repik":
                    continue
                for alias in node.names:
                    sub = f"{source}.{alias.name}"
                    targets.add(sub if sub in known else source)
        graph[name] = frozenset(targets - {name})
    return graph


def strongly_connected(graph: dict[str, frozenset[str]]) -> Iterator[list[str]]:
    """Tarjan's components of ``graph``, iteratively (no recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in graph:
                    continue
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                yield sorted(component)


def readme_layout() -> list[tuple[str, str]]:
    """``(head, description)`` for each entry of the README's ``src/repik/`` listing:
    ``head`` like ``design/`` or ``errors.py``."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Layout\n", 1)[1]
    block = section.split("```\n", 2)[1]
    lines = block.split("src/repik/\n", 1)[1].splitlines()
    entries: list[tuple[str, str]] = []
    for line in lines:
        if re.match(r"^\S", line):  # benchmarks/, examples/: outside the package
            break
        if re.match(r"^  \S", line):
            head, _, rest = line.strip().partition(" ")
            entries.append((head, rest))
        elif entries:
            entries[-1] = (entries[-1][0], entries[-1][1] + " " + line.strip())
    return entries


@cache
def layers() -> dict[str, int]:
    """The layer index of each top-level module or package (``repik.design``), from the
    README: a ``.py`` entry's description names further top-level modules of its layer."""
    index: dict[str, int] = {}
    for i, (head, description) in enumerate(readme_layout()):
        names = [head]
        if head.endswith(".py"):
            names += re.findall(r"\b(\w+\.py)\b", description)
        for name in names:
            index["repik." + name.removesuffix("/").removesuffix(".py")] = i
    return index


def layer_of(module: str) -> int | None:
    top = ".".join(module.split(".")[:2])
    return layers().get(top)


def test_the_readme_layout_lists_the_tree() -> None:
    tops = {
        ".".join(name.split(".")[:2]) for name in modules() if name != FACADE
    }  # every top-level module and package
    assert set(layers()) == tops
    for head, description in readme_layout():
        if head.endswith("/"):
            folder = PACKAGE / head
            for file in re.findall(r"\b(\w+\.py)\b", description):
                assert (folder / file).is_file(), f"README names {head}{file}, not in the tree"


def test_no_import_cycles() -> None:
    cycles = [c for c in strongly_connected(dict(edges())) if len(c) > 1]
    assert not cycles, f"import cycles: {cycles}"


def test_the_pipeline_has_a_cycle_detector_that_works() -> None:
    graph = {"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset({"a"}), "d": frozenset()}
    assert sorted(c for c in strongly_connected(graph) if len(c) > 1) == [["a", "b", "c"]]


def test_each_layer_imports_only_the_layers_above_it() -> None:
    against = []
    for source, targets in edges().items():
        if source == FACADE:
            continue
        here = layer_of(source)
        assert here is not None, source
        for target in targets:
            there = layer_of(target) if target != FACADE else None
            if there is None or there > here:
                against.append(f"{source} → {target}")
    assert not against, "imports against the README's layer order: " + "; ".join(against)


def kernel_sections() -> dict[str, set[str]]:
    """The names each module documents under a ``Kernel interface`` heading (in its
    own docstring or a class's)."""
    documented: dict[str, set[str]] = {}
    for name, module in modules().items():
        nodes = [module.tree, *(n for n in ast.walk(module.tree) if isinstance(n, ast.ClassDef))]
        for node in nodes:
            doc = ast.get_docstring(node) or ""
            if "Kernel interface" not in doc:
                continue
            section = doc.split("Kernel interface", 1)[1]
            section = re.split(r"\n\n(?=\S)", section, maxsplit=1)[0]
            documented.setdefault(name, set()).update(re.findall(r"``(_[A-Za-z]\w*)", section))
    return documented


def test_the_kernel_interface_is_documented_where_it_is_defined() -> None:
    sections = kernel_sections()
    assert {"_fk", "_jacobian", "_evaluate"} <= set().union(*sections.values())
    for name, names in sections.items():
        defined = {
            n.name
            for n in ast.walk(modules()[name].tree)
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
        }
        assert names <= defined, f"{name} documents kernels it does not define: {names - defined}"


def private_imports(module: Module) -> list[str]:
    """``path:line name`` for each private name ``module`` imports from another module; a
    package's private submodule may be imported by the package's own modules."""
    known, found = modules(), []
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):  # import repik.fast._drivers
            for alias in node.names:
                parts = alias.name.split(".")
                for k, part in enumerate(parts):
                    package = ".".join(parts[:k])
                    if part.startswith("_") and not part.startswith("__"):
                        if not module.name.startswith(package + "."):
                            found.append(f"{module.path.relative_to(ROOT)}:{node.lineno} {part}")
                        break
            continue
        if not isinstance(node, ast.ImportFrom):
            continue
        source = imported_from(module, node)
        for alias in node.names:
            private = alias.name.startswith("_") and not alias.name.startswith("__")
            inside = f"{source}.{alias.name}" in known and module.name.startswith(source + ".")
            if private and not inside:
                found.append(f"{module.path.relative_to(ROOT)}:{node.lineno} {alias.name}")
    return found


def test_no_private_name_is_imported_from_another_module() -> None:
    found = [hit for module in modules().values() for hit in private_imports(module)]
    assert not found, "private names imported across modules: " + "; ".join(found)


def test_private_attributes_of_other_objects_are_only_documented_kernels() -> None:
    kernels = set().union(*kernel_sections().values())
    found = []
    for module in modules().values():
        for node in ast.walk(module.tree):
            if not isinstance(node, ast.Attribute):
                continue
            attr, base = node.attr, node.value
            if not attr.startswith("_") or attr.startswith("__"):
                continue
            if isinstance(base, ast.Name) and base.id in {"self", "cls"}:
                continue
            if isinstance(base, ast.Call) and getattr(base.func, "id", None) == "super":
                continue  # a subclass calling the hook it overrides
            if attr not in kernels and attr not in FOREIGN_PRIVATE:
                found.append(f"{module.path.relative_to(ROOT)}:{node.lineno} .{attr}")
    assert not found, "private attributes read from other objects: " + "; ".join(found)


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        (
            "from repik.simulation.simulate import _count\n",
            ["src/repik/fast/compiled.py:1 _count"],
        ),
        ("from repik.fast import _drivers\n", []),  # inside repik.fast: its own submodule
        ("from repik.fast import _drivers as d\n", []),
        ("from . import _drivers\n", []),
        ("from ..simulation.simulate import _Setup\n", ["src/repik/fast/compiled.py:1 _Setup"]),
        ("import repik.simulation._hidden\n", ["src/repik/fast/compiled.py:1 _hidden"]),
        ("import repik.fast._drivers\n", []),
    ],
)
def test_the_private_import_rule_reads_source_as_intended(
    source: str, expected: list[str]
) -> None:
    module = Module("repik.fast.compiled", PACKAGE / "fast" / "compiled.py", ast.parse(source))
    assert private_imports(module) == expected
