"""Reading input files within bounds, and writing output files without losing anyone's.

:func:`read_input` reads only regular files (a named pipe, device, socket or folder is
refused before it is opened, so nothing waits or reads forever) and at most the cap of
their kind, :data:`INPUT_CAPS` (MiB). A whole number of MiB (1 to :data:`MAX_CAP_MIB`)
raises every kind's cap to it at once: given to :func:`raised_caps` for the code run
inside it (the command line's ``--max-input-mib N``), or else in the environment
variable ``REPIK_MAX_INPUT_MIB``. A cap is read in pieces, so a raised one reserves no
memory.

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
from collections.abc import Iterator
from contextvars import ContextVar
from pathlib import Path
from typing import BinaryIO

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
MAX_CAP_MIB = 2**20  # 1 TiB: a raised cap above any file this machine could hold
PIECE = 4 * MIB  # bytes read at a time
RAISED: ContextVar[int | None] = ContextVar("raised_input_cap", default=None)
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


def cap_mib(text: str, name: str) -> int:
    """``text`` as a whole number of MiB in ``1 … MAX_CAP_MIB``, else a one-line
    :class:`~repik.errors.InputError` naming ``name`` (the option or variable)."""
    try:
        mib: int | None = int(text.strip())
    except ValueError:
        mib = None
    if mib is None or not 1 <= mib <= MAX_CAP_MIB:
        shown = text if len(text) <= 40 else text[:40] + "…"
        raise InputError(f"{name}={shown!r}: must be a whole number of MiB in 1…{MAX_CAP_MIB}")
    return mib


@contextlib.contextmanager
def raised_caps(mib: int | None) -> Iterator[None]:
    """Inside the block, every cap is at least ``mib`` MiB (``None``: as outside), in
    place of :data:`CAP_VARIABLE`."""
    token = RAISED.set(mib)
    try:
        yield
    finally:
        RAISED.reset(token)


def input_cap(kind: str) -> int:
    """The cap in bytes for files of ``kind`` (a key of :data:`INPUT_CAPS`): its own, or
    the raised one where that is larger (see the module docstring)."""
    raised = RAISED.get()
    if raised is None:
        text = os.environ.get(CAP_VARIABLE, "").strip()
        raised = cap_mib(text, CAP_VARIABLE) if text else 0
    return max(INPUT_CAPS[kind], raised) * MIB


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
        data = _read_at_most(stream, cap + 1)
    if len(data) > cap:
        raise FileReadError(
            name,
            f"larger than the {cap // MIB} MiB cap for {kind} files; refused (pass "
            f"--max-input-mib N or set {CAP_VARIABLE}=N to raise it)",
        )
    return data


def _read_at_most(stream: BinaryIO, limit: int) -> bytes:
    """Up to ``limit`` bytes of ``stream``, :data:`PIECE` at a time."""
    pieces, size = [], 0
    while size < limit:
        piece = stream.read(min(PIECE, limit - size))
        if not piece:
            break
        pieces.append(piece)
        size += len(piece)
    return b"".join(pieces)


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
