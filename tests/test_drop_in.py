"""PDDL from elsewhere: hybrid's own reader against unified-planning's, and what other planners
accept (sections out of order, one name in several namespaces, undeclared parent types, nested
forall effects, byte-order marks)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from hybrid.model.ground import ground
from hybrid.model.parse import parse_files

from .conftest import ROOT, ipc_params, ipc_paths, project_paths, project_problems


def _both_readers(domain_path, problem_path):
    ours = ground(parse_files(domain_path, problem_path).lifted)
    theirs = ground(parse_files(domain_path, problem_path, reader="unified-planning").lifted)
    return ours, theirs


def _assert_same_task(ours, theirs):
    """The same grounded task, order included: atoms, operators (masks, conditional effects),
    initial state and goal."""
    for field in dataclasses.fields(ours):
        if field.compare:
            assert getattr(ours, field.name) == getattr(theirs, field.name), field.name


@pytest.mark.parametrize(("domain", "problem"), project_problems())
def test_own_reader_gives_unified_plannings_task_on_project_domains(domain, problem):
    _assert_same_task(*_both_readers(*project_paths(domain, problem)))


@pytest.mark.parametrize("case", ipc_params())
def test_own_reader_gives_unified_plannings_task_on_ipc_cases(case):
    _assert_same_task(*_both_readers(*ipc_paths(case)))


def test_importing_the_model_does_not_import_unified_planning():
    code = (
        "import sys, hybrid.model, hybrid.model.parse; "
        "from hybrid.model import load_task; "
        "load_task('domains/kitchen/domain.pddl', 'domains/kitchen/problems/boil-water.pddl', use_cache=False); "
        "print(sorted(m for m in sys.modules if m.startswith('unified_planning')))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert result.stdout.strip() == "[]"


def test_up_problem_is_read_on_first_use():
    parsed = parse_files(*project_paths("gripper", "balls-2"))
    assert "up_problem" not in parsed.__dict__
    assert {a.name for a in parsed.up_problem.actions} == {"move", "pick", "drop"}
