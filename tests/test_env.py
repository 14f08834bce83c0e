"""The gymnasium environment: check_env, seeding, masks, invalid actions, truncation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from hybrid.env import INVALID_ACTIONS, FlatActionWrapper, HybridEnv, make_env, register_envs
from hybrid.errors import InvalidActionError, UsageError


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped version")
@pytest.mark.parametrize("reward", ["intermediate", "terminal"])
def test_check_env_factored_and_flat(boil_water, reward):
    check_env(HybridEnv(boil_water, reward=reward), skip_render_check=True)
    check_env(FlatActionWrapper(HybridEnv(boil_water, reward=reward)), skip_render_check=True)


def test_observation_and_masks(boil_water):
    env = HybridEnv(boil_water)
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.int8 and obs.shape == (len(boil_water.atoms),)
    assert env.observation_space.contains(obs)
    mask = info["operator_mask"]
    names = {boil_water.operators[i].name for i in np.nonzero(mask)[0]}
    assert names == {"(move_to sink)", "(move_to stove)", "(move_to kettle)"}
    assert len(info["action_mask"]) == 4
    assert info["action_mask"][0][[s.name for s in boil_water.schemas].index("move_to")] == 1
    assert info["action_mask"][3].sum() == 0  # no applicable operator uses a preposition yet
    # gymnasium's masked sampling proposes, group by group, only values some applicable operator takes
    env.action_space.seed(0)
    for _ in range(50):
        sample = env.action_space.sample(mask=info["action_mask"])
        for group, value in enumerate(sample):
            if info["action_mask"][group].any():
                assert info["action_mask"][group][value] == 1


def test_invalid_actions_are_flagged_not_ignored(boil_water):
    env = HybridEnv(boil_water)
    obs, _ = env.reset(seed=0)
    grasp = env.groups.encode(boil_water.operator("(grasp kettle)"))  # the robot is not near it
    obs2, reward, terminated, truncated, info = env.step(grasp)
    assert INVALID_ACTIONS[info["invalid_action"]] == "inapplicable" and info["operator"] == -1
    assert (obs2 == obs).all() and reward == pytest.approx(-0.01) and not terminated and not truncated
    wrong = env.groups.encode(boil_water.operator("(keep kettle stovefire2 on)"))
    wrong[3] = 1  # "in"
    _, reward, _, _, info = env.step(wrong)
    assert INVALID_ACTIONS[info["invalid_action"]] == "not_grounded" and reward == pytest.approx(-0.01)


def test_strict_mode_raises(boil_water):
    env = HybridEnv(boil_water, strict=True)
    env.reset(seed=0)
    with pytest.raises(
        InvalidActionError, match=r"\(grasp kettle\) is not applicable in \['\(on kettle sink\)'\]"
    ):
        env.step(env.groups.encode(boil_water.operator("(grasp kettle)")))
    flat = FlatActionWrapper(HybridEnv(boil_water, strict=True))
    flat.reset(seed=0)
    with pytest.raises(InvalidActionError, match="not applicable"):
        flat.step(boil_water.operator("(turn_sink_knob)"))


def test_truncation_after_max_steps(boil_water):
    env = FlatActionWrapper(HybridEnv(boil_water, max_steps=500))
    env.reset(seed=0)
    sink, kettle = boil_water.operator("(move_to sink)"), boil_water.operator("(move_to kettle)")
    for step in range(1, 501):
        _, reward, terminated, truncated, _ = env.step(sink if step % 2 else kettle)
        assert not terminated
        assert truncated == (step == 500)
        assert reward == pytest.approx(-0.01)


def test_same_seed_same_episode(boil_water):
    first = _seeded_run(boil_water, 3)
    assert first == _seeded_run(boil_water, 3)
    assert first != _seeded_run(boil_water, 4)


def _seeded_run(task, seed):
    env = FlatActionWrapper(HybridEnv(task))
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    trace = []
    for _ in range(100):
        action = env.action_space.sample(mask=info["action_mask"])
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append((int(action), round(reward, 6), obs.tobytes()))
        if terminated or truncated:
            obs, info = env.reset()
    return trace


def test_reset_from_a_given_state(boil_water):
    env = HybridEnv(boil_water)
    start = boil_water.state_from_atoms(
        ["(near robot stove)", "(grasping robot kettle)", "(state kettle water)"]
    )
    _obs, _ = env.reset(seed=0, options={"state": start})
    assert env.state == start
    keep = boil_water.operator("(keep kettle stovefire2 on)")
    _, reward, _, _, _ = env.step_operator(keep)
    assert reward == pytest.approx(0.1 - 0.01)  # water was already true at reset: only the burner pays


def test_bad_arguments(boil_water):
    with pytest.raises(UsageError, match="unknown reward 'dense'"):
        HybridEnv(boil_water, reward="dense")
    with pytest.raises(UsageError, match="max_steps must be at least 1"):
        HybridEnv(boil_water, max_steps=0)


def test_registration_is_explicit():
    ids = register_envs()
    assert "hybrid/BoilWater-v0" in ids
    env = gym.make("hybrid/BoilWater-v0")
    obs, _info = env.reset(seed=0)
    assert obs.shape == (16,)
    flat = gym.make("hybrid/Task-v0", domain="blocksworld", problem="sussman", flat=True)
    assert isinstance(flat.action_space, gym.spaces.Discrete)
    assert isinstance(make_env("gripper", "balls-2").unwrapped, HybridEnv)


def test_render(boil_water):
    env = HybridEnv(boil_water, render_mode="ansi")
    env.reset(seed=0)
    assert env.render() == "step 0: (on kettle sink)"


def test_action_masks_match_the_action_space(boil_water):
    env = HybridEnv(boil_water)
    env.reset(seed=0)
    masks = env.action_masks()
    assert masks.shape == (sum(env.action_space.nvec),) and masks.dtype == bool
    flat = FlatActionWrapper(HybridEnv(boil_water))
    _, info = flat.reset(seed=0)
    assert (flat.action_masks() == info["action_mask"].astype(bool)).all()
    assert flat.action_masks().shape == (flat.action_space.n,)


def test_invalid_action_in_a_goal_state_does_not_end_the_episode(boil_water):
    from hybrid.planning.planner import astar, execute

    goal_state = execute(boil_water, astar(boil_water).plan)[-1]
    env = FlatActionWrapper(HybridEnv(boil_water))
    env.reset(seed=0, options={"state": goal_state})
    _, reward, terminated, _, info = env.step(boil_water.operator("(grasp kettle)"))
    assert (
        INVALID_ACTIONS[info["invalid_action"]] == "inapplicable"
        and not terminated
        and reward == pytest.approx(-0.01)
    )
    for bad in (-1, len(boil_water.operators)):
        _, reward, terminated, _, info = env.step(bad)
        assert INVALID_ACTIONS[info["invalid_action"]] == "not_grounded" and not terminated


def test_task_without_fluent_atoms_is_a_clear_error(tmp_path):
    """A task whose only predicate is static has no atom to observe: a UsageError naming the problem
    file, not gymnasium's ValueError on MultiBinary(0)."""
    from hybrid.model import load_task

    domain = tmp_path / "domain.pddl"
    problem = tmp_path / "problem.pddl"
    domain.write_text(
        "(define (domain still) (:predicates (p)) (:action wait :parameters () :precondition (p) :effect (and)))"
    )
    problem.write_text("(define (problem still-1) (:domain still) (:init (p)) (:goal (p)))")
    task = load_task(domain, problem, use_cache=False)
    assert not task.atoms
    with pytest.raises(UsageError, match="no fluent atom") as caught:
        HybridEnv(task)
    assert caught.value.location is not None and caught.value.location.path.endswith("problem.pddl")


