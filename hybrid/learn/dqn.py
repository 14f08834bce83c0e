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

import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from hybrid.errors import UsageError
from hybrid.learn.agent import Agent
from hybrid.learn.check import stop_rule_checker
from hybrid.learn.config import TrainConfig
from hybrid.learn.episodes import (
    Episode,
    EpisodeBook,
    TrainingStarts,
    TrainResult,
    greedy_episode,
    state_values,
)
from hybrid.learn.memory import MEMORIES
from hybrid.learn.reference import (
    References,
    environment_for,
    exact_values_along,
    plan_return,
    reference_plan,
)
from hybrid.learn.runs import NullRun, RunFolder, RunLog, load_checkpoint, read_json
from hybrid.learn.schedules import beta_at, epsilon_at
from hybrid.model.task import Task

# the learner's parts that callers have long imported from here (they live in their own modules)
__all__ = [
    "Episode",
    "TrainResult",
    "environment_for",
    "exact_values_along",
    "greedy_episode",
    "plan_return",
    "reference_plan",
    "state_values",
    "train",
]


def train(
    task: Task,
    config: TrainConfig = TrainConfig(),
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    source: dict | None = None,
    pause_at: int | None = None,
    log: RunLog | None = None,
    references: References | None = None,
) -> TrainResult:
    """Train one agent on ``task`` (see the module docstring). ``source`` is recorded in config.json.

    Where the run goes: a run folder ``out`` (:class:`~hybrid.learn.runs.RunFolder`), or ``log``
    (a :class:`~hybrid.learn.runs.MemoryLog`, say), or nowhere. ``references``: the task's
    reference plans when the caller has them already (one planner call per task).

    ``pause_at``: stop at the first episode end at or after this iteration, with a checkpoint
    (``stopped="paused"``); ``resume=True`` then goes on exactly as an unpaused run would."""
    from hybrid.learn.nets import denormals_flushed

    if resume and out is None:
        raise UsageError("resume needs the run folder (--out)")
    if out is not None and log is not None:
        raise UsageError("a run goes to one place: a run folder (out) or a log, not both")
    with denormals_flushed():  # about 1.5x faster updates, no weight changes in the tests
        return _train(task, config, out, resume, progress, source, pause_at, log, references)


def _train(task, config, out, resume, progress, source, pause_at, log, references) -> TrainResult:
    torch.set_num_threads(config.threads)
    started = time.perf_counter()
    run: RunLog = RunFolder(out, resume=resume) if out is not None else log if log is not None else NullRun()

    # -- the environment, the reference, the agent, the memory ---------------------------------
    env = environment_for(task, config)
    references = references if references is not None else References(task)
    generator = torch.Generator().manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    found = None
    if config.starts == "reachable" or config.stop == "optimal-policy":
        from hybrid.learn.check import start_states

        found = start_states(task, sample=config.check_sample, seed=config.seed)  # once for both uses
    starts = TrainingStarts(task, config, rng, found.states if found is not None else None)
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

    book = EpisodeBook(config, references, run, env, stop_rule_checker(task, config, found=found))
    iteration = 0
    if resume:
        trainer = read_json(Path(out) / "trainer.json", "resume needs its trainer state")
        agent.load_state_dict(load_checkpoint(out))
        with np.load(Path(out) / "replay.npz") as replay_state:
            memory.load_state_dict(dict(replay_state))
        rng.bit_generator.state = trainer["rng"]
        if starts.walker is not None:
            version, internal, gauss = trainer["walker"]
            starts.walker.setstate((version, tuple(internal), gauss))
        iteration = trainer["iteration"]
        book.load_state_dict(trainer)
        run.truncate_metrics(iteration)
    else:
        goal = [{"holds": task.describe(pos), "not": task.describe(neg)} for pos, neg in task.goal]
        run.write_config(
            {
                "config": config.to_dict(),
                "task": task.name,
                "source": source or task.source,
                "goal": goal,
                **references.of(config).record(),
                "groups": list(env.groups.sizes),
                "group_names": list(env.groups.names),
                "input_size": agent.encoder.size,
                "tensor_size": agent.encoder.tensor_size,
            }
        )

    def checkpoint() -> None:
        trainer = {
            "iteration": iteration,
            **book.state_dict(),
            "rng": rng.bit_generator.state,
            "walker": starts.walker.getstate() if starts.walker is not None else None,
        }
        run.save_checkpoint(agent.state_dict(), trainer, memory.state_dict())

    # -- the loop ------------------------------------------------------------------------------
    stopped = None
    next_checkpoint = (iteration // config.checkpoint_every + 1) * config.checkpoint_every
    bar = tqdm(
        total=config.iterations,
        initial=iteration,
        disable=not progress,
        unit="it",
        desc="training",
        dynamic_ncols=True,
    )
    loop_started = time.perf_counter()
    try:
        while iteration < config.iterations:
            start = starts.next(rng)
            observation, info = env.reset(options=None if start is None else {"state": start})
            encoded = agent.encoder(observation)
            episode_return, steps, done = 0.0, 0, False
            while not done and iteration < config.iterations:
                action = agent.act(encoded, info["operator_mask"], rng, epsilon_at(config, iteration))
                observation, reward, terminated, truncated, info = env.step(action)
                next_encoded = agent.encoder(observation)
                memory.add(encoded, action, agent.chooser.used(action), reward, next_encoded, terminated)
                encoded = next_encoded
                iteration += 1
                steps += 1
                episode_return += reward
                done = terminated or truncated
                if len(memory) >= config.learning_starts:
                    batch = memory.sample(config.batch_size, rng, beta_at(config, iteration))
                    demonstrated = kept.sample(config.demo_batch, rng) if kept is not None else None
                    memory.update_priorities(batch.indices, agent.update(batch, demonstrated))
                if config.source == "target" and iteration % config.target_update == 0:
                    agent.sync_target()
                if iteration % 100 == 0:
                    bar.update(iteration - bar.n)
            stopped = book.end_episode(agent, iteration, episode_return, steps, terminated)
            if book.episode % config.test_every == 0 and book.last_test is not None:
                bar.set_postfix(
                    episode=book.episode,
                    epsilon=f"{epsilon_at(config, iteration):.2f}",
                    test_return=f"{book.last_test.reward:.2f}",
                    test_length=book.last_test.length,
                )
            if stopped is not None:
                break
            if pause_at is not None and iteration >= pause_at:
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
    if stopped not in ("paused", "interrupted"):
        book.finish(agent)  # a test episode if none has run
    checkpoint()  # after an interruption the resumed run starts a new episode there
    run.flush()

    # -- what the run achieved -----------------------------------------------------------------
    book.stopped = stopped or "cap"
    result = book.result(agent, iteration)
    result.seconds = time.perf_counter() - started
    result.training_seconds = loop_seconds
    result.run_dir = str(run.path) if run.path is not None else None
    if stopped not in ("interrupted", "paused"):
        run.write_json("result.json", result.to_dict())
    run.close()
    return result


def load_run(run_dir: str | Path):
    """A finished run: its task, config, agent (weights from the checkpoint) and environment."""
    from dataclasses import replace

    from hybrid.model import load_task

    folder = Path(run_dir)
    saved = read_json(folder / "config.json", "its config")
    config = TrainConfig.from_dict(saved["config"])
    source = saved["source"]
    task = load_task(source["domain"], source["problem"])
    if "goal" in saved:
        clauses = tuple(
            (task.state_from_atoms(c["holds"]), task.state_from_atoms(c["not"])) for c in saved["goal"]
        )
        task = replace(task, goal=clauses)
    env = environment_for(task, config)
    agent = Agent(task, env.groups, config, torch.Generator().manual_seed(config.seed))
    agent.load_state_dict(load_checkpoint(folder))
    return task, config, agent, env
