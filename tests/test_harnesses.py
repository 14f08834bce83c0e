"""hybrid's environments under the RL ecosystem's own harnesses: gymnasium's checker, vector envs and
wrappers, Stable-Baselines3's vector envs and checker, sb3-contrib's MaskablePPO.

Every case steps HybridEnv and its flat wrapper with random actions, most of them inapplicable or
naming no ground operator, so that the info after an invalid action is batched too (gymnasium builds
one array per info key from the first value it sees, so a key whose type changes breaks it).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from gymnasium.vector import AsyncVectorEnv, SyncVectorEnv
from gymnasium.wrappers import FlattenObservation, NormalizeReward, RecordEpisodeStatistics, TimeLimit

from hybrid.env import INVALID_ACTIONS, NO_OPERATOR, FlatActionWrapper, HybridEnv, register_envs
from hybrid.model import load_task
from tests.conftest import project_paths

KINDS = ("factored", "flat")
INFO_TYPES = {
    "operator": int,
    "invalid_action": int,
    "cost": int,
    "goal_atoms": int,
    "is_success": bool,
}


@pytest.fixture(scope="module")
def task():
    return load_task(*project_paths("kitchen", "boil-water"))


def build(task, kind: str, **kwargs) -> gym.Env:
    env = HybridEnv(task, **kwargs)
    return FlatActionWrapper(env) if kind == "flat" else env


def maker(task, kind: str, **kwargs):
    return lambda: build(task, kind, **kwargs)


def assert_one_type_per_key(infos: list[dict]) -> None:
    """No None anywhere, and each key's value of the documented type in every step."""
    for info in infos:
        for key, value in info.items():
            assert value is not None, f"info[{key!r}] is None"
            if key in INFO_TYPES:
                assert type(value) is INFO_TYPES[key], f"info[{key!r}] is {type(value).__name__}"
            elif key == "operator_mask":
                assert isinstance(value, np.ndarray) and value.dtype == np.int8
    assert len({frozenset(info) for info in infos}) == 1, "the info keys differ between steps"


def random_steps(env: gym.Env, steps: int, seed: int) -> tuple[list[dict], set[int]]:
    """Random actions from the action space (mostly invalid ones); the infos and the codes seen."""
    env.action_space.seed(seed)
    _, info = env.reset(seed=seed)
    infos, codes = [info], set()
    for _ in range(steps):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert isinstance(reward, float)
        infos.append(info)
        codes.add(info["invalid_action"])
        if terminated or truncated:
            _, info = env.reset()
            infos.append(info)
    return infos, codes


@pytest.mark.parametrize("kind", KINDS)
def test_info_has_one_type_per_key_and_no_none(task, kind):
    infos, codes = random_steps(build(task, kind, max_steps=40), 300, seed=1)
    assert_one_type_per_key(infos)
    assert codes >= {1 if kind == "factored" else 2}  # invalid actions were among them
    reset_info = infos[0]
    assert reset_info["operator"] == NO_OPERATOR and INVALID_ACTIONS[reset_info["invalid_action"]] == "valid"


def test_a_valid_step_names_its_operator(task):
    env = FlatActionWrapper(HybridEnv(task))
    _, info = env.reset(seed=0)
    operator = int(np.flatnonzero(info["action_mask"])[0])
    _, _, _, _, info = env.step(operator)
    assert info["operator"] == operator and info["invalid_action"] == 0


@pytest.mark.parametrize("kind", KINDS)
def test_gymnasium_check_env(task, kind):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings count as failures here, but for the
        warnings.filterwarnings("ignore", message=".*different from the unwrapped")  # wrapper's own
        gymnasium_check_env(build(task, kind), skip_render_check=True)


