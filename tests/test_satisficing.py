"""Satisficing search (gbfs, wastar, anytime) and h_FF: every plan replays to the goal, none is
called optimal unless an admissible search proved it, and plans only get shorter when shortened."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from hybrid.cli import main
from hybrid.domains import available_domains
from hybrid.model import load_task
from hybrid.planning.exact import explore
from hybrid.planning.planner import Limits, Status, astar, execute
from hybrid.planning.relaxed_plan import RelaxedPlanHeuristic
from hybrid.planning.satisficing import SATISFICING, anytime, gbfs, shorten, wastar
from hybrid.testing.generators import random_task
from tests.conftest import project_paths

ROADS = Path(__file__).resolve().parent / "pddl" / "roads"
BUILT_IN = [
    (name, problem)
    for name, entry in available_domains().items()
    if name in ("kitchen", "blocksworld", "gripper", "courier")
    for problem in entry.problems()
]


def reaches_goal(task, plan, start=None) -> bool:
    """The plan applies step by step and ends at the goal."""
    try:
        return task.goal_reached(execute(task, plan, start)[-1])
    except ValueError:  # a step that does not apply
        return False


@pytest.mark.parametrize(("domain", "problem"), BUILT_IN)
@pytest.mark.parametrize("planner", ["gbfs", "wastar"])
def test_satisficing_plans_reach_the_goal_and_are_not_called_optimal(domain, problem, planner):
    task = load_task(*project_paths(domain, problem))
    result = SATISFICING[planner](task, Limits(seconds=60))
    assert result.status is Status.SOLVED and reaches_goal(task, result.plan)
    assert not result.optimal
    assert result.cost == task.plan_cost(result.plan) >= astar(task).cost


def test_anytime_proves_the_optimum_on_small_tasks():
    for domain, problem in [("kitchen", "boil-water"), ("gripper", "balls-4")]:
        task = load_task(*project_paths(domain, problem))
        result = anytime(task, Limits(seconds=120))
        assert result.status is Status.SOLVED and result.optimal and reaches_goal(task, result.plan)
        assert result.cost == astar(task).cost
        costs = [step["cost"] for step in result.stats["improvements"]]
        assert costs == sorted(costs, reverse=True) and len(set(costs)) == len(costs)  # each one cheaper


def test_action_costs_guide_the_satisficing_searches():
    """On the weighted roads the shortest plan is not the cheapest: anytime ends at A*'s cost."""
    roads = load_task(ROADS / "domain.pddl", ROADS / "problems" / "detour.pddl")
    optimum = astar(roads).cost
    for planner in ("gbfs", "wastar"):
        result = SATISFICING[planner](roads, Limits(seconds=30))
        assert reaches_goal(roads, result.plan) and result.cost >= optimum
    best = anytime(roads, Limits(seconds=60))
    assert best.optimal and best.cost == optimum


def test_random_tasks_agree_with_the_state_space():
    """On random tasks (negative conditions, conditional effects, disjunctions): a plan exactly
    where the goal is reachable, UNSOLVABLE exactly where it is not."""
    rng = random.Random(4)
    for _ in range(60):
        task = random_task(rng, atoms=6, operators=8)
        solvable = explore(task).distances.get(task.initial_state) is not None
        for planner in ("gbfs", "wastar", "anytime"):
            result = SATISFICING[planner](task, Limits(seconds=10))
            if solvable:
                assert result.status is Status.SOLVED and reaches_goal(task, result.plan), planner
            else:
                assert result.status is Status.UNSOLVABLE, planner


def test_ff_is_zero_at_the_goal_and_infinite_only_at_relaxed_dead_ends():
    rng = random.Random(7)
    for _ in range(30):
        task = random_task(rng, atoms=6, operators=8)
        h = RelaxedPlanHeuristic(task)
        space = explore(task)
        for state in space.states:
            value, preferred = h(state)
            if task.goal_reached(state):
                assert value == 0 and preferred == []
            if space.distances.get(state) is not None:
                assert value < float("inf")  # a real plan is a relaxed plan
            assert all(task.operators[op].applicable(state) for op in preferred)


def test_shorten_cuts_cycles_and_needless_steps_back_to_an_optimal_plan():
    """An optimal plan with a cycle (two steps that undo each other) or one needless step put in:
    shortening gives the optimal plan back, and leaves the optimal plan alone."""
    task = load_task(*project_paths("kitchen", "boil-water"))
    plan = tuple(astar(task).plan)
    states = execute(task, plan)
    operators = task.operators
    cycles, needless = [], []
    for i, state in enumerate(states[:-1]):
        for a, op in enumerate(operators):
            if not op.applicable(state):
                continue
            after = op.apply(state)
            for b, back in enumerate(operators):
                if back.applicable(after) and back.apply(after) == state:
                    cycles.append((*plan[:i], a, b, *plan[i:]))
            padded = (*plan[:i], a, *plan[i:])
            if a != plan[i] and reaches_goal(task, padded):
                needless.append(padded)
    assert cycles and needless
    for longer in cycles[:20] + needless[:20]:
        assert reaches_goal(task, longer)
        assert len(shorten(task, longer)) == len(plan) and reaches_goal(task, shorten(task, longer))
    assert shorten(task, plan) == plan


def test_plan_command_says_the_plan_is_not_proven_optimal(capsys):
    assert main(["plan", "kitchen", "boil-water", "--planner", "gbfs", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["planner"] == "gbfs(ff)" and data["optimal"] is False and data["length"] >= 8
    assert main(["plan", "kitchen", "boil-water", "--planner", "wastar", "--weight", "1.5"]) == 0
    assert "not proven optimal, wastar(ff, w=1.5)" in capsys.readouterr().out
    assert main(["plan", "kitchen", "boil-water", "--planner", "gbfs", "--weight", "2"]) == 2
    assert "--weight applies to --planner wastar" in capsys.readouterr().err
    assert main(["plan", "kitchen", "boil-water", "--heuristic", "ff"]) == 2
    assert "not admissible" in capsys.readouterr().err


def test_wastar_refuses_a_weight_below_one():
    task = load_task(*project_paths("kitchen", "boil-water"))
    with pytest.raises(Exception, match="weight must be at least 1"):
        wastar(task, weight=0.5)


def test_gbfs_stops_at_its_limits():
    task = load_task(*project_paths("kitchen", "make-ramen"))
    result = gbfs(task, Limits(nodes=2, seconds=None))
    assert result.status is Status.LIMIT and result.plan is None


@pytest.mark.parametrize(
    "files",
    [
        project_paths("kitchen", "make-ramen"),
        project_paths("gripper", "balls-4"),
        (ROADS / "domain.pddl", ROADS / "problems" / "detour.pddl"),
    ],
)
def test_unified_plannings_validator_accepts_the_plans(files):
    from hybrid.model.parse import parse_files
    from hybrid.testing.crosscheck import validate_with_unified_planning

    task = load_task(*files)
    parsed = parse_files(*files)
    for planner in ("gbfs", "wastar"):
        plan = SATISFICING[planner](task, Limits(seconds=60)).plan
        assert validate_with_unified_planning(parsed, task, list(plan)), planner
