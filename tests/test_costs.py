"""Action costs end to end: parsed, grounded onto the operators, searched cost-optimally, judged.

tests/pddl/roads is a tiny cost domain written for these tests (a truck on weighted roads: the
shortest plan, 7 steps, costs 30; the cheapest, 9 steps, costs 14). Fast Downward, run on the same
files by its own driver, is the judge of the optimal cost, and unified-planning's validator of the
plans. Random tasks with random costs check that hmax and LM-cut stay at most the true cost
(Dijkstra over the whole state space) and that A* and uniform-cost search find it.
"""

from __future__ import annotations

import random
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hybrid.compare import compare, render
from hybrid.errors import PDDLSemanticError, PDDLWarning, UnsupportedFeatureError
from hybrid.model import load_task
from hybrid.model.cache import task_from_json, task_to_json
from hybrid.model.ground import ground
from hybrid.model.parse import parse_files, parse_texts
from hybrid.planning import downward
from hybrid.planning.exact import explore, optimal_values
from hybrid.planning.heuristics import HEURISTICS, RelaxedTask
from hybrid.planning.planner import Status, astar, bfs
from hybrid.plans import format_plan, parse_plan_text, plan_cost_line
from hybrid.testing.generators import random_task
from tests.conftest import SHARED, project_paths

ROADS = Path(__file__).resolve().parent / "pddl" / "roads"
DOMAIN, PROBLEM = ROADS / "domain.pddl", ROADS / "problems" / "detour.pddl"
# the 7-step plan, the shortest: the direct road twice
SHORTEST = ["(load k1 t a)", "(drive t a f)", "(drive t f d)", "(load k2 t d)", "(drive t d f)",
            "(unload k1 t f)", "(unload k2 t f)"]  # fmt: skip


@pytest.fixture(scope="module")
def roads():
    return load_task(DOMAIN, PROBLEM, use_cache=False)


def test_operators_carry_their_costs(roads):
    assert not roads.unit_costs and not roads.uniform_costs
    costs = roads.operator_costs
    assert costs.dtype == np.int64 and not costs.flags.writeable and len(costs) == len(roads.operators)
    assert costs[roads.operator("(drive t a f)")] == 10  # a static cost function from :init
    assert costs[roads.operator("(drive t c d)")] == 1
    assert costs[roads.operator("(load k1 t a)")] == 2  # a constant
    assert costs[roads.operator("(unload k2 t f)")] == 1
    assert roads.plan_cost([roads.operator(name) for name in SHORTEST]) == 30
    assert "action-costs" in roads.features


def test_unit_cost_tasks_stay_unit(boil_water):
    assert boil_water.unit_costs and boil_water.uniform_costs
    assert set(boil_water.operator_costs) == {1}


def test_without_a_metric_every_action_costs_one():
    text = PROBLEM.read_text().replace("(:metric minimize (total-cost))", "")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PDDLWarning)
        task = ground(parse_texts(DOMAIN.read_text(), text, str(DOMAIN), "p.pddl").lifted)
    assert task.unit_costs


def test_both_readers_give_the_same_costs(roads):
    up = ground(parse_files(DOMAIN, PROBLEM, reader="unified-planning").lifted)
    assert up == roads  # operators compare their costs too
    assert list(up.operator_costs) == list(roads.operator_costs)


def test_the_cache_keeps_costs(roads):
    again = task_from_json(task_to_json(roads))
    assert again == roads and list(again.operator_costs) == list(roads.operator_costs)


@pytest.mark.parametrize("heuristic", sorted(HEURISTICS))
def test_astar_finds_the_cheapest_plan(roads, heuristic):
    result = astar(roads, heuristic=heuristic)
    assert result.status is Status.SOLVED and result.optimal
    assert (result.cost, result.length) == (14, 9)
    assert roads.plan_cost(result.plan) == result.cost


def test_breadth_first_becomes_uniform_cost_search(roads):
    result = bfs(roads)
    assert result.planner == "ucs" and result.status is Status.SOLVED
    assert (result.cost, result.length) == (14, 9)
    assert result.to_dict(roads)["cost"] == 14


def test_fast_downward_finds_the_same_optimal_cost(roads):
    if downward.driver() is None:
        pytest.skip("up-fast-downward is not installed")
    judge = downward.run(DOMAIN, PROBLEM, search_seconds=30)
    assert judge.status == "solved", judge.message
    assert judge.cost == astar(roads).cost == 14


