"""LM-cut against a plain reference, on random tasks: the same values as the forward-walk cut of
Helmert and Domshlak (2009), admissible, at least hmax without conditional effects; the incremental
form's inherited cuts are landmarks of the child; A* with either as short as breadth-first search."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid.planning.exact import explore
from hybrid.planning.heuristics import INF, RelaxedTask
from hybrid.planning.planner import Status, astar, bfs
from hybrid.testing.generators import random_task

from .test_compiled import _with_costs


def _zone_choice(relaxed: RelaxedTask, action: int, supporter: int, zone: set, cost, budget, chosen) -> int:
    """The tie rule for a zero-cost action's precondition while the zone is marked, written out
    plainly: of the preconditions as costly as ``supporter``, the first in the zone; else
    ``supporter`` if no reached zero-cost action adds it; else the first such precondition."""

    def border(atom: int) -> bool:
        return all(chosen[a] < 0 or budget[relaxed.owner[a]] > 0 for a in relaxed.achievers[atom])

    tied = [p for p in relaxed.pre[action] if cost[p] == cost[supporter]]
    in_zone = [p for p in tied if p in zone]
    if in_zone:
        return in_zone[0]
    if len(tied) == 1 or border(supporter):
        return supporter
    return next((p for p in tied if border(p)), supporter)


def forward_walk_lmcut(relaxed: RelaxedTask, state: int) -> float:
    """LM-cut as first written here: after every cut, walk the justification graph forward from the
    state (not entering the goal zone) and cut the edges into the zone. The hmax updates between
    cuts are the heuristic's own (:meth:`RelaxedTask._lower`), so the values must agree exactly."""
    budget = list(relaxed.budget)
    owner, add, achievers = relaxed.owner, relaxed.add, relaxed.achievers
    goal = relaxed.goal_atom
    start = relaxed.state_atoms(state)
    size = relaxed.n_atoms + 2
    chosen = [-1] * relaxed.n_actions
    pre_max = [INF] * relaxed.n_actions
    justified: list[list[int]] = [[] for _ in range(size)]
    cost = relaxed._hmax(start, budget, chosen, pre_max, justified)
    if cost[goal] == INF:
        return INF
    total = 0
    while cost[goal] != 0:
        zone = {goal}
        queue = [goal]  # breadth first, as the heuristic marks its zone (the tie rule reads the order)
        for q in queue:
            for a in achievers[q]:
                p = chosen[a]
                if p < 0 or p in zone or budget[owner[a]] != 0:
                    continue
                p = _zone_choice(relaxed, a, p, zone, cost, budget, chosen)
                if p != chosen[a]:
                    chosen[a] = p
                    justified[p].append(a)
                if p not in zone:
                    zone.add(p)
                    queue.append(p)
        seen = set(start)
        stack = list(start)
        cut = set()
        while stack:
            p = stack.pop()
            for a in justified[p]:
                if chosen[a] != p:
                    continue
                for q in add[a]:
                    if q in zone:
                        cut.add(owner[a])
                    elif q not in seen:
                        seen.add(q)
                        stack.append(q)
        assert cut, "a finite positive hmax always has a cut"
        smallest = min(budget[o] for o in cut)
        total += smallest
        for o in cut:
            budget[o] -= smallest
        relaxed._lower(cost, chosen, pre_max, budget, list(cut), justified)
    return total


def _random_tasks(count: int, seed: int):
    rng = random.Random(seed)
    for _ in range(count):
        yield random_task(rng, atoms=rng.randint(4, 10), operators=rng.randint(4, 16))


@pytest.mark.parametrize("seed", range(4))
def test_lmcut_matches_the_forward_walk_and_is_admissible(seed):
    checked = 0
    for task in _random_tasks(60, seed):
        relaxed = RelaxedTask(task)
        space = explore(task)
        plain = not any(op.conditional for op in task.operators)
        for state in space.states:
            value, hmax = relaxed.lmcut(state), relaxed.hmax_value(state)
            assert value == forward_walk_lmcut(relaxed, state), (task.operators, state)
            distance = space.distances[state]
            if distance is None:
                continue  # the relaxation may still find a plan: no bound to check
            assert value <= distance and hmax <= distance, (task.operators, state, value, distance)
            if plain:
                assert hmax <= value, (task.operators, state, hmax, value)
            checked += 1
    assert checked > 500  # the generator gives enough solvable states to mean something


