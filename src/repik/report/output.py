"""Output folders that never lose a user's files.

A folder that repik creates gets a marker file, :data:`MARKER`. repik writes into a
folder only if it is new, empty, or carries the marker (a previous repik run); any
other non-empty folder is refused unless ``force`` is given. Even with ``force``,
repik only writes its own file names, never deletes anything, and does not mark the
folder, so the next run needs ``--force`` again. Every file is written by
:func:`repik.files.write_file`: whole or not at all, and a symbolic link at one of its
names is replaced, never followed. :func:`staged_output` gathers a command's files in a
staging folder on the target's file system and moves them in only once all are written
and none would replace a folder or a user's file, so an error or Ctrl-C on the way
leaves the target as it was.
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
MARKER_TEXT = "This folder holds repik output; repik may overwrite it.\n"


def check_output_dir(path: str | Path, *, force: bool = False) -> None:
    """Refuse ``path`` if it is not a folder, or a non-empty folder that repik did not
    create (unless ``force``); creates nothing."""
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

    ``path`` is checked as by :func:`check_output_dir` first. The staging folder lies on
    the same file system as ``path`` (inside it when it exists, else beside where it
    will be, links resolved), so the final moves are renames. When the block ends
    normally, every staged name is checked against ``path`` first: a folder of that name
    there (but a folder item of a previous run, a ``drift.zarr`` store, which the new
    one replaces), or (in a folder repik did not create, written into with ``force``) a file of
    that name, refuses the whole output with one line and nothing moved, so a user's
    file is never replaced. Then ``path`` is created, marked as repik's if it is (a
    user's folder written into with ``force`` stays the user's), and each file renamed
    onto its name (a link at that name is replaced, not followed).
    When the block raises (or is interrupted), the staging folder is removed and
    ``path`` is left as it was.
    """
    check_output_dir(path, force=force)
    target = Path(path)
    real = Path(os.path.realpath(target))
    ours = not real.is_dir() or not any(real.iterdir()) or (real / MARKER).exists()
    try:
        where = real if real.is_dir() else _existing_ancestor(real.parent)
        stage = Path(tempfile.mkdtemp(prefix=".repik-", suffix=".partial", dir=where))
    except OSError as exc:
        raise InputError(f"--out {target}: cannot write there ({exc.strerror})") from None
    try:
        yield stage
        names = sorted(item.name for item in stage.iterdir())
        folders = {name for name in names if (stage / name).is_dir()}
        _check_names(target, real, names, ours, folders)
        real.mkdir(parents=True, exist_ok=True)
        if ours:
            write_file(real / MARKER, MARKER_TEXT)
        for name in names:
            _move(stage, real, name)
    except OSError as exc:
        raise InputError(f"--out {target}: cannot write there ({exc.strerror})") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _check_names(
    target: Path, real: Path, names: list[str], ours: bool, folders: set[str]
) -> None:
    """Refuse before moving anything if a staged name would replace a folder, or a file
    in a folder that is not repik's."""
    for name in names:
        there = real / name
        if name in folders and _replaceable_folder(there, ours):
            continue
        if there.is_dir() and not there.is_symlink():
            raise InputError(f"--out {target}: {name} there is a folder; nothing was written")
        if not ours and (there.exists() or there.is_symlink()):
            raise InputError(
                f"--out {target}: {name} already exists in this folder, which repik did not "
                "create; nothing was written (move it, or choose another folder)"
            )


def _replaceable_folder(there: Path, ours: bool) -> bool:
    """A folder that repik wrote as one output item (a ``drift.zarr`` store, carrying
    :data:`MARKER`) in a folder of repik's: a new one of that name may replace it."""
    return ours and there.is_dir() and not there.is_symlink() and (there / MARKER).is_file()


def _move(stage: Path, real: Path, name: str) -> None:
    """Rename ``stage / name`` onto ``real / name``; a folder item replaces the previous
    one (see :func:`_replaceable_folder`) by moving that into the staging folder first,
    to be removed with it."""
    there = real / name
    if (stage / name).is_dir() and there.is_dir() and not there.is_symlink():
        os.replace(there, stage / f".previous-{name}")
    os.replace(stage / name, there)


def _existing_ancestor(folder: Path) -> Path:
    """``folder``, or its nearest ancestor that exists (the staging folder goes there, so
    that nothing is created when the command fails)."""
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder
