"""Any policy against the optimum: the policy check for hybrid's agents and for everyone else's.

:func:`check_policy` takes a task and a policy and runs the policy through the gymnasium
environment (:class:`~hybrid.env.HybridEnv`, or :class:`~hybrid.env.FlatActionWrapper` for a
policy over ground operators) from every reachable state from which the goal can be reached and
does not hold yet, or from a seeded sample of them on a task with more than ``max_states``
states (the sample hybrid's own check in :mod:`hybrid.learn.check` takes). Distances and costs
to the goal come from :mod:`hybrid.planning.exact` (breadth-first steps and Dijkstra's
cost-to-go over the whole state graph) or, for sampled states, from A*.

A policy is anything :func:`as_policy` accepts: a callable of the observation and ``info``
(``policy(observation, info)``) or of the state as an int bitmask (``policy(state)``), returning
a ground operator index (the flat action), a factored group vector (the ``MultiDiscrete``
action) or None (no action); a callable that takes ``rng`` gets the check's seeded generator.
The adapters wrap what others bring: :class:`SB3Policy` (a Stable-Baselines3 ``.zip``: DQN, PPO,
A2C, sb3-contrib's MaskablePPO, which gets the action masks), :class:`TorchScriptPolicy` (a
module mapping a batch of observations to one score per ground operator), :class:`PlanPolicy`
(a plan file's steps: follows the plan, fails off its path) and :class:`AgentPolicy` (hybrid's
factored DQN agent, as a run folder loads it). :func:`load_policy` picks one by the file's content.

Greedy (``rollouts=None``): the policy is taken to be deterministic, so each start state is
rolled out once, and a state visited twice is a cycle, an invalid action a stuck policy.
Stochastic (``rollouts=N``): each start state is rolled out N times, up to ``max_steps`` steps,
an invalid action a wasted step; the shares come with Wilson score intervals.

A rollout fails when it does not reach the goal at the optimal cost; its first bad decision is
the first step whose operator is not an optimal one there (an applicable operator whose cost
plus the cost-to-go of its successor equals the state's cost-to-go), reported with the state's
true atoms, the chosen operator, the optimal operators and, where the adapter can tell, the
Q value or probability the policy gave each. On a unit-cost task cost and length are one figure.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import random
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import TYPE_CHECKING, Any, Protocol

import gymnasium as gym
import numpy as np

from hybrid.env import INVALID_ACTIONS, FlatActionWrapper, HybridEnv
from hybrid.errors import (
    PLAN_NOT_VALID,
    POLICY_CHECK_FAILED,
    InputFileError,
    Location,
    SearchLimitError,
    UsageError,
)
from hybrid.model.encode import ActionGroups
from hybrid.model.task import Task
from hybrid.sim import WALKS_PER_STATE, Simulator, simulator_of, walk_ends
from hybrid.text import count

if TYPE_CHECKING:
    from hybrid.planning.exact import StateSpace

SPACES = ("flat", "factored")  # which environment's observation, info and action a policy reads
Score = float | tuple[float, ...]  # a flat policy's score of an operator; a factored one's per group


class Policy(Protocol):
    """What :func:`check_policy` asks of a policy."""

    name: str  # for the report
    space: str  # "flat" (FlatActionWrapper's info) or "factored" (HybridEnv's)
    score: str | None  # what scores() gives: "Q", "probability", "output", or None

    def act(
        self, observation: np.ndarray, info: dict, state: int, greedy: bool, rng: np.random.Generator
    ) -> Any:
        """An operator index, a group vector, or None (no action)."""
        ...

    def scores(self, observation: np.ndarray, info: dict, state: int) -> Mapping[int, Score] | None:
        """The score the policy gives each ground operator here (None: it cannot tell)."""
        ...


# -- results -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BadDecision:
    """The first step of a failing rollout that leaves the optimal operators."""

    step: int  # 1-based
    state: tuple[str, ...]  # the state's true atoms
    chosen: str | None  # the operator chosen, None when the action names none
    action: int | list[int] | None  # the action as the policy gave it
    invalid: str | None  # "inapplicable", "not_grounded", "no_action", or None (applicable)
    optimal: tuple[str, ...]  # the optimal operators there
    scores: dict[str, Score] | None  # the policy's score of the chosen and the optimal operators


@dataclass(frozen=True)
class Failure:
    """A rollout that does not reach the goal at the optimal cost."""

    start: tuple[str, ...]
    rollout: int  # 0-based, per start state
    # "suboptimal" (reaches the goal, not at the optimal cost), "cycle", "stuck", "no_action", "cap",
    # "off_optimal" (stopped at its first bad decision: check_policy's optimal_only)
    outcome: str
    steps: int
    cost: int
    optimal_length: int | None
    optimal_cost: int
    decision: BadDecision | None  # None only when every step was optimal (a cycle of zero-cost steps)


@dataclass(frozen=True)
class StartOutcome:
    """What the rollouts from one start state did."""

    state: tuple[str, ...]
    optimal_length: int | None  # None: a sampled state on a task with action costs
    optimal_cost: int
    rollouts: int
    reached: int
    optimal: int  # rollouts in the optimal number of steps
    cost_optimal: int  # rollouts at the optimal cost

    @property
    def outcome(self) -> str:
        """What most of its rollouts did, one of :data:`OUTCOMES` (see :func:`start_outcome`)."""
        return start_outcome(self.rollouts, self.reached, self.cost_optimal)


OUTCOMES = ("optimal", "longer", "fails")


def start_outcome(rollouts: int, reached: int, cost_optimal: int) -> str:
    """What most of a start state's rollouts did (a greedy check has one): optimal (the goal at
    the optimal cost), longer (the goal at a higher cost) or fails; a tie goes to the worse. The
    one rule that colours a state in hybrid plot's graph and hybrid view's."""
    longer, fails = reached - cost_optimal, rollouts - reached
    return max((fails, 2, "fails"), (longer, 1, "longer"), (cost_optimal, 0, "optimal"))[2]


@dataclass(frozen=True)
class Validation:
    """The policy against the optimum (see the module docstring).

    Shares are over all rollouts (greedy: one per start state). The intervals are Wilson score
    intervals at ``confidence``; None for a greedy check of every reachable state, whose shares
    are exact. ``optimal`` is None where the shortest lengths are unknown (sampled states under
    action costs)."""

    task: str
    policy: str
    mode: str  # "greedy" or "stochastic"
    rollouts: int  # per start state
    states: int
    sampled: bool
    dead_ends: int
    unit_costs: bool
    reaches_goal: float
    optimal: float | None
    cost_optimal: float
    mean_excess: float | None  # steps over the shortest, over the rollouts that reach the goal
    mean_excess_cost: float | None
    confidence: float
    reaches_goal_interval: tuple[float, float] | None
    optimal_interval: tuple[float, float] | None
    cost_optimal_interval: tuple[float, float] | None
    initial_reaches_goal: float  # share of the rollouts from the initial state that reach the goal
    initial_plan: tuple[str, ...]  # the first rollout from the initial state
    failures_total: int
    failures: tuple[Failure, ...]  # the first max_failures of them
    per_state: tuple[StartOutcome, ...]
    score: str | None
    # True: each rollout stopped at its first step off the optimal operators (check_policy's
    # optimal_only); reaches_goal then counts the rollouts at the optimal cost only
    optimal_only: bool = False

    def passed(self, require: str = "goal") -> bool:
        """Every rollout reaches the goal (``require="optimal"``: at the optimal cost)."""
        return (self.cost_optimal if require == "optimal" else self.reaches_goal) == 1.0

    def to_dict(self) -> dict:
        return asdict(self)


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ((0, 1) without trials)."""
    if trials == 0:
        return (0.0, 1.0)
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


# -- the distances -------------------------------------------------------------------------------
class PlannerSearch:
    """The optimal search of a pool's sampled start states, ``search(task, start=state)``: hybrid's
    A* on the compiled core with its set-up built once for the task and kept for every state
    (:class:`~hybrid.planning.compiled.TaskPlanner`; numba's start is paid at the first search, so
    an enumerated task never pays it). A pool searches hundreds to thousands of states, most of
    them a few expansions from their end or dead ends, where a search built per state (the
    registry's ``astar`` by name: the Python A* first) spent most of each call in set-up and in the
    Python LM-cut: 0.17 s a state on citycar's first IPC problem against 0.025 s. The default of
    :class:`Distances` and so of every policy check. Without numba
    each call runs the Python A*. A checkpoint pickles it without the kept set-up (built again
    at the next search)."""

    def __init__(self) -> None:
        self._planner = None

    def __call__(self, task: Task, start: int):
        if self._planner is None or self._planner.task is not task:
            from hybrid.planning.compiled import TaskPlanner

            self._planner = TaskPlanner(task)
        return self._planner.plan(start=start)

    def __getstate__(self) -> dict:
        return {"_planner": None}


class Distances:
    """Cost-to-go and shortest lengths: exact over the state graph, or A*'s, cached, beyond it.

    ``search``: the optimal search run from a state beyond the graph, a function of the task and
    a ``start`` keyword giving a PlanResult (default: a :class:`PlannerSearch`, the compiled A*
    with its set-up kept for the task)."""

    def __init__(self, task: Task, space: StateSpace | None = None, search: Callable | None = None):
        self.task = task
        self.space = space
        self.search = search
        self._costs = dict(space.cost_distances) if space is not None else {}
        self._lengths = dict(space.distances) if space is not None else {}
        # A*'s optimal plans from the states searched (beyond the graph; within it, the demonstrations')
        self.plans: dict[int, tuple[int, ...]] = {}

    def cost(self, state: int) -> int | None:
        if state not in self._costs:
            if self.space is not None:
                return None  # not reachable from the initial state: no policy gets there
            if self.search is None:
                self.search = PlannerSearch()
            result = self.search(self.task, start=state)
            self._costs[state] = result.cost if result.plan is not None else None
            if result.plan is not None:
                self.plans[state] = tuple(result.plan)
            if result.plan is not None and self.task.unit_costs:
                self._lengths[state] = len(result.plan)
        return self._costs[state]

    def length(self, state: int) -> int | None:
        if state not in self._lengths:
            self.cost(state)
        return self._lengths.get(state)

    def optimal_operators(self, state: int, sim: Simulator | None = None) -> list[int]:
        """The operators applicable in ``state`` whose cost plus their successor's cost-to-go is
        the state's own: the optimal next steps there (none where the goal cannot be reached).
        The one definition the policy check's bad decisions and hybrid view's steps both use."""
        if self.cost(state) is None:
            return []
        sim = sim if sim is not None else simulator_of(self.task)
        return [op for op in sim.applicable(state) if self.keeps_optimal(state, op, sim)]

    def keeps_optimal(self, state: int, operator: int, sim: Simulator | None = None) -> bool:
        """``operator`` (applicable in ``state``) is an optimal step there: its cost plus its
        successor's cost-to-go is the state's own (one search beyond the graph, the successor's)."""
        here = self.cost(state)
        if here is None:
            return False
        sim = sim if sim is not None else simulator_of(self.task)
        after = self.cost(sim.successor(state, operator))
        return after is not None and int(self.task.operator_costs[operator]) + after == here


@dataclass(frozen=True)
class Starts:
    """The states a policy is checked from (:func:`start_states`)."""

    states: tuple[int, ...]
    sampled: bool
    dead_ends: int
    distances: Distances
    # sampled only: the walk (counted from 1) on which each start state and each dead end was
    # found, so that :meth:`first` can tell which of them a smaller sample would hold
    found_at: tuple[int, ...] = ()
    dead_found_at: tuple[int, ...] = ()

    @property
    def plans(self) -> tuple[tuple[int, ...], ...] | None:
        """Sampled only: A*'s optimal plan from each start state (demonstrations may reuse them)."""
        return tuple(self.distances.plans[s] for s in self.states) if self.sampled else None

    def first(self, sample: int) -> Starts:
        """What :func:`start_states` with ``sample`` (and the same task, limit and seed) finds,
        without searching again: every state of an enumerated task; of a sampled one, the states
        the first walks found (the walks are one seeded sequence, so a smaller sample is a prefix
        of a larger one). ``sample`` must not exceed the sample these were drawn with."""
        if not self.sampled:
            return self
        within = [i for i, walk in enumerate(self.found_at) if walk <= WALKS_PER_STATE * sample][:sample]
        last_walk = self.found_at[within[-1]] if len(within) == sample else WALKS_PER_STATE * sample
        return Starts(
            tuple(self.states[i] for i in within),
            True,
            sum(1 for walk in self.dead_found_at if walk <= last_walk),
            self.distances,
            tuple(self.found_at[i] for i in within),
            tuple(walk for walk in self.dead_found_at if walk <= last_walk),
        )

    def subset(self, keep: Callable[[int], bool]) -> Starts:
        """The start states that ``keep`` accepts, with the same distances (and dead ends)."""
        kept = [i for i, state in enumerate(self.states) if keep(state)]
        return Starts(
            tuple(self.states[i] for i in kept),
            self.sampled,
            self.dead_ends,
            self.distances,
            tuple(self.found_at[i] for i in kept) if self.found_at else (),
            self.dead_found_at,
        )


def start_states(
    task: Task,
    max_states: int = 20_000,
    sample: int = 1_000,
    seed: int = 0,
    search: Callable | None = None,
    progress: bool = False,
) -> Starts:
    """Every reachable state from which the goal can be reached and does not hold yet (with the
    exact distances); on a task with more than ``max_states`` states, ``sample`` states at the
    ends of seeded random walks (each of 0..50 steps, at most 20 walks per state asked for),
    each with an optimal search's distance and plan (``search``: see :class:`Distances`). The
    one rule for every policy check: hybrid's own (:mod:`hybrid.learn.check`), the learner's
    reachable starts and demonstrations, ``hybrid check --policy``, the view. ``progress``: a bar
    over the sampled states' searches."""
    from hybrid.planning.exact import explore

    try:
        space = explore(task, max_states=max_states)
    except SearchLimitError:
        space = None
    if space is not None:
        lengths = space.distances
        starts = tuple(s for s in space.states if lengths[s] not in (None, 0))
        dead = sum(1 for s in space.states if lengths[s] is None)
        return Starts(starts, False, dead, Distances(task, space))
    from tqdm import tqdm

    distances = Distances(task, search=search)
    starts, found_at, dead_found_at = [], [], []
    walker = random.Random(int(np.random.default_rng(seed).integers(2**31)))
    with tqdm(
        total=sample,
        disable=not progress,
        unit="state",
        desc="policy check: optimal plans from sampled states",
    ) as bar:
        for walk, state in walk_ends(task, walker, WALKS_PER_STATE * sample):
            if distances.cost(state) is None:
                dead_found_at.append(walk)
                continue
            starts.append(state)
            found_at.append(walk)
            bar.update(1)
            if len(starts) == sample:
                break
    return Starts(tuple(starts), True, len(dead_found_at), distances, tuple(found_at), tuple(dead_found_at))


# -- the check -----------------------------------------------------------------------------------
def check_policy(
    task: Task,
    policy,
    *,
    rollouts: int | None = None,
    max_steps: int = 500,
    max_states: int = 20_000,
    sample: int = 1_000,
    seed: int = 0,
    rng: np.random.Generator | None = None,
    confidence: float = 0.95,
    max_failures: int = 100,
    starts: Starts | None = None,
    optimal_only: bool = False,
) -> Validation:
    """Check ``policy`` (anything :func:`as_policy` takes) from every start state (see the module
    docstring). ``rollouts=None``: greedy, one rollout per state; ``rollouts=N``: N each.
    ``seed`` draws the sample on a large task; ``rng`` (default ``default_rng(seed)``) is what a
    stochastic policy samples with. ``starts``: start states already found by :func:`start_states`.

    ``optimal_only`` (greedy only): each rollout stops at its first step off the optimal
    operators (outcome ``off_optimal``), so that a rollout costs at most the optimal number of
    the policy's steps and one search per state it passes; ``cost_optimal`` (and, on a unit-cost
    task, ``optimal``) and the first bad decisions are the full check's, while ``reaches_goal``
    counts only the rollouts that reach the goal at the optimal cost (``initial_reaches_goal`` and
    ``initial_plan`` likewise: the initial state's rollout is cut too) and ``mean_excess`` is None.
    Where the policy's own steps are costly (a relational room agent in a VEIL-500 room, about a
    second each) and its failures cycle for hundreds of steps, this is the check that fits."""
    if rollouts is not None and rollouts < 1:
        raise UsageError(f"rollouts must be at least 1, got {rollouts}")
    if optimal_only and rollouts is not None:
        raise UsageError(
            "optimal_only judges a greedy policy: a stochastic rollout may waste a step and still end at the optimal cost",
            hint="leave rollouts out (greedy), or check the stochastic policy in full",
        )
    if max_steps < 1:
        raise UsageError(f"max_steps must be at least 1, got {max_steps}")
    policy = as_policy(policy)
    rng = np.random.default_rng(seed) if rng is None else rng
    found = starts if starts is not None else start_states(task, max_states, sample, seed)
    env = policy_environment(task, policy.space, max_steps)
    greedy = rollouts is None
    runs = 1 if greedy else rollouts
    distances = found.distances
    per_state, failures = [], []
    failures_total = 0
    excess, excess_cost = [], []
    for start in found.states:
        cost_to_go = distances.cost(start)
        shortest = distances.length(start)
        reached = optimal = cost_optimal = 0
        for k in range(runs):
            run = _rollout(task, policy, env, start, greedy, rng, distances, optimal_only)
            if run.outcome == "goal":
                reached += 1
                optimal += shortest is not None and run.steps == shortest
                cost_optimal += run.cost == cost_to_go
                if shortest is not None:
                    excess.append(run.steps - shortest)
                excess_cost.append(run.cost - cost_to_go)
            if run.outcome != "goal" or run.cost != cost_to_go:
                failures_total += 1
                if len(failures) < max_failures:
                    run.bad = run.bad or _first_bad_decision(task, policy, distances, run.decisions)
                    outcome = "suboptimal" if run.outcome == "goal" else run.outcome
                    failures.append(
                        Failure(
                            tuple(task.describe(start)),
                            k,
                            outcome,
                            run.steps,
                            run.cost,
                            shortest,
                            cost_to_go,
                            run.bad,
                        )
                    )
        per_state.append(
            StartOutcome(
                tuple(task.describe(start)), shortest, cost_to_go, runs, reached, optimal, cost_optimal
            )
        )
    total = runs * len(found.states)
    reached = sum(s.reached for s in per_state)
    optimal = sum(s.optimal for s in per_state)
    cost_optimal = sum(s.cost_optimal for s in per_state)
    lengths_known = all(s.optimal_length is not None for s in per_state)
    if optimal_only and not task.unit_costs:
        lengths_known = False  # a rollout cut at its first costly step may still have been the shortest
    exact = greedy and not found.sampled

    def share(k: int) -> float:
        return k / total if total else 0.0

    def interval(k: int) -> tuple[float, float] | None:
        return None if exact else wilson_interval(k, total, confidence)

    initial_runs = [
        _rollout(task, policy, env, task.initial_state, greedy, rng, distances, optimal_only)
        for _ in range(runs)
    ]
    return Validation(
        task=task.name,
        policy=policy.name,
        mode="greedy" if greedy else "stochastic",
        rollouts=runs,
        states=len(found.states),
        sampled=found.sampled,
        dead_ends=found.dead_ends,
        unit_costs=task.unit_costs,
        reaches_goal=share(reached),
        optimal=share(optimal) if lengths_known else None,
        cost_optimal=share(cost_optimal),
        mean_excess=float(np.mean(excess)) if excess and lengths_known and not optimal_only else None,
        mean_excess_cost=float(np.mean(excess_cost)) if excess_cost and not optimal_only else None,
        confidence=confidence,
        reaches_goal_interval=interval(reached),
        optimal_interval=interval(optimal) if lengths_known else None,
        cost_optimal_interval=interval(cost_optimal),
        initial_reaches_goal=sum(r.outcome == "goal" for r in initial_runs) / runs,
        initial_plan=tuple(task.operators[op].name for op in initial_runs[0].operators),
        failures_total=failures_total,
        failures=tuple(failures),
        per_state=tuple(per_state),
        score=policy.score,
        optimal_only=optimal_only,
    )


@dataclass
class _Decision:
    """One step of a rollout as the policy saw it, kept for the judge."""

    observation: np.ndarray
    info: dict
    state: int
    step: int  # 1-based
    action: Any
    operator: int | None
    applicable: bool


@dataclass
class _Run:
    outcome: str  # "goal", "cycle", "stuck", "no_action", "cap", "off_optimal" (optimal_only)
    steps: int
    cost: int
    operators: list[int]
    bad: BadDecision | None  # found online (optimal_only), else by the caller from the decisions
    decisions: list[_Decision] = field(default_factory=list)


def policy_environment(task: Task, space: str, max_steps: int = 500) -> gym.Env:
    """The environment a policy of ``space`` reads: HybridEnv (factored) or its flat wrapper."""
    if space not in SPACES:
        raise UsageError(f"unknown policy space {space!r}", hint=f"choose one of {', '.join(SPACES)}")
    env = HybridEnv(task, max_steps=max_steps)
    return FlatActionWrapper(env) if space == "flat" else env


def _rollout(
    task: Task,
    policy: Policy,
    env: gym.Env,
    start: int,
    greedy: bool,
    rng: np.random.Generator,
    distances: Distances,
    optimal_only: bool = False,
) -> _Run:
    """One episode from ``start`` through the environment. Its decisions are kept for
    :func:`_first_bad_decision` (a rollout that reaches the goal at the optimal cost took optimal
    steps only, so only a failing one is judged); ``optimal_only``: each decision is judged as it
    is taken, and the rollout stops at the first bad one."""
    base = env.unwrapped
    groups: ActionGroups = base.groups
    sim = simulator_of(task)
    observation, info = env.reset(options={"state": start})
    state, steps, cost, operators = start, 0, 0, []
    decisions: list[_Decision] = []
    visited = {start}
    if task.goal_reached(start):
        return _Run("goal", 0, 0, [], None)
    while True:
        action = policy.act(observation, info, state, greedy, rng)
        operator = operator_of(action, groups, len(task.operators))
        applicable = operator is not None and bool(sim.applicable_mask(state) >> operator & 1)
        decision = _Decision(observation, info, state, steps + 1, action, operator, applicable)
        if optimal_only:
            if not (applicable and distances.keeps_optimal(state, operator, sim)):
                return _Run(
                    "off_optimal", steps, cost, operators, _judge(task, policy, sim, distances, decision)
                )
        else:
            decisions.append(decision)
        if action is None:
            return _Run("no_action", steps, cost, operators, None, decisions)
        if greedy and not applicable:
            return _Run(
                "stuck", steps + 1, cost, operators, None, decisions
            )  # a deterministic policy repeats it
        if operator is None:
            observation, _, terminated, truncated, info = (
                env.step(-1) if isinstance(env, FlatActionWrapper) else base.step(np.asarray(action))
            )
        elif isinstance(env, FlatActionWrapper):
            observation, _, terminated, truncated, info = env.step(operator)
        else:
            observation, _, terminated, truncated, info = base.step_operator(operator, action)
        steps += 1
        cost += info["cost"]
        if info["operator"] >= 0:
            operators.append(info["operator"])
        state = base.state
        if terminated:
            return _Run("goal", steps, cost, operators, None, decisions)
        if truncated:
            return _Run("cap", steps, cost, operators, None, decisions)
        if greedy and state in visited:
            return _Run("cycle", steps, cost, operators, None, decisions)
        visited.add(state)


def _first_bad_decision(
    task: Task, policy: Policy, distances: Distances, decisions: list[_Decision]
) -> BadDecision | None:
    """The first of a failing rollout's decisions that is not an optimal step (one search per
    state it passes until then, and the optimal operators there); None when every step was
    optimal (a cycle of zero-cost steps)."""
    sim = simulator_of(task)
    for decision in decisions:
        if not (decision.applicable and distances.keeps_optimal(decision.state, decision.operator, sim)):
            return _judge(task, policy, sim, distances, decision)
    return None


def operator_of(action: Any, groups: ActionGroups, n_operators: int) -> int | None:
    """The ground operator an action names (None: none), a flat index or a group vector."""
    if action is None:
        return None
    vector = np.asarray(action)
    if vector.ndim == 0 or (vector.size == 1 and len(groups.sizes) > 1):
        index = int(vector.reshape(()))
        return index if 0 <= index < n_operators else None
    if vector.ndim == 1 and vector.size == len(groups.sizes):
        return groups.decode(vector)
    raise UsageError(
        f"the policy returned an action of shape {vector.shape}",
        hint=f"return a ground operator index or a group vector of length {len(groups.sizes)}",
    )


def _judge(
    task: Task, policy: Policy, sim: Simulator, distances: Distances, decision: _Decision
) -> BadDecision:
    """The BadDecision of a step that is not an optimal one: the optimal operators there, and the
    policy's scores of them and of its choice where it gives scores."""
    state, action, operator = decision.state, decision.action, decision.operator
    optimal = distances.optimal_operators(state, sim)
    invalid = "no_action" if action is None else None
    if invalid is None and not decision.applicable:
        invalid = INVALID_ACTIONS[1] if operator is None else INVALID_ACTIONS[2]
    scores = policy.scores(decision.observation, decision.info, state)
    named = None
    if scores is not None:
        shown = [*([operator] if operator is not None else []), *optimal]
        named = {task.operators[op].name: _plain(scores[op]) for op in shown if op in scores}
    return BadDecision(
        step=decision.step,
        state=tuple(task.describe(state)),
        chosen=task.operators[operator].name if operator is not None else None,
        action=None if action is None else _plain_action(action),
        invalid=invalid,
        optimal=tuple(task.operators[op].name for op in optimal),
        scores=named,
    )


def _last_line(error: Exception) -> str:
    """The last non-empty line of an error's message (where torch and SB3 say what went wrong)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[-1] if lines else type(error).__name__


def _plain(score: Any) -> Score:
    if isinstance(score, tuple | list | np.ndarray):
        return tuple(round(float(s), 6) for s in score)
    return round(float(score), 6)


def _plain_action(action: Any) -> int | list[int]:
    vector = np.asarray(action)
    return int(vector.reshape(())) if vector.size == 1 and vector.ndim <= 1 else [int(v) for v in vector]


# -- the adapters --------------------------------------------------------------------------------
class CallablePolicy:
    """A function of the observation and info, or of the state, as a :class:`Policy`."""

    def __init__(
        self,
        function: Callable,
        inputs: str | None = None,
        space: str = "flat",
        name: str | None = None,
        scores: Callable | None = None,
    ):
        """``inputs``: "observation" (``function(observation, info)``) or "state" (``function(state)``);
        by default read from the number of parameters it needs. ``scores``: a function of the same
        inputs giving a mapping or array of each operator's score."""
        parameters = [
            p
            for p in inspect.signature(function).parameters.values()
            if p.default is inspect.Parameter.empty
            and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
            and p.name != "rng"
        ]
        if inputs is None:
            inputs = "state" if len(parameters) == 1 else "observation"
        if inputs not in ("observation", "state"):
            raise UsageError(f"inputs must be 'observation' or 'state', not {inputs!r}")
        if space not in SPACES:
            raise UsageError(f"unknown policy space {space!r}", hint=f"choose one of {', '.join(SPACES)}")
        self.function = function
        self.inputs = inputs
        self.space = space
        self.name = name or getattr(function, "__name__", type(function).__name__)
        self.score = "score" if scores is not None else None
        self._scores = scores
        self._takes_rng = "rng" in inspect.signature(function).parameters

    def _call(self, function: Callable, observation: np.ndarray, info: dict, state: int, **extra: Any) -> Any:
        return function(state, **extra) if self.inputs == "state" else function(observation, info, **extra)

    def act(
        self, observation: np.ndarray, info: dict, state: int, greedy: bool, rng: np.random.Generator
    ) -> Any:
        return self._call(
            self.function, observation, info, state, **({"rng": rng} if self._takes_rng else {})
        )

    def scores(self, observation: np.ndarray, info: dict, state: int) -> dict[int, Score] | None:
        if self._scores is None:
            return None
        found = self._call(self._scores, observation, info, state)
        return dict(found) if isinstance(found, Mapping) else dict(enumerate(np.asarray(found).tolist()))


def as_policy(policy: Any) -> Policy:
    """A :class:`Policy` as it is, or a callable wrapped in :class:`CallablePolicy`."""
    if all(hasattr(policy, name) for name in ("act", "scores", "space", "name")):
        return policy
    if callable(policy):
        return CallablePolicy(policy)
    raise UsageError(
        f"{type(policy).__name__} is not a policy", hint="give a callable or a hybrid.validate adapter"
    )


