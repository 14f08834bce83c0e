"""A pool of worker processes that survives the death of a worker.

multiprocessing's ``Pool`` replaces a worker that dies but never answers the job it was running, and
its workers share one task queue whose lock a killed worker can take with it, after which even
``terminate()`` waits for ever (CPython issues 66587 and 96062). A study runs for hours; the kernel's
out-of-memory killer, a slip of ``kill`` or a scheduler's notice to one process must cost the runs
that worker held, not the study.

So each worker here has a pipe of its own, which only it writes and only the study process reads,
and the study process waits on the pipes and on the processes' sentinels together: a worker's death
is seen at once, its pipe is read to the end (a message cut short by the death is dropped) and
closed, and its job goes to a new worker, up to ``retries`` times. A job is a module-level function
``function(payload, emit)``; ``emit`` sends a result row (a dict, with a ``key``) or a progress int
to the study process as soon as it is ready.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
import sys
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.connection import wait

from hybrid.errors import WorkerLostError

_CONNECTION = None  # a worker's end of its pipe


def _emit(item) -> None:
    _CONNECTION.send(("item", item, None))


def _serve(connection, initializer, initargs) -> None:
    """A worker: run the jobs that come down the pipe until it is told to stop (None) or the
    pipe closes."""
    global _CONNECTION
    _CONNECTION = connection
    if initializer is not None:
        initializer(*initargs)
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        function, payload = message
        try:
            function(payload, _emit)
        except Exception as exc:  # the job's error goes to the study process, which raises it
            import traceback

            connection.send(("failed", _picklable(exc), traceback.format_exc()))
        else:
            connection.send(("done", None, None))


def _picklable(exc: Exception) -> Exception:
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


class _Worker:
    def __init__(self, context, initializer, initargs):
        self.connection, theirs = context.Pipe()
        self.process = context.Process(target=_serve, args=(theirs, initializer, initargs), daemon=True)
        self.process.start()
        theirs.close()
        self.job: int | None = None


def death(process) -> str:
    """How a worker process ended, in words."""
    code = process.exitcode
    if code is None:
        return "died"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    if code == 128 + signal.SIGTERM:
        return "stopped on SIGTERM"
    return f"exited with code {code}"


def _nth(n: int) -> str:
    return {1: "first", 2: "second", 3: "third"}.get(n, f"{n}th")


class WorkerPool:
    """``size`` spawned workers, each started with ``initializer(*initargs)``."""

    def __init__(
        self, size: int, initializer=None, initargs: tuple = (), name: str = "pool", retries: int = 3
    ):
        self.size = size
        self.initializer = initializer
        self.initargs = initargs
        self.name = name
        self.retries = retries
        self._context = multiprocessing.get_context("spawn")
        self._workers: list[_Worker] = []

    def run(
        self,
        function: Callable,
        payloads: Sequence,
        keys: Sequence[set[str]],
        again: Callable,
        what: Callable,
    ) -> Iterator[dict | int]:
        """``function`` over ``payloads``: the rows (each key's once) and progress ints the jobs
        emit, as they come. ``keys[i]``: the rows job i gives; ``again(payload, missing)``: job i's
        payload for a new worker when its worker died before it gave the rows ``missing``;
        ``what(payload)``: what the job trains and how it goes on, in words, for the message."""
        payloads = list(payloads)
        missing = [set(k) for k in keys]
        owner = {key: i for i, ks in enumerate(missing) for key in ks}
        lost = [0] * len(payloads)
        todo = deque(range(len(payloads)))
        done: set[int] = set()
        while len(done) < len(payloads):
            while todo and len(self._workers) < self.size:
                self._workers.append(_Worker(self._context, self.initializer, self.initargs))
            for worker in self._workers:
                if worker.job is None and todo:
                    worker.job = todo.popleft()
                    with contextlib.suppress(OSError):  # dead already: its sentinel says so
                        worker.connection.send((function, payloads[worker.job]))
            waiting = {w.connection: w for w in self._workers} | {
                w.process.sentinel: w for w in self._workers
            }
            for ready in wait(list(waiting)):
                worker = waiting[ready]
                if worker not in self._workers:
                    continue  # both its pipe and its sentinel were ready: handled already
                for message in self._read(worker, everything=ready is worker.process.sentinel):
                    if message is None:  # the worker is gone
                        self._workers.remove(worker)
                        worker.connection.close()
                        worker.process.join()
                        i = worker.job
                        if i is None or i in done:
                            continue
                        if not missing[i]:  # it gave every row, then died before it could say so
                            done.add(i)
                            continue
                        lost[i] += 1
                        thing, onwards = what(payloads[i])
                        pid, died = worker.process.pid, death(worker.process)
                        if lost[i] > self.retries:
                            raise WorkerLostError(
                                f"a worker (pid {pid}) {died} while it trained {thing}, the "
                                f"{_nth(lost[i])} worker lost on it; its {len(missing[i])} result "
                                "row(s) are not stored",
                                hint="an exit by SIGKILL is often the kernel's out-of-memory killer: try "
                                "fewer --workers (or a smaller --batch); run the same command again to go on",
                            )
                        print(
                            f"{self.name}: a worker (pid {pid}) {died} while it trained {thing}; {onwards} "
                            f"in another worker (retry {lost[i]} of {self.retries})",
                            file=sys.stderr,
                            flush=True,
                        )
                        payloads[i] = again(payloads[i], set(missing[i]))
                        todo.appendleft(i)
                        continue
                    kind, item, text = message
                    if kind == "item":
                        if isinstance(item, dict):
                            i = owner[item["key"]]
                            if item["key"] not in missing[i]:
                                continue  # given again by a job that went on after its worker died
                            missing[i].discard(item["key"])
                        yield item
                    elif kind == "failed":
                        raise item from RuntimeError(f"in the worker:\n{text}")
                    else:  # done
                        i, worker.job = worker.job, None
                        if missing[i]:
                            raise RuntimeError(
                                f"{self.name}: a job ended without {len(missing[i])} of its result rows"
                            )
                        done.add(i)

    @staticmethod
    def _read(worker: _Worker, everything: bool) -> Iterator:
        """The messages in the worker's pipe: one, or all of them when its process has ended (then
        None after them: a message cut short by the death reads as the end of the pipe)."""
        connection = worker.connection
        try:
            if not everything:
                yield connection.recv()
                return
            while connection.poll():
                yield connection.recv()
        except (EOFError, OSError):  # the pipe closed as the process ends (or is cut mid-message)
            worker.process.join(5)
            if worker.process.is_alive():  # a worker without its pipe is of no use
                worker.process.kill()
            yield None
            return
        if everything:
            yield None

    def close(self, grace: float = 60.0) -> None:
        """Stop the workers: ask the idle ones to leave, send SIGTERM to the busy ones (a batched
        worker saves its batch first), wait up to ``grace`` seconds (reading their pipes, so that
        none waits to write), then kill what is left."""
        import time

        for worker in self._workers:
            try:
                if worker.job is None:
                    worker.connection.send(None)
                else:
                    worker.process.terminate()
            except (OSError, ValueError):
                worker.process.terminate()
        deadline = time.monotonic() + grace
        for worker in self._workers:
            while worker.process.is_alive() and time.monotonic() < deadline:
                try:
                    while worker.connection.poll(0.1):
                        worker.connection.recv()  # what it still sends is not wanted now
                except (EOFError, OSError):
                    worker.process.join(max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
            worker.process.join()
            worker.connection.close()
        self._workers = []
