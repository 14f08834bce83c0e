"""One study run, wherever it happens (a pool worker, a Ray worker, this process).

:func:`execute` trains one run (:func:`hybrid.learn.dqn.train`, the engine with K = 1),
:func:`execute_batch` a group of runs with the same engine (:mod:`hybrid.learn.batched`); both
keep each run's records in a :class:`~hybrid.learn.runs.MemoryLog` and take the reference from one
:class:`~hybrid.learn.reference.References` per task, and turn them into the same result row
(curves and reference, see :mod:`hybrid.study.store`).
"""

from __future__ import annotations

import functools
import os
import platform
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from hybrid.study.spec import Run
from hybrid.study.store import RunRow


@dataclass(frozen=True)
class Resumed:
    """What an executor yields when a batch goes on from a checkpoint saved by an earlier call: the
    agent-iterations its runs still training had done then. The runner's ETA counts them as done,
    and its rate, of this call's work, does not."""

    iterations: int


@functools.cache
def cpu_description() -> str:
    """The CPU as /proc/cpuinfo names it, with its widest vector extension (the machine's
    architecture elsewhere). A run's floats and speed depend on it: each row names it (``worker``),
    and the benchmarks' machine lines do."""
    try:
        info = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return platform.machine()
    fields = dict(
        (k.strip(), v.strip()) for k, _, v in (line.partition(":") for line in info.splitlines()) if v
    )
    flags = set(fields.get("flags", "").split())
    vector = next((f for f in ("avx512f", "avx2", "avx") if f in flags), "")
    name = fields.get("model name", platform.machine())
    family = f" family {fields['cpu family']} model {fields['model']}" if "cpu family" in fields else ""
    return f"{name}{family}, {vector.upper().replace('512F', '-512')}, {os.cpu_count()} cores"


def _curves(metrics: list[dict]) -> dict:
    train = [m for m in metrics if m["kind"] == "train"]
    test = [m for m in metrics if m["kind"] == "test"]
    return {
        "train": {
            "iteration": [m["iteration"] for m in train],
            "return": [m["return"] for m in train],
            "length": [m["length"] for m in train],
        },
        "test": {
            "iteration": [m["iteration"] for m in test],
            "return": [m["return"] for m in test],
            "length": [m["length"] for m in test],
            "success": [m["success"] for m in test],
            "optimal": [m["optimal"] for m in test],
            "values_global": [m["values"]["global"] for m in test if "values" in m],
            "values_local": [m["values"]["local"] for m in test if "values" in m],
        },
    }


def _atom_values(task, result) -> dict:
    from hybrid.learn.dqn import state_values

    singles = [1 << i for i in range(len(task.atoms))]  # the paper's Fig. 10: one atom alone
    return {"names": [str(a) for a in task.atoms], **state_values(result.agent, result.env, singles)}


def result_row(run: Run, task, result, metrics: list[dict], reference: dict) -> RunRow:
    """The store's row for one run: its outcome, curves and reference."""
    curves = _curves(metrics)
    curves["atoms"] = _atom_values(task, result)
    return RunRow(
        key=run.key,
        task=run.task,
        seed=run.seed,
        label=run.label,
        factors=run.factors,
        config=run.config,
        success=int(result.success),
        optimal=int(result.first_optimal_iteration is not None),
        first_success_iteration=result.first_success_iteration,
        first_optimal_iteration=result.first_optimal_iteration,
        iterations=result.iterations,
        episodes=result.episodes,
        seconds=round(result.seconds, 3),
        training_seconds=round(result.training_seconds, 3),
        stopped=result.stopped,
        worker=f"{socket.gethostname()}:{os.getpid()} ({cpu_description()})",
        finished=time.time(),
        reference=reference,
        curves=curves,
    )


def execute(run: Run) -> RunRow:
    """Train one run (K = 1) and return its result row."""
    import torch

    from hybrid.domains import resolve
    from hybrid.learn.config import TrainConfig
    from hybrid.learn.dqn import train
    from hybrid.learn.reference import References
    from hybrid.learn.runs import MemoryLog
    from hybrid.model import load_task

    torch.set_num_threads(1)
    task = load_task(*resolve(*run.domain_problem))
    config = TrainConfig.from_dict(run.config)
    references = References(task)
    log = MemoryLog()
    result = train(task, config, log=log, references=references)
    return result_row(run, task, result, log.records, references.of(config).record())


