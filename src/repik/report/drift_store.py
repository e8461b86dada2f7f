"""``drift.zarr``: a drift map's arrays in a Zarr store, written block by block.

:class:`StoreSink` is the :class:`~repik.experiment.drift_chunk.Sink` of a map too
large for one ``drift.npz`` (more than :data:`STORE_STARTS` starts, or when asked): each
block is written into the store as its task completes and then dropped, so the ends of
cycle ``(C, N, K, n)``, the largest arrays, are never all in memory. The summary is
computed from the store, reading one control's ``(N, K)`` and ``(N,)`` arrays back at a
time. The store holds the arrays of ``drift.npz`` under the same names and shapes
(control axis first, Zarr chunks of ``(1, chunk, …)`` starts), the control names in
its attribute ``controls`` (``drift.npz`` has them as the array ``controls``), and two
more: ``max_joint_speed`` per cycle, and ``kind``, each start's singularity kind (0
none, else 1 + its index in :data:`~repik.experiment.drift_chunk.SINGULAR_KINDS`).

The store is a folder; it is written inside the command's staging folder (see
:func:`repik.report.output.staged_output`) and moved into place with the other files,
carrying the marker of repik's output so that a later run may replace it.
``zarr`` is imported only here.
"""

from __future__ import annotations

import pathlib
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from repik._validation import FloatArray
from repik._version import __version__
from repik.experiment.drift_chunk import DriftChunk, row_shapes
from repik.report.output import MARKER, MARKER_TEXT

if TYPE_CHECKING:
    from repik.experiment.drift import DriftMap

STORE_STARTS = 100_000  # a drift map of more starts is written as drift.zarr
STORE_NAME = "drift.zarr"
DTYPES = {"singular": np.bool_, "kind": np.int8}
FILLS: dict[str, Any] = {"singular": False, "kind": 0}


class StoreSink:
    """A new ``drift.zarr`` store at ``path`` for ``controls`` × ``count`` starts."""

    def __init__(
        self,
        path: str | pathlib.Path,
        controls: Sequence[str],
        count: int,
        cycles: int,
        n: int,
        chunk: int,
    ) -> None:
        import zarr

        self.location: str | None = str(path)
        self.cycles, self.n = cycles, n
        self.group = zarr.open_group(str(path), mode="w-")
        self.group.attrs.update({"controls": list(controls), "repik_version": __version__})
        rows = max(1, min(chunk, count))
        self.arrays: dict[str, Any] = {}
        for key, shape in row_shapes(cycles, n).items():
            self.arrays[key] = self.group.create_array(
                key,
                shape=(len(controls), count, *shape),
                chunks=(1, rows, *shape),
                dtype=DTYPES.get(key, np.float64),
                fill_value=FILLS.get(key, np.nan),
            )
        (pathlib.Path(path) / MARKER).write_text(MARKER_TEXT, encoding="utf-8")

    def write(self, index: int, begin: int, chunk: DriftChunk) -> None:
        for key, values in chunk.arrays.items():
            self.arrays[key][index, begin : begin + len(values)] = values

    def read(self, index: int, key: str) -> NDArray[Any]:
        return np.asarray(self.arrays[key][index])

    def ends(self, index: int, rows: NDArray[np.intp]) -> FloatArray:
        array = self.arrays["end_of_cycle"]
        return np.asarray(array.get_orthogonal_selection((index, rows)), dtype=np.float64)

    def end_of_cycle(self, index: int) -> FloatArray:
        return np.empty((0, self.cycles, self.n))

    def finish(self, result: DriftMap) -> None:
        """Add the map's starts (``samples``, ``starts``, ``valid``,
        ``projection_residual``)."""
        for key, values in (
            ("samples", result.samples),
            ("starts", result.starts),
            ("valid", result.valid),
            ("projection_residual", result.residual),
        ):
            self.group.create_array(key, data=np.asarray(values))


def read_store(path: str | pathlib.Path) -> dict[str, NDArray[Any]]:
    """Every array of the ``drift.zarr`` store at ``path``, with ``controls`` from its
    attributes: the keys and values of ``drift.npz`` (and ``kind``)."""
    import zarr

    group = zarr.open_group(str(path), mode="r")
    with warnings.catch_warnings():  # the marker file is not a Zarr node, as intended
        warnings.simplefilter("ignore")
        arrays = {key: np.asarray(array[...]) for key, array in group.arrays()}
    arrays["controls"] = np.array(group.attrs["controls"])
    return arrays
