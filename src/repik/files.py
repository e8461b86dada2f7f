"""Reading input files within bounds, and writing output files without losing anyone's.

:func:`read_input` reads only regular files (a named pipe, device, socket or folder is
refused before it is opened, so nothing waits or reads forever) and at most the cap of
their kind, :data:`INPUT_CAPS` (MiB), which the environment variable
``REPIK_MAX_INPUT_MIB`` raises for every kind at once.

:func:`write_file` writes into a fresh temporary file beside the target and renames it
onto the target name (``os.replace``). The rename is atomic, so an interrupted or
failed write (Ctrl-C, a full disk) leaves the previous file intact and no partial one;
and it replaces a symbolic link at the target name by a regular file instead of
writing into whatever the link points to.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from repik.errors import InputError

MIB = 2**20
INPUT_CAPS = {
    "TOML": 4,
    "design": 64,
    "URDF": 8,
    "starts": 256,
    "trajectory": 64,
}  # MiB, by kind of file
CAP_VARIABLE = "REPIK_MAX_INPUT_MIB"
KINDS = {
    stat.S_IFIFO: "a named pipe",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket",
    stat.S_IFDIR: "a folder",
}


class FileReadError(InputError):
    """An input file that cannot be read; ``reason`` is the message without the path."""

    def __init__(self, path: str, reason: str) -> None:
        self.path, self.reason = path, reason
        super().__init__(f"{path}: {reason}")


def input_cap(kind: str) -> int:
    """The cap in bytes for files of ``kind`` (a key of :data:`INPUT_CAPS`)."""
    raised = os.environ.get(CAP_VARIABLE, "").strip()
    mib = INPUT_CAPS[kind]
    if raised:
        try:
            mib = max(mib, int(raised))
        except ValueError:
            raise InputError(f"{CAP_VARIABLE}={raised!r}: must be a whole number of MiB") from None
    return mib * MIB


def read_input(path: str | os.PathLike[str], kind: str) -> bytes:
    """The bytes of the regular file ``path``, at most :func:`input_cap` of ``kind``.

    Raises :class:`FileReadError` for a file that is missing, unreadable, not a regular
    file, or larger than the cap.
    """
    name = os.fspath(path)
    cap = input_cap(kind)
    try:
        _regular(name, os.stat(name).st_mode)
        handle = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise FileReadError(name, f"cannot read the file: {exc.strerror or exc}") from None
    with os.fdopen(handle, "rb") as stream:
        _regular(name, os.fstat(stream.fileno()).st_mode)  # it may have changed since
        data = stream.read(cap + 1)
    if len(data) > cap:
        raise FileReadError(
            name,
            f"larger than the {cap // MIB} MiB cap for {kind} files; refused (set "
            f"{CAP_VARIABLE} to raise it)",
        )
    return data


def _regular(name: str, mode: int) -> None:
    if not stat.S_ISREG(mode):
        what = KINDS.get(stat.S_IFMT(mode), "not a regular file")
        raise FileReadError(name, f"cannot read the file: it is {what}, not a regular file")


def write_file(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` atomically; see the module docstring.

    Raises :class:`~repik.errors.InputError` naming the path if it cannot be written.
    """
    target = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    try:
        handle, temporary = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=".partial", dir=target.parent
        )
    except OSError as exc:
        raise InputError(f"{target}: cannot write there ({exc.strerror})") from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(payload)
        os.chmod(temporary, 0o666 & ~UMASK)  # what open() would have given
        os.replace(temporary, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        if isinstance(exc, OSError):
            raise InputError(f"{target}: cannot write there ({exc.strerror})") from None
        raise
    return target


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


UMASK = _read_umask()  # read once, at import: os.umask is process-wide
