"""VEIL-500 at full scale: the tellmedave domain, the import, the replay and the goals.

Tests that need the corpus read it from ../shared/data/veil500 and skip when it is absent; nothing
derived from it is written outside pytest's temporary folders.
"""

from __future__ import annotations

import pytest

from hybrid.domains import resolve
from hybrid.model import load_task
from hybrid.objectives import find_objective, load_objectives, task_for_objective
from hybrid.domains import find_domain
from hybrid.planning.exact import explore
from hybrid.registry import plan

from .conftest import VEIL

needs_veil = pytest.mark.skipif(
    not (VEIL / "data.xml").is_file(), reason=f"VEIL-500 not found at {VEIL} (../shared/data/veil500)"
)

CORPUS_OBJECTIVES = {
    "Boiling Water",
    "Making Affogato",
    "Clean the Kitchen",
    "Prepare Room for Game Night",
    "Making Ramen",
    "Make Breakfast",
    "Prepare Room for Study Night",
    "Clean the Room",
    "Prepare Room for Movie Night",
    "Prepare Room for Party",
}


@pytest.mark.parametrize(
    ("problem", "atoms", "operators", "states"),
    [("boil-water-paper", 10, 8, 120), ("make-ramen-paper", 21, 19, 6417)],
)
def test_the_learners_paper_size_kitchen_problems_keep_their_size(problem, atoms, operators, states):
    """The tellmedave action set lives in its own domain so that these stay as the paper has them."""
    task = load_task(*resolve("kitchen", problem), use_cache=False)
    assert (len(task.atoms), len(task.operators), len(explore(task).states)) == (atoms, operators, states)


def test_tellmedave_objectives_cover_the_corpus_and_are_solved_optimally():
    objectives = load_objectives(find_domain("tellmedave"))
    assert {o.veil500 for o in objectives.values()} == CORPUS_OBJECTIVES
    for objective in objectives.values():
        task = task_for_objective(objective)
        result = plan(task)
        assert result.optimal and result.length, objective.name
        state = task.initial_state
        for op in result.plan:
            assert task.operators[op].applicable(state)
            state = task.operators[op].apply(state)
        assert task.goal_reached(state), objective.name


def test_tellmedave_semantics_on_the_small_kitchen():
    """The tap fills what stands on the sink; a lit burner heats; a closed fridge keeps its items."""
    task = task_for_objective(find_objective("tellmedave", "boiling-water"))

    def run(names):
        state = task.initial_state
        for name in names:
            op = task.operators[task.operator(name)]
            if not op.applicable(state):
                return None
            state = op.apply(state)
        return set(task.describe(state))

    filled = run(["(move_to kettle)", "(grasp kettle)", "(move_to sink)", "(keep kettle sink on)", "(turn sinkknob)"])
    assert "(state kettle water)" in filled and "(state sinkknob switched_on)" in filled
    heated = run(["(move_to kettle)", "(grasp kettle)", "(move_to stovefire_1)", "(keep kettle stovefire_1 on)", "(turn stoveknob_1)"])
    assert "(state kettle hot)" in heated and "(near robot stove)" in heated
    assert run(["(move_to icecream_1)", "(grasp icecream_1)"]) is None  # the fridge door is shut
    assert run(["(move_to fridge)", "(open fridgeleftdoor)", "(move_to icecream_1)", "(grasp icecream_1)"])
