"""The room agents' greedy check (hybrid.general.rooms.check_goals): A*'s optimum per goal, kept once.

The check compares each goal's greedy rollout with A*'s optimal cost; that search is the check's
costliest part on VEIL-500's rooms, so :func:`optimal_cost` keeps each goal's cost in a folder
under the cache directory, keyed by the domain's operators, the room's initial state, the goal and
the expansion limit.
"""

from __future__ import annotations

import pytest

from hybrid.general import rooms
from hybrid.general.rooms import check_goals, objective_goals, optimal_cost, optimum_key, train_room_agent
from hybrid.planning.planner import Limits, Status, astar


@pytest.fixture(scope="module")
def kitchen_goals():
    return {goal.name: goal for goal in objective_goals("kitchen")}


def test_the_optimum_is_astars_and_is_searched_once(kitchen_goals, tmp_path, monkeypatch):
    task = kitchen_goals["boil-water"].task
    expected = astar(task, Limits(nodes=20_000, seconds=None))
    assert expected.status is Status.SOLVED
    assert optimal_cost(task, 20_000, tmp_path) == expected.cost
    assert len(list(tmp_path.glob("*.json"))) == 1

    def no_search(*args, **kwargs):
        raise AssertionError("the kept optimum was searched again")

    monkeypatch.setattr(rooms, "run_astar", no_search)
    assert optimal_cost(task, 20_000, tmp_path) == expected.cost


def test_an_optimum_not_proved_within_the_limit_is_none_and_kept(kitchen_goals, tmp_path):
    task = kitchen_goals["make-breakfast"].task
    assert optimal_cost(task, 1, tmp_path) is None
    assert optimal_cost(task, 1, tmp_path) is None and len(list(tmp_path.glob("*.json"))) == 1


def test_the_key_tells_goals_rooms_and_limits_apart(kitchen_goals):
    boil, paper = kitchen_goals["boil-water"].task, kitchen_goals["boil-water-paper-goal"].task
    keys = {optimum_key(boil, 20_000), optimum_key(paper, 20_000), optimum_key(boil, 5_000)}
    assert len(keys) == 3
    assert optimum_key(boil, 20_000) == optimum_key(kitchen_goals["boil-water"].task, 20_000)


def test_check_goals_keeps_its_optima(kitchen_goals, tmp_path):
    goals = [kitchen_goals["boil-water"]]
    agent = train_room_agent(goals, random_states=False, successors=1, steps=2, layers=2, width=8)
    first = check_goals(agent, goals, cache=tmp_path)
    assert len(list(tmp_path.glob("*.json"))) == 1
    again = check_goals(agent, goals, cache=tmp_path)
    assert first["goals"][0]["optimal_length"] == again["goals"][0]["optimal_length"] is not None
    assert (
        check_goals(agent, goals, cache=False)["goals"][0]["optimal_length"]
        == first["goals"][0]["optimal_length"]
    )


def test_the_policy_check_on_start_states_stops_at_the_first_step_off_the_optimum(kitchen_goals):
    """check_room_agent's default (optimal_only) measures the same optimal share as the check that
    runs every rollout to its end, and leaves the share reaching the goal unmeasured (None)."""
    from hybrid.pipeline import check_room_agent

    goals = [kitchen_goals["boil-water"]]
    agent = train_room_agent(goals, random_states=False, successors=1, steps=20, layers=2, width=8)
    cut = check_room_agent(agent, goals, starts=4, seed=0)["goals"][0]["policy_check"]
    full = check_room_agent(agent, goals, starts=4, seed=0, optimal_only=False)["goals"][0]["policy_check"]
    assert cut["states"] == full["states"] == 4
    assert cut["optimal_only"] and not full["optimal_only"]
    assert cut["optimal"] == full["optimal"] and 0 <= full["optimal"] <= full["reaches_goal"] <= 1
    assert cut["reaches_goal"] is None
    summary = check_room_agent(agent, goals, starts=4, seed=0)["objectives"]["boil-water"]
    assert summary["policy_reaches_goal"] is None and summary["policy_optimal"] == cut["optimal"]


@pytest.mark.slow  # about 20 s at a load of 6 on 2 cores
def test_the_start_states_check_by_the_compiled_core_equals_the_python_astars(kitchen_goals, monkeypatch):
    """check_room_agent searches the sampled states with the compiled A*: the same start states and
    the same optimal share as with the Python A*, the reference."""
    from hybrid import pipeline

    goals = [kitchen_goals["boil-water"]]
    agent = train_room_agent(goals, random_states=False, successors=1, steps=20, layers=2, width=8)
    searched = []

    def counted(task, start):
        searched.append(start)
        return compiled(task, start)

    compiled = pipeline.compiled_astar
    monkeypatch.setattr(pipeline, "compiled_astar", counted)
    by_core = pipeline.check_room_agent(agent, goals, starts=4, seed=3)["goals"][0]
    assert searched, "the sampled states are searched by compiled_astar"
    monkeypatch.setattr(pipeline, "compiled_astar", lambda task, start: astar(task, start=start))
    by_python = pipeline.check_room_agent(agent, goals, starts=4, seed=3)["goals"][0]
    assert by_core["policy_check"] == by_python["policy_check"] and by_core["policy_check"]["states"] == 4
