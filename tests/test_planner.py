"""Optimal planning: known optimal lengths, agreement with exact distances, limits, unsolvability."""

from __future__ import annotations

import random

import pytest

from hybrid.model import load_task
from hybrid.model.parse import parse_files
from hybrid.planning.exact import explore
from hybrid.planning.heuristics import RelaxedTask
from hybrid.planning.planner import Limits, PlanResult, Status, astar, bfs, execute
from hybrid.planning.relevance import relevant_projection
from hybrid.registry import plan
from hybrid.testing.crosscheck import validate_with_unified_planning

from .conftest import DOMAINS, KITCHEN_PROBLEMS, ipc_params, ipc_paths, project_paths, write_lock_task

SMALL = [
    ("kitchen", "boil-water"),
    ("blocksworld", "sussman"),
    ("gripper", "balls-2"),
    ("courier", "two-parcels"),
]


def test_plan_result_invariant():
    with pytest.raises(ValueError, match="status solved with plan None"):
        PlanResult(Status.SOLVED, "x")
    with pytest.raises(ValueError, match="status unsolvable with plan"):
        PlanResult(Status.UNSOLVABLE, "x", plan=(1,))
    with pytest.raises(ValueError, match="only a solved result can be optimal"):
        PlanResult(Status.LIMIT, "x", optimal=True)
    assert PlanResult(Status.SOLVED, "x", plan=()).length == 0


@pytest.mark.parametrize("case", ipc_params())
def test_ipc_optimal_lengths_and_validation(case):
    domain, problem = ipc_paths(case)
    task = load_task(domain, problem)
    parsed = parse_files(domain, problem)
    expected = int(case["optimal_length"])
    for planner in ("bfs", "astar"):
        result = plan(task, planner)
        assert result.status is Status.SOLVED and result.optimal, result
        assert result.length == expected, f"{planner}: {result.length} != {expected}"
        states = execute(task, result.plan)
        assert task.goal_reached(states[-1])
        assert validate_with_unified_planning(parsed, task, list(result.plan))


@pytest.mark.parametrize("problem", KITCHEN_PROBLEMS)
def test_kitchen_planners_agree(problem):
    task = load_task(*project_paths("kitchen", problem))
    lengths = {name: plan(task, name).length for name in ("bfs", "astar")}
    lengths["astar-hmax"] = astar(task, heuristic="hmax").length
    lengths["bfs-unpruned"] = bfs(task, prune=False).length
    assert len(set(lengths.values())) == 1, lengths


@pytest.mark.parametrize(("domain", "problem"), SMALL)
def test_planners_match_exact_distances(domain, problem):
    task = load_task(*project_paths(domain, problem))
    space = explore(task)
    rng = random.Random(0)
    states = rng.sample(space.states, min(25, len(space.states)))
    for state in states:
        distance = space.distances[state]
        for result in (
            bfs(task, start=state),
            astar(task, start=state),
            astar(task, start=state, reduce=False),
            astar(task, start=state, heuristic="hmax"),
            bfs(task, start=state, reduce=True),
        ):
            if distance is None:
                assert result.status is Status.UNSOLVABLE
            else:
                assert result.length == distance, (task.describe(state), result.planner)
                assert task.goal_reached(execute(task, result.plan, start=state)[-1])


# An operator whose conditional effect reads what the same operator adds: q needs two applications.
# hmax counts both (2); LM-cut's cut charges the operator's shared cost once (1); both are <= 2.
SELF_ENABLING_DOMAIN = """(define (domain self-enabling) (:requirements :conditional-effects)
  (:predicates (p) (q))
  (:action a :parameters () :effect (and (p) (when (p) (q)))))"""
SELF_ENABLING_PROBLEM = "(define (problem two-steps) (:domain self-enabling) (:init) (:goal (q)))"


def _self_enabling_task(folder):
    (folder / "domain.pddl").write_text(SELF_ENABLING_DOMAIN)
    (folder / "problem.pddl").write_text(SELF_ENABLING_PROBLEM)
    return load_task(folder / "domain.pddl", folder / "problem.pddl")