def _validates(parsed, task, plan) -> tuple[bool, object]:
    """unified-planning's sequential validator on the plan: (valid, the metric's value)."""
    from unified_planning.plans import ActionInstance, SequentialPlan
    from unified_planning.shortcuts import PlanValidator

    problem = parsed.up_problem
    steps = []
    for op in plan:
        operator = task.operators[op]
        action = problem.action(parsed.checked.reader_name("action", operator.schema))
        steps.append(
            ActionInstance(
                action, [problem.object(parsed.checked.reader_name("object", a)) for a in operator.args]
            )
        )
    # by name: the kind check refuses cost functions left undefined for pairs without a road
    with PlanValidator(name="sequential_plan_validator") as validator, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "cannot establish whether ... can validate"
        outcome = validator.validate(problem, SequentialPlan(steps))
    metric = next(iter(outcome.metric_evaluations.values()), None) if outcome.metric_evaluations else None
    return outcome.status.name == "VALID", metric


def test_the_plans_are_valid_by_unified_plannings_validator(roads):
    parsed = parse_files(DOMAIN, PROBLEM)
    for planner in (astar, bfs):
        plan = planner(roads).plan
        valid, metric = _validates(parsed, roads, plan)
        assert valid and metric == 14


def test_plan_files_write_and_read_their_cost(roads, boil_water):
    plan = astar(roads).plan
    text = format_plan(roads, list(plan))
    assert text.endswith("; cost = 14 (general cost)\n")
    assert plan_cost_line(text) == 14
    assert [s.operator for s in parse_plan_text(text, roads)] == list(plan)
    assert plan_cost_line("(a)\n; cost = 9 (unit cost)\n") == 9 and plan_cost_line("(a)\n") is None
    assert ";" not in format_plan(boil_water, list(astar(boil_water).plan))  # unit costs: as before


def test_the_comparator_judges_cost(roads):
    shortest = [roads.operator(name) for name in SHORTEST]
    verdict = compare(roads, shortest)
    assert verdict.valid and verdict.reaches_goal
    assert (verdict.cost, verdict.optimal_cost, verdict.optimal) == (30, 14, False)
    assert verdict.length == 7 and verdict.optimal_length == 9  # shorter, and not optimal
    assert verdict.cost_ratio == pytest.approx(30 / 14)
    assert "optimal: no (cost 30, optimum 14, ratio 2.14; length 7" in render(verdict)
    best = compare(roads, astar(roads).plan)
    assert best.optimal and best.cost == 14
    # a reference without the optimal cost says nothing of optimality under action costs
    assert compare(roads, shortest, reference=astar(roads).plan, optimal_length=9).optimal is None


def test_exact_distances_by_cost(roads, boil_water):
    space = explore(roads)
    assert space.cost_distances[roads.initial_state] == 14
    assert space.distances[roads.initial_state] == 7  # steps: the shortest plan
    small = explore(boil_water)
    assert small.cost_distances == small.distances


def test_exact_values_under_a_cost_penalty_are_minus_the_cost_to_go(roads):
    space = explore(roads)
    values = optimal_values(
        space, reward="terminal", gamma=1.0, step_penalty=1.0, goal_reward=0.0, cost_penalty=True
    )
    checked = 0
    for state, value in values.state_values.items():
        if not roads.goal_reached(state):  # (an episode started at the goal must still act)
            assert value == pytest.approx(-space.cost_distances[state]), roads.describe(state)
            checked += 1
    assert checked > 100


def _random_cost_tasks(count: int, seed: int):
    rng = random.Random(seed)
    for _ in range(count):
        task = random_task(rng, atoms=rng.randint(4, 9), operators=rng.randint(4, 14))
        operators = tuple(replace(op, cost=rng.choice((0, 1, 2, 3, 5, 8))) for op in task.operators)
        yield replace(task, operators=operators)


@pytest.mark.parametrize("seed", range(3))
def test_heuristics_stay_admissible_and_searches_find_the_cheapest_cost(seed):
    checked = 0
    for task in _random_cost_tasks(40, seed):
        space = explore(task)
        truth = space.cost_distances
        relaxed = RelaxedTask(task)
        for state in space.states:
            true_cost = truth[state]
            if true_cost is None:
                continue
            assert relaxed.hmax_value(state) <= true_cost
            assert relaxed.lmcut(state) <= true_cost
        expected = truth[task.initial_state]
        for result in (astar(task), astar(task, heuristic="hmax"), astar(task, heuristic="blind"), bfs(task)):
            if expected is None:
                assert result.status is Status.UNSOLVABLE
            else:
                assert result.status is Status.SOLVED and result.cost == expected, result.planner
                checked += 1
    assert checked > 20


