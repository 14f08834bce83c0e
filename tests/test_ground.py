"""Grounding agrees with unified-planning's SequentialSimulator and is deterministic."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys

import pytest

from hybrid.model.cache import task_to_json
from hybrid.model.ground import ground
from hybrid.model.parse import parse_files
from hybrid.sim import simulator_of
from hybrid.testing.crosscheck import crosscheck_with_unified_planning

from .conftest import ROOT, ipc_params, ipc_paths, project_paths, project_problems


def _crosscheck(domain_path, problem_path, walks=3, length=25, seed=0):
    parsed = parse_files(domain_path, problem_path)
    task = ground(parsed.lifted)
    report = crosscheck_with_unified_planning(parsed, task, walks, length, random.Random(seed))
    assert not report.mismatches, report.mismatches[0]
    assert report.states_checked > 0
    return task, report


@pytest.mark.parametrize(("domain", "problem"), project_problems())
def test_project_domains_match_unified_planning(domain, problem):
    _crosscheck(*project_paths(domain, problem))


@pytest.mark.parametrize("case", ipc_params())
def test_ipc_cases_match_unified_planning(case):
    _crosscheck(*ipc_paths(case), walks=2, length=20)


def test_static_facts_are_folded_away(boil_water):
    assert "part_of" in boil_water.static_predicates
    assert not any(a.predicate in boil_water.static_predicates for a in boil_water.atoms)


def test_unreachable_atoms_and_operators_are_pruned(boil_water):
    names = set(boil_water.atom_names)
    assert "(on kettle stovefire2)" in names
    assert "(in kettle sink)" not in names  # the sink supports nothing "in" it
    assert "(keep kettle stovefire2 in)" not in {op.name for op in boil_water.operators}
    assert "(move_to stovefire2)" not in {
        op.name for op in boil_water.operators
    }  # parts are reached via the stove


def test_same_files_same_order_across_processes():
    """Atom and operator order do not depend on hash seeds or set iteration."""
    script = (
        "import json,sys; from hybrid.model.parse import parse_files; from hybrid.model.ground import ground; "
        "from hybrid.model.cache import task_to_json; "
        "t=ground(parse_files(sys.argv[1], sys.argv[2]).lifted); print(json.dumps(task_to_json(t)))"
    )
    domain, problem = project_paths("kitchen", "make-breakfast")
    outputs = []
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        result = subprocess.run(
            [sys.executable, "-c", script, str(domain), str(problem)],
            capture_output=True,
            text=True,
            env=env,
            cwd=ROOT,
            check=True,
        )
        outputs.append(result.stdout)
    assert outputs[0] == outputs[1]
    here = task_to_json(ground(parse_files(domain, problem).lifted))
    assert json.loads(outputs[0]) == json.loads(json.dumps(here))


def test_disjunctive_and_quantified_preconditions(tmp_path):
    domain = tmp_path / "d.pddl"
    problem = tmp_path / "p.pddl"
    domain.write_text("""
(define (domain lamps)
  (:requirements :typing :disjunctive-preconditions :existential-preconditions :universal-preconditions
                 :negative-preconditions :equality)
  (:types lamp)
  (:constants l1 - lamp)
  (:predicates (lit ?l - lamp) (wired ?a - lamp ?b - lamp) (done))
  (:action light
    :parameters (?l - lamp)
    :precondition (and (not (lit ?l)) (or (exists (?m - lamp) (and (lit ?m) (wired ?m ?l))) (= ?l l1)))
    :effect (lit ?l))
  (:action finish
    :parameters ()
    :precondition (forall (?l - lamp) (lit ?l))
    :effect (done)))
""")
    problem.write_text("""
(define (problem three) (:domain lamps) (:objects l2 l3 - lamp)
  (:init (wired l1 l2) (wired l2 l3) (wired l3 l1)) (:goal (done)))
