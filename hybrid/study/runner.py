"""The study runner: the runs a store lacks, handed to an executor, each result stored as it comes.

:func:`run_study` is the loop (one run is :func:`hybrid.study.job.execute`): bind
the store to the study, skip the keys it holds, stream the rest through the executor, write each
result in one transaction, and show runs done, agent-iterations/s and an ETA.

Several processes may run one study into one store (a job array, two terminals): each run is
claimed in the store right before it trains (:class:`~hybrid.study.store.Claimant`; the executor
does it where it dispatches), a heartbeat renews this process's claims while it trains, and a run
another process holds is left to it. When the executor is done, the runs whose claims have gone
meanwhile (their process died and the lease expired, or it stopped) and that are still missing are
trained in another round. Every claim of this process is released when it stops.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from tqdm import tqdm

from hybrid.study.executors import ClaimedElsewhere, Executor
from hybrid.study.job import Resumed
from hybrid.study.spec import StudySpec
from hybrid.study.store import DEFAULT_LEASE, Claimant, Heartbeat, Store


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
    iterations: int  # agent-iterations this call trained (a run resumed from a checkpoint: its part)
    complete: bool
    stored: int = 0  # the study's runs (the shard's) the store holds at the end
    claimed_elsewhere: int = 0  # runs this call left to other processes that held them
    others_training: int = 0  # the study's runs that other processes hold at the end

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
    lease: float = DEFAULT_LEASE,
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
    runs in flight have done (before this call too, for those resumed from a checkpoint).

    ``lease``: seconds a claim of this process lives unless renewed (its heartbeat renews it every
    third of that); a run that another process holds is left to it, and taken when its lease expires
    before this call ends. The lines and the outcome say what the store holds, what this call
    trained and what other processes are training."""
    store.bind(spec)
    claimant = Claimant.here(store, lease)
    runs = spec.runs()
    if shard is not None:
        runs = runs[shard[0] - 1 :: shard[1]]
    keys = {run.key for run in runs}
    done = store.done_keys()
    missing = [run for run in runs if run.key not in done]
    if getattr(executor, "task_major", False):  # one task after the other (the sort is stable)
        missing.sort(key=lambda run: spec.tasks.index(run.task))
    stored_before = len(runs) - len(missing)
    held = store.held_by_others(claimant.owner, keys)
    todo = [run for run in missing if run.key not in held]
    if limit is not None:
        todo = todo[:limit]
    if status is not None:
        others_text = f", {len(held)} being trained by other processes" if held else ""
        status(
            f"{spec.name}: {stored_before}/{len(runs)} runs stored{others_text}; training {len(todo)} now "
            f"(executor {executor.name})"
        )
    started = last_status = time.perf_counter()
    ran = duplicates = 0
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
        others = len(store.held_by_others(claimant.owner, keys))
        return (
            f"{spec.name}: {len(store.done_keys() & keys)}/{len(runs)} runs stored, {ran} this call in "
            f"{_duration(elapsed)}, {progressed():,} agent-iterations ({progressed() / max(elapsed, 1e-9):,.0f}/s)"
            + (f", {others} being trained by other processes" if others else "")
            + eta_text(elapsed)
        )

    bar = tqdm(
        total=len(runs),
        initial=len(runs) - len(todo) if limit is None else len(done),
        disable=not progress,
        unit="run",
        desc=spec.name,
        dynamic_ncols=True,
    )
    claims_here = hasattr(executor, "claims")  # else each round's runs are claimed before it starts
    if claims_here:
        executor.claims = claimant
    task_of = {run.key: run.task for run in runs}
    elsewhere: set[str] = set()  # runs left to the other processes that held them

    def leave(key: str) -> None:
        elsewhere.add(key)
        left[task_of[key]] -= 1

    heartbeat = Heartbeat(claimant)
    heartbeat.start()
    try:
        batch = todo
        while batch:  # a round: the executor over ``batch``
            if not claims_here:
                mine = set(claimant.claim(run.key for run in batch))
                for run in batch:
                    if run.key not in mine:
                        leave(run.key)
                batch = [run for run in batch if run.key in mine]
            trained_before = ran + duplicates
            for row in executor.run(batch):
                if isinstance(row, Resumed):
                    resumed += row.iterations
                elif isinstance(row, int):  # progress of the runs in flight
                    reported += row
                elif isinstance(row, ClaimedElsewhere):
                    leave(row["key"])
                else:  # a RunRow
                    if store.add(row):
                        ran += 1
                    else:
                        duplicates += 1
                    received += row.iterations
                    left[row.task] -= 1
                    runs_of_task, sum_of_task = stored.get(row.task, (0, 0))
                    stored[row.task] = (runs_of_task + 1, sum_of_task + row.iterations)
                    last = row.label
                    bar.update(1)
                now = time.perf_counter()
                elapsed = now - started
                bar.set_postfix_str(
                    f"{progressed() / max(elapsed, 1e-9):,.0f} agent-it/s{eta_text(elapsed)}, last {last}"
                )
                if status is not None and now - last_status >= status_every:
                    status(account(now))
                    last_status, told = now, ran + duplicates
            # the next round: the missing runs that nobody holds now (a claim expired or released)
            taken = store.done_keys() | store.held_by_others(claimant.owner, keys)
            again = [run for run in missing if run.key not in taken]
            if limit is not None:
                again = again[: max(0, limit - ran - duplicates)]
            if ran + duplicates == trained_before and {r.key for r in again} == {r.key for r in batch}:
                break  # nothing trained, and nothing new to try
            for run in again:
                elsewhere.discard(run.key)
                left[run.task] += 1
            batch = again
    finally:
        bar.close()
        executor.close()  # (a batched worker saves its batch before its claims go)
        heartbeat.stop()
        if status is not None and told != ran + duplicates:
            status(account(time.perf_counter()))
    others = store.held_by_others(claimant.owner, keys)  # before the stored: a run in neither is free
    final = store.done_keys()
    return StudyOutcome(
        study=spec.name,
        store=str(store.path),
        executor=executor.name,
        runs=len(runs),
        already_done=len(done & keys),
        ran=ran,
        duplicates=duplicates,
        seconds=time.perf_counter() - started,
        iterations=progressed(),  # as the status lines count them: not a resumed run's earlier part
        complete=final >= keys,
        stored=len(final & keys),
        claimed_elsewhere=len(elsewhere - final),
        others_training=len(others - final),
    )


def _duration(seconds: float) -> str:
    """``seconds`` as 42 s, 12 min or 3.4 h."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
