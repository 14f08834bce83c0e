"""The study runner: the runs a store lacks, handed to an executor, each result stored as it comes.

:func:`run_study` is the loop (one run is :func:`hybrid.study.job.execute`): bind
the store to the study, skip the keys it holds, stream the rest through the executor, write each
result in one transaction, and show runs done, agent-iterations/s and an ETA.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from tqdm import tqdm

from hybrid.study.executors import Executor
from hybrid.study.job import Resumed
from hybrid.study.spec import StudySpec
from hybrid.study.store import Store


@dataclass
class StudyOutcome:
    """What one call of :func:`run_study` did."""

    study: str
    store: str
    executor: str
    runs: int  # the study's runs
    already_done: int  # stored before this call
    ran: int  # finished and stored by this call
    duplicates: int  # results whose key was stored meanwhile (not written twice)
    seconds: float
    iterations: int  # agent-iterations of the runs this call finished
    complete: bool

    @property
    def iterations_per_s(self) -> float:
        return self.iterations / self.seconds if self.seconds > 0 else 0.0

    def to_dict(self) -> dict:
        data = dict(self.__dict__)
        data["iterations_per_s"] = round(self.iterations_per_s, 1)
        data["seconds"] = round(self.seconds, 2)
        return data


def run_study(
    spec: StudySpec,
    store: Store,
    executor: Executor,
    progress: bool = False,
    limit: int | None = None,
    shard: tuple[int, int] | None = None,
    status: Callable[[str], None] | None = None,
    status_every: float = 60.0,
) -> StudyOutcome:
    """Run the study's missing runs (at most ``limit`` of them) into ``store``.

    ``shard=(i, n)``: only the study's runs i, i + n, i + 2n, ... (1-based, in the study's order),
    so that n machines can share a study without overlap, each into a store of its own, merged
    afterwards (``hybrid merge``); the outcome's ``complete`` is then the shard's.

    ``progress``: a progress bar (for a terminal). ``status``: gets a line saying what this call
    will train, then a one-line account (runs stored, agent-iterations/s, the ETA) when a result
    or the executor's progress arrives, at most once in ``status_every`` seconds, and at the end
    unless the last line said it all (for logs, where a bar cannot draw).

    Agent-iterations count those of the runs still training where the executor reports them
    (the batched and grouped Ray executors do, see :class:`~hybrid.study.executors.Executor`).
    The ETA is the agent-iterations left at this call's rate: each missing run is expected to take
    the mean iterations of its task's stored runs (the cap while none is stored), less what the
    runs in flight have done (before this call too, for those resumed from a checkpoint)."""
    store.bind(spec)
    runs = spec.runs()
    if shard is not None:
        runs = runs[shard[0] - 1 :: shard[1]]
    done = store.done_keys()
    todo = [run for run in runs if run.key not in done]
    if getattr(executor, "task_major", False):  # one task after the other (the sort is stable)
        todo.sort(key=lambda run: spec.tasks.index(run.task))
    stored_before = len(runs) - len(todo)
    if limit is not None:
        todo = todo[:limit]
    if status is not None:
        status(
            f"{spec.name}: {stored_before}/{len(runs)} runs stored; training {len(todo)} now "
            f"(executor {executor.name})"
        )
    started = last_status = time.perf_counter()
    ran = duplicates = iterations = 0
    received = reported = 0  # agent-iterations: of the rows received; of the executor's progress
    resumed = 0  # agent-iterations that runs going on from an earlier call's checkpoints had done
    left = Counter(run.task for run in todo)  # runs not yet received, by task
    stored = store.iterations_by_task()  # task -> (runs, agent-iterations)
    told = -1  # results counted in the last status line
    last = ""  # the label of the last run received

    def progressed() -> int:  # agent-iterations this call, those of the runs in flight included
        # an executor that reports progress reports all of this call's (a run resumed from a
        # checkpoint brings a row of more iterations than this call trained); others, the rows'
        return reported or received

    def eta_text(elapsed: float) -> str:
        rate = progressed() / elapsed if elapsed > 0 else 0.0
        if not rate or not sum(left.values()):
            return ""
        expected = sum(
            n * (stored[task][1] / stored[task][0] if task in stored else spec.iterations)
            for task, n in left.items()
        )
        in_flight = max(0, reported + resumed - received)
        return f", ETA {_duration(max(0.0, expected - in_flight) / rate)}"

    def account(now: float) -> str:
        elapsed = now - started
        return (
            f"{spec.name}: {stored_before + ran}/{len(runs)} runs stored, {ran} this call in "
            f"{_duration(elapsed)}, {progressed():,} agent-iterations ({progressed() / max(elapsed, 1e-9):,.0f}/s)"
            f"{eta_text(elapsed)}"
        )

    bar = tqdm(
        total=len(runs),
        initial=len(runs) - len(todo) if limit is None else len(done),
        disable=not progress,
        unit="run",
        desc=spec.name,
        dynamic_ncols=True,
    )
    try:
        for row in executor.run(todo):
            if isinstance(row, Resumed):
                resumed += row.iterations
            elif isinstance(row, int):  # progress of the runs in flight
                reported += row
            else:
                if store.add(row):
                    ran += 1
                    iterations += row["iterations"]
                else:
                    duplicates += 1
                received += row["iterations"]
                left[row["task"]] -= 1
                runs_of_task, sum_of_task = stored.get(row["task"], (0, 0))
                stored[row["task"]] = (runs_of_task + 1, sum_of_task + row["iterations"])
                last = row["label"]
                bar.update(1)
            now = time.perf_counter()
            elapsed = now - started
            bar.set_postfix_str(
                f"{progressed() / max(elapsed, 1e-9):,.0f} agent-it/s{eta_text(elapsed)}, last {last}"
            )
            if status is not None and now - last_status >= status_every:
                status(account(now))
                last_status, told = now, ran + duplicates
    finally:
        bar.close()
        executor.close()
        if status is not None and told != ran + duplicates:
            status(account(time.perf_counter()))
    return StudyOutcome(
        study=spec.name,
        store=str(store.path),
        executor=executor.name,
        runs=len(runs),
        already_done=len(done & {run.key for run in runs}),
        ran=ran,
        duplicates=duplicates,
        seconds=time.perf_counter() - started,
        iterations=iterations,
        complete=store.done_keys() >= {run.key for run in runs},
    )


def _duration(seconds: float) -> str:
    """``seconds`` as 42 s, 12 min or 3.4 h."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
