"""The baselines run for real through unified-planning and agree with hybrid's optimal lengths."""

from __future__ import annotations

import pytest

from baselines import BASELINES
from hybrid.model import load_task
from hybrid.model.parse import parse_files
from hybrid.planner import Status, astar, execute

from .conftest import ipc_cases, ipc_paths, project_paths

STRIPS = [("blocksworld", "sussman"), ("gripper", "balls-2")]


@pytest.mark.parametrize(("domain", "problem"), STRIPS)
@pytest.mark.parametrize("planner", ["pyperplan", "pyperplan-astar", "fd"])
def test_baselines_on_strips(domain, problem, planner):
    paths = project_paths(domain, problem)
    task = load_task(*paths)
    result = BASELINES[planner](task, parsed=parse_files(*paths))
    assert result.status is Status.SOLVED and result.optimal, result
    assert result.length == astar(task).length
    assert task.goal_reached(execute(task, result.plan)[-1])


def test_fast_downward_with_conditional_effects(boil_water):
    result = BASELINES["fd"](boil_water)
    assert result.status is Status.SOLVED and result.planner == "fd-astar(hmax)" and result.length == 8


def test_pyperplan_reports_what_it_cannot_do(boil_water):
    result = BASELINES["pyperplan"](boil_water)
    assert result.status is Status.UNSUPPORTED and result.plan is None
    assert result.message.startswith("could not compile the task to STRIPS for pyperplan")


@pytest.mark.slow
@pytest.mark.parametrize("case", [pytest.param(c, id=c["id"]) for c in ipc_cases()])
def test_fast_downward_on_every_ipc_case(case):
    task = load_task(*ipc_paths(case))
    result = BASELINES["fd"](task)
    assert result.status is Status.SOLVED and result.length == int(case["optimal_length"])
