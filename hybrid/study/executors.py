"""Executors: where a study's runs are trained. The runner hands one a list of runs and stores each
result row it yields, in whatever order they finish.

The interface is deliberately the whole list at once (``run(runs) -> iterator of rows``), so that
an executor may schedule the runs as it likes: the process pool and Ray train one run per task;
the batched executor groups the runs by task and network shape and trains each group as one
computation. Nothing else in the runner changes.

- ``local`` (default): a process pool (spawn), one torch thread per worker; workers die with the
  study process (Linux: the parent-death signal), so a killed study leaves no orphans behind. A
  worker that dies on its own (killed, out of memory) is replaced and its run trained again
  (``retries`` times; then :class:`~hybrid.errors.WorkerLostError`).
- ``ray``: Ray tasks (one CPU each) on a local Ray instance or a cluster (``address``); a task
  whose worker dies is retried by Ray (``max_retries``), and results come back as tasks finish.
  With ``batch`` > 1 (or a GPU ``device``) each task trains a group of runs as the batched
  executor does, one GPU each on a GPU device.
- ``batched``: a process pool whose workers each train a group of runs sharing a task and a
  network shape as one computation (:func:`hybrid.learn.batched.train_batched`); ``--device cuda``
  puts the group on a GPU. A group whose worker dies goes on in another from its last checkpoint.
- ``inline``: one run after another in this process (debugging, small tests).

Claims: the runner gives each executor that has a ``claims`` attribute its
:class:`~hybrid.study.store.Claimant`, and the executor claims a run (a group: all its runs in one
transaction) right where it starts training it: a pool worker as it takes its job, the inline
executor before each run, the Ray executor as it hands its runs to Ray (all at once: Ray queues
them). A run that another process holds is not trained: the executor yields a
:class:`ClaimedElsewhere` for it in place of its row.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Protocol

from hybrid.errors import UsageError
from hybrid.study.job import Resumed, execute
from hybrid.study.spec import Run
from hybrid.study.store import Claimant, RunRow


class ClaimedElsewhere(dict):
    """What an executor yields in place of a run's row when another process holds the run's claim
    (or stored it meanwhile): ``{"key": ...}``. A dict, so that the worker pool counts it as the
    answer for its key; the runner tells it from a row by its type."""

    @classmethod
    def of(cls, key: str) -> ClaimedElsewhere:
        return cls(key=key)


def _claimed(claims: Claimant | None, runs: Sequence[Run], together: bool = False) -> list[Run]:
    """The runs of ``runs`` this process may train, claimed for it (all of them without ``claims``);
    ``together``: all or none."""
    if claims is None:
        return list(runs)
    mine = set(claims.claim([run.key for run in runs], together))
    return [run for run in runs if run.key in mine]


class Executor(Protocol):
    """``task_major`` (optional, default False): the runner hands this executor the missing runs one
    task after another (the study's order of tasks; trial by trial within a task), so that an
    executor which trains whole groups of trials finishes each task as early as it can."""

    name: str

    def run(self, runs: Sequence[Run]) -> Iterator[dict | int]:
        """Train every run; yield each result row as it is ready (any order), or, with ``claims``
        (an optional attribute that the runner sets), a :class:`ClaimedElsewhere` for a run another
        process holds. An executor that
        trains runs for long stretches may also yield ints: agent-iterations done since its last
        int by the runs it trains, each yielded before the rows whose iterations it includes (the
        runner's progress and ETA while no run finishes); and, for runs that go on from where an
        earlier call left them, a :class:`~hybrid.study.job.Resumed` with the agent-iterations
        they had done, before their ints."""
        ...

    def close(self) -> None:
        """Stop whatever is still running and release the workers."""
        ...


def _single_thread() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)


def _pool_worker_init() -> None:
    """Pool workers: one torch thread; die when the study process dies (SIGKILL included)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: orphans finish their run and exit
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the study process's to handle
    _single_thread()


def _run_one(payload: tuple[Run, Claimant | None], emit) -> None:
    """The local executor's job: one run, claimed as the worker takes it, its row to the study
    process (a :class:`ClaimedElsewhere` when another process holds it)."""
    run, claims = payload
    emit(execute(run).to_dict() if _claimed(claims, [run]) else ClaimedElsewhere.of(run.key))


class InlineExecutor:
    """One run after another in this process."""

    name = "inline"

    def __init__(self, workers: int = 1):
        self.workers = 1
        self.claims: Claimant | None = None

    def run(self, runs: Sequence[Run]) -> Iterator[dict]:
        for run in runs:
            yield execute(run) if _claimed(self.claims, [run]) else ClaimedElsewhere.of(run.key)

    def close(self) -> None: ...


class LocalExecutor:
    """A pool of ``workers`` processes, one run each at a time (:class:`~hybrid.study.pool.WorkerPool`:
    a worker that dies is replaced, and its run trained again by another, ``retries`` times)."""

    name = "local"
    retries = 3
    _initializer = staticmethod(_pool_worker_init)

    def __init__(self, workers: int | None = None):
        self.workers = workers or max(1, os.cpu_count() or 1)
        if self.workers < 1:
            raise UsageError(f"--workers must be at least 1, got {self.workers}")
        self._pool = None
        self.claims: Claimant | None = None

    def run(self, runs: Sequence[Run]) -> Iterator[dict | int]:
        yield from self._supervise(
            _run_one,
            [(run, self.claims) for run in runs],
            keys=[{run.key} for run in runs],
            again=lambda payload, missing: payload,
            what=lambda payload: (
                f"run {payload[0].label} of {payload[0].task}",
                "it is trained again from its start",
            ),
        )

    def _supervise(self, function, payloads: list, keys: list[set[str]], again, what) -> Iterator[dict | int]:
        """``function(payload, emit)`` over ``payloads`` in a :class:`~hybrid.study.pool.WorkerPool`;
        its :meth:`~hybrid.study.pool.WorkerPool.run`'s arguments and yield."""
        from hybrid.study.pool import WorkerPool

        if not payloads:
            return
        self._pool = WorkerPool(
            min(self.workers, len(payloads)), self._initializer, name=self.name, retries=self.retries
        )
        for item in self._pool.run(function, payloads, keys, again, what):
            # a row crosses the pool's pipe as its columns (the pool counts dicts with a key)
            yield RunRow.from_dict(item) if type(item) is dict else item
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None


def _ray_execute(run: Run) -> dict:
    _single_thread()
    return execute(run)


def _ray_execute_batch(group: list[Run], device: str, rows) -> int:
    """One group as one Ray task; each row goes into the ``rows`` queue (a Ray actor) as its run
    leaves the batch, and the group's progress (ints) between them."""
    _single_thread()
    return _train_group(group, device, rows.put, rows.put)


RAY_CONNECT_SECONDS = 10.0  # how long a Ray cluster's address may take to answer


def check_reachable(address: str, seconds: float = RAY_CONNECT_SECONDS) -> None:
    """Refuse a Ray cluster address whose host does not answer on its port within ``seconds``
    (``ray.init`` would try for minutes); ``auto`` and addresses without a port are left to Ray."""
    import socket

    where = address.removeprefix("ray://")
    host, _, port = where.rpartition(":")
    if address == "auto" or not host or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=seconds).close()
    except OSError as exc:
        reason = f"no answer within {seconds:g} s" if isinstance(exc, TimeoutError) else exc.strerror or exc
        raise UsageError(
            f"cannot reach the Ray cluster at {address}: {reason}",
            hint="start it with `ray start --head`, or leave out --address for a local instance",
        ) from None


class RayExecutor:
    """Ray tasks, one CPU each: a local instance of ``workers`` CPUs, or the cluster at ``address``.

    ``batch`` > 1 (or a GPU ``device``): each task trains a group of runs as one computation, as the
    batched executor's workers do (:func:`batches`), with one GPU per task on a GPU device. Rows
    come back through a Ray queue as each run leaves its group; a group whose worker dies is run
    again from its start, and the rows it had already given are stored once (the store's key)."""

    name = "ray"

    def __init__(
        self,
        workers: int | None = None,
        address: str | None = None,
        max_retries: int = 3,
        batch: int = 1,
        device: str = "cpu",
    ):
        if batch < 1:
            raise UsageError(f"--batch must be at least 1, got {batch}")
        try:
            import ray
        except ImportError:
            raise UsageError(
                "the ray executor needs Ray", hint="pip install 'hybrid[study]' (or pip install ray)"
            ) from None
        if address is not None:
            check_reachable(address)
        self.ray = ray
        self.workers = workers
        self.address = address
        self.max_retries = max_retries
        self.batch = batch
        self.device = device
        self.task_major = batch > 1 or device != "cpu"  # groups, as the batched executor's
        self._pending: list = []
        self._stdout = None
        self.claims: Claimant | None = None

    def run(self, runs: Sequence[Run]) -> Iterator[dict | int]:
        mine = _claimed(self.claims, runs)  # Ray queues every task at once: they are claimed at once
        kept = {run.key for run in mine}
        for run in runs:
            if run.key not in kept:
                yield ClaimedElsewhere.of(run.key)
        runs = mine
        if not runs:
            return
        ray = self.ray
        # Ray's driver prints worker deaths and the like to sys.stdout: send them to stderr while
        # Ray runs, so that stdout keeps only the command's own output (one JSON object, --json).
        self._stdout, sys.stdout = sys.stdout, sys.stderr
        if not ray.is_initialized():
            options = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
            if self.address is None:
                options["num_cpus"] = self.workers or os.cpu_count() or 1
            try:
                ray.init(address=self.address, **options)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise UsageError(
                    f"cannot reach the Ray cluster at {self.address}: {exc}",
                    hint="start it with `ray start --head`, or leave out --address for a local instance",
                ) from None
        if self.task_major:  # groups
            yield from self._run_batches(runs)
            return
        task = ray.remote(num_cpus=1, max_retries=self.max_retries)(_ray_execute)
        self._pending = [task.remote(run) for run in runs]
        while self._pending:
            ready, self._pending = ray.wait(self._pending, num_returns=1)
            yield ray.get(ready[0])

    def _run_batches(self, runs: Sequence[Run]) -> Iterator[dict | int]:
        import queue

        from ray.util.queue import Queue

        ray = self.ray
        gpus = 1 if self.device.startswith("cuda") else 0
        if gpus and not ray.cluster_resources().get("GPU"):
            raise UsageError(
                f"--device {self.device}: the Ray cluster has no GPU",
                hint="start Ray on a machine with one, or leave out --device",
            )
        rows = Queue(actor_options={"num_cpus": 0})
        task = ray.remote(num_cpus=1, num_gpus=gpus, max_retries=self.max_retries)(_ray_execute_batch)
        self._pending = [task.remote(group, self.device, rows) for group in batches(runs, self.batch)]
        while True:
            try:
                yield rows.get(timeout=0.5)
                continue
            except queue.Empty:
                pass
            if not self._pending:  # every task returned, after putting its rows: none is on its way
                break
            ready, self._pending = ray.wait(self._pending, num_returns=len(self._pending), timeout=0)
            for ref in ready:
                ray.get(ref)  # raises a task's exception here (after its retries)

    def close(self) -> None:
        for ref in self._pending:
            self.ray.cancel(ref, force=True)
        self._pending = []
        if self.ray.is_initialized():
            self.ray.shutdown()
        if self._stdout is not None:
            sys.stdout, self._stdout = self._stdout, None


def batches(runs: Sequence[Run], size: int, per_job: int | None = None) -> list[list[Run]]:
    """The runs grouped by task and network shape (what one batched computation may share:
    :func:`hybrid.learn.batched.batch_key`), in their order, at most ``size`` a group (a run with
    demonstrations is a group of its own, as its key says); with ``per_job`` (more than ``size``),
    jobs of up to ``per_job`` runs, each trained ``size`` at a time, the others taking the rows of
    runs that leave (the trainer's ``slots``).

    The groups of the first task come first, then the next task's. Within a group, runs that take
    the same path through an update come together (the same target source, double estimate, memory
    and estimate), so that a batch need not do the work of several paths (the batched learner
    evaluates every estimate the batch's agents use, and double agents' extra pass), and runs that
    tend to stop at similar times share a batch. Each agent's numbers do not depend on which others
    share its batch. In a job of ``per_job`` runs the runs come one of each replay memory and
    environment setting in turn, since a run that leaves is followed in its row by one of the
    same memory and setting (``BatchedTrainer._refill``): so every kind keeps runs waiting about
    as long as the others."""
    from hybrid.learn.batched import batch_key
    from hybrid.learn.config import TrainConfig

    groups: dict[tuple, list[tuple[tuple, Run]]] = {}
    tasks: dict[str, int] = {}  # the tasks in the order they come
    for run in runs:
        config = TrainConfig.from_dict(run.config)
        tasks.setdefault(run.task, len(tasks))
        key = (run.task, batch_key(config))
        path = (config.source, config.double, config.memory, config.estimate)
        groups.setdefault(key, []).append((path, run))
    # one task's groups before the next's, so that each task's runs are complete as early as they can
    # be (a resumed study's missing runs would otherwise come in whatever order they were missed)
    order = sorted(groups, key=lambda key: tasks[key[0]])  # stable: first come first within a task
    ordered = [[run for _, run in sorted(groups[key], key=lambda pair: pair[0])] for key in order]
    step = size if per_job is None or per_job <= size else per_job
    jobs = [group[i : i + step] for group in ordered for i in range(0, len(group), step)]
    return jobs if step == size else [_taking_turns(job) for job in jobs]


def _taking_turns(runs: list[Run]) -> list[Run]:
    """The runs one of each (replay memory, environment setting) in turn, each kind in its order."""
    from itertools import zip_longest

    from hybrid.learn.batched import ENV_FIELDS
    from hybrid.learn.config import TrainConfig

    kinds: dict[tuple, list[Run]] = {}
    for run in runs:
        config = TrainConfig.from_dict(run.config)
        kind = (config.memory == "per", *(getattr(config, name) for name in ENV_FIELDS))
        kinds.setdefault(kind, []).append(run)
    return [run for turn in zip_longest(*kinds.values()) for run in turn if run is not None]


def _batch_worker_init() -> None:
    """A batched worker: its SIGTERM handler holds the stop request its batches watch."""
    from hybrid.learn.batched import StopRequest

    _pool_worker_init()
    signal.signal(signal.SIGTERM, CheckpointAndStop(StopRequest()))


class CheckpointAndStop:
    """A batched worker's SIGTERM handler (the pool's close, when the study is interrupted; a job
    scheduler's notice): the batch in flight saves its checkpoint at the end of its iteration and
    the worker exits, so that the next call (or another worker) goes on from there; with none in
    flight, it exits now. The handler owns the worker's :class:`~hybrid.learn.batched.StopRequest`;
    a job finds it as the process's SIGTERM handler (:func:`worker_stop_request`)."""

    def __init__(self, request) -> None:
        self.request = request

    def __call__(self, signum, frame) -> None:
        if not self.request.request():
            raise SystemExit(128 + signum)


def worker_stop_request():
    """The stop request this process's SIGTERM handler makes (a batched worker's), or None."""
    handler = signal.getsignal(signal.SIGTERM)
    return handler.request if isinstance(handler, CheckpointAndStop) else None


def _run_group(payload: tuple, emit) -> None:
    """The batched executor's job: one group; each row goes to the study process as its run leaves
    the batch, and the group's progress (ints) between them; a group that goes on from a checkpoint
    an earlier call saved (``earlier``) first sends a :class:`~hybrid.study.job.Resumed`.

    With ``claims``, the group's runs are claimed together as the worker takes the job: a new group
    trains the runs no other process holds (a :class:`ClaimedElsewhere` for each of the others,
    and its checkpoint named by the runs it keeps); a group that goes on from a checkpoint, or
    again after its worker died (``wanted``), trains all of ``wanted`` or none of them."""
    runs, device, checkpoint, every, wanted, earlier, slots, *claimed = payload  # claims: optional, last
    claims = claimed[0] if claimed else None
    if claims is not None:
        asked = [run for run in runs if wanted is None or run.key in wanted]
        kept = {run.key for run in _claimed(claims, asked, together=wanted is not None)}
        for run in asked:
            if run.key not in kept:
                emit(ClaimedElsewhere.of(run.key))
        if not kept:
            return
        if wanted is None:
            runs, checkpoint = _kept(runs, checkpoint, kept)
        else:
            wanted = set(wanted) & kept
    resumed = (lambda n: emit(Resumed(n))) if earlier else None

    def rows(row: RunRow) -> None:  # as its columns through the pool's pipe (LocalExecutor._supervise)
        emit(row.to_dict())

    _train_group(runs, device, rows, emit, checkpoint, every, wanted, resumed, worker_stop_request(), slots)


def _kept(runs: list[Run], checkpoint: str | None, kept: set[str]) -> tuple[list[Run], str | None]:
    """A new group less the runs other processes hold, and its checkpoint's file for what is left."""
    runs = [run for run in runs if run.key in kept]
    if checkpoint is not None:
        checkpoint = str(Path(checkpoint).with_name(f"{_group_name(runs)}.pt"))
    return runs, checkpoint


def _train_group(
    runs: list[Run],
    device: str,
    emit,
    progress=None,
    checkpoint=None,
    every: float = 600.0,
    wanted=None,
    resumed=None,
    stop=None,
    slots=None,
) -> int:
    """One group of :func:`batches`: ``emit`` gets each row as its run leaves the group;
    ``progress`` the agent-iterations done since its last call, before the rows they include;
    ``checkpoint``, ``every``, ``wanted``, ``resumed``, ``stop``, ``slots``: :func:`~hybrid.study.job.execute_batch`'s."""
    from hybrid.study.job import execute_batch

    rows = execute_batch(
        runs,
        device,
        emit=emit,
        progress=progress,
        checkpoint=checkpoint,
        checkpoint_every=every,
        wanted=wanted,
        resumed=resumed,
        stop=stop,
        slots=slots,
    )
    return len(rows)


class BatchedExecutor(LocalExecutor):
    """A pool of ``workers`` processes, each training a group of up to ``batch`` runs that share a
    task and a network shape as one computation (the batched learner). Each row comes back as its
    run leaves the batch (its stop rule or the cap), so a killed study loses only the runs still
    training in the groups in flight; the groups' progress (ints) comes between the rows."""

    name = "batched"
    task_major = True
    _initializer = staticmethod(_batch_worker_init)
    # a job holds up to this many batches' worth of runs (see per_job). 1: one batch a job, no runs
    # waiting. bench_study --estimate (2026-12-24) found jobs of 4 batches' worth (the paper study's
    # 8 jobs of 160) 1.5 % less CPU than batches of 40 whose rows empty, but 16 % longer on 2 workers
    # (the last job's worker finishes late), so the default stays 1
    REFILLS = 1

    def __init__(
        self,
        workers: int | None = None,
        batch: int = 40,
        device: str = "cpu",
        checkpoints: str | Path | None = None,
        checkpoint_every: float = 600.0,
    ):
        if batch < 1:
            raise UsageError(f"--batch must be at least 1, got {batch}")
        if checkpoint_every <= 0:
            raise UsageError(f"--checkpoint-every must be more than 0 seconds, got {checkpoint_every:g}")
        super().__init__(workers)
        self.batch = batch
        self.device = device
        self.checkpoints = Path(checkpoints) if checkpoints is not None else None
        self.checkpoint_every = checkpoint_every

    def per_job(self, runs: int) -> int:
        """How many runs a job holds (trained ``batch`` at a time, the others refilling the rows
        of runs that leave): up to ``REFILLS`` batches' worth, but no more than leaves every
        worker a job."""
        return max(self.batch, min(self.batch * self.REFILLS, -(-runs // self.workers)))

    def jobs(self, runs: Sequence[Run]) -> list[tuple[list[Run], str | None, set[str] | None]]:
        """The groups to train: first those a checkpoint holds (the runs it was made with, its
        file, the keys of ``runs`` among them), then :func:`batches` of the other runs, each with
        the file its checkpoints go to (none without ``checkpoints``)."""
        import json

        out: list[tuple[list[Run], str | None, set[str] | None]] = []
        todo = {run.key for run in runs}
        claimed: set[str] = set()
        if self.checkpoints is not None and self.checkpoints.is_dir():
            for sidecar in sorted(self.checkpoints.glob("*.json")):
                saved = sidecar.with_suffix(".pt")
                try:
                    group = [Run(**data) for data in json.loads(sidecar.read_text())["runs"]]
                except (OSError, ValueError, KeyError, TypeError):
                    group = []
                wanted = {run.key for run in group} & todo - claimed
                damaged = not group or not saved.is_file() or _group_name(group) != sidecar.stem
                if (
                    not wanted
                    and not damaged
                    and self.claims is not None
                    and self.claims.unstored(run.key for run in group)
                ):
                    continue  # not this call's runs (--limit, --shard, another process's)
                if not wanted or damaged:
                    sidecar.unlink(missing_ok=True)  # done, damaged or never saved: start afresh
                    saved.unlink(missing_ok=True)
                    continue
                out.append((group, str(saved), wanted))
                claimed |= wanted
        fresh = [run for run in runs if run.key not in claimed]
        for group in batches(fresh, self.batch, self.per_job(len(fresh))):
            path = None if self.checkpoints is None else self.checkpoints / f"{_group_name(group)}.pt"
            out.append((group, str(path) if path else None, None))
        return out

    def run(self, runs: Sequence[Run]) -> Iterator[dict | int]:
        jobs = self.jobs(runs)
        if not jobs:
            return
        resumed = [wanted for _, _, wanted in jobs if wanted is not None]
        if resumed:
            print(
                f"batched: {sum(map(len, resumed))} runs go on from the checkpoints of {len(resumed)} "
                f"batches in {self.checkpoints}",
                file=sys.stderr,
                flush=True,
            )

        elsewhere: set[str] = set()  # the runs that other processes held when a job claimed them

        def again(payload: tuple, missing: set[str]) -> tuple:  # the runs it has not given yet
            group, device, path, every, wanted, _, slots, claims = payload  # (this call counted what it did)
            if wanted is None and claims is not None:  # a new group keeps what its claims left it
                group, path = _kept(group, path, {run.key for run in group} - elsewhere)
            return group, device, path, every, missing, False, slots, claims

        def what(payload: tuple) -> tuple[str, str]:
            group, _, path, _, _, _, _, _ = payload
            saved = path is not None and Path(path).is_file()
            return (
                f"a batch of {len(group)} runs of {group[0].task}",
                "it goes on from its checkpoint" if saved else "it is trained again from its start",
            )

        for item in self._supervise(
            _run_group,
            [
                (
                    group,
                    self.device,
                    path,
                    self.checkpoint_every,
                    wanted,
                    wanted is not None,
                    self.batch,
                    self.claims,
                )
                for group, path, wanted in jobs
            ],
            keys=[{run.key for run in group} if wanted is None else set(wanted) for group, _, wanted in jobs],
            again=again,
            what=what,
        ):
            if isinstance(item, ClaimedElsewhere):
                elsewhere.add(item["key"])
            yield item


def _group_name(group: Sequence[Run]) -> str:
    """A group's checkpoint name: a hash of its runs' keys, in order."""
    import hashlib

    return hashlib.sha256("\n".join(run.key for run in group).encode()).hexdigest()[:20]


EXECUTORS = {"local": LocalExecutor, "batched": BatchedExecutor, "ray": RayExecutor, "inline": InlineExecutor}


def make_executor(
    name: str,
    workers: int | None = None,
    address: str | None = None,
    batch: int | None = None,
    device: str = "cpu",
    checkpoints: str | Path | None = None,
    checkpoint_every: float = 600.0,
) -> Executor:
    """The executor ``name``; ``batch`` None means the batched executor's 40, or one run per Ray task."""
    if name not in EXECUTORS:
        raise UsageError(f"unknown executor {name!r}", hint=f"choose one of {', '.join(EXECUTORS)}")
    if checkpoints is not None and name != "batched":
        raise UsageError("checkpoints of batches are for --executor batched")
    if address is not None and name != "ray":
        raise UsageError("--address is for --executor ray")
    if name not in ("batched", "ray"):
        if device != "cpu":
            raise UsageError(
                "--device is for --executor batched or ray", hint="the other executors train on the CPU"
            )
        if batch is not None:
            raise UsageError(
                "--batch is for --executor batched or ray", hint="the other executors train one run at a time"
            )
    if name == "ray":
        return RayExecutor(workers, address, batch=1 if batch is None else batch, device=device)
    if name == "batched":
        return BatchedExecutor(workers, 40 if batch is None else batch, device, checkpoints, checkpoint_every)
    if checkpoints is not None:
        raise UsageError(
            "checkpoints are for --executor batched", hint="the other executors train one run at a time"
        )
    return EXECUTORS[name](workers)
