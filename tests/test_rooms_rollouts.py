"""Labels on the states a room agent itself reaches (hybrid.general.rooms: visited_neighbourhood,
rollout_paths, rollout_labels, train_room_agent's rollouts): DAgger's aggregation with the planner
as the expert, on the kitchen's objectives."""

from __future__ import annotations

import random

from hybrid.general.rooms import (
    plan_neighbourhood,
    rollout_labels,
    rollout_paths,
    train_room_agent,
    visited_neighbourhood,
)
from hybrid.planning.planner import Limits, astar
from hybrid.sim import simulator_of
from tests.conftest import TINY_ROOM_AGENT, by_name


def optimal_path(task) -> list[int]:
    sim, states = simulator_of(task), [task.initial_state]
    for op in astar(task).plan:
        states.append(sim.successor(states[-1], op))
    return states


def detour(task) -> tuple[list[int], int]:
    """A path that takes a wrong step at its second state (one that raises the optimal cost), then
    follows A*'s plan from there; and the index of the state of the wrong step."""
    sim, plan = simulator_of(task), optimal_path(task)
    state = plan[1]
    cost = astar(task, start=state).cost
    for op in sim.applicable(state):
        after = sim.successor(state, op)
        rest = astar(task, Limits(nodes=50_000), start=after)
        if rest.cost is not None and rest.cost + task.operator_costs[op] > cost:
            path = [plan[0], state, after]
            for step in rest.plan:
                path.append(sim.successor(path[-1], step))
            return path, 1
    raise AssertionError("no wrong step found")


def test_an_optimal_rollout_adds_values_but_no_successors(kitchen_goals):
    task = by_name(kitchen_goals, "boil-water").task
    labels = visited_neighbourhood(task, 0, [optimal_path(task)], random.Random(0), successors=None)
    assert labels and all(s.q_labels is None for s in labels)
    values = {s.state: s.value for s in labels}
    assert values[task.initial_state] == astar(task).cost


def test_labels_start_at_the_first_bad_decision_and_are_optimal_costs(kitchen_goals):
    task = by_name(kitchen_goals, "boil-water").task
    path, wrong_at = detour(task)
    labels = visited_neighbourhood(task, 0, [path], random.Random(0), successors=None, limit_nodes=50_000)
    by_state = {s.state: s for s in labels}
    sim = simulator_of(task)
    assert all(by_state[s].q_labels is None for s in path[:wrong_at]), "before the mistake: values only"
    wrong = by_state[path[wrong_at]]
    assert sorted(wrong.operators) == sorted(sim.applicable(path[wrong_at])), "every successor labelled"
    assert min(wrong.q_labels) == wrong.value
    taken = wrong.successors.index(path[wrong_at + 1])
    assert wrong.q_labels[taken] > wrong.value, "the step the policy took is ranked below the best"
    assert by_state[path[wrong_at + 1]].q_labels, "after the mistake too"
    for labelled in random.Random(3).sample(labels, 10):
        assert labelled.value == astar(task, Limits(nodes=50_000), start=labelled.state).cost


def test_known_states_and_drawn_successors(kitchen_goals):
    task = by_name(kitchen_goals, "boil-water").task
    path, wrong_at = detour(task)
    sim = simulator_of(task)
    drawn = visited_neighbourhood(task, 0, [path], random.Random(0), successors=1, limit_nodes=50_000)
    wrong = next(s for s in drawn if s.state == path[wrong_at])
    assert path[wrong_at + 1] in wrong.successors, "the policy's own step is always labelled"
    best = sim.successor(path[wrong_at], astar(task, start=path[wrong_at]).plan[0])
    assert len(wrong.successors) <= 3 and (best in wrong.successors or min(wrong.q_labels) == wrong.value)
    skipped = visited_neighbourhood(task, 0, [path], random.Random(0), None, 50_000, known={path[wrong_at]})
    assert all(s.q_labels is None for s in skipped if s.state == path[wrong_at])


def test_rollouts_are_labelled_cached_and_trained_on(kitchen_goals, tmp_path):
    goals = [by_name(kitchen_goals, "boil-water")]
    agent = train_room_agent(goals, seed=0, random_states=False, **TINY_ROOM_AGENT)
    paths = rollout_paths(agent, goals[0].task, starts=2, seed=0, longest=10)
    assert len(paths) == 3 and paths[0][0] == goals[0].task.initial_state
    assert all(len(p) <= 11 for p in paths)
    assert rollout_paths(agent, goals[0].task, starts=2, seed=0, longest=10) == paths, "seeded"
    known = {s.state for s in plan_neighbourhood(goals[0].task, 0, random.Random(0)) if s.q_labels}
    first = rollout_labels(goals[0], 0, agent, "tiny", 0, 4, 5_000, 2, known, tmp_path)
    assert list(tmp_path.glob("rollouts-*.json")), "kept in the cache"
    again = rollout_labels(goals[0], 0, None, "tiny", 0, 4, 5_000, 2, known, tmp_path)  # read, not rolled out
    assert [(s.state, s.value, s.q_labels) for s in again] == [(s.state, s.value, s.q_labels) for s in first]
    run = lambda: train_room_agent(  # noqa: E731
        goals, seed=0, random_states=False, rollouts=[("tiny", agent)], rollout_starts=2,
        rollout_successors=4, label_cache=tmp_path, **TINY_ROOM_AGENT,
    )  # fmt: skip
    one, two = run(), run()
    training = one.config["training"]
    assert training["rollouts"] == ["tiny"] and training["rollout_labelled_states"] == len(first)
    plain = train_room_agent(goals, seed=0, random_states=False, label_cache=tmp_path, **TINY_ROOM_AGENT)
    assert training["labelled_states"] > plain.config["training"]["labelled_states"]
    for a, b in zip(one.network.state_dict().values(), two.network.state_dict().values(), strict=True):
        assert (a == b).all(), "the same seed, the same weights"


def test_the_first_bad_decision_of_a_rollout(kitchen_goals):
    from bench.bench_rooms import first_bad_decision

    goal = by_name(kitchen_goals, "boil-water")
    agent = train_room_agent([goal], seed=0, random_states=False, **TINY_ROOM_AGENT)
    row = first_bad_decision(agent, goal)
    assert not row["optimal"], "three steps of training do not give the optimal plan"
    assert row["chosen"] not in row["optimal_operators"] and row["step"] >= 1
    assert row["optimal_cost"] == astar(goal.task).cost
    assert set(row["values"]) == {row["chosen"], *row["optimal_operators"]}


def test_the_greedy_choice_against_the_labels_of_its_training_goals(kitchen_goals, tmp_path):
    from argparse import Namespace

    from bench.bench_rooms import training_decisions

    goal = by_name(kitchen_goals, "boil-water")
    agent = train_room_agent([goal], seed=0, random_states=False, label_cache=tmp_path, **TINY_ROOM_AGENT)
    args = Namespace(seed=0, data_seed=0, successors="all", limit=5_000)
    found = training_decisions(agent, [goal], args, tmp_path)
    entry = found[goal.objective]
    plan_states = [s for s in plan_neighbourhood(goal.task, 0, random.Random(0)) if s.q_labels]
    assert entry["decisions"] == len(plan_states) and 0 <= entry["right"] <= entry["decisions"]
    assert entry["mean_value_error"] > 0, "three steps of training do not fit the labels"
