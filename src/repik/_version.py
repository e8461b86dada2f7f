"""The installed package's version, for results files and ``repik --version``.

A base module with no imports from repik, so that every layer can record the version
without importing the top-level package (which imports every layer).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("repik")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"