def _assert_admissible(task):
    """hmax and LM-cut are each at most the true distance; neither bounds the other with
    conditional effects, so their order is not checked."""
    space = explore(task)
    relaxed = RelaxedTask(task)
    for state in space.states:
        distance = space.distances[state]
        if distance is None:
            continue
        lmcut, hmax = relaxed.lmcut(state), relaxed.hmax_value(state)
        assert hmax <= distance and lmcut <= distance, (task.describe(state), hmax, lmcut, distance)


@pytest.mark.parametrize(("domain", "problem"), SMALL)
def test_heuristics_are_admissible(domain, problem):
    _assert_admissible(load_task(*project_paths(domain, problem)))


def test_hmax_may_exceed_lmcut_with_conditional_effects(tmp_path):
    task = _self_enabling_task(tmp_path)
    relaxed = RelaxedTask(task)
    assert (relaxed.hmax_value(task.initial_state), relaxed.lmcut(task.initial_state)) == (2, 1)
    assert astar(task).length == 2 == astar(task, heuristic="hmax").length
    _assert_admissible(task)


def test_relevance_drops_what_the_goal_cannot_use():
    task = load_task(*project_paths("kitchen", "make-breakfast"))
    projection = relevant_projection(task)
    names = {task.operators[i].name for i in projection.operators}
    assert "(turn_stove_fire2)" not in names
    assert projection.relevant_atoms.bit_count() < len(task.atoms)
    assert "(close fridge)" in names  # the goal wants the fridge shut: deleting door_open matters


def test_unsolvable_is_proven_by_exhaustion(tmp_path):
    task = load_task(*write_lock_task(tmp_path))
    assert RelaxedTask(task).lmcut(task.initial_state) == 2  # relaxed-solvable: only search can tell
    for result in (bfs(task), astar(task), astar(task, heuristic="hmax"), bfs(task, prune=False)):
        assert result.status is Status.UNSOLVABLE and result.plan is None
        assert "explored" in result.message


def test_node_limit(tmp_path):
    task = load_task(*project_paths("kitchen", "make-ramen"))
    result = bfs(task, Limits(nodes=50))
    assert result.status is Status.LIMIT and result.plan is None and result.expanded == 50
    assert bfs(task, Limits(nodes=1)).message == "stopped after 1 expansion (limit)"
    assert astar(task, Limits(nodes=5)).status is Status.LIMIT
    assert astar(task, Limits(nodes=0)).status is Status.LIMIT
    assert bfs(task, Limits(seconds=1e-9)).status is Status.LIMIT
    assert astar(task, Limits(seconds=1e-9)).status is Status.LIMIT


def test_unbounded_limits():
    task = load_task(*project_paths("kitchen", "boil-water"))
    for search in (bfs, astar):
        result = search(task, Limits(nodes=None, seconds=None))
        assert result.status is Status.SOLVED and result.length == 8


def test_plans_are_deterministic():
    task = load_task(*project_paths("kitchen", "make-affogato"))
    assert astar(task).plan == astar(task).plan
    assert bfs(task).plan == bfs(task).plan


def test_a_callers_alarm_passes_through_the_search(tmp_path):
    """An outer CPU-time limit around ``plan`` (as the general check's rollout limit sets) that rings
    inside the Python A* reaches the caller: the search does not report it as its own limit (it did,
    with no expansion count, and ``astar`` by name then failed comparing that count)."""
    from hybrid.general.generators import generate_problems
    from hybrid.planning.planner import _alarm, _TimeUp

    (tmp_path / "p.pddl").write_text(generate_problems("blocksworld", 14, 1, 3)[0].text)
    task = load_task(DOMAINS / "blocksworld" / "domain.pddl", tmp_path / "p.pddl")
    with pytest.raises(_TimeUp), _alarm(0.0, cpu_time=True):
        plan(task, "astar", Limits())
    solved = plan(task, "astar", Limits(seconds=0.0))  # its own alarm, or its clock: its own limit
    assert solved.status is Status.LIMIT


def _fourteen_blocks(tmp_path):
    from hybrid.general.generators import generate_problems

    (tmp_path / "p.pddl").write_text(generate_problems("blocksworld", 14, 1, 3)[0].text)
    return load_task(DOMAINS / "blocksworld" / "domain.pddl", tmp_path / "p.pddl")


