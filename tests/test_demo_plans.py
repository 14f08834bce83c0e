"""hybrid.learn.demos: the demonstrations' A* plans on an enumerated task are searched once per
process, task and seed (kept in the start-state pool), and are A*'s plans."""

from __future__ import annotations

import hybrid.registry as registry
from hybrid.learn.demos import demonstration_plans
from hybrid.model import load_task

from .conftest import project_paths

PAPER = project_paths("kitchen", "boil-water-paper")


def test_a_second_call_searches_no_start_state_again(monkeypatch):
    task = load_task(*PAPER)  # a task object no earlier test has asked about
    searched = []
    real = registry.plan

    def counting(task, name, **options):
        if "start" in options:
            searched.append(options["start"])
        return real(task, name, **options)

    monkeypatch.setattr(registry, "plan", counting)
    first = demonstration_plans(task, 20, seed=3)
    assert len(first) == 20 and len(searched) == len(set(searched)) == 19
    again = demonstration_plans(task, 20, seed=3)
    assert again == first and len(searched) == 19  # the pool kept the plans: no search
    for start, steps in first[1:]:
        assert steps == list(real(task, "astar", start=start).plan)  # A*'s own plan
    assert len(demonstration_plans(task, 20, seed=4)) == 20 and len(searched) > 19  # another seed's pool
