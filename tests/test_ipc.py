"""The IPC optimal track (../shared/data/ipc-opt, skipped when absent): on the first problem of
every one of the 88 domains, hybrid's A* (LM-cut; the compiled core where it runs) and Fast
Downward's A* with LM-cut, each with 10 s of CPU time, find the same optimal cost where both solve,
and hybrid's plan replays to the goal at that cost. (That every domain loads:
tests/test_lenient.py; the survey over all 440 cases at 60 s: bench/bench_ipc.py, docs/ipc.md.)"""

from __future__ import annotations

import warnings

import pytest

from bench.bench_ipc import IPC_OPT, read_cases
from hybrid.errors import PDDLWarning
from hybrid.model import load_task
from hybrid.planning import downward
from hybrid.planning.compiled import run_astar
from hybrid.planning.planner import Limits, Status, execute

LIMIT = 10.0  # CPU seconds for each planner's search


def _first_problems() -> list:
    if not (IPC_OPT / "cases.tsv").is_file():
        return [
            pytest.param(
                None, marks=pytest.mark.skip(reason=f"IPC optimal-track cases not found at {IPC_OPT}")
            )
        ]
    firsts: dict[str, dict] = {}
    for case in read_cases(IPC_OPT):
        firsts.setdefault(case["domain_name"], case)
    return [pytest.param(case, id=name) for name, case in firsts.items()]


@pytest.mark.slow
@pytest.mark.parametrize("case", _first_problems())
def test_the_optimal_cost_agrees_with_fast_downward(case):
    if downward.driver() is None:
        pytest.skip("up-fast-downward is not installed")
    domain, problem = IPC_OPT / case["domain"], IPC_OPT / case["problem"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PDDLWarning)
        task = load_task(domain, problem, use_cache=False)
    mine = run_astar(task, Limits(nodes=None, seconds=LIMIT, cpu_time=True), heuristic="lmcut")
    if mine.status is not Status.SOLVED:
        pytest.skip(f"hybrid's A* did not solve it within {LIMIT:g} s ({mine.status.value})")
    assert task.goal_reached(execute(task, mine.plan)[-1])
    assert task.plan_cost(mine.plan) == mine.cost
    # its translator given time enough (its own CPU limit, 10 s by default, would skip a large grounding)
    theirs = downward.run(domain, problem, search_seconds=LIMIT, translate_seconds=300)
    if theirs.status != "solved":
        pytest.skip(f"Fast Downward did not solve it within {LIMIT:g} s ({theirs.status})")
    assert mine.cost == theirs.cost, f"hybrid {mine.cost}, Fast Downward {theirs.cost} ({theirs.search})"