def _goal_reachable_without_actions(relaxed: RelaxedTask, state: int, actions: int) -> bool:
    """Whether the relaxed goal is reachable from ``state`` when none of the relaxed actions in the
    mask ``actions`` may be used (a plain fixpoint, independent of the heuristic's code). The other
    relaxed actions of the same operators may: a landmark is a set of relaxed actions."""
    reached = set(relaxed.state_atoms(state))
    changed = True
    while changed:
        changed = False
        for a in range(relaxed.n_actions):
            if actions >> a & 1 or not set(relaxed.pre[a]) <= reached:
                continue
            new = set(relaxed.add[a]) - reached
            if new:
                reached |= new
                changed = True
    return relaxed.goal_atom in reached


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("facts", [False, True], ids=["lmcut", "lmcut-facts"])
def test_incremental_lmcut_inherits_landmarks_of_the_child(seed, facts):
    """Every cut a child inherits from its parent (and every cut it adds) is a landmark of the
    child's relaxed task: without its relaxed actions the goal is out of reach. The value stays
    at most the true distance. With ``facts`` (lmcut-facts-incremental) the fact landmarks are
    landmarks of their achievers, inherited alike, and the value from scratch is lmcut_facts'."""
    checked = 0
    for task in _random_tasks(50, seed + 20):
        relaxed = RelaxedTask(task)
        space = explore(task)
        index = space.index
        from_scratch = relaxed.lmcut_facts_landmarks if facts else relaxed.lmcut_landmarks
        from_parent = relaxed.lmcut_facts_from if facts else relaxed.lmcut_from
        for source, operator, target in space.edges:
            parent, child = space.states[source], space.states[target]
            value, landmarks = from_scratch(parent)
            if facts:
                assert value == relaxed.lmcut_facts(parent)
            if value == INF:
                continue
            child_value, child_landmarks = from_parent(child, landmarks, operator, parent)
            assert (child_value == INF) == (relaxed.lmcut(child) == INF)
            if child_value == INF:
                continue
            assert child_value == sum(landmark.cost for landmark in child_landmarks)
            for landmark in child_landmarks:
                assert not _goal_reachable_without_actions(relaxed, child, landmark.actions), (
                    task.operators,
                    child,
                    landmark,
                )
            distance = space.distances[child]
            if distance is not None:
                assert child_value <= distance, (task.operators, child, child_value, distance)
            checked += 1
            assert index[child] == target
    assert checked > 300


@pytest.mark.parametrize("seed", range(2))
def test_astar_with_lmcut_is_as_short_as_breadth_first_search(seed):
    for task in _random_tasks(80, seed + 10):
        expected = bfs(task, prune=False)
        for result in (
            astar(task),
            astar(task, heuristic="lmcut-plain"),
            astar(task, reduce=False),
            astar(task, prune=False),
        ):
            assert result.status is expected.status, (task.operators, result, expected)
            if expected.status is Status.SOLVED:
                assert result.length == expected.length, (task.operators, result.planner)


@pytest.mark.parametrize("seed", range(2))
def test_max_lmcut_facts_asks_for_the_fact_landmarks_only_where_lmcut_leaves_the_state_due(seed, monkeypatch):
    """A* with max-lmcut-facts (lazy: the fact landmarks' pass only for a state that LM-cut alone
    leaves at most its key) finds the cost-optimal plans, action costs 0-5 included; it expands no
    state without the pass (the initial state's successors are asked for once before the search),
    asks for it on no more states than it evaluates, and skips it on some."""
    from hybrid.planning.heuristics import MaxLMCutFacts
    from hybrid.sim import Simulator

    completed: set[int] = set()
    expanded: list[int] = []
    second, applicable_mask = MaxLMCutFacts.second, Simulator.applicable_mask

    def recorded_second(self, state):
        completed.add(state)
        return second(self, state)

    def recorded_expansion(self, state):
        expanded.append(state)
        return applicable_mask(self, state)

    asked = skipped = 0
    rng = random.Random(seed + 40)
    for task in _random_tasks(60, seed + 30):
        task = _with_costs(task, rng)
        expected = astar(task, heuristic="blind", dominance=False, symmetry=False)
        completed.clear()
        expanded.clear()
        with monkeypatch.context() as patch:
            patch.setattr(MaxLMCutFacts, "second", recorded_second)
            patch.setattr(Simulator, "applicable_mask", recorded_expansion)
            result = astar(task, heuristic="max-lmcut-facts", dominance=False, symmetry=False)
        assert result.status is expected.status, (task.operators, result, expected)
        if expected.status is Status.SOLVED:
            assert result.cost == expected.cost, (task.operators, result, expected)
        assert set(expanded[1:]) <= completed, task.operators
        passes, evaluations = result.stats["fact_landmark_evaluations"], result.stats["evaluations"]
        assert passes == len(completed) <= evaluations
        asked += passes
        skipped += evaluations - passes
    assert asked > 0 and skipped > 0, (asked, skipped)


def test_lmcut_is_exact_where_every_cut_is_forced():
    """A chain p0 -> p1 -> ... -> p5 (each operator needs the previous atom): LM-cut finds one
    landmark per link, 5, the true distance."""
    from hybrid.model.task import Atom, Operator, SchemaInfo, Task

    ops = tuple(Operator(f"step{i}", (), ((1 << i, 0),), 1 << (i + 1), 0) for i in range(5))
    task = Task(
        "chain",
        "chain-5",
        (),
        (),
        (("object", None),),
        (),
        tuple((f"p{i}", ()) for i in range(6)),
        (),
        tuple(SchemaInfo(op.schema, ()) for op in ops),
        tuple(Atom(f"p{i}", ()) for i in range(6)),
        ops,
        1,
        ((1 << 5, 0),),
    )
    assert RelaxedTask(task).lmcut(task.initial_state) == 5 == astar(task).length