""")
    task, _ = _crosscheck(domain, problem, walks=4, length=6)
    light_l2 = task.operators[task.operator("(light l2)")]
    assert len(light_l2.preconditions) == 1  # (lit l1) only: wired is static
    assert task.operators[task.operator("(finish)")].preconditions[0][0].bit_count() == 3


# -- complex conditions (issue 6, item 4) -------------------------------------------------------

REPAIR_DOMAIN = """
(define (domain repair)
  (:requirements :typing :negative-preconditions :universal-preconditions :existential-preconditions)
  (:types bolt part machine)
  (:predicates (tight ?b - bolt) (mounted ?p - part ?m - machine) (holds ?b - bolt ?p - part) (running ?m - machine))
  (:action loosen :parameters (?b - bolt) :precondition (tight ?b) :effect (not (tight ?b)))
  (:action tighten :parameters (?b - bolt) :precondition (not (tight ?b)) :effect (tight ?b))
  (:action start :parameters (?m - machine)
    :precondition (and (not (running ?m))
                       (exists (?p - part) (and (mounted ?p ?m) (forall (?b - bolt) (imply (holds ?b ?p) (tight ?b))))))
    :effect (running ?m))
  (:action unmount :parameters (?p - part ?m - machine)
    :precondition (and (mounted ?p ?m) (forall (?b - bolt) (imply (holds ?b ?p) (not (tight ?b)))))
    :effect (not (mounted ?p ?m))))
"""


def _repair_problem(bolts: int) -> str:
    names = " ".join(f"b{i}" for i in range(bolts))
    holds = " ".join(f"(holds b{i} p1)" for i in range(bolts))
    tight = " ".join(f"(tight b{i})" for i in range(bolts))
    return f"""
(define (problem repair-{bolts}) (:domain repair)
  (:objects {names} - bolt p1 p2 - part m - machine)
  (:init {holds} {tight} (mounted p1 m))
  (:goal (and (running m) (not (mounted p1 m)) (not (tight b0)))))
