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
