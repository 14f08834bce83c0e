"""Symmetry reduction: which objects are interchangeable (and which only look so), that a
representative is an image of its state, and that A* with orbit search finds plans as short as
breadth-first search's, valid step by step on the real states."""

from __future__ import annotations

import random

import pytest

from hybrid.model import load_task
from hybrid.planning.planner import Status, astar, bfs, execute
from hybrid.planning.symmetry import Symmetries
from hybrid.testing.generators import write_problem

ROOMS_DOMAIN = """(define (domain rooms) (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types place item)
  (:constants sink - place)
  (:predicates (near ?p - place) (holding ?x - item) (on ?x - item ?p - place) (wet ?x - item)
               (tap ?p - place) (running))
  (:action move_to :parameters (?p - place) :effect (near ?p))
  (:action take :parameters (?x - item ?p - place)
    :precondition (and (near ?p) (on ?x ?p) (not (holding ?x)))
    :effect (and (holding ?x) (not (on ?x ?p))))
  (:action put :parameters (?x - item ?p - place)
    :precondition (and (near ?p) (holding ?x))
    :effect (and (on ?x ?p) (not (holding ?x)) (when (and (tap ?p) (running)) (wet ?x))))
  (:action switch :parameters ()
    :effect (and (running) (forall (?x - item) (when (on ?x sink) (wet ?x))))))"""


def _rooms_problem(rng: random.Random, items: int, places: int) -> str:
    place_names = ["sink"] + [f"p{k}" for k in range(places)]
    item_names = [f"i{k}" for k in range(items)]
    init = [f"(on {x} {rng.choice(place_names[1:])})" for x in item_names] + ["(tap sink)"]
    goal = [f"(wet {x})" for x in rng.sample(item_names, rng.randint(1, 2))]
    goal += [f"(on {x} {rng.choice(place_names)})" for x in rng.sample(item_names, rng.randint(0, 1))]
    return f"""(define (problem r) (:domain rooms)
  (:objects {" ".join(item_names)} - item {" ".join(place_names[1:])} - place)
  (:init {" ".join(init)})
  (:goal (and {" ".join(goal)})))"""


def _load(tmp_path, domain: str, problem: str):
    (tmp_path / "domain.pddl").write_text(domain)
    (tmp_path / "problem.pddl").write_text(problem)
    return load_task(tmp_path / "domain.pddl", tmp_path / "problem.pddl", use_cache=False)


def test_gripper_balls_and_grippers_are_interchangeable(tmp_path):
    task = load_task(*write_problem(tmp_path, "gripper", 4), use_cache=False)
    classes = {tuple(members) for members in Symmetries(task).classes}
    assert ("ball1", "ball2", "ball3", "ball4") in classes
    assert ("left", "right") in classes
    with_symmetry, without = astar(task), astar(task, symmetry=False)
    assert with_symmetry.length == without.length == bfs(task).length
    assert with_symmetry.generated < without.generated
    assert task.goal_reached(execute(task, with_symmetry.plan)[-1])


def test_objects_that_an_effect_tells_apart_are_not_interchangeable(tmp_path):
    """``switch`` names no item, but it wets only the soaking items on the sink, and which items
    soak is a static fact folded into its effects: ``c`` differs from ``a`` and ``b`` although no
    operator argument, initial atom or goal atom says so."""
    domain = ROOMS_DOMAIN.replace(
        "(tap ?p - place) (running))", "(tap ?p - place) (running) (soaks ?x - item))"
    ).replace("(when (on ?x sink) (wet ?x))", "(when (and (on ?x sink) (soaks ?x)) (wet ?x))")
    problem = """(define (problem r) (:domain rooms)
      (:objects a b c - item p0 - place)
      (:init (on a p0) (on b p0) (on c p0) (tap sink) (soaks a) (soaks b))
      (:goal (and (wet a) (wet b) (wet c))))"""
    task = _load(tmp_path, domain, problem)
    assert Symmetries(task).classes == [["a", "b"]]
    assert astar(task).length == bfs(task, prune=False).length


