"""Boundary checks: coerce user arrays to float64 and verify their trailing shapes."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from repik.errors import InputError

FloatArray = NDArray[np.float64]


def as_float_array(value: ArrayLike, name: str) -> FloatArray:
    """``value`` as a float64 array, or an :class:`InputError` naming ``name``: real
    numbers only (no strings, no complex values, which NumPy would cut to their real part)."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged lists and the like
        raise InputError(f"{name} must be an array of numbers ({exc})") from None
    if np.iscomplexobj(raw):
        raise InputError(f"{name} must be real numbers, got complex values")
    if raw.dtype.kind in "USVMm":
        raise InputError(f"{name} must be an array of numbers, got text or dates")
    try:
        array = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:  # objects that are not numbers
        raise InputError(f"{name} must be an array of numbers ({exc})") from None
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinite values")
    return array


def as_batch(value: ArrayLike, name: str, trailing: tuple[int, ...]) -> FloatArray:
    """``value`` as an array of shape ``(..., *trailing)``."""
    array = as_float_array(value, name)
    k = len(trailing)
    if array.ndim < k or array.shape[array.ndim - k :] != trailing:
        expected = "(..., " + ", ".join(str(t) for t in trailing) + ")"
        raise InputError(f"{name} must have shape {expected}, got {array.shape}")
    return array


def as_vector(value: ArrayLike, name: str, size: int | None = None) -> FloatArray:
    """``value`` as a 1-D array, of length ``size`` when given."""
    array = as_float_array(value, name)
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        expected = f"({size},)" if size is not None else "(k,)"
        raise InputError(f"{name} must have shape {expected}, got {array.shape}")
    return array


def positive(value: Any, name: str) -> float:
    """``value`` as a positive finite float."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(number) or number <= 0.0:
        raise InputError(f"{name} must be positive and finite, got {value!r}")
    return number


def count(value: Any, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """``value`` as an integer in ``[minimum, maximum]`` (Python or NumPy integers, not
    bools; no upper bound where ``maximum`` is ``None``)."""
    wanted = f"≥ {minimum}" if maximum is None else f"in {minimum}…{maximum}"
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"{name} must be an integer {wanted}, got {value!r}")
    if value < minimum or (maximum is not None and value > maximum):
        raise InputError(f"{name} must be an integer {wanted}, got {value}")
    return int(value)


def freeze_arrays(result: object) -> None:
    """Make every NumPy array attribute of a (frozen dataclass) result read-only."""
    for value in vars(result).values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
