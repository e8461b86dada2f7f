"""In-process blocks of a drift map (:mod:`repik.experiment.drift_chunk`): the block
integrating ahead on a helper thread runs with the caller's Numba thread count."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest

import repik.experiment.drift_chunk as drift_chunk
from repik.experiment import load_experiment
from repik.experiment.drift import drift_map

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "three_link_circle.toml"


def test_the_block_ahead_keeps_the_callers_numba_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    integrate = drift_chunk.integrate_chunk

    def recording(*args: Any, **kwargs: Any) -> Any:
        seen.append(numba.get_num_threads())
        return integrate(*args, **kwargs)

    monkeypatch.setattr(drift_chunk, "integrate_chunk", recording)
    experiment = load_experiment(EXAMPLE).with_cycles(1)
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        one = drift_map(experiment, count=12, chunk=4, controls=["pinv"])
    finally:
        numba.set_num_threads(before)
    assert seen and set(seen) == {1}
    again = drift_map(experiment, count=12, chunk=4, controls=["pinv"])  # the default count
    np.testing.assert_array_equal(one.control("pinv").drift, again.control("pinv").drift)