"""


def test_forall_over_a_static_relation_is_folded_before_dnf(tmp_path):
    """25 bolts: a lifted DNF of the unmount condition would have 2^25 clauses; folding the static
    ``holds`` facts under each binding leaves one clause per operator (pddlgym's fridge is this)."""
    domain, problem = tmp_path / "d.pddl", tmp_path / "p.pddl"
    domain.write_text(REPAIR_DOMAIN)
    problem.write_text(_repair_problem(25))
    task, _ = _crosscheck(domain, problem, walks=3, length=30)
    unmount = task.operators[task.operator("(unmount p1 m)")]
    assert len(unmount.preconditions) == 1
    assert unmount.preconditions[0][1].bit_count() == 25  # every bolt of p1 must be loose
    assert task.operators[task.operator("(start m)")].preconditions  # p2 has no bolts: always startable


WIDE_DOMAIN = """
(define (domain wide)
  (:requirements :typing :disjunctive-preconditions :universal-preconditions)
  (:types cell)
  (:predicates (red ?c - cell) (blue ?c - cell) (done))
  (:action paint-red :parameters (?c - cell) :precondition (not (red ?c)) :effect (and (red ?c) (not (blue ?c))))
  (:action paint-blue :parameters (?c - cell) :precondition (not (blue ?c)) :effect (and (blue ?c) (not (red ?c))))
  (:action wipe :parameters (?c - cell) :precondition (or (red ?c) (blue ?c)) :effect (and (not (red ?c)) (not (blue ?c))))
  (:action finish :parameters ()
    :precondition (forall (?c - cell) (or (red ?c) (blue ?c)))
    :effect (done)))
"""


def _wide_problem(cells: int, painted: int) -> str:
    names = " ".join(f"c{i}" for i in range(cells))
    init = " ".join(f"(red c{i})" for i in range(painted))
    return f"(define (problem wide-{cells}) (:domain wide) (:objects {names} - cell) (:init {init}) (:goal (done)))"


def test_condition_too_wide_for_dnf_is_compiled_with_auxiliary_atoms(tmp_path):
    """(forall (?c) (or (red ?c) (blue ?c))) over 16 cells has 2^16 > MAX_CLAUSES clauses: each
    disjunction becomes an auxiliary atom kept equal to it, and plan lengths do not change."""
    from hybrid.model.ground import AUX_PREDICATE, MAX_CLAUSES
    from hybrid.registry import plan

    assert MAX_CLAUSES < 2**16
    domain, problem = tmp_path / "d.pddl", tmp_path / "p.pddl"
    domain.write_text(WIDE_DOMAIN)
    problem.write_text(_wide_problem(16, 13))
    task = ground(parse_files(domain, problem).lifted)
    aux = [i for i, atom in enumerate(task.atoms) if atom.predicate.startswith(AUX_PREDICATE)]
    assert len(aux) == 16
    finish = task.operators[task.operator("(finish)")]
    assert len(finish.preconditions) == 1 and finish.preconditions[0][0] == sum(1 << i for i in aux)
    # every auxiliary atom equals its disjunction in every state of random walks
    cell_bits = {}
    for i, atom in enumerate(task.atoms):
        if atom.predicate in ("red", "blue"):
            cell_bits.setdefault(atom.args[0], 0)
            cell_bits[atom.args[0]] |= 1 << i
    for seed in range(5):
        for state in simulator_of(task).random_walk(random.Random(seed), 60):
            painted = sum(1 for mask in cell_bits.values() if state & mask)
            true_aux = sum(1 for i in aux if state >> i & 1)
            assert painted == true_aux
    result = plan(task, "astar")
    assert result.plan is not None and len(result.plan) == 3 + 1  # paint the 3 bare cells, finish
    assert plan(task, "bfs").plan is not None and len(plan(task, "bfs").plan) == 4


def test_pddlgym_fridge_loads():
    """The IPC ADL fridge domain as pddlgym ships it: refused before (a condition with more than
    20,000 DNF clauses); now it grounds in well under a second."""
    pddlgym = pytest.importorskip("pddlgym", reason="pddlgym is not installed (pip install -e '.[bench]')")
    from pathlib import Path

    folder = Path(pddlgym.__file__).parent / "pddl"
    if not (folder / "fridge.pddl").is_file():
        pytest.skip("this pddlgym has no fridge domain")
    parsed = parse_files(folder / "fridge.pddl", folder / "fridge" / "problem1.pddl")
    task = ground(parsed.lifted)
    assert len(task.atoms) == 80 and len(task.operators) == 160
    report = crosscheck_with_unified_planning(parsed, task, 2, 20, random.Random(0))
    assert not report.mismatches, report.mismatches[0]


ROWS_DOMAIN = """
(define (domain rows)
  (:requirements :typing :disjunctive-preconditions :universal-preconditions)
  (:types row cell)
  (:predicates (ready ?r - row) (red ?r - row ?c - cell) (blue ?r - row ?c - cell) (done ?r - row))
  (:action paint :parameters (?r - row ?c - cell) :precondition (ready ?r) :effect (red ?r ?c))
  (:action tint :parameters (?r - row ?c - cell) :precondition (ready ?r) :effect (blue ?r ?c))
  (:action finish :parameters (?r - row)
    :precondition (and (ready ?r) (forall (?c - cell) (or (red ?r ?c) (blue ?r ?c))))
    :effect (done ?r)))
"""


def test_auxiliary_atoms_do_not_depend_on_hash_seeds(tmp_path):
    """Auxiliary atoms are made in the join's order, which follows set iteration; their names and
    order come from what they stand for, so every process grounds the same task."""
    cells = " ".join(f"c{i}" for i in range(15))
    rows = " ".join(f"r{i}" for i in range(6))
    domain, problem = tmp_path / "d.pddl", tmp_path / "p.pddl"
    domain.write_text(ROWS_DOMAIN)
    problem.write_text(
        f"(define (problem rows) (:domain rows) (:objects {rows} - row {cells} - cell)"
        f" (:init {' '.join(f'(ready r{i})' for i in range(6))}) (:goal (done r3)))"
    )
    script = (
        "import json,sys; from hybrid.model.parse import parse_files; from hybrid.model.ground import ground; "
        "from hybrid.model.cache import task_to_json; "
        "t=ground(parse_files(sys.argv[1], sys.argv[2]).lifted); print(json.dumps(task_to_json(t)))"
    )
    outputs = set()
    for seed in ("1", "2", "3", "4"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        result = subprocess.run(
            [sys.executable, "-c", script, str(domain), str(problem)],
            capture_output=True,
            text=True,
            env=env,
            cwd=ROOT,
            check=True,
        )
        outputs.add(result.stdout)
    assert len(outputs) == 1
    task = ground(parse_files(domain, problem).lifted)
    assert sum(a.predicate.startswith("hybrid-aux") for a in task.atoms) == 6 * 15
