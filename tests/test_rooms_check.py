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

    monkeypatch.setattr(rooms, "astar", no_search)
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
