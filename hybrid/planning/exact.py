"""Exact values for small tasks: the reachable state graph, true distances, optimal returns.

This is what learned values are checked against. :func:`explore` enumerates every state reachable
from the initial state; :class:`StateSpace` exports the graph with networkx (GraphML and so on) and
gives the true distance to the goal from every state; :func:`optimal_values` gives the optimal
discounted return of the environment (:class:`~hybrid.env.HybridEnv`) from every state, under its
intermediate or terminal-only rewards.

The intermediate reward depends on which goal atoms were already seen in the episode, so values are
computed on states extended with that history: ``(state, goal atoms seen, rewards paid)``. The value
of a state is that of a fresh episode started there (as ``env.reset(options={"state": s})``).
Episodes end at the goal; the 500-step truncation is ignored (0.9**500 is below 1e-22). An action
that does not apply is also available, as in the environment: it keeps the state and pays the step
penalty.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import networkx as nx
import numpy as np

from hybrid.errors import SearchLimitError
from hybrid.model.task import Task
from hybrid.planning.potential import HeuristicPotential
from hybrid.rewards import goal_atoms_paid, shaping_potential
from hybrid.sim import simulator_of
from hybrid.text import count


@dataclass(frozen=True)
class StateSpace:
    """Every state reachable from ``start``, in breadth-first order, and the transitions."""

    task: Task
    states: tuple[int, ...]
    edges: tuple[tuple[int, int, int], ...]  # (from index, operator, to index)
    goal_states: frozenset[int]  # indices

    @cached_property
    def index(self) -> dict[int, int]:
        return {s: i for i, s in enumerate(self.states)}

    def graph(self) -> nx.MultiDiGraph:
        """The state graph: node i carries ``atoms`` (the state in words) and ``goal``; each edge
        carries ``operator`` (its name)."""
        graph = nx.MultiDiGraph(task=self.task.name)
        for i, state in enumerate(self.states):
            graph.add_node(i, atoms=" ".join(self.task.describe(state)), goal=i in self.goal_states)
        for src, op, dst in self.edges:
            graph.add_edge(src, dst, operator=self.task.operators[op].name)
        return graph

    def write_graphml(self, path: str | Path) -> None:
        nx.write_graphml(self.graph(), str(path))

    @cached_property
    def distances(self) -> dict[int, int | None]:
        """Steps from every state to the nearest goal state (None: the goal is unreachable)."""
        reverse = nx.DiGraph()
        reverse.add_nodes_from(range(len(self.states)))
        reverse.add_edges_from((dst, src) for src, _, dst in self.edges)
        sink = -1
        reverse.add_node(sink)
        reverse.add_edges_from((sink, g) for g in self.goal_states)
        lengths = nx.single_source_shortest_path_length(reverse, sink)
        return {state: (lengths[i] - 1 if i in lengths else None) for i, state in enumerate(self.states)}

    @cached_property
    def cost_distances(self) -> dict[int, int | None]:
        """The cheapest cost from every state to a goal state (None: the goal is unreachable), by
        Dijkstra over the reversed graph with the operators' costs (the cheapest of parallel
        edges). Under unit costs it equals :attr:`distances`."""
        if self.task.unit_costs:
            return self.distances
        costs = self.task.operator_costs
        reverse = nx.DiGraph()
        reverse.add_nodes_from(range(len(self.states)))
        for src, op, dst in self.edges:
            weight = int(costs[op])
            if not reverse.has_edge(dst, src) or reverse[dst][src]["weight"] > weight:
                reverse.add_edge(dst, src, weight=weight)
        sink = -1
        reverse.add_node(sink)
        reverse.add_edges_from((sink, g) for g in self.goal_states)
        for g in self.goal_states:
            reverse[sink][g]["weight"] = 0
        lengths = nx.single_source_dijkstra_path_length(reverse, sink, weight="weight")
        return {state: (int(lengths[i]) if i in lengths else None) for i, state in enumerate(self.states)}


def explore(task: Task, max_states: int = 200_000, start: int | None = None) -> StateSpace:
    """Enumerate the reachable states (breadth-first), or raise SearchLimitError beyond ``max_states``."""
    sim = simulator_of(task)
    first = task.initial_state if start is None else start
    index = {first: 0}
    states = [first]
    edges = []
    queue = deque([first])
    while queue:
        state = queue.popleft()
        i = index[state]
        for op in sim.applicable(state):
            child = sim.successor(state, op)
            j = index.get(child)
            if j is None:
                if len(states) >= max_states:
                    raise SearchLimitError(
                        f"{task.name} has more than {count(max_states, 'reachable state')}",
                        hint="exact values are for small tasks; raise --max-states (max_states=) if memory allows",
                    )
                j = index[child] = len(states)
                states.append(child)
                queue.append(child)
            edges.append((i, op, j))
    goal_states = frozenset(i for i, s in enumerate(states) if task.goal_reached(s))
    return StateSpace(task, tuple(states), tuple(edges), goal_states)


@dataclass
class Values:
    """Optimal returns. ``state_values[s]`` is a fresh episode's from state s; ``q_values[(s, op)]``
    that of applying op first. ``along(plan)`` gives the values of the states a plan visits, with
    the episode's history (so along the paper's Table 1 they are the paper's Fig. 8 ground truth)."""

    reward: str
    gamma: float
    state_values: dict[int, float]
    q_values: dict[tuple[int, int], float]
    iterations: int
    _node_values: np.ndarray = field(repr=False, default=None)
    _node_index: dict = field(repr=False, default=None)
    _transition: object = field(repr=False, default=None)

    def along(self, task: Task, plan) -> list[float]:
        goal_atoms = task.goal_atoms
        state = task.initial_state
        node = (state, state & goal_atoms, 0)
        values = [float(self._node_values[self._node_index[node]])]
        for op in plan:
            node, _, terminal = self._transition(node, op)
            if terminal:
                values.append(0.0)
                break
            values.append(float(self._node_values[self._node_index[node]]))
        return values


