"""hybrid.planning.sas: a plan replayed on Fast Downward's translation of the files, the validator
bench_ipc uses where unified-planning's reader refuses them. Fast Downward's translator runs for real
(up-fast-downward's driver); hybrid's optimal plans check valid at their cost, derived predicates and
action costs included, and broken plans do not."""

from __future__ import annotations

import pytest

from hybrid.model import load_task
from hybrid.planning import downward
from hybrid.planning.planner import astar
from hybrid.planning.sas import SasCheck, check_plan, read_sas, replay, translate

from .conftest import ROOT
from .test_derived import CASES as DERIVED_CASES
from .test_derived import _write as _write_derived

pytestmark = pytest.mark.skipif(downward.driver() is None, reason="needs up-fast-downward's driver")

ROADS = ROOT / "tests" / "pddl" / "roads"


def _files_and_plan(domain, problem):
    task = load_task(domain, problem, use_cache=False)
    result = astar(task)
    assert result.plan is not None
    return task, result, [task.operators[op].name for op in result.plan]


@pytest.mark.parametrize("number", range(len(DERIVED_CASES)))
def test_hybrids_plans_on_the_derived_predicate_domains_are_valid_on_the_translation(tmp_path, number):
    _, domain_text, _, problem_text = DERIVED_CASES[number]
    domain, problem = _write_derived(tmp_path, domain_text, problem_text)
    _, result, names = _files_and_plan(domain, problem)
    sas = read_sas(translate(domain, problem, seconds=60))
    assert any(layer >= 0 for layer in sas.layers)  # the axioms are there as derived variables
    assert replay(sas, names) == SasCheck(True, result.cost)
    if names:  # the goal needs every step of an optimal plan: without its last one it is not reached
        assert replay(sas, names[:-1]).valid is False


def test_action_costs_count_under_the_metric_and_a_broken_plan_is_invalid():
    domain, problem = ROADS / "domain.pddl", ROADS / "problems" / "detour.pddl"
    task, result, names = _files_and_plan(domain, problem)
    assert not task.unit_costs
    check = check_plan(domain, problem, names, seconds=60)
    assert check == SasCheck(True, result.cost)
    assert check.cost != len(names) or all(op.cost == 1 for op in task.operators)
    broken = check_plan(domain, problem, list(reversed(names)), seconds=60) if len(names) > 1 else None
    assert broken is None or broken.valid is False
    unknown = check_plan(domain, problem, ["(no-such-operator a b)"], seconds=60)
    assert unknown.valid is None and "not in the translation" in unknown.message


def test_a_file_the_translator_cannot_read_is_unchecked_with_its_reason(tmp_path):
    domain = tmp_path / "domain.pddl"
    domain.write_text("(define (domain broken) (:action")
    problem = tmp_path / "problem.pddl"
    problem.write_text("(define (problem p) (:domain broken))")
    check = check_plan(domain, problem, [], seconds=20)
    assert check.valid is None and "translator wrote no task" in check.message
