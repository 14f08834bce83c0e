"""The policy check: the greedy policy from every reachable state, against the exact distances.

A learned plan from the initial state says little about the policy elsewhere. This check runs the
greedy policy from every reachable state from which the goal can be reached (or from a seeded
sample of them where the task has more than ``max_states``) and reports the share that reaches the
goal, the share that reaches it in the optimal number of steps, and the mean excess length over
the optimum. Which states, and their distances, is :func:`hybrid.validate.start_states`' rule (the
one every policy check uses): exact distances from :mod:`hybrid.planning.exact` (breadth-first
over the whole state graph) or, for sampled states, hybrid's compiled A*
(:class:`hybrid.validate.PlannerSearch`). A greedy policy is
deterministic: a state visited twice is a cycle, and the rollout fails there.

A run needs the same start states several times: the optimal-policy stop rule's check, the
``reachable`` training starts, the demonstrations (:mod:`hybrid.learn.demos`), the check at the
end of ``hybrid train`` and the benchmarks'. :func:`start_states` finds them once per task, state
limit and seed in a process and hands a smaller sample the prefix of a larger one
(:meth:`hybrid.validate.Starts.first`), so no state is searched twice. A pool holds its task
(its distances search from it), so the cache holds the tasks of its last ``KEPT_TASKS`` pools
outright, by identity, and forgets the least recently asked one beyond them: no weak reference,
whose callback would run while the interpreter tears the module down at exit.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from hybrid.model.encode import state_to_vector
from hybrid.model.task import Task
from hybrid.sim import simulator_of
from hybrid.validate import Starts
from hybrid.validate import start_states as find_start_states


@dataclass
class PolicyCheck:
    states: int  # start states checked (goal reachable, goal not already true)
    sampled: bool  # True: a seeded sample, not every reachable state
    reaches_goal: float  # share of start states from which the policy reaches the goal
    optimal: float  # share from which it does so in the optimal number of steps
    mean_excess: float | None  # mean (steps - optimal steps) over the rollouts that reach the goal
    dead_ends: int  # reachable states from which no plan reaches the goal (not checked)
    failures: list[dict] = field(default_factory=list)  # a few start states where the policy fails

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class StartStates:
    """The states a policy is checked from, with their optimal lengths to the goal, as lists: a
    view of :class:`hybrid.validate.Starts` (``pool``)."""

    states: list[int]
    distances: list[int]
    sampled: bool  # True: a seeded sample, not every reachable state
    dead_ends: int  # reachable states from which no plan reaches the goal (left out)
    # sampled only: the planner's optimal plan from each state (demonstrations reuse them)
    plans: list[list[int]] | None = None
    pool: Starts | None = None

    @classmethod
    def of(cls, pool: Starts) -> StartStates:
        """The lists of ``pool``: a sampled state's length is its optimal plan's (where action
        costs leave the shortest length unknown, the cost-optimal plan's)."""
        lengths = pool.distances
        plans = pool.plans
        distances = [
            length if (length := lengths.length(s)) is not None else len(plans[i])
            for i, s in enumerate(pool.states)
        ]
        return cls(
            list(pool.states),
            distances,
            pool.sampled,
            pool.dead_ends,
            [list(plan) for plan in plans] if plans is not None else None,
            pool,
        )

    def subset(self, keep: Callable[[int], bool]) -> StartStates:
        """The start states ``keep`` accepts (the same distances and dead ends)."""
        kept = [i for i, state in enumerate(self.states) if keep(state)]
        return StartStates(
            [self.states[i] for i in kept],
            [self.distances[i] for i in kept],
            self.sampled,
            self.dead_ends,
            [self.plans[i] for i in kept] if self.plans is not None else None,
            self.pool.subset(keep) if self.pool is not None else None,
        )


def needs_start_states(config) -> bool:
    """Whether a run of ``config`` (a TrainConfig) reads the policy check's start states before it
    trains: its ``reachable`` training starts or its optimal-policy stop rule."""
    return config.starts == "reachable" or config.stop == "optimal-policy"


KEPT_TASKS = 8  # the tasks whose start states a process keeps (a benchmark worker trains many in turn)
# id(task) -> (the task itself, {(max_states, seed): (sample, Starts)}), least recently asked first;
# holding the task keeps its id from being reused by another task while the entry lives
_FOUND: OrderedDict[int, tuple[Task, dict[tuple[int, int], tuple[int, Starts]]]] = OrderedDict()


def start_states(
    task: Task, max_states: int = 20_000, sample: int = 1_000, seed: int = 0, progress: bool = False
) -> StartStates:
    """Every reachable state from which the goal can be reached and does not hold yet, with its
    exact distance; on a task with more than ``max_states`` states, a seeded sample of ``sample``
    states at the ends of random walks, with the planner's distances and plans
    (:func:`hybrid.validate.start_states`, its default search; found once per process, see
    the module docstring; ``progress``: a bar over the sampled states' searches)."""
    key = id(task)
    entry = _FOUND.get(key)
    if entry is None:
        entry = _FOUND[key] = (task, {})
        while len(_FOUND) > KEPT_TASKS:
            _FOUND.popitem(last=False)
    _FOUND.move_to_end(key)
    known = entry[1].get((max_states, seed))
    if known is not None and (not known[1].sampled or sample <= known[0]):
        return StartStates.of(known[1].first(sample))
    pool = find_start_states(task, max_states, sample, seed, progress=progress)
    entry[1][(max_states, seed)] = (sample, pool)
    return StartStates.of(pool)


class PolicyChecker:
    """The start states and their distances, found once; calling it checks an agent's policy."""

    def __init__(
        self,
        task: Task,
        max_steps: int = 500,
        max_states: int = 20_000,
        sample: int = 1_000,
        seed: int = 0,
        found: StartStates | None = None,
        progress: bool = False,
    ):
        """``found``: start states already found (by :func:`start_states` with these arguments)."""
        self.task = task
        self.max_steps = max_steps
        if found is None:
            found = start_states(task, max_states, sample, seed, progress)
        self.starts, self.distances, self.sampled, self.dead = (
            found.states,
            found.distances,
            found.sampled,
            found.dead_ends,
        )

    def __call__(self, agent) -> PolicyCheck:
        return _check(self.task, agent, self.max_steps, self.starts, self.distances, self.sampled, self.dead)


def stop_rule_checker(task: Task, config, found: StartStates | None = None) -> PolicyChecker | None:
    """The checker of the optimal-policy stop rule for a run of ``config`` (a TrainConfig), with
    the run's sample and seed; None for the other stop rules."""
    if config.stop != "optimal-policy":
        return None
    return PolicyChecker(
        task, max_steps=config.max_episode_steps, sample=config.check_sample, seed=config.seed, found=found
    )


def check_policy(
    task: Task,
    agent,
    max_steps: int = 500,
    max_states: int = 20_000,
    sample: int = 1_000,
    seed: int = 0,
    progress: bool = False,
) -> PolicyCheck:
    """Run ``agent``'s greedy policy from every reachable start state (see the module docstring)."""
    return PolicyChecker(task, max_steps, max_states, sample, seed, progress=progress)(agent)


def _check(task: Task, agent, max_steps: int, starts, distances, sampled: bool, dead: int) -> PolicyCheck:
    sim = simulator_of(task)
    n_atoms = len(task.atoms)
    chooser = agent.chooser
    current = list(starts)
    visited = [{s} for s in starts]
    steps = [0] * len(starts)
    outcome: list[str | None] = [None] * len(starts)  # "goal", "cycle", "cap"
    active = list(range(len(starts)))
    while active:
        inputs = np.stack([agent.encoder(state_to_vector(current[i], n_atoms)) for i in active])
        q = agent.q_values(inputs)
        still = []
        for row, i in enumerate(active):
            state = current[i]
            mask = None
            if chooser.mask == "applicable":
                mask = state_to_vector(sim.applicable_mask(state), len(task.operators)).astype(bool)
            action = chooser.greedy(q[row], chooser.allowed(mask))
            operator = agent.groups.decode(action)
            steps[i] += 1
            if operator is not None and task.operators[operator].applicable(state):
                state = sim.successor(state, operator)
            current[i] = state
            if task.goal_reached(state):
                outcome[i] = "goal"
            elif state in visited[i]:
                outcome[i] = "cycle"
            elif steps[i] >= max_steps:
                outcome[i] = "cap"
            else:
                visited[i].add(state)
                still.append(i)
        active = still
    reached = [i for i, o in enumerate(outcome) if o == "goal"]
    optimal = [i for i in reached if steps[i] == distances[i]]
    excess = [steps[i] - distances[i] for i in reached]
    failures = [
        {"state": task.describe(starts[i]), "optimal_length": distances[i], "outcome": outcome[i]}
        for i, o in enumerate(outcome)
        if o != "goal"
    ][:5]
    n = len(starts)
    return PolicyCheck(
        states=n,
        sampled=sampled,
        reaches_goal=len(reached) / n if n else 0.0,
        optimal=len(optimal) / n if n else 0.0,
        mean_excess=float(np.mean(excess)) if excess else None,
        dead_ends=dead,
        failures=failures,
    )
