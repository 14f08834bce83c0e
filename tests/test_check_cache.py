"""hybrid.learn.check's start-state cache: a pool per task, limit and seed in a process, the last
KEPT_TASKS tasks kept, and nothing printed when the interpreter tears the module down at exit."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import hybrid.learn.check as check
from hybrid.model import load_task

from .conftest import project_paths

PAPER = project_paths("kitchen", "boil-water-paper")


def test_the_cache_keeps_the_last_tasks_asked(monkeypatch):
    monkeypatch.setattr(check, "_FOUND", type(check._FOUND)())
    monkeypatch.setattr(check, "KEPT_TASKS", 2)
    tasks = [load_task(*PAPER) for _ in range(3)]  # three task objects of one problem
    first = check.start_states(tasks[0])
    check.start_states(tasks[1])
    assert check.start_states(tasks[0]).pool is first.pool  # asked again: found, and now the newest
    check.start_states(tasks[2])
    assert list(check._FOUND) == [id(tasks[0]), id(tasks[2])]  # tasks[1], the least recent, forgotten
    assert check.start_states(tasks[1]).pool is not first.pool


def test_exit_prints_nothing_after_start_states_were_found():
    """The cache's dict freed while its module's names are None (as at interpreter exit): an
    earlier weak-reference callback read the module's cache there and printed 'Exception ignored
    ... TypeError'. A real exit is checked too."""
    script = textwrap.dedent(
        f"""
        import hybrid.learn.check as check
        from hybrid.model import load_task
        task = load_task({str(PAPER[0])!r}, {str(PAPER[1])!r})
        check.start_states(task)
        del task
        found, check._FOUND = check._FOUND, None
        found.clear()
        """
    )
    # the second half: a fresh process that finds start states and exits normally
    exit_script = textwrap.dedent(
        f"""
        import hybrid.learn.check as check
        from hybrid.model import load_task
        check.start_states(load_task({str(PAPER[0])!r}, {str(PAPER[1])!r}))
        """
    )
    for text in (script, exit_script):
        done = subprocess.run([sys.executable, "-c", text], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr, done.stderr


def test_sampled_start_states_search_on_one_kept_planner():
    """A sampled pool's searches (PlannerSearch: the compiled core's set-up built once for the
    task) give the Python A*'s optimal costs and valid plans, state by state; the search pickles
    without its kept set-up (a checkpoint holds the pool) and searches again after."""
    import pickle

    from hybrid.planning.planner import astar
    from hybrid.sim import simulator_of

    task = load_task(*PAPER)
    pool = check.start_states(task, max_states=50, sample=12, seed=5)
    assert pool.sampled and len(pool.states) == 12
    sim = simulator_of(task)
    for state, plan, distance in zip(pool.states, pool.plans, pool.distances, strict=True):
        assert distance == astar(task, start=state).cost
        for op in plan:
            state = sim.successor(state, op)
        assert task.goal_reached(state)
    from hybrid.validate import PlannerSearch

    search = PlannerSearch()
    first = search(task, pool.states[0])
    copy = pickle.loads(pickle.dumps(search))
    assert copy._planner is None and copy(task, pool.states[0]).cost == first.cost
