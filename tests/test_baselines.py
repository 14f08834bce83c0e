"""The baselines run for real through unified-planning and agree with hybrid's optimal lengths."""

from __future__ import annotations

import os

import pytest

from baselines import BASELINES
from hybrid.model import load_task
from hybrid.model.parse import parse_files
from hybrid.planning.planner import Status, astar, execute

from .conftest import ipc_cases, ipc_paths, project_paths, write_lock_task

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


def test_pyperplan_without_a_proof_says_so(tmp_path, capsys):
    """pyperplan's UNSOLVABLE_INCOMPLETELY is "unsolvable (not proven)", not an error."""
    from hybrid.cli import main

    domain, problem = write_lock_task(tmp_path)
    task = load_task(domain, problem)
    for planner in ("pyperplan", "pyperplan-astar"):
        result = BASELINES[planner](task)
        assert result.status is Status.UNSOLVABLE_UNPROVEN and result.plan is None, result
        assert result.stats["engine_status"] == "UNSOLVABLE_INCOMPLETELY"
    assert BASELINES["fd"](task).status is Status.UNSOLVABLE  # Fast Downward proves it
    code = main(["plan", str(domain), str(problem), "--planner", "pyperplan"])
    assert code == 11 and "pyperplan-bfs: unsolvable (not proven)" in capsys.readouterr().err


FD_IN_A_CHILD = """
import sys
from baselines import BASELINES
from hybrid.model import load_task
task = load_task(sys.argv[1], sys.argv[2])
result = BASELINES["fd"](task)
print(result.status.value, result.length)
"""


def test_fast_downward_twice_at_once_from_one_folder(tmp_path):
    """Two Fast Downward runs started together from one working folder do not share output.sas."""
    import subprocess
    import sys

    from .conftest import ROOT

    domain, problem = project_paths("gripper", "balls-2")
    script = tmp_path / "fd_once.py"
    script.write_text(FD_IN_A_CHILD)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for _ in range(3):
        runs = [
            subprocess.Popen(
                [sys.executable, str(script), str(domain), str(problem)],
                cwd=tmp_path,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
            for _ in range(2)
        ]
        outputs = [run.communicate(timeout=300) for run in runs]
        for out, err in outputs:
            assert out.split() == ["solved", str(astar(load_task(domain, problem)).length)], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fd_once.py"]  # nothing left in the folder


AXIOM_DOMAIN = """(define (domain axioms) (:requirements :typing :universal-preconditions)
  (:types item) (:predicates (done ?x - item) (finished))
  (:action do :parameters (?x - item) :precondition (not (done ?x)) :effect (done ?x))
  (:action finish :parameters () :precondition (forall (?x - item) (done ?x)) :effect (finished)))"""
AXIOM_PROBLEM = "(define (problem two) (:domain axioms) (:objects a b - item) (:init) (:goal (finished)))"


def test_fast_downward_when_its_translator_makes_axioms(tmp_path):
    """LM-cut refuses axioms (the fridge domain's case); A* with the blind heuristic takes them."""
    (tmp_path / "d.pddl").write_text(AXIOM_DOMAIN)
    (tmp_path / "p.pddl").write_text(AXIOM_PROBLEM)
    task = load_task(tmp_path / "d.pddl", tmp_path / "p.pddl")
    result = BASELINES["fd"](task)
    assert result.status is Status.SOLVED and result.optimal, result
    assert result.planner == "fd-astar(blind)" and result.length == 3 == astar(task).length


def test_fast_downward_keeps_the_action_costs_metric():
    """On a cost task the baseline minimises the files' total cost, not the plan length: on the
    weighted roads the cheapest plan (cost 14, 9 steps) and not the shortest (cost 30, 7 steps);
    pyperplan, which knows no costs, refuses instead of calling a shortest plan optimal."""
    from pathlib import Path

    roads = Path(__file__).resolve().parent / "pddl" / "roads"
    task = load_task(roads / "domain.pddl", roads / "problems" / "detour.pddl")
    result = BASELINES["fd"](task)
    assert result.status is Status.SOLVED and result.optimal
    assert task.plan_cost(result.plan) == astar(task).cost == 14
    assert BASELINES["pyperplan"](task).status is Status.UNSUPPORTED
