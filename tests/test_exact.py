"""Exact values: state graph, distances, optimal returns under both reward schemes."""

from __future__ import annotations

import networkx as nx
import pytest

from hybrid.model import load_task
from hybrid.planning.exact import explore, optimal_values
from hybrid.plans import read_plan

from .conftest import DOMAINS, project_paths


@pytest.fixture(scope="module")
def space(boil_water):
    return explore(boil_water)


def test_state_graph(space, boil_water, tmp_path):
    assert space.states[0] == boil_water.initial_state
    assert len(space.states) == len(set(space.states))
    assert space.distances[boil_water.initial_state] == 8
    assert all(space.distances[space.states[g]] == 0 for g in space.goal_states)
    path = tmp_path / "graph.graphml"
    space.write_graphml(path)
    graph = nx.read_graphml(path)
    assert graph.number_of_nodes() == len(space.states)
    assert graph.number_of_edges() == len(space.edges)
    assert graph.nodes["0"]["atoms"] == "(on kettle sink)"


def test_terminal_values_have_a_closed_form(space):
    """With terminal-only rewards, V*(s) = -0.01 (1 - g^d) / (1 - g) + g^(d-1) for a goal d steps away."""
    gamma = 0.9
    values = optimal_values(space, reward="terminal", gamma=gamma)
    for state in space.states:
        d = space.distances[state]
        if d is None or d == 0:
            continue
        expected = -0.01 * (1 - gamma**d) / (1 - gamma) + gamma ** (d - 1)
        assert values.state_values[state] == pytest.approx(expected, abs=1e-9)


def test_values_satisfy_bellman(space, boil_water):
    for reward in ("intermediate", "terminal"):
        values = optimal_values(space, reward=reward)
        for state in space.states[:200]:
            qs = [q for (s, _), q in values.q_values.items() if s == state]
            best = max([*qs, -0.01 + 0.9 * values.state_values[state]])
            assert values.state_values[state] == pytest.approx(best, abs=1e-9)


def test_values_along_table_1(space, boil_water):
    plan = [s.operator for s in read_plan(DOMAINS / "kitchen/plans/boil-water.paper.plan", boil_water)]
    values = optimal_values(space, reward="intermediate")
    along = values.along(boil_water, plan)
    assert len(along) == 9 and along[-1] == 0.0
    assert along[7] == pytest.approx(0.99)  # S7: one step from the goal
    terminal = optimal_values(space, reward="terminal").along(boil_water, plan)
    assert terminal[:8] == sorted(terminal[:8])  # on an optimal path, terminal-only values only grow


def test_exploration_limit():
    from hybrid.errors import SearchLimitError

    task = load_task(*project_paths("kitchen", "make-breakfast"))
    with pytest.raises(SearchLimitError, match="more than 100 reachable states"):
        explore(task, max_states=100)