@pytest.mark.parametrize("planner", ["astar-python", "anytime"])
def test_a_callers_cpu_limit_stops_every_search_and_is_not_swallowed(tmp_path, planner):
    """``cpu_limit`` around a search with no limit of its own: the search stops at the caller's
    limit and the caller learns it (``reached``); the anytime loop caught every alarm as its own
    and returned its best plan so far. The alarm's TimeUp carries the search's expansions."""
    from hybrid.planning.planner import TimeUp, _alarm, cpu_limit

    task = _fourteen_blocks(tmp_path)
    unlimited = Limits(nodes=None, seconds=None)
    with cpu_limit(0.3) as limit:
        plan(task, planner, unlimited)
    assert limit.armed and limit.reached
    with pytest.raises(TimeUp) as caught, _alarm(0.3, cpu_time=True):
        plan(task, planner, unlimited)
    assert caught.value.progress is not None and caught.value.progress.expanded > 0


def test_cpu_limit_lets_an_enclosing_alarm_pass_and_runs_unlimited_where_it_cannot_arm():
    from hybrid.planning.planner import TimeUp, _alarm, cpu_limit

    # the enclosing alarm holds SIGPROF: the inner one is not armed
    with pytest.raises(TimeUp), _alarm(0.0, cpu_time=True), cpu_limit(30.0) as inner:
        while True:
            pass
    assert not inner.armed and not inner.reached
    with cpu_limit(30.0) as quick:
        total = sum(range(1000))
    assert quick.armed and not quick.reached and total == 499500


def test_a_search_stopped_by_its_own_alarm_reports_its_expansions():
    """A step the search cannot split (a compiled chunk, one LM-cut on a huge task) runs past the
    limit: the wrapper's alarm stops it and the result says how many expansions it made."""
    from hybrid.planning.planner import _projected, reporting

    def unsplittable(task, limits, start=None):  # expands without looking at its clock
        expanded = 0
        with reporting(lambda: PlanResult(Status.LIMIT, "unsplittable", expanded=expanded)):
            while True:
                expanded += 1

    search = _projected(unsplittable, lambda task, options: "unsplittable")
    task = load_task(*project_paths("blocksworld", "sussman"))
    result = search(task, Limits(seconds=0.05, cpu_time=True))
    assert result.status is Status.LIMIT and result.expanded > 0
    assert result.seconds >= 0.05 and "relevant_atoms" in result.stats


def test_the_switch_off_rule_stops_stubborn_sets_that_prune_too_little(tmp_path):
    """Pruning counts the applicable and the kept operators of its first ``after`` calls and stops
    the stubborn sets when they pruned under ``min_pruned`` of them: in the visits task they keep
    1 of 8 moves (7/8 pruned), so a rule asking for 90 % stops them and one asking for 50 % does not."""
    from hybrid.planning.pruning import Pruning, StubbornSets, SwitchOff
    from hybrid.sim import simulator_of

    from .test_pruning import VISITS_DOMAIN, VISITS_PROBLEM

    (tmp_path / "domain.pddl").write_text(VISITS_DOMAIN)
    (tmp_path / "problem.pddl").write_text(VISITS_PROBLEM)
    task = load_task(tmp_path / "domain.pddl", tmp_path / "problem.pddl", use_cache=False)
    state = task.initial_state
    applicable = simulator_of(task).applicable_mask(state)
    for min_pruned, stopped in ((0.9, True), (0.5, False)):
        pruning = Pruning(StubbornSets(task), SwitchOff(after=1, min_pruned=min_pruned))
        assert pruning(state, applicable).bit_count() == 1
        assert pruning.stats()["pruned_share"] == 0.875
        assert ("stubborn_sets_off_after" in pruning.stats()) is stopped
        assert pruning(state, applicable) == (
            applicable if stopped else pruning.sets.prune(state, applicable)
        )
    result = astar(task, switch_off=SwitchOff(after=1, min_pruned=0.9))
    assert result.stats["stubborn_sets_off_after"] == 1 and result.length == 4
