"""The paper's factored DQN, top to bottom: ``train(task, config)`` is the whole algorithm.

One run: build the environment (the paper's rewards, a 500-step cap) and the agent; plan the
optimal reference plan once (its length is what "optimal" means, its states are where the Q
estimates are compared with exact values); then, each iteration, choose an epsilon-greedy factored
action, step, store the transition, and train on one replay batch. Every ``test_every`` episodes a
greedy test episode from the initial state is run and logged. The run stops at the iteration cap,
or, with ``stop="first-optimal"``, at the first test episode whose plan is optimal. A run folder
(:mod:`hybrid.learn.runs`) keeps the config, per-episode metrics and checkpoints; ``resume=True``
continues from the last checkpoint: exactly as if the run had not stopped when the checkpoint was
written at an episode's end (every ``checkpoint_every`` iterations, or ``pause_at``); after Ctrl-C,
with a new episode from the point of interruption.
"""

from __future__ import annotations

import random
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from hybrid.env import HybridEnv
from hybrid.errors import UsageError
from hybrid.learn.agent import Agent
from hybrid.learn.check import stop_rule_checker
from hybrid.learn.config import TrainConfig
from hybrid.learn.replay import MEMORIES
from hybrid.learn.runs import NullRun, RunFolder, load_checkpoint, read_json
from hybrid.model.task import Task
from hybrid.sim import simulator_of


@dataclass
class Episode:
    """One episode's outcome. ``actions`` names each step's action, as chosen, and ``operators``
    the ground operator it names (None: the combination names none)."""

    reward: float
    length: int
    success: bool
    operators: list[int | None]
    actions: list[str] = field(default_factory=list)

    def plan_steps(self, task: Task) -> list:
        """The episode as plan steps the comparator reads (wasted steps included)."""
        from hybrid.plans import PlanStep

        out = []
        for name, operator in zip(self.actions, self.operators, strict=True):
            schema, *args = name.strip("()").split()
            out.append(PlanStep(None, schema, tuple(args), operator))
        return out


@dataclass
class TrainResult:
    """What a run achieved. Iterations count training steps (test episodes are not counted)."""

    success: bool  # some test episode reached the goal
    first_success_iteration: int | None
    first_optimal_iteration: int | None
    optimal: bool  # the last test episode's plan reached the goal in the optimal length
    plan: list[str]  # the last test episode's actions, as chosen (wasted steps included)
    optimal_length: int | None
    iterations: int
    episodes: int
    seconds: float  # the whole call, reference planning included
    training_seconds: float  # the training loop alone (what speed is measured on)
    stopped: str  # "first-optimal", "cap", "paused" or "interrupted"
    config: dict = field(default_factory=dict)
    run_dir: str | None = None
    # the trained agent, its environment and its last test episode, for callers in the same
    # process (the policy check, the pipeline); not part of the result's data
    agent: Agent | None = field(default=None, repr=False, compare=False)
    env: HybridEnv | None = field(default=None, repr=False, compare=False)
    last_episode: Episode | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        live = {"agent", "env", "last_episode"}
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in live}


def environment_for(task: Task, config: TrainConfig) -> HybridEnv:
    """The environment a configuration trains in: its reward, episode cap, action groups, gamma."""
    return HybridEnv(
        task,
        reward=config.env_reward,
        max_steps=config.max_episode_steps,
        groups=config.groups,
        gamma=config.gamma,
    )


def reference_plan(task: Task) -> tuple[list[int] | None, int | None]:
    """The planner's optimal plan and its length (None, None when there is none)."""
    from hybrid.registry import plan

    result = plan(task, "astar")
    if result.plan is None:
        return None, None
    return list(result.plan), len(result.plan)


def plan_return(env: HybridEnv, plan: list[int] | None, gamma: float) -> float | None:
    """The discounted return of a plan under the environment's rewards."""
    if plan is None:
        return None
    env.reset()
    total, discount = 0.0, 1.0
    for op in plan:
        total += discount * env.step_operator(op)[1]
        discount *= gamma
    return round(total, 6)


