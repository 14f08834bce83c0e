"""Reading PDDL as Fast Downward reads it: what the grammar does not allow but the meaning is clear
is read with a PDDLWarning naming the file and line, not refused.

The IPC optimal track's own files have these: zenotravel's ``(aircraft?a)``, storage's type
``area`` declared under ``object`` and under ``surface``, and its ``(either storearea crate)``
predicate parameter. The slow test loads the first problem of every IPC optimal-track domain in
../shared/data/ipc-opt (skipped when absent).
"""

from __future__ import annotations

import csv
import warnings

import pytest

from hybrid.errors import PDDLSemanticError, PDDLWarning, UnsupportedFeatureError
from hybrid.model import load_task_with_report
from hybrid.model.ground import ground
from hybrid.model.parse import parse_texts
from tests.conftest import SHARED

IPC_OPT = SHARED / "data" / "ipc-opt"

GLUED = """(define (domain glued) (:requirements :strips)
  (:predicates (p ?x) (q ?x))
  (:action go :parameters (?x) :precondition (p?x) :effect (and (q ?x) (not (p ?x)))))"""
SPACED = GLUED.replace("(p?x)", "(p ?x)")
GLUED_PROBLEM = "(define (problem g) (:domain glued) (:objects a b) (:init (p a)) (:goal (q a)))"


def _parse(domain: str, problem: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return parse_texts(domain, problem, "domain.pddl", "problem.pddl")


def test_a_variable_glued_to_its_predicate_is_read_with_a_warning():
    parsed = _parse(GLUED, GLUED_PROBLEM)
    assert ground(parsed.lifted) == ground(_parse(SPACED, GLUED_PROBLEM).lifted)
    (warning,) = parsed.warnings
    assert "'p?x' has no space before its variable; read as 'p ?x'" in warning.message
    assert (warning.location.path, warning.location.line) == ("domain.pddl", 3)
    # unified-planning's reader is given the space too
    assert len(parsed.up_problem.actions) == 1


def test_a_question_mark_in_a_comment_is_not_a_glued_variable():
    domain = SPACED.replace("(:predicates", "; what?x\n  (:predicates")
    assert _parse(domain, GLUED_PROBLEM).warnings == ()


TWO_PARENTS = """(define (domain storage-like) (:requirements :typing)
  (:types surface area place - object
          storearea - area
          area crate - surface)
  (:predicates (clear ?s - surface) (in ?x - (either storearea crate) ?p - place))
  (:action fill :parameters (?s - storearea ?p - place) :precondition (clear ?s)
    :effect (and (in ?s ?p) (not (clear ?s)))))"""
TWO_PARENTS_PROBLEM = """(define (problem s) (:domain storage-like)
  (:objects s1 - storearea c1 - crate p1 - place)
  (:init (clear s1) (clear c1) (in c1 p1)) (:goal (in s1 p1)))"""


def test_a_type_declared_under_object_and_another_type_is_merged_with_a_warning():
    parsed = _parse(TWO_PARENTS, TWO_PARENTS_PROBLEM)
    (warning,) = parsed.warnings
    assert (
        warning.message == "type 'area' is declared twice (also at line 2); merged as a type under 'surface'"
    )
    assert (warning.location.path, warning.location.line) == ("domain.pddl", 4)
    task = ground(parsed.lifted)
    assert task.is_subtype("storearea", "surface")  # through area, now under surface
    assert "(clear s1)" in task.describe(task.initial_state)


def test_a_type_under_two_unrelated_parents_is_an_error():
    domain = TWO_PARENTS.replace("surface area place - object", "surface place - object area - surface")
    domain = domain.replace("area crate - surface", "area crate - place")
    with pytest.raises(PDDLSemanticError, match="type 'area' is declared under two parents"):
        _parse(domain, TWO_PARENTS_PROBLEM)


def test_either_in_a_predicate_parameter_checks_each_member():
    task = ground(_parse(TWO_PARENTS, TWO_PARENTS_PROBLEM).lifted)
    assert dict(task.predicates)["in"] == ("surface", "place")  # the members' common ancestor
    problem = TWO_PARENTS_PROBLEM.replace("(in c1 p1)", "(in p1 p1)")
    with pytest.raises(PDDLSemanticError, match=r"must be of type \(either storearea crate\)"):
        _parse(TWO_PARENTS, problem)


def test_either_elsewhere_is_still_refused_by_name():
    domain = TWO_PARENTS.replace("(?s - storearea ?p - place)", "(?s - (either storearea crate) ?p - place)")
    with pytest.raises(
        UnsupportedFeatureError, match=r"\(either \.\.\.\) types outside predicate declarations"
    ):
        _parse(domain, TWO_PARENTS_PROBLEM)


def _first_problems() -> list:
    table = IPC_OPT / "cases.tsv"
    if not table.is_file():
        return [
            pytest.param(
                None, marks=pytest.mark.skip(reason=f"IPC optimal-track cases not found at {IPC_OPT}")
            )
        ]
    firsts: dict[str, tuple[str, str]] = {}
    with open(table, encoding="utf-8") as handle:
        for row in csv.reader(handle, delimiter="\t"):
            if row and not row[0].startswith("#"):
                firsts.setdefault(row[0], (row[1], row[2]))
    return [pytest.param(paths, id=name) for name, paths in firsts.items()]


@pytest.mark.slow
@pytest.mark.parametrize("paths", _first_problems())
def test_every_ipc_optimal_domain_loads(paths):
    """All 88 domains of the optimal track load, the four with derived predicates too."""
    domain, problem = (IPC_OPT / p for p in paths)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PDDLWarning)
        task, _ = load_task_with_report(domain, problem, use_cache=False)
    assert task.operators and task.goal


def test_an_undefined_cost_function_value_names_the_problems_init_and_the_increase(tmp_path):
    domain = tmp_path / "domain.pddl"
    problem = tmp_path / "problem.pddl"
    domain.write_text(
        """(define (domain roads)
  (:requirements :strips :action-costs)
  (:predicates (at ?x) (road ?x ?y))
  (:functions (total-cost) - number (len ?x ?y) - number)
  (:action go :parameters (?x ?y) :precondition (and (at ?x) (road ?x ?y))
    :effect (and (not (at ?x)) (at ?y) (increase (total-cost) (len ?x ?y)))))"""
    )
    problem.write_text(
        """(define (problem r) (:domain roads) (:objects a b c)
  (:init (at a) (road a b) (road b c)
     (= (len a b) 3))
  (:goal (at c)) (:metric minimize (total-cost)))"""
    )
    with pytest.raises(PDDLSemanticError, match=r"costs \(len b c\), which :init gives no value") as raised:
        load_task_with_report(domain, problem, use_cache=False)
    assert (raised.value.location.path, raised.value.location.line) == (str(problem), 2)
    assert f"{domain}:6:" in str(raised.value)  # where the increase asks for it