def optimal_values(
    space: StateSpace,
    reward: str = "intermediate",
    gamma: float = 0.9,
    step_penalty: float = 0.01,
    atom_reward: float = 0.1,
    goal_reward: float = 1.0,
    include_invalid: bool = True,
    tolerance: float = 1e-12,
    max_nodes: int = 2_000_000,
    cost_penalty: bool = False,
) -> Values:
    """Optimal discounted returns of the environment's rewards (see the module docstring).

    ``cost_penalty``: an applied operator pays ``step_penalty`` times its action cost instead of
    ``step_penalty`` (a reward of minus the cost, scaled; an inapplicable action still pays
    ``step_penalty``). With ``gamma=1``, ``step_penalty=1``, no goal reward and terminal-only rewards
    a state's value is minus its :attr:`StateSpace.cost_distances`."""
    task = space.task
    costs = task.operator_costs if cost_penalty else None
    goal_atoms = task.goal_atoms
    cap = max(0, goal_atoms.bit_count() - 1)
    intermediate = reward == "intermediate"
    potential = reward == "potential"
    heuristic = HeuristicPotential(task, atom_reward) if reward == "heuristic" else None

    def phi(state: int) -> float:
        if heuristic is not None:
            return heuristic(state)
        return shaping_potential(state, goal_atoms, atom_reward) if potential else 0.0

    successors: dict[int, dict[int, int]] = {}
    for src, op, dst in space.edges:
        successors.setdefault(space.states[src], {})[op] = space.states[dst]

    def transition(node, op):
        state, seen, paid = node
        nxt = successors[state][op]
        penalty = step_penalty if costs is None else step_penalty * float(costs[op])
        if task.goal_reached(nxt):
            return None, goal_reward - penalty - phi(state), True
        if intermediate:
            count, seen, paid = goal_atoms_paid(nxt, seen, paid, goal_atoms, cap)
            return (nxt, seen, paid), atom_reward * count - penalty, False
        return (nxt, 0, 0), -penalty + gamma * phi(nxt) - phi(state), False

    def start(state):
        return (state, state & goal_atoms, 0) if intermediate else (state, 0, 0)

    node_index: dict[tuple[int, int, int], int] = {}
    queue = deque()
    for state in space.states:
        node = start(state)
        if node not in node_index:
            node_index[node] = len(node_index)
            queue.append(node)
    src, dst, rew, term = [], [], [], []
    while queue:
        node = queue.popleft()
        i = node_index[node]
        for op in successors.get(node[0], ()):
            nxt, r, terminal = transition(node, op)
            j = -1
            if not terminal:
                j = node_index.get(nxt)
                if j is None:
                    if len(node_index) >= max_nodes:
                        raise SearchLimitError(
                            f"more than {max_nodes} (state, reward history) pairs in {task.name}"
                        )
                    j = node_index[nxt] = len(node_index)
                    queue.append(nxt)
            src.append(i)
            dst.append(max(j, 0))
            rew.append(r)
            term.append(terminal)
        if include_invalid:
            src.append(i)
            dst.append(i)
            rew.append(-step_penalty + (gamma - 1.0) * phi(node[0]))
            term.append(False)
    n = len(node_index)
    src_a, dst_a = np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64)
    rew_a, alive = np.array(rew), ~np.array(term, dtype=bool)
    values = np.zeros(n)
    iterations = 0
    while True:
        iterations += 1
        q = rew_a + gamma * values[dst_a] * alive
        new = np.full(n, -np.inf)
        np.maximum.at(new, src_a, q)
        new[np.isneginf(new)] = 0.0  # no action at all (only without include_invalid)
        delta = np.max(np.abs(new - values)) if n else 0.0
        values = new
        if delta < tolerance or iterations >= 10_000:
            break
    state_values = {s: float(values[node_index[start(s)]]) for s in space.states}
    q_values = {}
    for state in space.states:
        node = start(state)
        for op in successors.get(state, ()):
            nxt, r, terminal = transition(node, op)
            q_values[(state, op)] = r + (0.0 if terminal else gamma * float(values[node_index[nxt]]))
    return Values(reward, gamma, state_values, q_values, iterations, values, node_index, transition)
