"""Strong stubborn sets: operators that only add atoms commute and do not interfere, so a goal that
needs one visit out of eight expands one move, not eight; and the reduction keeps optimal plans."""

from __future__ import annotations

import random

from hybrid.model import load_task
from hybrid.planning.planner import astar, bfs
from hybrid.planning.pruning import StubbornSets
from hybrid.sim import simulator_of
from hybrid.testing.generators import random_task

# Every move adds (near ?x) and (moved): the moves share an effect, never delete anything.
VISITS_DOMAIN = """(define (domain visits) (:requirements :strips)
  (:predicates (near ?x) (moved) (done ?x))
  (:action move_to :parameters (?x) :effect (and (near ?x) (moved)))
  (:action work :parameters (?x) :precondition (and (near ?x) (moved)) :effect (done ?x)))"""
VISITS_PROBLEM = """(define (problem eight) (:domain visits)
  (:objects a b c d e f g h)
  (:init)
  (:goal (and (done c) (done f))))"""


def test_moves_that_only_add_do_not_interfere(tmp_path):
    (tmp_path / "domain.pddl").write_text(VISITS_DOMAIN)
    (tmp_path / "problem.pddl").write_text(VISITS_PROBLEM)
    task = load_task(tmp_path / "domain.pddl", tmp_path / "problem.pddl", use_cache=False)
    stubborn = StubbornSets(task)
    state = task.initial_state
    applicable = simulator_of(task).applicable_mask(state)
    assert applicable.bit_count() == 8
    kept = stubborn.prune(state, applicable)
    assert [task.operators[i].name for i in range(len(task.operators)) if kept >> i & 1] in (
        ["(move_to c)"],
        ["(move_to f)"],
    )
    assert stubborn.interferes[task.operator("move_to a")] == 0
    assert bfs(task, reduce=True).length == 4 == astar(task).length


def test_pruned_searches_stay_optimal_on_random_tasks():
    rng = random.Random(7)
    for _ in range(150):
        task = random_task(rng, atoms=rng.randint(4, 9), operators=rng.randint(4, 14))
        expected = bfs(task, prune=False)
        for result in (bfs(task, prune=False, reduce=True), astar(task, prune=False)):
            assert result.status is expected.status, (task.operators, result)
            assert result.length == expected.length, (task.operators, result.planner)
