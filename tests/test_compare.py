"""The comparator's verdicts on hand-made plans, cross-checked with unified-planning's validator."""

from __future__ import annotations

import pytest

from hybrid.compare import compare, render
from hybrid.errors import PlanFileError, UsageError
from hybrid.model.parse import parse_files
from hybrid.plans import parse_plan_text
from hybrid.testing.crosscheck import validate_with_unified_planning

from .conftest import project_paths

PAPER = """(move_to sink)
(turn_sink_knob)
(turn_sink_knob)
(move_to kettle)
(grasp kettle)
(move_to stove)
(keep kettle stovefire2 on)
(turn_stove_fire2)
"""
REORDERED = PAPER.replace(
    "(keep kettle stovefire2 on)\n(turn_stove_fire2)\n", "(turn_stove_fire2)\n(keep kettle stovefire2 on)\n"
)
REDUNDANT = PAPER.replace("(move_to stove)\n", "(move_to stove)\n(turn_stove_fire1)\n(turn_stove_fire1)\n")
BROKEN = PAPER.replace("(move_to kettle)\n", "")
SHORT = PAPER.replace("(turn_stove_fire2)\n", "")
DETOUR = PAPER.replace("(grasp kettle)\n", "(move_to sink)\n(move_to kettle)\n(grasp kettle)\n")
TAP_ON = PAPER.replace("(turn_sink_knob)\n(turn_sink_knob)\n", "(turn_sink_knob)\n")

CASES = {
    "paper": PAPER,
    "reordered": REORDERED,
    "redundant": REDUNDANT,
    "broken": BROKEN,
    "short": SHORT,
    "detour": DETOUR,
    "tap-on": TAP_ON,
}


@pytest.fixture(scope="module")
def parsed():
    return parse_files(*project_paths("kitchen", "boil-water"))


@pytest.fixture(scope="module")
def reference(boil_water):
    return [s.operator for s in parse_plan_text(PAPER, boil_water)]


@pytest.mark.parametrize("name", CASES)
def test_validity_agrees_with_unified_planning(boil_water, parsed, reference, name):
    steps = parse_plan_text(CASES[name], boil_water)
    verdict = compare(boil_water, steps, reference, optimal_length=8)
    ops = [s.operator for s in steps]
    assert (verdict.valid and verdict.reaches_goal) == validate_with_unified_planning(parsed, boil_water, ops)
    assert render(verdict)


def test_verdicts(boil_water, reference):
    def judge(text):
        return compare(boil_water, parse_plan_text(text, boil_water), reference, optimal_length=8)

    paper = judge(PAPER)
    assert paper.valid and paper.reaches_goal and paper.optimal and paper.divergence is None
    assert paper.redundant_steps == [] and not paper.reordered_optimal

    reordered = judge(REORDERED)
    assert reordered.optimal and reordered.reordered_optimal and reordered.same_actions_as_reference
    assert reordered.divergence.step == 7 and reordered.divergence.learned == "(turn_stove_fire2)"

    redundant = judge(REDUNDANT)
    assert redundant.valid and redundant.reaches_goal and not redundant.optimal
    assert redundant.length_ratio == pytest.approx(10 / 8)
    assert redundant.redundant_steps == [7, 8]  # burner 1 may stay lit: either toggle can go
    assert redundant.eliminable == [[7], [8]] and redundant.reduced_length == 8
    detour = judge(DETOUR)
    assert detour.redundant_steps == [] and detour.length == 10  # no single step can go ...
    assert detour.eliminable == [[4, 5]] and detour.reduced_length == 8  # ... but a move there and back can

    broken = judge(BROKEN)
    assert not broken.valid and broken.first_failure.step == 4
    assert broken.first_failure.action == "(grasp kettle)"
    assert broken.first_failure.missing == ["(near robot kettle)"]
    assert broken.first_failure.line == 4

    short = judge(SHORT)
    assert short.valid and not short.reaches_goal
    assert short.unmet_goal == ["(state stove stovefire2)"]
    assert short.divergence.step == 8 and short.divergence.learned is None

    tap = judge(TAP_ON)
    assert tap.valid and not tap.reaches_goal and tap.unmet_goal == ["(not (state sink_knob tap_on))"]


def test_default_reference_is_an_optimal_plan(boil_water):
    verdict = compare(boil_water, parse_plan_text(REORDERED, boil_water))
    assert verdict.optimal_length == 8 and verdict.optimal
    assert verdict.reference_source.startswith("astar")


def test_pruned_action_is_invalid_with_a_reason(boil_water):
    steps = parse_plan_text("(move_to sink)\n(keep kettle stovefire2 in)\n", boil_water)
    verdict = compare(boil_water, steps, optimal_length=8)
    assert not verdict.valid and verdict.first_failure.step == 2
    assert "pruned" in verdict.first_failure.reason


def test_operator_indices_are_a_plan(boil_water, reference):
    """What env.step's info["operator"] holds can be judged directly, numpy integers included."""
    import numpy as np

    from_steps = compare(boil_water, parse_plan_text(PAPER, boil_water), reference, optimal_length=8)
    from_indices = compare(boil_water, reference, reference, optimal_length=8)
    from_numpy = compare(boil_water, [np.int64(i) for i in reference], reference, optimal_length=8)
    assert from_indices.optimal and from_indices.to_dict() == from_steps.to_dict() == from_numpy.to_dict()
    with pytest.raises(UsageError, match="plan step 2 is 999, not an operator"):
        compare(boil_water, [reference[0], 999], reference, optimal_length=8)


def test_invalid_reference_is_an_error(boil_water, reference):
    broken = parse_plan_text(BROKEN, boil_water)
    with pytest.raises(PlanFileError, match=r"ref.plan:4:1: the reference plan is not valid: step 4 "):
        compare(boil_water, reference, broken, 8, "ref.plan")
    short = parse_plan_text(SHORT, boil_water)
    with pytest.raises(PlanFileError, match=r"does not reach the goal: missing \(state stove stovefire2\)"):
        compare(boil_water, reference, short, 8, "ref.plan")


def test_a_long_plan_is_abridged_in_words_and_whole_in_json(boil_water):
    """A random 481-step policy: the verdict's lists show their first and last items and a count."""
    import numpy as np

    from hybrid.env import FlatActionWrapper, HybridEnv
    from hybrid.text import abridge

    flat = FlatActionWrapper(HybridEnv(boil_water))
    rng = np.random.default_rng(0)
    _, info = flat.reset(seed=0)
    operators, done = [], False
    while not done:
        _, _, terminated, truncated, info = flat.step(rng.choice(np.flatnonzero(info["action_mask"])))
        operators.append(info["operator"])
        done = terminated or truncated
    verdict = compare(boil_water, operators)
    assert len(verdict.redundant_steps) > 20 and len(verdict.eliminable) > 20
    text = render(verdict)
    assert max(len(line) for line in text.splitlines()) < 200
    assert f"({len(verdict.redundant_steps)} in all)" in text
    assert f"... {len(verdict.redundant_steps) - 11} more ..." in text
    assert len(verdict.to_dict()["redundant_steps"]) == len(verdict.redundant_steps)  # --json: every step
    assert abridge(list(range(12))) == list(range(12))
    assert abridge(list(range(13))) == [0, 1, 2, 3, 4, 5, 6, 7, "... 2 more ...", 10, 11, 12]
