"""Stale Numba caches: drop them when any kernel source changes.

Numba's on-disk cache (``cache=True``) keys each compiled function on the time stamp
and size of the one file that defines it, not on the files whose functions it inlines
or calls. A kernel whose helpers changed in another module of :mod:`repik.fast` (an
upgrade, a ``git checkout`` of an editable install) would load the old machine code.
:func:`drop_stale_caches` keeps a digest of every source file of the package next to
the cache; when it differs, every cached kernel there is deleted before any is loaded,
so the next use compiles afresh. A cache elsewhere (``NUMBA_CACHE_DIR``, or Numba's
per-user folder for a read-only install) is left alone.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "repik-kernel-sources.sha256"


def sources_digest(folder: Path) -> str:
    """SHA-256 over the names and contents of ``folder``'s ``*.py`` files, in name order."""
    digest = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def drop_stale_caches(folder: Path) -> bool:
    """Delete the Numba cache files (``*.nbi``, ``*.nbc``) in ``folder/__pycache__`` when
    the sources' digest differs from the one stamped there, then stamp it; ``True`` when
    something was deleted. Does nothing under ``NUMBA_CACHE_DIR`` or when the folder
    cannot be written."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    cache = folder / "__pycache__"
    stamp = cache / STAMP
    digest = sources_digest(folder)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        stale = [*cache.glob("*.nbi"), *cache.glob("*.nbc")]
        for path in stale:
            path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        partial = cache / f"{STAMP}.{os.getpid()}"
        partial.write_text(digest)
        partial.replace(stamp)
    except OSError:
        return False
    return bool(stale)
