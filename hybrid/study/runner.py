"""The study runner: the runs a store lacks, handed to an executor, each result stored as it comes.

:func:`run_study` is the loop (one run is :func:`hybrid.study.job.execute`): bind
the store to the study, skip the keys it holds, stream the rest through the executor, write each
result in one transaction, and show runs done, agent-iterations/s and an ETA.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from tqdm import tqdm

from hybrid.study.executors import Executor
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
    status: Callable[[str], None] | None = None,
    status_every: float = 60.0,
) -> StudyOutcome:
    """Run the study's missing runs (at most ``limit`` of them) into ``store``.

    ``progress``: a progress bar (for a terminal). ``status``: gets a one-line account (runs
    stored, agent-iterations/s, the ETA at the rate so far) when a result arrives, at most once in
    ``status_every`` seconds, and at the end unless the last line said it all (for logs, where a
    bar cannot draw)."""
    store.bind(spec)
    runs = spec.runs()
    done = store.done_keys()
    todo = [run for run in runs if run.key not in done]
    if getattr(executor, "task_major", False):  # one task after the other (the sort is stable)
        todo.sort(key=lambda run: spec.tasks.index(run.task))
    stored_before = len(runs) - len(todo)
    if limit is not None:
        todo = todo[:limit]
    started = last_status = time.perf_counter()
    ran = duplicates = iterations = 0
    told = -1  # results counted in the last status line

    def account(now: float) -> str:
        elapsed = now - started
        left = len(todo) - ran - duplicates
        eta = f", ETA {_duration(elapsed / (ran + duplicates) * left)}" if ran + duplicates and left else ""
        return (
            f"{spec.name}: {stored_before + ran}/{len(runs)} runs stored, {ran} this call in "
            f"{_duration(elapsed)}, {iterations:,} agent-iterations ({iterations / max(elapsed, 1e-9):,.0f}/s){eta}"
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
            if store.add(row):
                ran += 1
                iterations += row["iterations"]
            else:
                duplicates += 1
            bar.update(1)
            now = time.perf_counter()
            bar.set_postfix(agent_it_s=f"{iterations / max(now - started, 1e-9):,.0f}", last=row["label"])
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
