"""Output folders that never lose a user's files.

A folder that repik creates gets a marker file, :data:`MARKER`. repik writes into a
folder only if it is new, empty, or carries the marker (a previous repik run); any
other non-empty folder is refused unless ``force`` is given. Even with ``force``,
repik only writes its own file names, never deletes anything, and does not mark the
folder, so the next run needs ``--force`` again. Every file is written by
:func:`repik.files.write_file`: whole or not at all, and a symbolic link at one of its
names is replaced, never followed. :func:`staged_output` gathers a command's files in a
staging folder beside the target and moves them in only once all are written, so an
error or Ctrl-C on the way leaves the target as it was.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from repik.errors import InputError
from repik.files import write_file

MARKER = ".repik-output"


def prepare_output_dir(path: str | Path, *, force: bool = False) -> Path:
    """Check that ``path`` may be written, create it if needed, and mark it as repik's."""
    check_output_dir(path, force=force)
    out = Path(path)
    ours = not out.exists() or not any(out.iterdir()) or (out / MARKER).exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        if ours:  # a user's folder written into with --force stays the user's
            write_file(out / MARKER, "This folder holds repik output; repik may overwrite it.\n")
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write there ({exc.strerror})") from None
    return out


def check_output_dir(path: str | Path, *, force: bool = False) -> None:
    """The checks of :func:`prepare_output_dir` without creating anything."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists() and not force:
        raise InputError(
            f"--out {out}: folder is not empty and was not created by repik; "
            "choose another folder or pass --force to write into it"
        )


@contextmanager
def staged_output(path: str | Path, *, force: bool = False) -> Iterator[Path]:
    """A fresh staging folder for a command's output files, moved into ``path`` at the end.

    ``path`` is checked as by :func:`check_output_dir` first. When the block ends
    normally, ``path`` is prepared (:func:`prepare_output_dir`), each staged file is
    renamed onto its name there (a link at that name is replaced, not followed) and the
    staging folder removed; when it raises (or is interrupted), the staging folder and
    what it holds are removed and ``path`` is left as it was.
    """
    check_output_dir(path, force=force)
    target = Path(path)
    try:
        beside = _existing_ancestor(target.absolute().parent)
        stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=beside))
    except OSError as exc:
        raise InputError(f"--out {target}: cannot write there ({exc.strerror})") from None
    try:
        yield stage
        out = prepare_output_dir(target, force=force)
        for item in sorted(stage.iterdir()):
            os.replace(item, out / item.name)
    except OSError as exc:
        raise InputError(f"--out {target}: cannot write there ({exc.strerror})") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _existing_ancestor(folder: Path) -> Path:
    """``folder``, or its nearest ancestor that exists (the staging folder goes there, so
    that nothing is created when the command fails)."""
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder
