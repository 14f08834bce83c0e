"""Episodes and what a run makes of them: where they start, test episodes, stop rules, the result.

Both engines (one agent, :mod:`hybrid.learn.dqn`; K agents, :mod:`hybrid.learn.batched`) end an
agent's training episode with :meth:`EpisodeBook.end_episode`: it logs the train record, runs the
greedy test episode from the initial state every ``test_every`` episodes (:func:`greedy_episode`)
with its record and the Q estimates along the reference plan, keeps the first success and the
first optimal test, and applies the stop rules (first-optimal, first-success, optimal-policy, the
iteration cap). :meth:`EpisodeBook.result` turns the account into the run's :class:`TrainResult`.
:class:`TrainingStarts` says where each training episode starts (``TrainConfig.starts``).
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np

from hybrid.env import HybridEnv
from hybrid.learn.config import TrainConfig
from hybrid.learn.runs import Logger
from hybrid.model.task import Task
from hybrid.sim import simulator_of

if TYPE_CHECKING:
    from hybrid.learn.agent import Agent
    from hybrid.learn.reference import References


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
    stopped: str  # "first-optimal", "first-success", "optimal-policy", "cap", "paused" or "interrupted"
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


class TrainingStarts:
    """Where an agent's training episodes start (``TrainConfig.starts``): the initial state (None),
    the end of a random walk of up to ``start_walk`` applicable steps from it (its own
    ``random.Random``, seeded from the agent's generator; the initial state where the walk ends at
    a goal), or a state drawn with the agent's generator from ``pool`` (the policy check's start
    states). Test episodes always start at the initial state."""

    def __init__(self, task: Task, config: TrainConfig, rng: np.random.Generator, pool: list[int] | None):
        self.task = task
        self.start_walk = config.start_walk
        self.walker = random.Random(int(rng.integers(2**31))) if config.starts == "random" else None
        self.pool = pool if config.starts == "reachable" else None

    def next(self, rng: np.random.Generator) -> int | None:
        """The next training episode's start state (None: the initial state)."""
        if self.walker is not None:
            walk = simulator_of(self.task).random_walk(self.walker, self.walker.randint(0, self.start_walk))
            return None if self.task.goal_reached(walk[-1]) else walk[-1]
        if self.pool:
            return self.pool[int(rng.integers(len(self.pool)))]
        return None


class EpisodeBook:
    """One agent's account of its run: episodes, its test episodes, the stop rules, its result.

    ``checker``: the optimal-policy stop rule's policy check (:func:`~hybrid.learn.check.stop_rule_checker`;
    None for the other rules). ``test_env``: the environment its greedy test episodes run in."""

    def __init__(
        self,
        config: TrainConfig,
        references: References,
        log: Logger,
        test_env: HybridEnv,
        checker: Callable | None = None,
    ):
        self.config = config
        self.optimal_length = references.optimal_length
        self.reference_states = references.states
        self.log = log
        self.test_env = test_env
        self.checker = checker
        self.episode = 0
        self.first_success: int | None = None
        self.first_optimal: int | None = None
        self.last_test: Episode | None = None
        self.stopped: str | None = None

    def test_due(self) -> bool:
        """Whether the training episode ending now brings a test episode."""
        return (self.episode + 1) % self.config.test_every == 0

    def end_episode(
        self, agent: Agent, iteration: int, episode_return: float, length: int, success: bool
    ) -> str | None:
        """A training episode ended at ``iteration``: its record, a test episode when one is due,
        the stop rules. Returns why the run stops now (``stopped``), or None."""
        config = self.config
        self.episode += 1
        self.log.log(
            {
                "kind": "train",
                "episode": self.episode,
                "iteration": iteration,
                "return": round(episode_return, 6),
                "length": length,
                "success": bool(success),
            }
        )
        if self.episode % config.test_every == 0:
            stop = self._test(agent, iteration)
            if stop is not None:
                self.stopped = stop
                return stop
        if iteration >= config.iterations:
            self.stopped = "cap"
            return "cap"
        return None

    def _test(self, agent: Agent, iteration: int) -> str | None:
        config = self.config
        self.last_test = test = greedy_episode(self.test_env, agent)
        optimal = test.success and test.length == self.optimal_length
        if test.success and self.first_success is None:
            self.first_success = iteration
        if optimal and self.first_optimal is None:
            self.first_optimal = iteration
        record = {
            "kind": "test",
            "episode": self.episode,
            "iteration": iteration,
            "return": round(test.reward, 6),
            "length": test.length,
            "success": test.success,
            "optimal": optimal,
        }
        if self.reference_states:
            record["values"] = state_values(agent, self.test_env, self.reference_states)
        self.log.log(record)
        if optimal and config.stop == "first-optimal":
            return "first-optimal"
        if test.success and config.stop == "first-success":
            return "first-success"
        if optimal and self.checker is not None:
            share = self.checker(agent).optimal
            self.log.log(
                {"kind": "policy", "episode": self.episode, "iteration": iteration, "optimal": share}
            )
            if share >= config.policy_target:
                return "optimal-policy"
        return None

    def finish(self, agent: Agent) -> None:
        """At the run's end (not an interrupt or a pause): a test episode if none has run yet."""
        if self.last_test is None:
            self.last_test = greedy_episode(self.test_env, agent)

    def result(self, agent: Agent, iterations: int) -> TrainResult:
        """The run's result as far as it went (seconds and the run folder are the caller's)."""
        test = self.last_test or Episode(0.0, 0, False, [])
        result = TrainResult(
            success=self.first_success is not None,
            first_success_iteration=self.first_success,
            first_optimal_iteration=self.first_optimal,
            optimal=bool(test.success and test.length == self.optimal_length),
            plan=list(test.actions),
            optimal_length=self.optimal_length,
            iterations=iterations,
            episodes=self.episode,
            seconds=0.0,
            training_seconds=0.0,
            stopped=self.stopped or "cap",
            config=self.config.to_dict(),
            run_dir=None,
        )
        result.agent, result.env, result.last_episode = agent, self.test_env, test
        return result

    def state_dict(self) -> dict:
        """The counters a resumed run needs (trainer.json)."""
        return {
            "episode": self.episode,
            "first_success": self.first_success,
            "first_optimal": self.first_optimal,
            "last_test": asdict(self.last_test) if self.last_test else None,
        }

    def load_state_dict(self, state: dict) -> None:
        self.episode = state["episode"]
        self.first_success, self.first_optimal = state["first_success"], state["first_optimal"]
        self.last_test = Episode(**state["last_test"]) if state.get("last_test") else None