class PlanPolicy:
    """The policy that follows a plan: in each state the plan passes through, the operator the plan
    applies there (its last visit, so the plan's loops are cut), and no action anywhere else."""

    space = "flat"
    score = None

    def __init__(self, task: Task, operators: Sequence[int | None], name: str = "plan"):
        sim = simulator_of(task)
        self.name = name
        self.choice: dict[int, int] = {}
        state = task.initial_state
        for op in operators:
            if task.goal_reached(state):
                break
            self.choice[state] = -1 if op is None else int(op)  # -1: a step that names no ground operator
            if op is None or not task.operators[op].applicable(state):
                break
            state = sim.successor(state, op)

    def act(
        self, observation: np.ndarray, info: dict, state: int, greedy: bool, rng: np.random.Generator
    ) -> Any:
        return self.choice.get(state)

    def scores(self, observation: np.ndarray, info: dict, state: int) -> dict[int, Score] | None:
        return None


class AgentPolicy:
    """hybrid's factored DQN agent (:class:`hybrid.learn.agent.Agent`, as ``hybrid check RUNDIR``
    loads it) as a policy: its greedy choice under its own mask, its Q values per action group."""

    space = "factored"
    score = "Q"

    def __init__(self, agent: Any, name: str = "hybrid agent"):
        self.agent = agent
        self.name = name

    def _q(self, observation: np.ndarray) -> np.ndarray:
        return self.agent.q_one(self.agent.encoder(observation))

    def act(
        self, observation: np.ndarray, info: dict, state: int, greedy: bool, rng: np.random.Generator
    ) -> Any:
        chooser = self.agent.chooser
        mask = info["operator_mask"] if chooser.mask == "applicable" else None
        action = chooser.greedy(self._q(observation), chooser.allowed(mask))
        operator = self.agent.groups.decode(action)  # the agent's own groups, which may be the grounded ones
        return -1 if operator is None else operator

    def scores(self, observation: np.ndarray, info: dict, state: int) -> dict[int, Score] | None:
        return self.agent.chooser.operator_scores(self._q(observation))


class SB3Policy:
    """A Stable-Baselines3 model (DQN, PPO, A2C; sb3-contrib's MaskablePPO) trained on a HybridEnv
    (``MultiDiscrete``: factored) or on the flat wrapper (``Discrete``: flat). Greedy: the model's
    ``predict(deterministic=True)``; stochastic: a sample from its action distribution drawn with
    the check's generator (a DQN stays greedy). MaskablePPO gets the action masks."""

    def __init__(self, model: Any, task: Task, name: str = "sb3 model"):
        from gymnasium import spaces

        self.model = model
        self.name = name
        self.maskable = (
            type(model).__module__.startswith("sb3_contrib") and "Maskable" in type(model).__name__
        )
        self.is_dqn = hasattr(model, "q_net")
        self.score = "Q" if self.is_dqn else "probability"
        observed = model.observation_space
        if observed.shape != (len(task.atoms),):
            raise InputFileError(
                f"{name} observes shape {observed.shape}, but {task.name} has {len(task.atoms)} atoms",
                hint="validate the model on the task it was trained on",
            )
        action_space = model.action_space
        groups = ActionGroups.of(task)
        if isinstance(action_space, spaces.Discrete) and action_space.n == len(task.operators):
            self.space = "flat"
        elif isinstance(action_space, spaces.MultiDiscrete) and tuple(action_space.nvec) == tuple(
            max(1, s) for s in groups.sizes
        ):
            self.space = "factored"
        else:
            raise InputFileError(
                f"{name} acts in {action_space}, which fits neither {task.name}'s {len(task.operators)} ground "
                f"operators (Discrete) nor its action groups {tuple(groups.sizes)} (MultiDiscrete)",
                hint="validate the model on the task it was trained on",
            )
        self.codes = groups.operator_codes

    def _masks(self, info: dict) -> np.ndarray:
        mask = info["action_mask"]
        return np.asarray(mask, dtype=bool) if self.space == "flat" else np.concatenate(mask).astype(bool)

    def _distribution(self, observation: np.ndarray, info: dict) -> list[np.ndarray]:
        """The action probabilities: one array (flat) or one per group (factored)."""
        import torch

        tensor, _ = self.model.policy.obs_to_tensor(observation)
        with torch.no_grad():
            if self.is_dqn:
                return [self.model.q_net(tensor)[0].cpu().numpy()]
            if self.maskable:
                dist = self.model.policy.get_distribution(tensor, action_masks=self._masks(info))
            else:
                dist = self.model.policy.get_distribution(tensor)
        inner = dist.distribution
        parts = inner if isinstance(inner, list) else [inner]
        return [part.probs[0].cpu().numpy() for part in parts]

    def act(
        self, observation: np.ndarray, info: dict, state: int, greedy: bool, rng: np.random.Generator
    ) -> Any:
        if greedy or self.is_dqn:
            extra = {"action_masks": self._masks(info)} if self.maskable else {}
            action, _ = self.model.predict(observation, deterministic=True, **extra)
            return action
        chosen = []
        for probabilities in self._distribution(observation, info):
            p = np.asarray(probabilities, dtype=np.float64)
            chosen.append(int(rng.choice(len(p), p=p / p.sum())))
        return chosen[0] if self.space == "flat" else np.array(chosen)

    def scores(self, observation: np.ndarray, info: dict, state: int) -> dict[int, Score] | None:
        parts = self._distribution(observation, info)
        if self.space == "flat":
            return {op: float(v) for op, v in enumerate(parts[0])}
        return {
            op: tuple(float(parts[g][int(code[g])]) for g in range(len(code)) if code[g] >= 0)
            for op, code in enumerate(self.codes)
        }


