"""The classical baselines (baselines/classical.py) on what their reader cannot take: a task with
derived predicates is refused with the feature named and exit 6, not unified-planning's parse error."""

from __future__ import annotations

import pytest

from hybrid.cli import main
from hybrid.errors import UnsupportedFeatureError

DOMAIN = """(define (domain reach)
  (:requirements :strips :derived-predicates)
  (:predicates (at ?x) (road ?x ?y) (reach ?x))
  (:derived (reach ?x) (or (at ?x) (exists (?y) (and (reach ?y) (road ?y ?x)))))
  (:action build :parameters (?x ?y) :precondition (reach ?x) :effect (road ?x ?y)))
"""
PROBLEM = """(define (problem three) (:domain reach)
  (:objects a b c)
  (:init (at a))
  (:goal (reach c)))
"""


@pytest.mark.parametrize("planner", ["pyperplan", "pyperplan-astar", "fd"])
def test_a_baseline_refuses_derived_predicates_by_name(tmp_path, capsys, planner):
    pytest.importorskip("unified_planning")
    domain, problem = tmp_path / "domain.pddl", tmp_path / "problem.pddl"
    domain.write_text(DOMAIN)
    problem.write_text(PROBLEM)
    code = main(["plan", str(domain), str(problem), "--planner", planner])
    err = capsys.readouterr().err
    assert code == UnsupportedFeatureError.exit_code == 6
    assert "derived predicates (:derived)" in err and "Traceback" not in err
    assert main(["plan", str(domain), str(problem)]) == 0  # hybrid's own A* plans it
