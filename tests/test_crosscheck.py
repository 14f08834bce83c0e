"""The cross-check helpers name things as unified-planning's reader knows them, renamed names included."""

from __future__ import annotations

import random

from hybrid.model import load_task
from hybrid.model.parse import parse_files
from hybrid.testing.crosscheck import crosscheck_with_unified_planning, validate_with_unified_planning

# `grab` is an action and an object (and a predicate): the reader gets grab_1 for the action and
# grab_2 for the object, so inverting the alias map sends the action to the object's alias.
CLASH_DOMAIN = """(define (domain clash) (:requirements :strips :typing)
  (:types box)
  (:predicates (box ?x - box) (grab ?x - box) (held ?x - box))
  (:action grab :parameters (?x - box) :precondition (and (box ?x) (grab ?x)) :effect (held ?x)))"""
CLASH_PROBLEM = """(define (problem two) (:domain clash)
  (:objects box grab - box)
  (:init (box box) (grab box) (box grab) (grab grab))
  (:goal (and (held box) (held grab))))"""


def _clash(tmp_path):
    domain, problem = tmp_path / "domain.pddl", tmp_path / "problem.pddl"
    domain.write_text(CLASH_DOMAIN)
    problem.write_text(CLASH_PROBLEM)
    return parse_files(domain, problem), load_task(domain, problem, use_cache=False)


def test_crosscheck_maps_an_action_renamed_beside_an_object(tmp_path):
    parsed, task = _clash(tmp_path)
    assert parsed.checked.reader_name("action", "grab") != parsed.checked.reader_name("object", "grab")
    report = crosscheck_with_unified_planning(parsed, task, 2, 3, random.Random(0))
    assert not report.mismatches, report.mismatches
    assert report.steps == 6  # two walks of three steps (grabbing never disables itself)


def test_validator_names_the_action_not_the_object(tmp_path):
    parsed, task = _clash(tmp_path)
    plan = [task.operator("grab box"), task.operator("grab grab")]
    assert validate_with_unified_planning(parsed, task, plan)
    assert not validate_with_unified_planning(parsed, task, plan[:1])  # valid steps, goal not reached
