"""Implied clauses: a precondition clause that implies another clause of its operator in every
reachable state can go; the reachable states and every distance stay those of the task (exact
state spaces of random tasks), and near a burner means near the stove."""

from __future__ import annotations

import random

from hybrid.model import load_task
from hybrid.model.task import parse_atom
from hybrid.planning.exact import explore
from hybrid.planning.relevance import implied_atoms, without_implied_clauses
from hybrid.testing.generators import random_task

STOVE_DOMAIN = """(define (domain stove) (:requirements :strips :typing :disjunctive-preconditions)
  (:types thing item)
  (:predicates (near ?t - thing) (part_of ?t - thing ?w - thing) (holding ?x - item)
               (on ?x - item ?t - thing))
  (:action move_to :parameters (?t - thing)
    :effect (and (near ?t) (forall (?w - thing) (when (part_of ?t ?w) (near ?w)))))
  (:action take :parameters (?x - item) :effect (holding ?x))
  (:action keep :parameters (?x - item ?t - thing)
    :precondition (and (holding ?x) (or (near ?t) (exists (?w - thing) (and (part_of ?t ?w) (near ?w)))))
    :effect (and (on ?x ?t) (not (holding ?x)))))"""
STOVE_PROBLEM = """(define (problem s) (:domain stove)
  (:objects stove fire1 fire2 - thing kettle - item)
  (:init (part_of fire1 stove) (part_of fire2 stove))
  (:goal (on kettle fire2)))"""


def test_near_a_burner_implies_near_the_stove(tmp_path):
    (tmp_path / "domain.pddl").write_text(STOVE_DOMAIN)
    (tmp_path / "problem.pddl").write_text(STOVE_PROBLEM)
    task = load_task(tmp_path / "domain.pddl", tmp_path / "problem.pddl", use_cache=False)
    index = {str(atom): i for i, atom in enumerate(task.atoms)}
    implied = implied_atoms(task)
    assert implied[index["(near fire1)"]] >> index["(near stove)"] & 1
    assert not implied[index["(near stove)"]] >> index["(near fire1)"] & 1
    keep = task.operators[task.operator("keep kettle fire2")]
    assert len(keep.preconditions) == 2
    simplified = without_implied_clauses(task)
    (clause,) = simplified.operators[task.operator("keep kettle fire2")].preconditions
    assert clause[0] >> index["(near stove)"] & 1


def test_dropping_implied_clauses_keeps_every_distance():
    rng = random.Random(5)
    dropped = 0
    for _ in range(300):
        task = random_task(rng, atoms=rng.randint(4, 8), operators=rng.randint(4, 12), disjunctive=0.6)
        simplified = without_implied_clauses(task)
        dropped += sum(
            len(a.preconditions) - len(b.preconditions)
            for a, b in zip(task.operators, simplified.operators, strict=True)
        )
        before, after = explore(task), explore(simplified)
        assert set(before.states) == set(after.states), task.operators
        assert before.distances == after.distances, task.operators
        assert sorted(before.edges) == sorted(after.edges), task.operators
    assert dropped > 20  # the random tasks had implied clauses to drop


START_DOMAIN = """(define (domain st) (:requirements :strips :disjunctive-preconditions)
 (:predicates (nearb) (nears) (done))
 (:action gob :parameters () :effect (and (nearb) (nears)))
 (:action gos :parameters () :effect (nears))
 (:action work :parameters () :precondition (or (nearb) (nears)) :effect (done)))"""
START_PROBLEM = "(define (problem p) (:domain st) (:init) (:goal (done)))"


def test_a_search_from_another_state_keeps_the_clauses_that_state_breaks(tmp_path):
    """From the initial state "near b" implies "near s"; a start state with near b alone breaks
    that (it is not reachable), and the search from it must still find the one-step plan."""
    from hybrid.planning.planner import astar, bfs

    (tmp_path / "domain.pddl").write_text(START_DOMAIN)
    (tmp_path / "problem.pddl").write_text(START_PROBLEM)
    task = load_task(tmp_path / "domain.pddl", tmp_path / "problem.pddl", use_cache=False)
    start = 1 << task.atom_index[parse_atom("(nearb)")]
    for search in (astar, bfs):
        found = search(task, start=start)
        assert found.optimal and [task.operators[op].name for op in found.plan] == ["(work)"]
    assert len(without_implied_clauses(task).operators[task.operator("work")].preconditions) == 1
    assert len(without_implied_clauses(task, start).operators[task.operator("work")].preconditions) == 2
