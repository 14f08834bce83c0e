"""Pool jobs that kill their worker or fail on purpose, for the tests of the executors' handling of
lost workers and of errors in a worker (a spawned worker must import its job's function, so these
live in the package)."""

from __future__ import annotations

import os
import signal
from pathlib import Path


def killed(payload, emit) -> None:
    """Die by SIGKILL, as the kernel's out-of-memory killer kills."""
    os.kill(os.getpid(), signal.SIGKILL)


def killed_once(payload: tuple, emit) -> None:
    """The payload is (marker file, run): the first worker to take the job writes the marker and
    dies by SIGKILL; the next trains the run with the local executor's own job."""
    from hybrid.study.executors import _run_one

    marker, run = payload
    if not Path(marker).exists():
        Path(marker).touch()
        os.kill(os.getpid(), signal.SIGKILL)
    _run_one((run, None), emit)


def failing(payload, emit) -> None:
    """Raise ValueError(payload), as a job with a bug or bad input would."""
    raise ValueError(payload)


def killed_at_start() -> None:
    """A worker initializer that dies by SIGKILL, before the worker can take a job."""
    os.kill(os.getpid(), signal.SIGKILL)
