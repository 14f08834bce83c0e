"""The paper's factored DQN for one run: ``train(task, config)``.

One run is the K-agent engine (:mod:`hybrid.learn.batched`) with K = 1: the same act / step /
store / sample / update code that trains a study's batches. This module is what a single run adds
around it: where the run goes (a run folder, a log, or nowhere), its config.json, its checkpoints
and resuming, and its result.

Each iteration the engine chooses an epsilon-greedy factored action, steps the environment (the
paper's rewards, a 500-step cap), stores the transition and trains on one replay batch (the loss:
:mod:`hybrid.learn.targets`; the memories: :mod:`hybrid.learn.memory`; the schedules:
:mod:`hybrid.learn.schedules`). Every ``test_every`` episodes a greedy test episode from the
initial state is run and logged (:mod:`hybrid.learn.episodes`). The run stops at the iteration cap,
or at its stop rule (``stop="first-optimal"``: the first test episode whose plan is optimal).

The run's result, its plan and its checkpoint.pt all come from one network: the one its last test
episode ran (at the cap that may be up to ``test_every`` episodes before the last update). A run
folder (:mod:`hybrid.learn.runs`) keeps the config, per-episode metrics and checkpoints (the
engine pickled, every ``checkpoint_every`` iterations at an episode's end, at ``pause_at`` and on
Ctrl-C); ``resume=True`` goes on from the last one exactly as if the run had not stopped (after
Ctrl-C, with a new episode where it was).
"""

from __future__ import annotations

import time
from pathlib import Path

import torch

from hybrid.errors import InputFileError, Location, UsageError
from hybrid.learn.agent import Agent
from hybrid.learn.batched import BatchedTrainer
from hybrid.learn.check import needs_start_states, start_states
from hybrid.learn.config import TrainConfig
from hybrid.learn.episodes import Episode, TrainResult, greedy_episode, state_values
from hybrid.learn.reference import (
    References,
    environment_for,
    exact_values_along,
    plan_return,
    reference_plan,
)
from hybrid.learn.runs import NullRun, RunFolder, RunLog, load_checkpoint, load_trainer, read_json
from hybrid.model.task import Task

# the learner's parts that callers have long imported from here (they live in their own modules)
__all__ = [
    "Episode",
    "TrainResult",
    "environment_for",
    "exact_values_along",
    "greedy_episode",
    "load_run",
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
    (``stopped="paused"``); ``resume=True`` then goes on exactly as an unpaused run would, with
    ``config`` (a longer ``iterations``, say) in place of the one the run started with."""
    if resume and out is None:
        raise UsageError("resume needs the run folder (--out)")
    if out is not None and log is not None:
        raise UsageError("a run goes to one place: a run folder (out) or a log, not both")
    started = time.perf_counter()
    torch.set_num_threads(config.threads)
    run: RunLog = RunFolder(out, resume=resume) if out is not None else log if log is not None else NullRun()

    # -- the engine, K = 1: a new run, or the one the last checkpoint saved ---------------------
    if resume:
        engine: BatchedTrainer = load_trainer(out)
        engine.resume(loggers=[run], configs=[config])
        run.truncate_metrics(engine.iteration)
    else:
        if progress and needs_start_states(config):
            # the policy check's start states, found once per process: on a task too large to
            # enumerate each is an A* search, so the engine's call below finds them with a bar drawn
            start_states(task, sample=config.check_sample, seed=config.seed, progress=True)
        # a single run's memory is memory_size slots whatever its iterations, so that a resumed run
        # may be given more of them
        engine = BatchedTrainer(
            task, [config], loggers=[run], references=references, capacity=config.memory_size
        )
        agent, env = engine.agents[0].agent, engine.agents[0].book.test_env
        references = references if references is not None else engine.references
        run.write_config(
            {
                "config": config.to_dict(),
                "task": task.name,
                "source": source or task.source,
                "goal": [{"holds": task.describe(pos), "not": task.describe(neg)} for pos, neg in task.goal],
                **references.of(config).record(),
                "groups": list(env.groups.sizes),
                "group_names": list(env.groups.names),
                "input_size": agent.encoder.size,
                "tensor_size": agent.encoder.tensor_size,
            }
        )

    def checkpoint(engine: BatchedTrainer) -> None:
        tested = engine.agents_at_start[0].agent  # the network of the last test episode
        run.save_checkpoint(tested.state_dict(), engine, {"iteration": engine.iteration})

    engine.set_checkpoint(checkpoint, None, every_iterations=config.checkpoint_every, on_interrupt=True)

    # -- the run ----------------------------------------------------------------------------------
    (result,) = engine.run(progress, pause_at=pause_at)
    if result.stopped not in ("paused", "interrupted"):  # (those saved their checkpoint already)
        checkpoint(engine)
    result.seconds = time.perf_counter() - started
    result.run_dir = str(run.path) if run.path is not None else None
    if result.stopped not in ("paused", "interrupted"):
        run.write_json("result.json", result.to_dict())
    run.close()
    return result


def load_run(run_dir: str | Path):
    """A finished run: its task, config, agent (the network of its checkpoint) and environment."""
    from dataclasses import replace

    from hybrid.model import load_task

    folder = Path(run_dir)
    saved = read_json(folder / "config.json", "its config")
    missing = [key for key in ("config", "source") if not isinstance(saved, dict) or key not in saved]
    if missing:
        raise InputFileError(
            f"no {' or '.join(repr(k) for k in missing)} here: this is not the config of a run of "
            "`hybrid train DOMAIN PROBLEM --out DIR`",
            location=Location(str(folder / "config.json")),
            hint="give the folder that `hybrid train --out` wrote",
        )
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
