"""Objectives: goals from the problem, from a reference plan, or from a list of atoms."""

from __future__ import annotations

import pytest

from hybrid.domains import DomainEntry
from hybrid.errors import UsageError
from hybrid.objectives import find_objective, goal_from_plan, load_objectives, task_for_objective
from hybrid.planning.planner import astar
from hybrid.plans import read_plan

from .conftest import DOMAINS


def test_every_kitchen_objective_plans_optimally():
    for name, objective in load_objectives(DomainEntry("kitchen", DOMAINS / "kitchen")).items():
        task = task_for_objective(objective)
        result = astar(task)
        assert result.optimal and result.length >= 7, name


def test_goal_from_the_papers_sequence(boil_water):
    steps = read_plan(DOMAINS / "kitchen/plans/boil-water.paper.plan", boil_water)
    _final, goal = goal_from_plan(boil_water, steps)
    assert set(boil_water.describe(goal)) >= {
        "(state kettle water)",
        "(on kettle stovefire2)",
        "(state stove stovefire2)",
        "(near robot stove)",
    }
    task = task_for_objective(find_objective("kitchen", "boil-water-paper-goal"))
    # The paper's own goal says nothing of the tap, so turning it off again is not needed: 7 steps.
    assert astar(task).length == 7
    assert astar(task_for_objective(find_objective("kitchen", "boil-water"))).length == 8


def test_goal_as_atoms(tmp_path):
    folder = tmp_path / "kitchen"
    folder.mkdir()
    (folder / "domain.pddl").write_text((DOMAINS / "kitchen/domain.pddl").read_text())
    (folder / "problems").mkdir()
    (folder / "problems/boil-water.pddl").write_text(
        (DOMAINS / "kitchen/problems/boil-water.pddl").read_text()
    )
    (folder / "objectives.toml").write_text(
        '[fill]\nproblem = "boil-water"\ngoal = ["(state kettle water)", "(not (state sink_knob tap_on))"]\n'
        '[bad]\nproblem = "boil-water"\ngoal = ["(state kettle coffee)"]\n'
    )
    objectives = load_objectives(DomainEntry("kitchen", folder))
    assert astar(task_for_objective(objectives["fill"])).length == 3
    with pytest.raises(
        Exception, match=r"\(state kettle coffee\) cannot be a goal: it is a static fact or can never"
    ):
        task_for_objective(objectives["bad"])


def test_unknown_objective():
    with pytest.raises(UsageError, match="domain 'kitchen' has no objective 'boil-milk'"):
        find_objective("kitchen", "boil-milk")


@pytest.mark.parametrize(
    ("text", "pattern", "line"),
    [
        ('[a]\nproblem = "boil-water"\ngaol = "plan"\n', r"objective \[a\] has unknown key\(s\) gaol", 1),
        ('[a]\nproblem = "boil-watter"\n', r"names problem 'boil-watter', which kitchen does not have", 1),
        ('[a]\nproblem = "boil-water"\ngoal = ["(on kettle"]\n', r"'\(on kettle' is not an atom", 1),
        ("[a]\nproblem = boil-water\n", r"not valid TOML", 2),
    ],
)
def test_objective_file_errors(tmp_path, text, pattern, line):
    folder = tmp_path / "kitchen"
    (folder / "problems").mkdir(parents=True)
    (folder / "domain.pddl").write_text((DOMAINS / "kitchen/domain.pddl").read_text())
    (folder / "problems/boil-water.pddl").write_text(
        (DOMAINS / "kitchen/problems/boil-water.pddl").read_text()
    )
    (folder / "objectives.toml").write_text(text)
    with pytest.raises(UsageError, match=pattern) as info:
        load_objectives(DomainEntry("kitchen", folder))
    assert info.value.location.path.endswith("objectives.toml") and info.value.location.line == line
