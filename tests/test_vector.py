"""The vector environment: step for step what gymnasium's SyncVectorEnv over HybridEnv gives."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from hybrid.env import HybridEnv
from hybrid.errors import UsageError
from hybrid.model import load_task
from hybrid.vector import HybridVectorEnv
from tests.conftest import project_paths


@pytest.fixture(scope="module")
def paper_task():
    return load_task(*project_paths("kitchen", "boil-water-paper"))


@pytest.fixture(scope="module")
def ramen():
    return load_task(*project_paths("kitchen", "make-ramen"))


def random_actions(env: HybridVectorEnv, masks: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Half the copies take a random applicable operator, the rest any group vector (mostly wasted)."""
    n = env.num_envs
    actions = rng.integers(0, env.single_action_space.nvec, size=(n, len(env.single_action_space.nvec)))
    for i in range(n):
        applicable = np.flatnonzero(masks[i])
        if len(applicable) and rng.random() < 0.6:
            actions[i] = env.groups.encode(int(applicable[rng.integers(len(applicable))]))
    return actions


def compare_with_sync(task, reward: str, mode: AutoresetMode, steps: int, max_steps: int, n: int = 6) -> dict:
    """``task``: one task, or a list of tasks (copy i runs task i % len)."""
    kwargs = {"reward": reward, "max_steps": max_steps}
    tasks = task if isinstance(task, list) else [task]
    vector = HybridVectorEnv(task, n, autoreset_mode=mode, **kwargs)
    copies = [tasks[i % len(tasks)] for i in range(n)]
    sync = SyncVectorEnv([lambda t=t: HybridEnv(t, **kwargs) for t in copies], autoreset_mode=mode)
    rng = np.random.default_rng(7)
    obs_v, info_v = vector.reset(seed=3)
    obs_s, info_s = sync.reset(seed=3)
    assert np.array_equal(obs_v, obs_s)
    seen = {"terminated": 0, "truncated": 0, "invalid": 0}
    for _ in range(steps):
        assert np.array_equal(info_v["operator_mask"], np.stack(info_s["operator_mask"]))
        for g, group_mask in enumerate(info_v["action_mask"]):
            assert np.array_equal(group_mask, np.stack([m[g] for m in info_s["action_mask"]]))
        actions = random_actions(vector, info_v["operator_mask"], rng)
        obs_v, rew_v, term_v, trunc_v, info_v = vector.step(actions)
        obs_s, rew_s, term_s, trunc_s, info_s = sync.step(actions)
        assert np.array_equal(obs_v, obs_s)
        assert np.array_equal(rew_v, rew_s)  # the same floats, not just close ones
        assert np.array_equal(term_v, term_s) and np.array_equal(trunc_v, trunc_s)
        assert np.array_equal(info_v["invalid_action"], info_s["invalid_action"])
        assert np.array_equal(info_v["operator"], info_s["operator"])
        assert np.array_equal(info_v["is_success"], info_s["is_success"])
        assert np.array_equal(info_v["goal_atoms"], info_s["goal_atoms"])
        if mode == AutoresetMode.SAME_STEP and "final_obs" in info_s:
            ended = info_s["_final_obs"]
            assert np.array_equal(info_v["_final_obs"], ended)
            assert np.array_equal(info_v["final_obs"][ended], np.stack(info_s["final_obs"][ended]))
        seen["terminated"] += int(term_v.sum())
        seen["truncated"] += int(trunc_v.sum())
        seen["invalid"] += int((info_v["invalid_action"] > 0).sum())
    return seen


@pytest.mark.parametrize("reward", ["intermediate", "terminal", "potential"])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_agrees_with_sync_vector_env(paper_task, reward, mode):
    seen = compare_with_sync(paper_task, reward, mode, steps=400, max_steps=15)
    # the comparison saw every kind of step end
    assert seen["terminated"] > 0 and seen["truncated"] > 0 and seen["invalid"] > 0


def test_agrees_on_a_larger_task(ramen):
    seen = compare_with_sync(ramen, "intermediate", AutoresetMode.NEXT_STEP, steps=300, max_steps=40, n=4)
    assert seen["truncated"] > 0 and seen["invalid"] > 0


def test_spaces_and_metadata(paper_task):
    env = HybridVectorEnv(paper_task, 5)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs.shape == (5, len(paper_task.atoms)) and obs.dtype == np.int8
    env.action_space.seed(0)
    actions = env.action_space.sample()
    assert env.action_space.contains(actions)
    obs, rewards, terminated, truncated, _ = env.step(actions)
    assert env.observation_space.contains(obs)
    assert rewards.shape == terminated.shape == truncated.shape == (5,)
    assert rewards.dtype == np.float64 and terminated.dtype == truncated.dtype == np.bool_


def test_seeding_per_copy(paper_task):
    env = HybridVectorEnv(paper_task, 3)
    env.reset(seed=10)
    assert env.np_random_seed == (10, 11, 12)
    single = HybridEnv(paper_task)
    single.reset(seed=11)
    assert env.np_random[1].random() == single.np_random.random()
    env.reset(seed=[5, None, 6])
    assert env.np_random_seed[0] == 5 and env.np_random_seed[2] == 6


def test_start_states_and_reset_mask(paper_task):
    from hybrid.sim import simulator_of

    walk = simulator_of(paper_task).random_walk(__import__("random").Random(0), 4)
    env = HybridVectorEnv(paper_task, 3, autoreset_mode="Disabled")
    env.reset(seed=0, options={"state": [walk[-1], None, walk[2]]})
    single = HybridEnv(paper_task)
    obs, _ = single.reset(options={"state": walk[-1]})
    assert np.array_equal(env._observations()[0], obs)
    before = env.states
    env.reset(options={"reset_mask": np.array([False, False, True])})
    after = env.states
    assert np.array_equal(before[:2], after[:2])
    assert after[2, 0] == paper_task.initial_state


def test_disabled_autoreset_refuses_to_step_an_ended_copy(paper_task):
    env = HybridVectorEnv(paper_task, 2, autoreset_mode="Disabled", max_steps=1)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    with pytest.raises(UsageError, match="autoreset is disabled"):
        env.step(env.action_space.sample())
    env.reset(options={"reset_mask": np.array([True, True])})
    env.step(env.action_space.sample())


def test_decode_matches_action_groups(ramen):
    env = HybridVectorEnv(ramen, 64)
    rng = np.random.default_rng(0)
    actions = rng.integers(-1, env.single_action_space.nvec + 1, size=(64, len(env.single_action_space.nvec)))
    actions[::2] = [env.groups.encode(int(o)) for o in rng.integers(0, len(ramen.operators), 32)]
    decoded = env.decode(actions)
    expected = [env.groups.decode(a) for a in actions]
    assert [None if d < 0 else int(d) for d in decoded] == expected


def test_bad_arguments(paper_task):
    with pytest.raises(UsageError, match="num_envs"):
        HybridVectorEnv(paper_task, 0)
    with pytest.raises(UsageError, match="autoreset_mode"):
        HybridVectorEnv(paper_task, 2, autoreset_mode="sometimes")
    with pytest.raises(UsageError, match="unknown reward"):
        HybridVectorEnv(paper_task, 2, reward="nice")
    env = HybridVectorEnv(paper_task, 2)
    with pytest.raises(UsageError, match="before reset"):
        env.step(env.action_space.sample())
    with pytest.raises(UsageError, match="seeds for 2 copies"):
        env.reset(seed=[1, 2, 3])


@pytest.mark.parametrize("problem", ["kitchen", "livingroom"])
def test_agrees_on_states_of_several_words(problem):
    """Tell Me Dave's rooms: about a hundred atoms (two 64-bit words a state), conditional effects."""
    task = load_task(*project_paths("tellmedave", problem))
    assert len(task.atoms) > 64
    seen = compare_with_sync(task, "intermediate", AutoresetMode.NEXT_STEP, steps=150, max_steps=30, n=4)
    assert seen["truncated"] > 0 and seen["invalid"] > 0


def goals_of_one_problem(task):
    """Three tasks of one grounded model: the problem's own goal, one atom of it, and an atom that
    must become true with another that must not hold."""
    from hybrid.objectives import with_goal

    must, _ = task.goal[0]
    first = must & -must
    others = [1 << i for i in range(len(task.atoms)) if not must >> i & 1 and not task.initial_state >> i & 1]
    return [task, with_goal(task, first), with_goal(task, others[0], first)]


@pytest.mark.parametrize("reward", ["intermediate", "potential"])
def test_several_tasks_of_one_model_agree_with_their_own_envs(paper_task, reward):
    tasks = goals_of_one_problem(paper_task)
    seen = compare_with_sync(tasks, reward, AutoresetMode.NEXT_STEP, steps=400, max_steps=15, n=6)
    assert seen["terminated"] > 0 and seen["truncated"] > 0
    vector = HybridVectorEnv(tasks, 5)
    assert vector.task_of.tolist() == [0, 1, 2, 0, 1]
    vector.reset(seed=0)
    vector.keep([4, 0])  # copies keep their own task
    caps = [max(0, t.goal_atoms.bit_count() - 1) for t in (tasks[1], tasks[0])]
    assert vector.task_of.tolist() == [1, 0] and vector.rule.cap.tolist() == caps == [0, caps[1]]


def test_several_tasks_need_one_grounded_model(paper_task, ramen):
    with pytest.raises(UsageError, match="do not share one grounded model"):
        HybridVectorEnv([paper_task, ramen], 2)
    with pytest.raises(UsageError, match="at least one task"):
        HybridVectorEnv([], 2)


def test_packed_rows_of_a_transposed_array_of_whole_words():
    """A transposed input whose rows fill whole 64-bit words (pddlgym's ferry problem1: 190
    operators) packs as its contiguous copy does (it raised ValueError)."""
    from hybrid.vector import _pack_rows

    bits = np.random.default_rng(0).random((190, 7)) < 0.5
    assert np.array_equal(_pack_rows(bits.T), _pack_rows(np.ascontiguousarray(bits.T)))


