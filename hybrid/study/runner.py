"""The study runner: the runs a store lacks, handed to an executor, each result stored as it comes.

:func:`run_study` is the loop (one run is :func:`hybrid.study.job.execute`): bind
the store to the study, skip the keys it holds, stream the rest through the executor, write each
result in one transaction, and show runs done, agent-iterations/s and an ETA.
"""

from __future__ import annotations

import time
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
    spec: StudySpec, store: Store, executor: Executor, progress: bool = False, limit: int | None = None
) -> StudyOutcome:
    """Run the study's missing runs (at most ``limit`` of them) into ``store``."""
    store.bind(spec)
    runs = spec.runs()
    done = store.done_keys()
    todo = [run for run in runs if run.key not in done]
    if limit is not None:
        todo = todo[:limit]
    started = time.perf_counter()
    ran = duplicates = iterations = 0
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
            elapsed = time.perf_counter() - started
            bar.set_postfix(agent_it_s=f"{iterations / max(elapsed, 1e-9):,.0f}", last=row["label"])
    finally:
        bar.close()
        executor.close()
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
