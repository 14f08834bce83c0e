"""Dominance pruning on positive atoms: which atoms are positive, that a state holding more of them
is never farther from the goal (exact distances), and that A* with the pruning, alone or with
stubborn sets and the relevance projection, is as short as breadth-first search on random tasks
built to have positive atoms."""

from __future__ import annotations

import random

from hybrid.model import load_task
from hybrid.model.task import ConditionalEffect, Operator
from hybrid.planning.dominance import positive_atoms
from hybrid.planning.exact import explore
from hybrid.planning.planner import Status, astar, bfs
from hybrid.testing.generators import random_task

VISITS_DOMAIN = """(define (domain visits) (:requirements :strips :negative-preconditions)
  (:predicates (near ?x) (holding ?x) (done ?x))
  (:action move_to :parameters (?x) :effect (near ?x))
  (:action take :parameters (?x) :precondition (and (near ?x) (not (holding ?x))) :effect (holding ?x))
  (:action work :parameters (?x) :precondition (holding ?x) :effect (and (done ?x) (not (holding ?x)))))"""
VISITS_PROBLEM = """(define (problem three) (:domain visits)
  (:objects a b c)
  (:init)
  (:goal (and (done a) (done c))))"""


def test_only_atoms_asked_for_true_are_positive(tmp_path):
    (tmp_path / "domain.pddl").write_text(VISITS_DOMAIN)
    (tmp_path / "problem.pddl").write_text(VISITS_PROBLEM)
    task = load_task(tmp_path / "domain.pddl", tmp_path / "problem.pddl", use_cache=False)
    positive = positive_atoms(task)
    names = {str(task.atoms[a]).split()[0].strip("(") for a in range(len(task.atoms)) if positive >> a & 1}
    assert names == {"near", "done"}  # holding is needed false
    result = astar(task)
    assert result.length == bfs(task, prune=False).length == 6


def _with_positive_atoms(task, rng: random.Random):
    """``task`` with a random half of its atoms never needed false, most of them never deleted
    either, and a few moves that only add such atoms, so that states differ in them only and
    dominance has something to prune. Effect conditions stay as drawn: it is
    :func:`positive_atoms`' job to leave out the atoms they read."""
    n = len(task.atoms)
    chosen = sum(1 << a for a in range(n) if rng.random() < 0.5)
    kept = ~chosen
    undeleted = ~sum(1 << a for a in range(n) if chosen >> a & 1 and rng.random() < 0.7)

    def clause(pos: int, neg: int) -> tuple[int, int]:
        return pos, neg & kept

    ops = []
    for op in task.operators:
        conditional = tuple(
            ConditionalEffect(e.condition_true, e.condition_false, e.add, e.delete & undeleted)
            for e in op.conditional
        )
        preconditions = tuple(clause(pos, neg) for pos, neg in op.preconditions)
        ops.append(Operator(op.schema, op.args, preconditions, op.add, op.delete & undeleted, conditional))
    atoms = [a for a in range(n) if chosen >> a & 1]
    for index in range(rng.randint(1, 3) if atoms else 0):
        ops.append(Operator(f"move{index}", (), ((0, 0),), 1 << rng.choice(atoms), 0))
    goal = tuple(clause(pos, neg) for pos, neg in task.goal)
    from dataclasses import replace

    return replace(task, operators=tuple(ops), goal=goal), chosen


def _random_positive_tasks(count: int, seed: int):
    rng = random.Random(seed)
    for _ in range(count):
        task = random_task(rng, atoms=rng.randint(4, 9), operators=rng.randint(4, 14), conditional=0.5)
        yield _with_positive_atoms(task, rng)


def test_a_state_with_more_positive_atoms_is_no_farther_from_the_goal():
    compared = 0
    for task, chosen in _random_positive_tasks(200, 3):
        positive = positive_atoms(task)
        conditions = 0
        for op in task.operators:
            for e in op.conditional:
                conditions |= e.condition_true | e.condition_false
        assert positive & ~conditions & chosen == chosen & ~conditions
        space = explore(task)
        distances = space.distances
        by_rest: dict[int, list[int]] = {}
        for state in space.states:
            by_rest.setdefault(state & ~positive, []).append(state)
        for group in by_rest.values():
            for more in group:
                for less in group:
                    if more == less or more & less != less:
                        continue
                    farther = distances[less]
                    if farther is not None:
                        nearer = distances[more]
                        assert nearer is not None and nearer <= farther, (task.operators, more, less)
                    compared += 1
    assert compared > 200


def test_astar_with_dominance_is_as_short_as_breadth_first_search():
    pruned = 0
    for task, _ in _random_positive_tasks(200, 11):
        expected = bfs(task, prune=False)
        for result in (
            astar(task),
            astar(task, reduce=False),
            astar(task, prune=False),
            astar(task, heuristic="blind"),
            astar(task, heuristic="lmcut-plain", reduce=False, prune=False),
        ):
            assert result.status is expected.status, (task.operators, result, expected)
            if expected.status is Status.SOLVED:
                assert result.length == expected.length, (task.operators, result.planner)
            pruned += result.stats.get("dominated", 0)
        assert astar(task, dominance=False).length == expected.length
    assert pruned > 20  # the pruning did happen