def step_vector(env: gym.vector.VectorEnv, steps: int, seed: int) -> dict:
    """Random batched steps; the batched info of the last step, after checking every step's."""
    env.action_space.seed(seed)
    observations, info = env.reset(seed=seed)
    assert observations.shape == (env.num_envs, *env.single_observation_space.shape)
    invalid = 0
    for _ in range(steps):
        observations, _, _, _, info = env.step(env.action_space.sample())
        assert observations.dtype == env.single_observation_space.dtype
        assert info["operator"].dtype.kind == "i" and info["invalid_action"].dtype.kind == "i"
        assert info["is_success"].dtype == bool
        invalid += int((info["invalid_action"] > 0).sum())
        assert np.all(info["operator"][info["invalid_action"] > 0] == NO_OPERATOR)
    assert invalid > 0
    env.close()
    return info


@pytest.mark.parametrize("kind", KINDS)
def test_sync_vector_env(task, kind):
    step_vector(SyncVectorEnv([maker(task, kind, max_steps=25)] * 3), 120, seed=2)


@pytest.mark.parametrize("kind", KINDS)
def test_async_vector_env(task, kind):
    step_vector(AsyncVectorEnv([maker(task, kind, max_steps=25)] * 2), 60, seed=3)


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("kind", KINDS)
def test_make_vec(kind, mode):
    register_envs()
    env = gym.make_vec(
        "hybrid/BoilWater-v0", num_envs=2, vectorization_mode=mode, flat=kind == "flat", max_steps=25
    )
    step_vector(env, 60, seed=4)


@pytest.mark.parametrize("kind", KINDS)
def test_common_wrappers(task, kind):
    env = build(task, kind)
    env = NormalizeReward(RecordEpisodeStatistics(FlattenObservation(TimeLimit(env, max_episode_steps=15))))
    env.action_space.seed(5)
    observation, _ = env.reset(seed=5)
    assert observation.shape == (len(task.atoms),)
    episodes = []
    for _ in range(100):
        observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.isfinite(reward)
        if terminated or truncated:
            episodes.append(info["episode"])
            assert info["invalid_action"] in (0, 1, 2)
            env.reset()
    assert len(episodes) >= 6 and all(episode["l"] <= 15 for episode in episodes)


@pytest.mark.parametrize("vec_env", ["dummy", "subproc"])
@pytest.mark.parametrize("kind", KINDS)
def test_stable_baselines3_vector_envs(task, kind, vec_env):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    cls = DummyVecEnv if vec_env == "dummy" else SubprocVecEnv
    env = make_vec_env(maker(task, kind, max_steps=20), n_envs=2, seed=6, vec_env_cls=cls)
    env.action_space.seed(6)
    env.reset()
    ended = 0
    for _ in range(60):
        actions = np.stack([env.action_space.sample() for _ in range(env.num_envs)])
        observations, rewards, dones, infos = env.step(actions)
        assert observations.shape == (2, len(task.atoms)) and rewards.dtype.kind == "f"
        assert_one_type_per_key([{k: v for k, v in info.items() if k in INFO_TYPES} for info in infos])
        ended += int(dones.sum())
    assert ended >= 4  # SB3's Monitor and its autoreset saw episodes end
    env.close()


@pytest.mark.parametrize("kind", KINDS)
def test_stable_baselines3_check_env(task, kind):
    from stable_baselines3.common.env_checker import check_env

    check_env(build(task, kind), warn=False)


@pytest.mark.parametrize("kind", KINDS)
def test_maskable_ppo_through_action_masker(task, kind):
    from sb3_contrib import MaskablePPO
    from sb3_contrib.common.maskable.utils import get_action_masks
    from sb3_contrib.common.wrappers import ActionMasker

    env = ActionMasker(build(task, kind, max_steps=30), lambda e: e.action_masks())
    model = MaskablePPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=7, device="cpu")
    model.learn(total_timesteps=128)
    observation, info = env.reset(seed=7)
    for _ in range(30):
        action, _ = model.predict(observation, action_masks=get_action_masks(env), deterministic=False)
        observation, _, terminated, truncated, info = env.step(action)
        assert env.action_space.contains(action)
        if kind == "flat":  # masked per operator, the policy never picks an invalid one; the factored
            assert info["invalid_action"] == 0  # masks are per group and still let a combination fail
        if terminated or truncated:
            break