def _visitall(folder, width: int, height: int, start: tuple[int, int]):
    """A visitall grid (the IPC domain: every cell to visit), written to ``folder``."""
    from hybrid.model import load_task

    cells = [f"c{x}-{y}" for x in range(width) for y in range(height)]
    links = [
        f"(connected c{x}-{y} c{x + dx}-{y + dy})"
        for x in range(width)
        for y in range(height)
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
        if 0 <= x + dx < width and 0 <= y + dy < height
    ]
    domain = folder / "domain.pddl"
    domain.write_text(
        "(define (domain grid-visit-all) (:requirements :typing) (:types place - object)"
        " (:predicates (connected ?x ?y - place) (at-robot ?x - place) (visited ?x - place))"
        " (:action move :parameters (?from ?to - place)"
        " :precondition (and (at-robot ?from) (connected ?from ?to))"
        " :effect (and (at-robot ?to) (not (at-robot ?from)) (visited ?to))))"
    )
    problem = folder / "problem.pddl"
    x, y = start
    problem.write_text(
        f"(define (problem grid) (:domain grid-visit-all) (:objects {' '.join(cells)} - place)"
        f" (:init (at-robot c{x}-{y}) (visited c{x}-{y}) {' '.join(links)})"
        f" (:goal (and {' '.join(f'(visited {c})' for c in cells)})))"
    )
    return load_task(domain, problem, use_cache=False)


@pytest.mark.parametrize(("width", "height", "start"), [(3, 3, (1, 1)), (5, 5, (2, 2)), (6, 6, (3, 3))])
def test_lmcut_finds_a_landmark_per_cell_in_visitall(tmp_path, width, height, start):
    """Each unvisited cell's moves into it are a landmark of their own. With the lowest-atom rule
    alone the goal zone ran on through the moves into a cell an earlier cut had paid for, and the
    moves into two cells made one landmark (6 x 6 from the centre: 20 where 35 is the optimum;
    Fast Downward's LM-cut without its border detection gives 6 and 17 on the smaller two)."""
    task = _visitall(tmp_path, width, height, start)
    assert RelaxedTask(task).lmcut(task.initial_state) == width * height - 1


def _reaches_goal_without(relaxed, start, banned):
    """Whether the relaxed goal is reachable from ``start`` by relaxed actions none of which adds
    ``banned`` (-1: none), and the atoms reached."""
    reached = [False] * (relaxed.n_atoms + 2)
    remaining = list(relaxed.pre_count)
    stack = []
    for p in start:
        if not reached[p]:
            reached[p] = True
            stack.append(p)
    while stack:
        p = stack.pop()
        for a in relaxed.consumers[p]:
            remaining[a] -= 1
            if remaining[a] or banned in relaxed.add[a]:
                continue
            for q in relaxed.add[a]:
                if not reached[q]:
                    reached[q] = True
                    stack.append(q)
    return reached[relaxed.goal_atom], reached


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_fact_landmarks_are_landmarks_the_goal_atoms_among_them(seed):
    """Each atom ``fact_landmarks`` gives is a landmark (its achievers removed, the goal is out of
    reach: removing each atom's achievers in turn finds them all), the goal's own false atoms among
    them; lmcut_facts is admissible (at most h*), action costs 0-5 included."""
    rng = random.Random(seed)
    task = _with_costs(random_task(rng, atoms=rng.randint(4, 10), operators=rng.randint(4, 18)), rng)
    relaxed = RelaxedTask(task)
    for state in explore(task, max_states=2000).states[:20]:
        start = relaxed.state_atoms(state)
        reachable, reached = _reaches_goal_without(relaxed, start, -1)
        found = relaxed.fact_landmarks(state)
        if not reachable:
            assert found is None and relaxed.lmcut_facts(state) == float("inf")
            continue
        exhaustive = [
            p
            for p in range(relaxed.n_atoms)
            if reached[p] and p not in start and not _reaches_goal_without(relaxed, start, p)[0]
        ]
        assert set(found) <= set(exhaustive)
        if len(task.goal) == 1:  # the goal's own atoms, false in the state, are causal landmarks
            (goal_action,) = relaxed.achievers[relaxed.goal_atom]
            assert set(relaxed.pre[goal_action]) - set(start) <= set(found)
        optimum = astar(task, start=state, heuristic="blind", dominance=False, symmetry=False)
        if optimum.status is Status.SOLVED:
            assert relaxed.lmcut_facts(state) <= optimum.cost
