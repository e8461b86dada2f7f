"""Cached kernels are dropped when any source of repik.fast changes, and kept otherwise."""

from __future__ import annotations

from pathlib import Path

import pytest

from repik.fast._cache import STAMP, drop_stale_caches


def test_cached_kernels_are_dropped_when_any_source_changes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    (tmp_path / "_engine.py").write_text("x = 1\n")
    (tmp_path / "_drivers.py").write_text("y = 2\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()

    def plant() -> list[Path]:
        files = [cache / "_drivers.run-12.py311.nbi", cache / "_drivers.run-12.py311.1.nbc"]
        for f in files:
            f.write_bytes(b"machine code")
        return files

    keep = cache / "_engine.cpython-311.pyc"
    keep.write_bytes(b"bytecode")
    planted = plant()
    assert drop_stale_caches(tmp_path)  # no stamp yet: nothing known to be current
    assert not any(f.exists() for f in planted) and keep.exists()
    assert (cache / STAMP).exists()
    planted = plant()
    assert not drop_stale_caches(tmp_path)  # same sources: kept
    assert all(f.exists() for f in planted)
    (tmp_path / "_engine.py").write_text("x = 3\n")  # a helper changed, not the driver
    assert drop_stale_caches(tmp_path)
    assert not any(f.exists() for f in planted)
    planted = plant()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    (tmp_path / "_engine.py").write_text("x = 4\n")
    assert not drop_stale_caches(tmp_path)  # a cache elsewhere is not ours to manage
    assert all(f.exists() for f in planted)
