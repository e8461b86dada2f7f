"""Lazy package exports (PEP 562): a package's public names load their modules on first use.

A package ``__init__`` lists where each of its public names is defined and installs
the module-level ``__getattr__`` and ``__dir__`` that :func:`exports` returns. Reading
``package.Name`` or ``from package import Name`` then imports the defining module
once and caches the value in the package's namespace, so ``import repik`` pays for
no module the caller does not use. The package's submodules are attributes as well
(``repik.simulation`` after ``import repik``), as an eager package's would be. The
package keeps the same imports under ``TYPE_CHECKING`` for type checkers.

A name that is also a submodule's name (``repik.simulation.simulate``) cannot be lazy:
importing the submodule would bind the module object to it. Such names stay eager.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping
from typing import Any


def exports(
    package: str, where: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, whose name ``N`` is ``where[N].N``."""
    namespace = vars(sys.modules[package])

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is not None:
            value = getattr(importlib.import_module(module), name)
        elif not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}"):
            value = importlib.import_module(f"{package}.{name}")
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where))

    return __getattr__, __dir__
