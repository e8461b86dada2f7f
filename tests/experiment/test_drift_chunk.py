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


PANDA = Path(__file__).resolve().parents[2] / "examples" / "panda_circle.toml"


def test_a_panda_map_is_the_same_to_the_bit_at_any_chunk_and_thread_count(
    tmp_path: Path,
) -> None:
    """The compiled measures (the tracking error's kinematics among them) of a Panda map
    do not depend on how its starts are cut into blocks nor on the threads."""
    text = PANDA.read_text(encoding="utf-8")
    text = text[: text.index("[integrator]")] + (
        '[integrator]\nmethod = "rk4"\nsteps_per_cycle = 100\n\n'
        + text[text.index("[[control]]") :]
    )
    (tmp_path / "panda.toml").write_text(text, encoding="utf-8")
    experiment = load_experiment(tmp_path / "panda.toml").with_cycles(2)
    maps = []
    before = numba.get_num_threads()
    for chunk, threads in ((7, before), (2, 1), (3, before)):
        numba.set_num_threads(threads)
        try:
            maps.append(drift_map(experiment, count=7, chunk=chunk, mode="relative").arrays())
        finally:
            numba.set_num_threads(before)
    assert np.isfinite(maps[0]["max_tracking_error"]).all()
    for other in maps[1:]:
        for key, value in maps[0].items():
            assert np.array_equal(value, other[key], equal_nan=value.dtype.kind == "f"), key
