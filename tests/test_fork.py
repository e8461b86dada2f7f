"""repik._fork: a job in a forked worker returns what it returns in this process, and
its failures come back as exceptions here."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from repik._fork import forked
from repik.errors import InputError, RepikError

FORKS = sys.platform == "linux"


class Unpicklable(RepikError):
    def __init__(self, message: str, extra: object) -> None:  # pickling loses `extra`
        super().__init__(message)
        self.extra = extra


def values() -> dict[str, np.ndarray]:
    return {"x": np.sin(np.linspace(0.0, 3.0, 100_001))}  # more than a pipe's buffer


@pytest.mark.parametrize("parallel", [True, False])
def test_the_value_is_the_one_computed_here(parallel: bool) -> None:
    with forked(values, parallel=parallel) as job:
        here = values()
        there = job.result()
    assert np.array_equal(here["x"], there["x"])


def test_the_job_runs_in_another_process() -> None:
    with forked(os.getpid) as job:
        pid = job.result()
    assert (pid != os.getpid()) is FORKS


def test_an_input_error_comes_back_as_itself() -> None:
    def fail() -> None:
        raise InputError("bad key 'x': choose 'a' or 'b'")

    with forked(fail) as job, pytest.raises(InputError, match="bad key 'x'"):
        job.result()


def test_an_error_that_does_not_pickle_keeps_its_kind_and_message() -> None:
    def fail() -> None:
        raise Unpicklable("one line", extra=lambda: None)

    with forked(fail) as job, pytest.raises(RepikError, match=r"^one line$") as raised:
        job.result()
    assert isinstance(raised.value, RepikError)

    def bug() -> None:
        raise ValueError(lambda: None)

    with forked(bug) as job, pytest.raises(ValueError if not FORKS else RuntimeError):
        job.result()


@pytest.mark.skipif(not FORKS, reason="fork is used on Linux only; elsewhere the job runs here")
def test_a_worker_that_dies_is_an_error() -> None:
    with forked(lambda: os._exit(9)) as job, pytest.raises(RuntimeError, match="died"):
        job.result()


@pytest.mark.skipif(not FORKS, reason="fork is used on Linux only; elsewhere the job runs here")
def test_leaving_without_the_result_stops_the_worker() -> None:
    import time

    with forked(lambda: time.sleep(60)) as job:
        pid = job.pid
    assert pid is not None and job.pid is None
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, 0)  # already reaped
