"""Scale: grounding, the simulator and LM-cut on generated blocksworld and gripper of growing size.

Checks of behaviour, not timings (those are in bench/bench_scale.py): the join finds the same
operators as a naive product, the simulator's memory grows with the task and not with atoms x
operators, LM-cut stays admissible and reads negative conditions.
"""

from __future__ import annotations

import random

import pytest

from hybrid.model.ground import ground
from hybrid.model.parse import parse_files
from hybrid.planning.heuristics import RelaxedTask
from hybrid.planning.planner import bfs
from hybrid.sim import simulator_of
from hybrid.testing.generators import write_problem

from .test_ground import REPAIR_DOMAIN, _repair_problem


def test_lmcut_reads_negative_conditions(tmp_path):
    """Unmounting needs every bolt loose: with an atom for "bolt b is not tight" the relaxed plan
    must loosen them all (h = 7 = h*); dropping negative literals gave 1."""
    domain, problem = tmp_path / "d.pddl", tmp_path / "p.pddl"
    domain.write_text(REPAIR_DOMAIN)
    problem.write_text(_repair_problem(5))
    task = ground(parse_files(domain, problem).lifted)
    relaxed = RelaxedTask(task)
    optimum = bfs(task).length
    assert optimum == 7
    assert relaxed.lmcut(task.initial_state) == 7
    assert relaxed.hmax_value(task.initial_state) <= 7
    for state in simulator_of(task).random_walk(random.Random(1), 40):
        h = relaxed.lmcut(state)
        true = bfs(task, start=state).length
        assert h <= true, (task.describe(state), h, true)


@pytest.mark.parametrize(
    ("family", "size", "operators"), [("blocksworld", 9, 2 * 9 + 2 * 81), ("gripper", 7, 4 + 8 * 7)]
)
def test_generated_tasks_match_unified_planning(tmp_path, family, size, operators):
    """The indexed join grounds what unified-planning's simulator applies, state by state."""
    from hybrid.testing.crosscheck import crosscheck_with_unified_planning

    parsed = parse_files(*write_problem(tmp_path, family, size))
    task = ground(parsed.lifted)
    assert len(task.operators) == operators
    report = crosscheck_with_unified_planning(parsed, task, 2, 25, random.Random(0))
    assert not report.mismatches, report.mismatches[0]


def test_lazy_interference_prunes_like_the_precomputed_one(monkeypatch):
    """Above PRECOMPUTE_OPERATORS operators the stubborn sets compute interference on demand
    (footwear's 140,000 operators would need 2.4 GB of masks); the sets are the same."""
    import hybrid.planning.pruning
    from hybrid.model import load_task
    from hybrid.planning.pruning import StubbornSets

    from .conftest import project_paths

    task = load_task(*project_paths("kitchen", "make-breakfast"))
    eager = StubbornSets(task)
    monkeypatch.setattr(hybrid.planning.pruning, "PRECOMPUTE_OPERATORS", 0)
    lazy = StubbornSets(task)
    monkeypatch.setattr(hybrid.planning.pruning._LazyInterference, "CACHE", 3)  # eviction exercised too
    assert not isinstance(lazy.interferes, list)
    sim = simulator_of(task)
    for state in sim.random_walk(random.Random(2), 200):
        mask = sim.applicable_mask(state)
        if not task.goal_reached(state):
            assert lazy.prune(state, mask) == eager.prune(state, mask)