def _refused(domain: str, problem: str, error, match: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PDDLWarning)
        with pytest.raises(error, match=match):
            parse_texts(domain, problem, "d.pddl", "p.pddl")


def test_other_numeric_fluents_are_refused_by_name():
    domain, problem = DOMAIN.read_text(), PROBLEM.read_text()
    fuel = domain.replace(
        "(road-length ?from ?to - place) - number", "(road-length ?from ?to - place) (fuel ?t - truck)"
    )
    _refused(
        fuel.replace("(road ?from ?to))", "(road ?from ?to) (> (fuel ?t) 0))"),
        problem,
        UnsupportedFeatureError,
        r"numeric conditions \('>'\)",
    )
    _refused(
        fuel.replace("(at ?t ?to) (increase", "(at ?t ?to) (decrease (fuel ?t) 1) (increase"),
        problem,
        UnsupportedFeatureError,
        r"numeric fluents \(a numeric effect 'decrease'",
    )
    _refused(
        domain.replace("(increase (total-cost) 2)", "(increase (total-cost) (total-cost))"),
        problem,
        UnsupportedFeatureError,
        "neither a number nor a declared cost function",
    )
    _refused(
        domain,
        problem.replace("minimize (total-cost)", "maximize (total-cost)"),
        UnsupportedFeatureError,
        "the plan metric",
    )
    _refused(
        domain.replace(
            "(not (in ?k ?p)) (carried ?k ?t)",
            "(not (in ?k ?p)) (carried ?k ?t) (when (in ?k ?p) (increase (total-cost) 1))",
        ),
        problem,
        UnsupportedFeatureError,
        "action costs inside a conditional or universal effect",
    )


def test_a_cost_without_a_value_names_the_function():
    problem = PROBLEM.read_text().replace("(= (road-length c d) 1)", "")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PDDLWarning)
        lifted = parse_texts(DOMAIN.read_text(), problem, str(DOMAIN), "p.pddl").lifted
    with pytest.raises(
        PDDLSemanticError, match=r"\(drive t c d\) costs \(road-length c d\), which :init gives no value"
    ):
        ground(lifted)


def test_project_domains_keep_unit_costs():
    for domain, problem in (("kitchen", "boil-water"), ("blocksworld", "sussman")):
        assert load_task(*project_paths(domain, problem)).unit_costs


IPC_OPT = SHARED / "data" / "ipc-opt"
# small IPC optimal-track cases with action costs (both planners solve each in seconds)
SMALL_COST_CASES = [
    ("elevators-opt08-strips", "domain.pddl", "p01.pddl"),
    ("elevators-opt11-strips", "domain.pddl", "p01.pddl"),
    ("floortile-opt11-strips", "domain.pddl", "opt-p01-001.pddl"),
    ("caldera-split-opt18-adl", "domain.pddl", "p01.pddl"),
    ("ged-opt14-strips", "domain.pddl", "d-1-2.pddl"),
]


@pytest.mark.slow
@pytest.mark.parametrize("case", SMALL_COST_CASES, ids=[c[0] for c in SMALL_COST_CASES])
def test_ipc_costs_agree_with_fast_downward(case):
    domain, problem = (IPC_OPT / case[0] / name for name in case[1:])
    if not problem.is_file():
        pytest.skip(f"IPC optimal-track case not found at {problem}")
    if downward.driver() is None:
        pytest.skip("up-fast-downward is not installed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PDDLWarning)
        task = load_task(domain, problem, use_cache=False)
        parsed = parse_files(domain, problem)
    assert not task.unit_costs
    result = astar(task)
    judge = downward.run(domain, problem, search_seconds=60)
    assert result.status is Status.SOLVED and judge.status == "solved", judge.message
    assert result.cost == judge.cost
    valid, metric = _validates(parsed, task, result.plan)
    assert valid and metric == result.cost


def test_plan_command_reports_cost_and_length(capsys, tmp_path):
    import json

    from hybrid.cli import main

    out = tmp_path / "best.plan"
    assert main(["plan", str(DOMAIN), str(PROBLEM), "--json", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["cost"], data["length"], data["optimal"]) == (14, 9, True)
    assert plan_cost_line(out.read_text()) == 14
    assert main(["plan", str(DOMAIN), str(PROBLEM), "--planner", "bfs"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("; 9 steps, cost 14, optimal, ucs")
