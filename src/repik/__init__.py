"""repik: repeatable inverse kinematics for kinematically redundant robot arms."""

from importlib.metadata import PackageNotFoundError, version

from repik.errors import RepikError

try:
    __version__ = version("repik")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["RepikError", "__version__"]