def execute_batch(
    runs: Sequence[Run],
    device: str = "cpu",
    emit: Callable[[RunRow], None] | None = None,
    progress: Callable[[int], None] | None = None,
    checkpoint: str | Path | None = None,
    checkpoint_every: float = 600.0,
    wanted: set[str] | None = None,
    resumed: Callable[[int], None] | None = None,
    stop=None,
    slots: int | None = None,
) -> list[RunRow]:
    """Train runs of one task that share a network shape (one :func:`~hybrid.learn.batched.batch_key`)
    as one computation (:class:`~hybrid.learn.batched.BatchedTrainer`); the rows equal
    :func:`execute`'s on CPU, but for ``seconds`` and ``training_seconds`` (the batch's until the
    run left it) and ``worker``. ``emit(row)`` gets each row as soon as its run leaves the batch; the
    rows are also returned, in the runs' order, when the whole batch is done. ``progress(n)``: the
    agent-iterations done since its last call, each time before the rows they include.

    ``checkpoint``: a file where the batch is saved every ``checkpoint_every`` seconds of training
    (the trainer and the rows given so far, with the runs beside it as ``.json``), and resumed
    from when it is there: a batch killed mid-run goes on where its last checkpoint was, to the
    numbers an uninterrupted batch gives. Both files go when the batch is done. ``wanted``: the
    keys still needed (a resumed batch trains and gives only these; None: all). ``resumed(n)``: on
    going on from a checkpoint, before any progress, the agent-iterations that the runs it trains
    on had done when it was saved. ``stop``: the :class:`~hybrid.learn.batched.StopRequest` the
    batch watches while it checkpoints (a batched worker's, which its SIGTERM handler makes;
    default: the trainer's own). ``slots``: how many runs train at once (default all); the others
    wait and take the rows of runs that leave."""
    import torch

    from hybrid.domains import resolve
    from hybrid.learn.batched import BatchedTrainer, batch_key, check_batchable, train_batched
    from hybrid.learn.config import TrainConfig
    from hybrid.learn.reference import References
    from hybrid.learn.runs import MemoryLog
    from hybrid.model import load_task

    torch.set_num_threads(1)
    if len({run.task for run in runs}) != 1:
        raise ValueError("execute_batch takes the runs of one task")
    task = load_task(*resolve(*runs[0].domain_problem))
    configs = [TrainConfig.from_dict(run.config) for run in runs]
    references = References(task)
    rows: list[RunRow | None] = [None] * len(runs)
    given: list[RunRow] = []  # the rows emitted so far (a checkpoint keeps them)
    index = {run.key: i for i, run in enumerate(runs)}

    def give(row: RunRow) -> None:
        rows[index[row.key]] = row
        if emit is not None and (wanted is None or row.key in wanted):
            emit(row)

    def finished(i: int, result) -> None:
        row = result_row(runs[i], task, result, logs[i].records, references.of(configs[i]).record())
        given.append(row)
        give(row)

    if len({batch_key(c) for c in configs}) != 1:  # several batches, one after the other: no checkpoints
        logs = [MemoryLog() for _ in runs]
        train_batched(
            task,
            configs,
            device=device,
            loggers=logs,
            finished=finished,
            on_progress=progress,
            references=references,
            max_batch=slots,
        )
        return [row for row in rows if row is not None]
    check_batchable(configs, device)
    path = Path(checkpoint) if checkpoint is not None else None
    saved = _load_checkpoint(path, runs, device) if path is not None and path.is_file() else None
    if saved is not None:
        trainer = saved["trainer"]
        logs = trainer.loggers
        for row in saved["rows"]:
            given.append(row)
            give(row)
        trainer.resume(
            finished=finished,
            on_progress=progress,
            stop=stop,
            keep_numbers={
                i for i, run in enumerate(runs) if rows[i] is None and (wanted is None or run.key in wanted)
            },
        )
        if resumed is not None:
            resumed(sum(min(trainer.own_iteration(a), a.config.iterations) for a in trainer.agents))
    else:
        logs = [MemoryLog() for _ in runs]
        trainer = BatchedTrainer(
            task,
            configs,
            device=device,
            loggers=logs,
            references=references,
            finished=finished,
            on_progress=progress,
            stop=stop,
            slots=slots,
        )
    if path is not None:
        import dataclasses
        import json

        def save(trainer: BatchedTrainer) -> None:
            described = [dataclasses.asdict(run) for run in runs]
            partial = path.with_name(path.name + ".partial")
            torch.save({"trainer": trainer, "rows": given, "runs": described}, partial)
            partial.replace(path)
            sidecar = path.with_suffix(".json")
            if not sidecar.is_file():
                sidecar.with_name(sidecar.name + ".partial").write_text(json.dumps({"runs": described}))
                sidecar.with_name(sidecar.name + ".partial").replace(sidecar)

        path.parent.mkdir(parents=True, exist_ok=True)
        trainer.set_checkpoint(save, checkpoint_every)
    trainer.run()
    if path is not None:
        path.unlink(missing_ok=True)
        path.with_suffix(".json").unlink(missing_ok=True)
    return [row for row in rows if row is not None]


def _load_checkpoint(path: Path, runs: Sequence[Run], device: str) -> dict | None:
    """A batch's checkpoint, or None (with a warning: the batch then starts afresh) when the file
    cannot be read or holds other runs."""
    import sys

    import torch

    try:
        saved = torch.load(path, weights_only=False, map_location=device)
        if [r["key"] for r in saved["runs"]] == [run.key for run in runs]:
            return saved
        problem = "it holds other runs than this batch's"
    except Exception as exc:  # a damaged or foreign pickle: any error unpickling can raise
        problem = f"it cannot be read ({type(exc).__name__}: {exc})"
    print(f"hybrid: {path}: {problem}; the batch starts afresh", file=sys.stderr, flush=True)
    return None
