"""Off-the-shelf RL agents on the same task: Stable-Baselines3's DQN and sb3-contrib's MaskablePPO.

They see the task through :class:`~hybrid.env.FlatActionWrapper` (one discrete action per ground
operator; MaskablePPO also gets the environment's action mask) and are judged as hybrid's learner
is: a greedy test episode from the initial state after every 5 training episodes, the first
iteration whose test episode reaches the goal, the first whose plan is optimal. Settings are each
library's defaults unless ``settings`` overrides them (``matched_dqn`` gives SB3's DQN the paper's
replay, batch, update and exploration settings, for the speed benchmark).
Needs the ``baselines`` extra (``pip install 'hybrid[baselines]'``).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from hybrid.env import FlatActionWrapper, HybridEnv
from hybrid.errors import UnsupportedFeatureError
from hybrid.model.task import Task


@dataclass
class BaselineRun:
    agent: str
    success: bool
    first_success_iteration: int | None
    first_optimal_iteration: int | None
    optimal: bool  # the last test episode's plan was optimal
    test_length: int | None
    iterations: int
    seconds: float

    def to_dict(self) -> dict:
        return asdict(self)


def matched_dqn(seed: int) -> dict:
    """SB3 DQN settings that match the paper's learner: epsilon 0.1 from the start, memory 100,000,
    batch 32, one update per step, gamma 0.9, target copied every 5,000 steps, Adam 1e-3."""
    return {
        "learning_rate": 1e-3,
        "buffer_size": 100_000,
        "learning_starts": 32,
        "batch_size": 32,
        "gamma": 0.9,
        "train_freq": 1,
        "gradient_steps": 1,
        "target_update_interval": 5_000,
        "exploration_fraction": 1e-9,
        "exploration_initial_eps": 0.1,
        "exploration_final_eps": 0.1,
        "seed": seed,
    }


def _greedy_length(model, env: FlatActionWrapper, masked: bool, max_steps: int) -> int | None:
    """Steps the model's deterministic policy takes to the goal (None: it does not get there)."""
    observation, info = env.reset()
    inner = env.unwrapped
    seen = {inner.state}
    for step in range(1, max_steps + 1):
        kwargs = {"action_masks": info["action_mask"].astype(bool)} if masked else {}
        action, _ = model.predict(observation, deterministic=True, **kwargs)
        observation, _, terminated, truncated, info = env.step(int(action))
        if terminated:
            return step
        if truncated or inner.state in seen:
            return None
        seen.add(inner.state)
    return None


def run_sb3(
    task: Task,
    agent: str = "dqn",
    iterations: int = 50_000,
    seed: int = 0,
    reward: str = "intermediate",
    hidden: tuple[int, ...] = (128, 128),
    optimal_length: int | None = None,
    settings: dict | None = None,
    test_every: int = 5,
    max_steps: int = 500,
    stop_at_optimal: bool = True,
) -> BaselineRun:
    """Train an SB3 agent with the same budget and test protocol as hybrid's learner."""
    try:
        import torch
        from stable_baselines3 import DQN
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError as exc:  # pragma: no cover - depends on the installed extras
        raise UnsupportedFeatureError(
            f"the SB3 baselines need stable-baselines3: {exc}", hint="pip install 'hybrid[baselines]'"
        ) from None
    torch.set_num_threads(1)
    env = FlatActionWrapper(HybridEnv(task, reward=reward, max_steps=max_steps))
    test_env = FlatActionWrapper(HybridEnv(task, reward=reward, max_steps=max_steps))
    masked = agent == "maskable-ppo"
    policy_kwargs = {"net_arch": list(hidden)}
    if agent == "dqn":
        options = {"seed": seed, **(settings or {})}
        model = DQN("MlpPolicy", env, policy_kwargs=policy_kwargs, verbose=0, device="cpu", **options)
    elif masked:
        from sb3_contrib import MaskablePPO

        options = {"seed": seed, **(settings or {})}
        model = MaskablePPO("MlpPolicy", env, policy_kwargs=policy_kwargs, verbose=0, device="cpu", **options)
    else:
        raise UnsupportedFeatureError(f"unknown SB3 agent {agent!r}", hint="dqn or maskable-ppo")

    record = {"episodes": 0, "first_success": None, "first_optimal": None, "last": None}

    class Tester(BaseCallback):
        def _on_step(self) -> bool:
            for done in np.atleast_1d(self.locals["dones"]):
                if not done:
                    continue
                record["episodes"] += 1
                if record["episodes"] % test_every:
                    continue
                length = _greedy_length(self.model, test_env, masked, max_steps)
                record["last"] = length
                if length is not None and record["first_success"] is None:
                    record["first_success"] = self.num_timesteps
                if length is not None and length == optimal_length and record["first_optimal"] is None:
                    record["first_optimal"] = self.num_timesteps
                    if stop_at_optimal:
                        return False
            return True

    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))  # SB3's own makes a folder per run in /tmp
    start = time.perf_counter()
    model.learn(total_timesteps=iterations, callback=Tester())
    seconds = time.perf_counter() - start
    last = record["last"]
    return BaselineRun(
        agent=agent,
        success=record["first_success"] is not None,
        first_success_iteration=record["first_success"],
        first_optimal_iteration=record["first_optimal"],
        optimal=last is not None and last == optimal_length,
        test_length=last,
        iterations=int(model.num_timesteps),
        seconds=seconds,
    )


# name -> runner (the benchmarks' and tests' choices)
RL_BASELINES = {
    "sb3-dqn": lambda task, **kw: run_sb3(task, "dqn", **kw),
    "sb3-maskable-ppo": lambda task, **kw: run_sb3(task, "maskable-ppo", **kw),
}