def _roads():
    from pathlib import Path

    from hybrid.model import load_task

    folder = Path(__file__).resolve().parent / "pddl" / "roads"
    return load_task(folder / "domain.pddl", folder / "problems" / "detour.pddl")


@pytest.mark.parametrize("reward", ["terminal", "intermediate"])
def test_action_costs_in_info_and_as_the_step_penalty(reward):
    """info["cost"] is the cost of the operator applied; with cost_penalty=True it scales the step
    penalty, so that with gamma 1 the return of a plan is the goal reward minus its cost, scaled; an
    invalid action pays the step penalty once, as exact.optimal_values(cost_penalty=True) assumes."""
    from hybrid.planning.exact import explore, optimal_values
    from hybrid.planning.planner import astar

    roads = _roads()
    plan = list(astar(roads).plan)
    for cost_penalty in (False, True):
        env = FlatActionWrapper(HybridEnv(roads, reward=reward, gamma=1.0, cost_penalty=cost_penalty))
        _, info = env.reset(seed=0)
        assert info["cost"] == 0
        total, costs = 0.0, []
        for op in plan:
            _, r, terminated, _, info = env.step(op)
            total += r
            costs.append(info["cost"])
        assert terminated and costs == [roads.operators[op].cost for op in plan]
        if reward == "terminal":
            units = roads.plan_cost(plan) if cost_penalty else len(plan)
            assert total == pytest.approx(1.0 - 0.01 * units)
        inapplicable = next(o for o in range(len(roads.operators)) if not info["action_mask"][o])
        _, r, _, _, info = env.step(inapplicable)
        assert info["cost"] == 0 and r == pytest.approx(-0.01)
    values = optimal_values(explore(roads), reward="terminal", gamma=1.0, cost_penalty=True)
    assert values.state_values[roads.initial_state] == pytest.approx(1.0 - 0.01 * roads.plan_cost(plan))


def test_the_vector_env_pays_costs_as_the_single_one():
    from hybrid.vector import HybridVectorEnv

    roads = _roads()
    n = len(roads.operators)
    vector = HybridVectorEnv(
        roads, 4, reward="terminal", cost_penalty=True, max_steps=20, autoreset_mode="SameStep"
    )
    singles = [HybridEnv(roads, reward="terminal", cost_penalty=True, max_steps=20) for _ in range(4)]
    vector.reset(seed=0)
    for env in singles:
        env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(60):
        operators = rng.integers(-1, n + 1, size=4)
        _, rewards, _, _, info = vector.step_operators(operators)
        for i, env in enumerate(singles):
            _, r, terminated, truncated, single = env.step_operator(int(operators[i]))
            assert r == rewards[i]
            if terminated or truncated:  # the copy's info is its reset's
                env.reset()
            else:
                assert single["cost"] == info["cost"][i]