def exact_values_along(task: Task, plan: list[int] | None, config: TrainConfig, max_states: int = 50_000):
    """The optimal discounted return of each state along the reference plan (the paper's Fig. 8
    truth), or None where the task is too large to enumerate."""
    from hybrid.errors import SearchLimitError
    from hybrid.planning.exact import explore, optimal_values

    if plan is None:
        return None
    try:
        values = optimal_values(
            explore(task, max_states=max_states), reward=config.env_reward, gamma=config.gamma
        )
    except SearchLimitError:
        return None
    return [round(v, 6) for v in values.along(task, plan)[:-1]]


def greedy_episode(env: HybridEnv, agent: Agent, start: int | None = None) -> Episode:
    """Run the greedy policy (no exploration) for at most ``env.max_steps`` steps.

    The policy is deterministic, so a state seen twice means a cycle that never reaches the goal;
    the rest of the episode is then accounted for without being simulated (each remaining step pays
    the step penalty: every atom on the cycle has been seen, so no intermediate reward is left).
    """
    options = None if start is None else {"state": start}
    observation, info = env.reset(options=options)
    seen = {env.state}
    total, operators, actions = 0.0, [], []
    for step in range(1, env.max_steps + 1):
        action = agent.act(agent.encoder(observation), info["operator_mask"], None, 0.0)
        operators.append(env.groups.decode(action))
        actions.append(env.groups.describe(action))
        observation, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated:
            return Episode(total, step, True, operators, actions)
        if truncated:
            break
        if env.state in seen:
            remaining = env.max_steps - step
            return Episode(total - env.step_penalty * remaining, env.max_steps, False, operators, actions)
        seen.add(env.state)
    return Episode(total, len(operators), False, operators, actions)


def state_values(agent: Agent, env: HybridEnv, states: list[int]) -> dict[str, list[float]]:
    """The network's value of each state: the largest Q over all groups (the global reading) and
    the largest Q of the action group (the local reading)."""
    from hybrid.model.encode import state_to_vector

    inputs = np.stack([agent.encoder(state_to_vector(s, env.n_atoms)) for s in states])
    q = agent.q_values(inputs)
    action_group = q[:, agent.network.group_slices[0]]
    return {"global": q.max(axis=1).round(5).tolist(), "local": action_group.max(axis=1).round(5).tolist()}


def train(
    task: Task,
    config: TrainConfig = TrainConfig(),
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    source: dict | None = None,
    pause_at: int | None = None,
) -> TrainResult:
    """Train one agent on ``task`` (see the module docstring). ``source`` is recorded in config.json.

    ``pause_at``: stop at the first episode end at or after this iteration, with a checkpoint
    (``stopped="paused"``); ``resume=True`` then goes on exactly as an unpaused run would."""
    from hybrid.learn.nets import denormals_flushed

    with denormals_flushed():  # about 1.5x faster updates, no weight changes in the tests
        return _train(task, config, out, resume, progress, source, pause_at)


