"""Writing a file without losing anyone's: a whole new file or none, never through a link.

:func:`write_file` writes into a fresh temporary file beside the target and renames it
onto the target name (``os.replace``). The rename is atomic, so an interrupted or
failed write (Ctrl-C, a full disk) leaves the previous file intact and no partial one;
and it replaces a symbolic link at the target name by a regular file instead of
writing into whatever the link points to.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from repik.errors import InputError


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
