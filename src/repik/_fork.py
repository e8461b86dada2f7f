"""One job in a forked child process, beside the caller's own work on the other core.

:func:`forked` starts ``job()`` in a child forked from this process (it inherits every
object, so nothing has to be pickled on the way in) and yields a :class:`Job`; its
:meth:`~Job.result` waits for the child and returns the job's value (pickled back
through a pipe) or raises the job's exception here: the same exception where it
survives pickling, else a :class:`~repik.errors.RepikError` with its message (the
CLI's one-line error, exit 2) for one of those and a :class:`RuntimeError` naming
it for any other; a child that dies without an answer is a :class:`RuntimeError`.
Leaving the ``with`` block without the result kills and reaps the child. The job must
not print (the child shares the terminal) and must be deterministic; then the result
is the one ``job()`` would give in this process. Where ``fork`` is unsafe or missing
(anything but Linux), or ``parallel`` is false, the job runs in this process when its
result is asked for.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from repik.errors import RepikError

T = TypeVar("T")


class Job(Generic[T]):
    """A job started by :func:`forked`: :meth:`result` once."""

    def __init__(self, job: Callable[[], T], pid: int | None, pipe: int | None) -> None:
        self.job, self.pid, self.pipe = job, pid, pipe

    def result(self) -> T:
        """The job's value, or its exception raised here (see the module)."""
        if self.pid is None or self.pipe is None:
            return self.job()
        with os.fdopen(self.pipe, "rb") as reader:
            self.pipe = None
            data = reader.read()
        _, status = os.waitpid(self.pid, 0)
        self.pid = None
        if not data or not (os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0):
            raise RuntimeError(f"the worker process died (wait status {status})")
        ok, value = pickle.loads(data)
        if not ok:
            raise value
        return value  # type: ignore[no-any-return]

    def stop(self) -> None:
        """Kill and reap the child if it is still running."""
        if self.pipe is not None:
            os.close(self.pipe)
            self.pipe = None
        if self.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            os.waitpid(self.pid, 0)
            self.pid = None


@contextlib.contextmanager
def forked(job: Callable[[], T], *, parallel: bool = True) -> Iterator[Job[T]]:
    """Run ``job`` in a forked child while the ``with`` block runs (see the module)."""
    if not (parallel and sys.platform == "linux" and hasattr(os, "fork")):
        yield Job(job, None, None)
        return
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, send, exit without running the parent's cleanup
        os.close(read)
        status = 0
        try:
            with os.fdopen(write, "wb") as writer:
                writer.write(_outcome(job))
        except BaseException:
            status = 1
        finally:
            os._exit(status)
    os.close(write)
    running = Job(job, pid, read)
    try:
        yield running
    finally:
        running.stop()


def _outcome(job: Callable[[], T]) -> bytes:
    """``(True, value)`` or ``(False, exception)`` pickled; an exception that does not
    survive pickling is sent as one that does, with the same message."""
    try:
        return pickle.dumps((True, job()))
    except BaseException as exc:  # every failure goes back to the parent
        try:
            data = pickle.dumps((False, exc))
            pickle.loads(data)
            return data
        except Exception:
            if isinstance(exc, RepikError):
                return pickle.dumps((False, RepikError(str(exc))))
            return pickle.dumps((False, RuntimeError(f"{type(exc).__name__}: {exc}")))