@pytest.mark.parametrize("reward", ["intermediate", "potential"])
def test_step_rewards_is_step_without_observations(ramen, reward):
    """The learner's step (step_rewards) gives step's rewards, ends, states and masks, float for float."""
    kwargs = {"reward": reward, "max_steps": 12, "autoreset_mode": "Disabled", "info": False}
    full, lean = HybridVectorEnv(ramen, 5, **kwargs), HybridVectorEnv(ramen, 5, **kwargs)
    full.reset(seed=1)
    lean.reset(seed=1)
    rng = np.random.default_rng(3)
    ends = 0
    for _ in range(40):
        actions = random_actions(full, full.operator_masks, rng)
        _, rewards, terminated, truncated, _ = full.step(actions)
        lean_rewards, lean_terminated, lean_truncated = lean.step_rewards(actions)
        assert np.array_equal(rewards, lean_rewards)
        assert np.array_equal(terminated, lean_terminated) and np.array_equal(truncated, lean_truncated)
        assert np.array_equal(full.states, lean.states)
        assert np.array_equal(full.operator_masks, lean.operator_masks)
        ended = terminated | truncated
        ends += int(ended.sum())
        if ended.any():
            for env in (full, lean):
                env.reset(options={"reset_mask": ended})
    assert ends  # episodes ended and restarted on the way
    with pytest.raises(UsageError, match="autoreset_mode='Disabled'"):
        HybridVectorEnv(ramen, 2).step_rewards(
            np.zeros((2, len(full.single_action_space.nvec)), dtype=np.int64)
        )


def _roads():
    from pathlib import Path

    folder = Path(__file__).resolve().parent / "pddl" / "roads"
    return load_task(folder / "domain.pddl", folder / "problems" / "detour.pddl")


@pytest.mark.parametrize(
    ("case", "reward", "cost_penalty"),
    [
        ("ramen", "intermediate", False),
        ("several goals", "terminal", False),
        ("ramen", "potential", False),
        ("several goals", "intermediate", False),
        ("several goals", "potential", False),
        ("two words", "intermediate", False),
        ("roads", "intermediate", True),
        ("roads", "potential", True),
    ],
)
def test_the_compiled_step_is_the_numpy_step(ramen, paper_task, case, reward, cost_penalty):
    """step_rewards' compiled pass (hybrid.vector_step) against the numpy step it stands in for:
    the same rewards, ends, states, masks and episode counters, float for float, with group values
    out of range now and then (those steps go the numpy way)."""
    pytest.importorskip("numba")
    task = {
        "ramen": ramen,
        "several goals": goals_of_one_problem(paper_task),
        "two words": load_task(*project_paths("tellmedave", "kitchen")),
        "roads": _roads(),
    }[case]
    kwargs = {"reward": reward, "max_steps": 9, "autoreset_mode": "Disabled", "info": False}
    compiled = HybridVectorEnv(task, 7, cost_penalty=cost_penalty, **kwargs)
    numpy_way = HybridVectorEnv(task, 7, cost_penalty=cost_penalty, **kwargs)
    numpy_way._step_tables = None  # the numpy step only
    assert compiled._compiled_step() is not None
    for env in (compiled, numpy_way):
        env.reset(seed=2)
    rng = np.random.default_rng(5)
    ends, rewards, passes = 0, set(), []
    compiled_pass = compiled._step_compiled

    def counted(tables, actions):
        stepped = compiled_pass(tables, actions)
        passes.append(stepped is not None)
        return stepped

    compiled._step_compiled = counted
    for step in range(120):
        actions = random_actions(compiled, compiled.operator_masks, rng)
        if step % 17 == 5:
            actions[step % 7, -1] = compiled.single_action_space.nvec[-1]  # out of range
        got = compiled.step_rewards(actions)
        expected = numpy_way.step_rewards(actions)
        for a, b in zip(got, expected, strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        for name in ("_states", "_applicable", "_steps", "_seen", "_paid", "_autoreset"):
            assert np.array_equal(getattr(compiled, name), getattr(numpy_way, name)), name
        ended = got[1] | got[2]
        ends += int(ended.sum())
        rewards.update(got[0].tolist())
        if ended.any():
            for env in (compiled, numpy_way):
                env.reset(options={"reset_mask": ended})
    assert ends and len(rewards) > 1  # episodes ended; steps paid more than the penalty, or other costs
    assert sum(passes) >= 100 and not all(passes)  # the compiled pass, and the numpy way out of range


def test_the_compiled_step_refuses_what_the_numpy_step_refuses(ramen):
    pytest.importorskip("numba")
    env = HybridVectorEnv(ramen, 2, autoreset_mode="Disabled", info=False, max_steps=1)
    actions = np.zeros((2, len(env.single_action_space.nvec)), dtype=np.int64)
    with pytest.raises(UsageError, match="before reset"):
        env.step_rewards(actions)
    env.reset(seed=0)
    env.step_rewards(actions)  # both copies truncated after one step
    with pytest.raises(UsageError, match=r"copies \[0, 1\] have ended"):
        env.step_rewards(actions)
