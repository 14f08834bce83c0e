"""The paper's boiling-water task (Table 1) replays exactly in hybrid's kitchen."""

from __future__ import annotations

import pytest

from hybrid.env import HybridEnv
from hybrid.model import load_task
from hybrid.model.encode import ActionGroups
from hybrid.sim import simulator_of

from .conftest import KITCHEN_PROBLEMS, project_paths

TABLE_1 = [
    ("(move_to sink)", {"(on kettle sink)", "(near robot sink)"}),
    (
        "(turn_sink_knob)",
        {"(on kettle sink)", "(near robot sink)", "(state sink_knob tap_on)", "(state kettle water)"},
    ),
    ("(turn_sink_knob)", {"(on kettle sink)", "(near robot sink)", "(state kettle water)"}),
    ("(move_to kettle)", {"(on kettle sink)", "(near robot kettle)", "(state kettle water)"}),
    ("(grasp kettle)", {"(grasping robot kettle)", "(state kettle water)"}),
    ("(move_to stove)", {"(near robot stove)", "(grasping robot kettle)", "(state kettle water)"}),
    ("(keep kettle stovefire2 on)", {"(on kettle stovefire2)", "(near robot stove)", "(state kettle water)"}),
    ("(turn_stove_fire2)", None),  # S8: checked below
]
PAPER_S8 = {
    "(state stove stovefire2)",
    "(on kettle stovefire2)",
    "(near robot stove)",
    "(state kettle water)",
}
INTERMEDIATE = [0, 0.1, 0, 0, 0, 0.1, 0.1, 1]
TERMINAL = [0, 0, 0, 0, 0, 0, 0, 1]


def test_table_1_states(boil_water):
    task = boil_water
    state = task.initial_state
    assert set(task.describe(state)) == {"(on kettle sink)"}  # S0
    for action, expected in TABLE_1:
        op = task.operators[task.operator(action)]
        assert op.applicable(state), f"{action} should apply in {task.describe(state)}"
        state = simulator_of(task).successor(state, task.operator(action))
        if expected is not None:
            assert set(task.describe(state)) == expected, action
    final = set(task.describe(state))
    assert final >= PAPER_S8
    # hybrid's stove heats what stands on a lit burner (as Tell-Me-Dave's does): the one extra atom
    assert final - PAPER_S8 == {"(state kettle hot)"}
    assert task.goal_reached(state)


@pytest.mark.parametrize(("reward", "expected"), [("intermediate", INTERMEDIATE), ("terminal", TERMINAL)])
def test_table_1_rewards(boil_water, reward, expected):
    env = HybridEnv(boil_water, reward=reward)
    env.reset(seed=0)
    rewards, terminated = [], False
    for action, _ in TABLE_1:
        assert not terminated
        _, r, terminated, truncated, info = env.step_operator(boil_water.operator(action))
        assert info["invalid_action"] == 0
        assert not truncated
        rewards.append(r)
    assert terminated
    assert rewards == pytest.approx([r - 0.01 for r in expected])
    assert [r + 0.01 for r in rewards] == pytest.approx(expected)


def test_table_1_through_factored_actions(boil_water):
    """The same sequence, given as the paper's group vectors (action, object1, object2, preposition)."""
    env = HybridEnv(boil_water)
    groups = env.groups
    env.reset(seed=0)
    total = 0.0
    for action, _ in TABLE_1:
        parts = action.strip("()").split()
        vector = [groups.vocabulary[0].index(parts[0])]
        vector += [groups.vocabulary[k + 1].index(arg) for k, arg in enumerate(parts[1:])]
        vector += [0] * (len(groups.sizes) - len(vector))
        _, r, terminated, _, info = env.step(vector)
        assert info["invalid_action"] == 0, action
        total += r
    assert terminated
    assert total == pytest.approx(1.3 - 0.08)


def test_kitchen_has_the_papers_four_groups(boil_water):
    groups = ActionGroups.of(boil_water)
    assert groups.names == ("action", "object1", "object2", "preposition")
    assert groups.vocabulary[3] == ("on", "in")
    keep = boil_water.operator("(keep kettle stovefire2 on)")
    assert groups.groups_used(keep) == 4
    assert groups.groups_used(boil_water.operator("(grasp kettle)")) == 2
    assert groups.groups_used(boil_water.operator("(turn_stove_fire2)")) == 1
    vector = groups.encode(keep)
    assert groups.decode(vector) == keep
    assert groups.describe(vector) == "(keep kettle stovefire2 on)"
    # (keep kettle stovefire2 in): well-formed, but the burner supports nothing "in" it
    wrong = vector.copy()
    wrong[3] = groups.vocabulary[3].index("in")
    assert groups.decode(wrong) is None
    assert groups.describe(wrong) == "(keep kettle stovefire2 in)"


@pytest.mark.parametrize("problem", KITCHEN_PROBLEMS)
def test_kitchen_problems_load_at_the_papers_scale(problem):
    task = load_task(*project_paths("kitchen", problem))
    assert 10 <= len(task.atoms) <= 120  # the paper's state vector has 108 entries
    assert task.goal and task.goal_atoms
    assert ActionGroups.of(task).names == ("action", "object1", "object2", "preposition")