class TorchScriptPolicy:
    """A TorchScript module that maps a batch of observations (float32, one column per atom) to
    one score per ground operator. Greedy: the best-scored operator (among the applicable ones
    with ``masked``, the default); stochastic: a sample from the softmax of the scores (over the
    applicable ones with ``masked``)."""

    space = "flat"
    score = "output"

    def __init__(self, module: Any, task: Task, name: str = "torchscript module", masked: bool = True):
        import torch

        self.module = module
        self.name = name
        self.masked = masked
        probe = torch.zeros((1, len(task.atoms)), dtype=torch.float32)
        try:
            with torch.no_grad():
                shape = tuple(module(probe).shape)
        except Exception as error:  # the module's own failure, for a file the user gave
            raise InputFileError(
                f"{name} fails on a batch of one observation of {len(task.atoms)} atoms: {_last_line(error)}",
                hint="the module must map a float32 tensor (batch, atoms) to (batch, operators)",
            ) from None
        if shape != (1, len(task.operators)):
            raise InputFileError(
                f"{name} maps a (1, {len(task.atoms)}) observation to shape {shape}; expected one score "
                f"per ground operator of {task.name}, (1, {len(task.operators)})",
                hint="validate the module on the task it was written for",
            )

    def _output(self, observation: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            tensor = torch.as_tensor(np.asarray(observation, dtype=np.float32))[None]
            return self.module(tensor)[0].numpy().astype(np.float64)

    def act(
        self, observation: np.ndarray, info: dict, state: int, greedy: bool, rng: np.random.Generator
    ) -> Any:
        output = self._output(observation)
        allowed = np.flatnonzero(info["operator_mask"]) if self.masked else np.arange(len(output))
        if not len(allowed):
            allowed = np.arange(len(output))
        if greedy:
            return int(allowed[np.argmax(output[allowed])])
        logits = output[allowed] - output[allowed].max()
        p = np.exp(logits) / np.exp(logits).sum()
        return int(allowed[rng.choice(len(allowed), p=p)])

    def scores(self, observation: np.ndarray, info: dict, state: int) -> dict[int, Score] | None:
        return {op: float(v) for op, v in enumerate(self._output(observation))}


SB3_ALGORITHMS = ("DQN", "PPO", "A2C", "MaskablePPO")


def _sb3_algorithm(archive: zipfile.ZipFile, path: Path) -> str:
    """Which algorithm saved an SB3 archive, from its ``data`` member."""
    try:
        data = json.loads(archive.read("data"))
    except (KeyError, ValueError):
        raise InputFileError(
            "not a Stable-Baselines3 model: the archive has no readable 'data' member",
            location=Location(str(path)),
            hint="save the model with model.save(path)",
        ) from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if "maskable" in module:
        return "MaskablePPO"
    if "dqn" in module:
        return "DQN"
    return "PPO" if "clip_range" in data else "A2C"


def policy_file_kind(path: Path) -> str | None:
    """What a policy file holds, by its content: "sb3" (a Stable-Baselines3 model's archive),
    "torchscript" (a TorchScript module's), or None (a plan file, or no policy; a torch.save'd
    checkpoint is a zip archive too, but holds no code)."""
    if not path.is_file() or not zipfile.is_zipfile(path):
        return None
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    if "data" in names and "policy.pth" in names:
        return "sb3"
    if any(name.endswith("constants.pkl") for name in names) and any("/code/" in name for name in names):
        return "torchscript"
    return None


def decide(policy: Policy, env: gym.Env, state: int) -> tuple[Any, int | None, Mapping[int, Score] | None]:
    """The greedy decision of ``policy`` in ``state`` through ``env`` (:func:`policy_environment`):
    its action, the ground operator that names (None: none) and its score of each operator (None
    where it gives none). What hybrid view shows of a policy file, one state at a time."""
    observation, info = env.reset(options={"state": state})
    action = policy.act(observation, info, state, True, np.random.default_rng(0))
    groups: ActionGroups = env.unwrapped.groups
    operator = operator_of(action, groups, len(groups.operator_codes))
    return action, operator, policy.scores(observation, info, state)


def load_policy(path: str | Path, task: Task, run_loader: Callable | None = None) -> Policy:
    """The policy in a file, by its content: a Stable-Baselines3 ``.zip`` (:class:`SB3Policy`), a
    TorchScript module (:class:`TorchScriptPolicy`), a plan file (:class:`PlanPolicy`), or, with
    ``run_loader`` (a function of the folder returning its task and agent), a hybrid run folder."""
    p = Path(path)
    if not p.exists():
        raise InputFileError(
            "policy file not found",
            location=Location(str(p)),
            hint="give an SB3 .zip, a TorchScript file, a plan file or a hybrid run folder",
        )
    if p.is_dir():
        if not (p / "config.json").is_file():
            raise InputFileError(
                "policy path is a folder but not a hybrid run folder (no config.json)",
                location=Location(str(p)),
                hint="give a folder written by `hybrid train --out`, or a policy file",
            )
        if run_loader is None:
            raise UsageError(
                f"{p} is a hybrid run folder",
                hint="check it with `hybrid check --policy` or `hybrid check RUNDIR`",
            )
        run_task, agent = run_loader(p)
        if run_task.atom_names != task.atom_names or [op.name for op in run_task.operators] != [
            op.name for op in task.operators
        ]:
            raise InputFileError(
                f"the run in {p} was trained on {run_task.name}, whose atoms or operators differ from {task.name}'s",
                hint="check the run on its own task: `hybrid check RUNDIR`",
            )
        return AgentPolicy(agent, name=f"hybrid run {p}")
    kind = policy_file_kind(p)
    if kind == "sb3":
        with zipfile.ZipFile(p) as archive:
            return _load_sb3(p, task, _sb3_algorithm(archive, p))
    if kind == "torchscript":
        return _load_torchscript(p, task)
    if zipfile.is_zipfile(p):
        raise InputFileError(
            "a zip archive that is neither a Stable-Baselines3 model nor a TorchScript module",
            location=Location(str(p)),
            hint="torch.save'd weights are not a policy: save torch.jit.script(module) instead",
        )
    from hybrid.plans import read_plan

    steps = read_plan(p, task)
    return PlanPolicy(task, [step.operator for step in steps], name=f"plan {p}")


def _load_sb3(path: Path, task: Task, algorithm: str) -> SB3Policy:
    if algorithm == "MaskablePPO":
        from sb3_contrib import MaskablePPO as model_class
    else:
        import stable_baselines3

        model_class = getattr(stable_baselines3, algorithm)
    try:
        model = model_class.load(str(path), device="cpu")
    except Exception as error:  # SB3's own failure on a file the user gave
        raise InputFileError(
            f"cannot load the {algorithm} model: {_last_line(error)}", location=Location(str(path))
        ) from None
    return SB3Policy(model, task, name=f"{algorithm} {path.name}")


def _load_torchscript(path: Path, task: Task) -> TorchScriptPolicy:
    import torch

    try:
        module = torch.jit.load(str(path), map_location="cpu")
    except Exception as error:  # torch's own failure on a file the user gave
        raise InputFileError(
            f"cannot load the TorchScript module: {_last_line(error)}", location=Location(str(path))
        ) from None
    module.eval()
    return TorchScriptPolicy(module, task, name=f"TorchScript {path.name}")


# -- text ----------------------------------------------------------------------------------------
def render(result: Validation, failures: int = 3) -> str:
    """The result in words: the shares (with their intervals) and the first few failures."""
    where = f"{result.states:,} {'sampled' if result.sampled else 'reachable'} states"
    runs = f", {result.rollouts} rollouts each" if result.mode == "stochastic" else ""

    def figure(name: str, value: float | None, interval: tuple[float, float] | None) -> str:
        if value is None:
            return ""
        span = f" [{interval[0]:.1%}, {interval[1]:.1%}]" if interval else ""
        return f"{value:.1%}{span} {name}"

    parts = (
        []
        if result.optimal_only
        else [figure("reach the goal", result.reaches_goal, result.reaches_goal_interval)]
    )
    if result.unit_costs:
        parts.append(figure("optimally", result.cost_optimal, result.cost_optimal_interval))
    else:
        parts.append(figure("in the fewest steps", result.optimal, result.optimal_interval))
        parts.append(figure("at the optimal cost", result.cost_optimal, result.cost_optimal_interval))
    lines = [
        f"{result.policy} on {result.task}, {result.mode} over {where}{runs}: "
        + ", ".join(p for p in parts if p)
    ]
    if result.mode == "stochastic" or result.sampled:
        lines[0] += f" ({result.confidence:.0%} Wilson intervals)"
    if result.optimal_only:
        lines.append("  each rollout stopped at its first step off the optimal operators")
    if result.mean_excess_cost is not None and result.reaches_goal:
        extra = "extra steps" if result.unit_costs else "extra cost"
        lines.append(f"  {result.mean_excess_cost:.2f} {extra} on average where it reaches the goal")
    if result.failures_total:
        shown = min(failures, len(result.failures))
        noun = "failing rollout" if runs else "failing start state"
        failing = f"{result.failures_total:,} {noun}{'s' * (result.failures_total != 1)}"
        if shown == 0:
            lines.append(f"  {failing} (their first bad decisions are in --json)")
        elif shown == result.failures_total:
            lines.append(
                f"  {failing}; {'its' if shown == 1 else 'the'} first bad decision{'s' * (shown > 1)}:"
            )
        else:
            lines.append(f"  {failing}; the first bad decision of the first {shown}:")
    for failure in result.failures[:failures]:
        paid = "" if result.unit_costs else f" at cost {failure.cost}"
        optimum = (
            f"optimum {failure.optimal_cost}" if result.unit_costs else f"optimal cost {failure.optimal_cost}"
        )
        lines.append(
            f"  from {' '.join(failure.start)}: {failure.outcome} after {count(failure.steps, 'step')}{paid} ({optimum})"
        )
        decision = failure.decision
        if decision is None:
            continue
        chosen = decision.chosen or ("no action" if decision.action is None else f"action {decision.action}")
        flag = f" ({decision.invalid})" if decision.invalid not in (None, "no_action") else ""
        lines.append(f"    step {decision.step} in {' '.join(decision.state)}")
        lines.append(f"    chose {chosen}{flag}; optimal: {', '.join(decision.optimal) or 'none'}")
        if decision.scores:
            shown = ", ".join(f"{name} {value}" for name, value in decision.scores.items())
            lines.append(f"    {result.score}: {shown}")
    return "\n".join(lines)


# -- the command ---------------------------------------------------------------------------------
def check_command(args: argparse.Namespace, run_loader: Callable | None = None) -> int:
    """``hybrid check --policy FILE DOMAIN [PROBLEM] [--objective NAME] [--rollouts N] [--json]``:
    the policy in FILE against the optimum, with the comparator's verdict on its plan from the
    initial state. ``run_loader``: a function of a run folder giving (its task, its agent). The
    exit code: 12 when a rollout from the initial state misses the goal, 15 when the check fails
    (``--require``), else 0."""
    from hybrid.compare import compare
    from hybrid.compare import render as render_verdict
    from hybrid.objectives import task_named

    if args.run is None:
        raise UsageError(
            "--policy needs a DOMAIN (and a PROBLEM or --objective)", hint="see `hybrid check --help`"
        )
    task, _ = task_named(args.run, args.problem, args.objective)
    policy = load_policy(args.policy, task, run_loader)
    result = check_policy(
        task,
        policy,
        rollouts=args.rollouts,
        max_steps=args.max_steps,
        sample=args.check_sample if args.check_sample is not None else 1_000,
        seed=args.seed,
    )
    verdict = compare(task, [task.operator(name) for name in result.initial_plan])
    if args.json:
        data = {
            "task": task.name,
            "plan": list(result.initial_plan),
            "verdict": verdict.to_dict(),
            "policy_check": result.to_dict(),
        }
        print(json.dumps(data, indent=2))
    else:
        print(f"{task.name}: {policy.name}, its plan from the initial state")
        print(render_verdict(verdict))
        print(render(result))
    if result.initial_reaches_goal < 1.0:
        return PLAN_NOT_VALID
    return 0 if result.passed(args.require) else POLICY_CHECK_FAILED