def test_a_representative_is_an_image_of_its_state(tmp_path):
    task = load_task(*write_problem(tmp_path, "gripper", 3), use_cache=False)
    symmetries = Symmetries(task)
    rng = random.Random(1)
    state = task.initial_state
    from hybrid.sim import simulator_of

    sim = simulator_of(task)
    for _ in range(200):
        state = sim.successor(state, rng.choice(sim.applicable(state)))
        representative, renaming = symmetries.canonical(state)
        if renaming is None:
            assert representative == state
            continue
        assert symmetries._image(state, renaming) == representative
        names = {str(task.atoms[a]) for a in range(len(task.atoms)) if state >> a & 1}
        assert len(names) == representative.bit_count()
        assert symmetries.canonical(representative)[0] == representative


@pytest.mark.parametrize("seed", range(3))
def test_orbit_search_is_as_short_as_breadth_first_search(tmp_path, seed):
    rng = random.Random(seed)
    renamed = generated = generated_without = 0
    for _ in range(25):
        task = _load(tmp_path, ROOMS_DOMAIN, _rooms_problem(rng, rng.randint(2, 5), rng.randint(1, 3)))
        expected = bfs(task, prune=False)
        for result in (astar(task), astar(task, reduce=False, dominance=False), astar(task, prune=False)):
            assert result.status is expected.status, result
            if expected.status is Status.SOLVED:
                assert result.length == expected.length, (result.planner, result.plan_names(task))
                assert task.goal_reached(execute(task, result.plan)[-1])
        renamed += bool(Symmetries(task))
        generated += astar(task).generated
        generated_without += astar(task, symmetry=False).generated
    assert renamed > 5  # most of the rooms had interchangeable objects
    assert generated < generated_without


CROSS_DOMAIN = """(define (domain cr) (:requirements :strips :disjunctive-preconditions)
 (:predicates (pair ?x ?y) (r ?x ?y) (q))
 (:action mk :parameters (?x ?y) :precondition (pair ?x ?y) :effect (r ?x ?y))
 (:action mq :parameters () :effect (q)))"""
CROSS_PROBLEM = """(define (problem p) (:domain cr) (:objects a b c d) (:init (pair a c) (pair b d))
 (:goal (or (r a c) (r b d) (q))))"""


def test_a_swap_whose_images_are_not_atoms_is_refused_not_a_crash(tmp_path):
    (tmp_path / "domain.pddl").write_text(CROSS_DOMAIN)
    (tmp_path / "problem.pddl").write_text(CROSS_PROBLEM)
    task = load_task(tmp_path / "domain.pddl", tmp_path / "problem.pddl", use_cache=False)
    Symmetries(task)  # swapping a and d renames (r a c) into (r d c), which is no atom
    found = astar(task)
    assert found.status == Status.SOLVED and found.length == 1


_DESCRIBE = """
import hashlib, sys
from pathlib import Path
from hybrid.model import load_task
from hybrid.planning.symmetry import Symmetries
from hybrid.testing.generators import write_problem
symmetries = Symmetries(load_task(*write_problem(Path(sys.argv[1]), "blocksworld", 12), use_cache=False))
print(symmetries.classes, hashlib.sha256(repr(symmetries.describes).encode()).hexdigest())
"""


def test_the_state_representatives_do_not_depend_on_the_hash_seed(tmp_path):
    """The templates that describe a class member's atoms were numbered in a set's order, which
    follows the hash seed: on this blocksworld task some processes chose other representatives,
    and A* expanded 2,832 states instead of 2,786 (seeds 5 and 8 gave different templates)."""
    import os
    import subprocess
    import sys

    seen = set()
    for seed in ("5", "8", "12"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        out = subprocess.run(
            [sys.executable, "-c", _DESCRIBE, str(tmp_path / seed)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        seen.add(out.stdout)
    assert len(seen) == 1, seen