def _train(task, config, out, resume, progress, source, pause_at) -> TrainResult:
    torch.set_num_threads(config.threads)
    started = time.perf_counter()
    run = RunFolder(out, resume=resume) if out is not None else NullRun()
    if resume and out is None:
        raise UsageError("resume needs the run folder (--out)")

    # -- the environment, the reference, the agent, the memory ---------------------------------
    env = environment_for(task, config)
    reference, optimal_length = reference_plan(task)
    reference_states = [task.initial_state]
    for op in reference or []:
        reference_states.append(simulator_of(task).successor(reference_states[-1], op))
    reference_states = reference_states[:-1]  # the goal state has no value to estimate
    generator = torch.Generator().manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    walker = random.Random(int(rng.integers(2**31))) if config.starts == "random" else None
    start_pool = found = None
    if config.starts == "reachable" or config.stop == "optimal-policy":
        from hybrid.learn.check import start_states

        found = start_states(task, sample=config.check_sample, seed=config.seed)  # once for both uses
    if config.starts == "reachable":  # the policy check's start states
        start_pool = found.states
    agent = Agent(task, env.groups, config, generator)
    memory_class = MEMORIES[config.memory]
    memory_options = (
        {"alpha": config.alpha, "resort_every": config.resort_every} if memory_class.prioritized else {}
    )
    memory = memory_class(config.memory_size, agent.encoder.size, len(agent.chooser.sizes), **memory_options)

    kept = None  # the demonstrations kept apart for demo_batch (DQfD's)
    if config.demonstrations and (config.demo_batch or not resume):  # resumed: only the kept ones
        from hybrid.learn.demos import add_demonstrations, demonstration_plans, kept_demonstrations

        plans = demonstration_plans(task, config.demonstrations, config.seed)
        if not resume:  # on resume they are in the saved memory already
            add_demonstrations(memory, env, agent, plans)
        if config.demo_batch:
            kept = kept_demonstrations(env, agent, plans)

    iteration = episode = 0
    first_success = first_optimal = None
    last_test: Episode | None = None
    if resume:
        trainer = read_json(Path(out) / "trainer.json", "resume needs its trainer state")
        agent.load_state_dict(load_checkpoint(out))
        with np.load(Path(out) / "replay.npz") as replay_state:
            memory.load_state_dict(dict(replay_state))
        rng.bit_generator.state = trainer["rng"]
        if walker is not None:
            version, internal, gauss = trainer["walker"]
            walker.setstate((version, tuple(internal), gauss))
        iteration, episode = trainer["iteration"], trainer["episode"]
        first_success, first_optimal = trainer["first_success"], trainer["first_optimal"]
        if trainer.get("last_test"):
            last_test = Episode(**trainer["last_test"])
        run.truncate_metrics(iteration)
    else:
        goal = [{"holds": task.describe(pos), "not": task.describe(neg)} for pos, neg in task.goal]
        run.write_config(
            {
                "config": config.to_dict(),
                "task": task.name,
                "source": source or task.source,
                "goal": goal,
                "optimal_length": optimal_length,
                "reference_plan": [task.operators[op].name for op in reference or []],
                "exact_values": exact_values_along(task, reference, config),
                "reference_return": plan_return(env, reference, config.gamma),
                "groups": list(env.groups.sizes),
                "group_names": list(env.groups.names),
                "input_size": agent.encoder.size,
                "tensor_size": agent.encoder.tensor_size,
            }
        )

    def checkpoint() -> None:
        trainer = {
            "iteration": iteration,
            "episode": episode,
            "first_success": first_success,
            "first_optimal": first_optimal,
            "rng": rng.bit_generator.state,
            "walker": walker.getstate() if walker is not None else None,
            "last_test": asdict(last_test) if last_test else None,
        }
        run.save_checkpoint(agent.state_dict(), trainer, memory.state_dict())

    # -- the loop ------------------------------------------------------------------------------
    stopped = "cap"
    next_checkpoint = (iteration // config.checkpoint_every + 1) * config.checkpoint_every
    bar = tqdm(
        total=config.iterations,
        initial=iteration,
        disable=not progress,
        unit="it",
        desc="training",
        dynamic_ncols=True,
    )
    checker = stop_rule_checker(task, config, found=found)
    loop_started = time.perf_counter()
    try:
        while iteration < config.iterations:
            start = None
            if walker is not None:  # exploring starts: the end of a random walk, unless it is a goal
                start = simulator_of(task).random_walk(walker, walker.randint(0, config.start_walk))[-1]
                start = None if task.goal_reached(start) else start
            elif start_pool:
                start = start_pool[int(rng.integers(len(start_pool)))]
            observation, info = env.reset(options=None if start is None else {"state": start})
            encoded = agent.encoder(observation)
            episode_reward, steps, done = 0.0, 0, False
            while not done and iteration < config.iterations:
                action = agent.act(encoded, info["operator_mask"], rng, config.epsilon_at(iteration))
                observation, reward, terminated, truncated, info = env.step(action)
                next_encoded = agent.encoder(observation)
                memory.add(encoded, action, agent.chooser.used(action), reward, next_encoded, terminated)
                encoded = next_encoded
                iteration += 1
                steps += 1
                episode_reward += reward
                done = terminated or truncated
                if len(memory) >= config.learning_starts:
                    beta = config.beta_start + (config.beta_end - config.beta_start) * min(
                        1.0, iteration / config.iterations
                    )
                    batch = memory.sample(config.batch_size, rng, beta)
                    demonstrated = kept.sample(config.demo_batch, rng) if kept is not None else None
                    memory.update_priorities(batch.indices, agent.update(batch, demonstrated))
                if config.source == "target" and iteration % config.target_update == 0:
                    agent.sync_target()
                if iteration % 100 == 0:
                    bar.update(iteration - bar.n)
            episode += 1
            run.log(
                {
                    "kind": "train",
                    "episode": episode,
                    "iteration": iteration,
                    "return": round(episode_reward, 6),
                    "length": steps,
                    "success": bool(terminated),
                }
            )

            if episode % config.test_every == 0:
                last_test = greedy_episode(env, agent)
                optimal = last_test.success and last_test.length == optimal_length
                if last_test.success and first_success is None:
                    first_success = iteration
                if optimal and first_optimal is None:
                    first_optimal = iteration
                record = {
                    "kind": "test",
                    "episode": episode,
                    "iteration": iteration,
                    "return": round(last_test.reward, 6),
                    "length": last_test.length,
                    "success": last_test.success,
                    "optimal": optimal,
                }
                if reference_states:
                    record["values"] = state_values(agent, env, reference_states)
                run.log(record)
                bar.set_postfix(
                    episode=episode,
                    epsilon=f"{config.epsilon_at(iteration):.2f}",
                    test_return=f"{last_test.reward:.2f}",
                    test_length=last_test.length,
                )
                if optimal and config.stop == "first-optimal":
                    stopped = "first-optimal"
                    break
                if last_test.success and config.stop == "first-success":
                    stopped = "first-success"
                    break
                if optimal and checker is not None:
                    share = checker(agent).optimal
                    record_policy = {
                        "kind": "policy",
                        "episode": episode,
                        "iteration": iteration,
                        "optimal": share,
                    }
                    run.log(record_policy)
                    if share >= config.policy_target:
                        stopped = "optimal-policy"
                        break
            if pause_at is not None and iteration >= pause_at and iteration < config.iterations:
                stopped = "paused"
                break
            if iteration >= next_checkpoint:
                checkpoint()
                next_checkpoint = (iteration // config.checkpoint_every + 1) * config.checkpoint_every
    except KeyboardInterrupt:
        stopped = "interrupted"
    finally:
        bar.update(iteration - bar.n)
        bar.close()
        loop_seconds = time.perf_counter() - loop_started
    if stopped in ("paused", "interrupted"):
        checkpoint()  # after an interruption the resumed run starts a new episode there
    elif stopped != "interrupted":
        if last_test is None:
            last_test = greedy_episode(env, agent)
        checkpoint()
    run.flush()

    # -- what the run achieved -----------------------------------------------------------------
    test = last_test or Episode(0.0, 0, False, [])
    result = TrainResult(
        success=first_success is not None,
        first_success_iteration=first_success,
        first_optimal_iteration=first_optimal,
        optimal=bool(test.success and test.length == optimal_length),
        plan=list(test.actions),
        optimal_length=optimal_length,
        iterations=iteration,
        episodes=episode,
        seconds=time.perf_counter() - started,
        training_seconds=loop_seconds,
        stopped=stopped,
        config=config.to_dict(),
        run_dir=str(run.path) if run.path is not None else None,
    )
    if stopped not in ("interrupted", "paused"):
        run.write_json("result.json", result.to_dict())
    run.close()
    result.agent, result.env, result.last_episode = agent, env, test
    return result
