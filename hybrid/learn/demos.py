"""Demonstrations: the planner's optimal plans as transitions in the replay memory (hybrid's option).

Q-learning learns the way to a goal only after it has seen the goal. Where a random walk rarely
finds it (make-ramen-paper: none of 200 factored random walks of 500 steps, docs/learning.md),
epsilon-greedy exploration may never see it. ``TrainConfig.demonstrations = N`` steps N optimal
plans through the environment before the first update and puts their transitions into the replay
memory: the planner's plan from the initial state first, then plans from start states drawn
without replacement (seeded) from the policy check's start states. On a task too large to
enumerate, those are the first N of the check's seeded sample (what a sample of N would be), with
the optimal plans the check's searches found: the demonstrations take the run's start states
and their distances from :func:`hybrid.learn.check.start_states`, which finds them once per
process, and search no state the check has searched. On an enumerated task the plans are A*'s
from each drawn start state, kept in the pool's :class:`hybrid.validate.Distances` (``plans``), so
that a second call for the run's task and seed in the process (the benchmark's count of the
demonstrated states) searches none of them again (casino's problem1: about 0.56 s of CPU an A*
search, 280 s for 500 demonstrations). The transitions are ordinary ones, with the
environment's rewards, and age out of the memory like any other.

Two more of DQfD's (Hester et al. 2018) ideas are options: ``demo_batch = M`` keeps the
demonstrations apart for the whole run as well (:func:`kept_demonstrations`) and adds M of them,
drawn uniformly, to every update's batch, so they never thin out among the agent's own transitions;
``margin = w`` adds DQfD's large-margin loss on those M (hybrid.learn.targets.margin_loss), which
pushes the demonstrated value of each group above the others. DQfD's pre-training phase, n-step
returns and L2 term are not taken over.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hybrid.model.task import Task

if TYPE_CHECKING:
    from hybrid.learn.check import StartStates


def demonstration_plans(
    task: Task,
    count: int,
    seed: int = 0,
    starts: StartStates | None = None,
    reference: list[int] | None = None,
) -> list[tuple[int, list[int]]]:
    """Up to ``count`` (start state, optimal operator sequence) pairs, the initial state's first.
    ``starts``: the run's start states (:func:`hybrid.learn.check.start_states` with its seed;
    found, or taken from its process's earlier call, when None). ``reference``: the optimal plan
    from the initial state when the caller has it (the engine's reference; [] for none), else
    the planner is asked."""
    from hybrid.learn.check import StartStates, start_states
    from hybrid.registry import plan

    if count < 1:
        return []
    out = []
    if reference is None:
        reference = plan(task, "astar").plan
    if reference:
        out.append((task.initial_state, list(reference)))
    if count > len(out):
        # on a task too large to enumerate, no more start states than the plans asked for
        found = start_states(task, sample=count, seed=seed) if starts is None else starts
        if found.sampled and found.pool is not None:
            found = StartStates.of(found.pool.first(count))
        # the pool's A* plans (a sampled pool's from its searches; an enumerated one's from earlier
        # demonstrations of this process: the pool is found once, and the plans are kept in it)
        known = found.pool.distances.plans if found.pool is not None else {}
        if found.pool is None and found.plans is not None:
            known = dict(zip(found.states, map(tuple, found.plans), strict=True))
        pool = [s for s in found.states if s != task.initial_state]
        picks = np.random.default_rng(seed).permutation(len(pool))[: count - len(out)]
        for index in picks:
            start = pool[int(index)]
            steps = known.get(start)
            if steps is None:
                steps = plan(task, "astar", start=start).plan
                if steps:
                    known[start] = tuple(steps)
            if steps:
                out.append((start, list(steps)))
    return out


def demonstrated_transitions(env, plans: list[tuple[int, list[int]]]) -> list[tuple]:
    """Each plan stepped through ``env``: (state, action, reward, next state, terminated) per step,
    the states as the task's int bitmasks."""
    out = []
    for start, operators in plans:
        env.reset(options={"state": start})
        for operator in operators:
            state = env.state
            action = env.groups.encode(operator)
            _, reward, terminated, _, _ = env.step(action)
            out.append((state, action, reward, env.state, terminated))
    return out


def add_demonstrations(memory, env, agent, plans: list[tuple[int, list[int]]]) -> int:
    """Step each plan through ``env`` and add its transitions to ``memory``; how many were added."""
    from hybrid.model.encode import state_to_vector

    transitions = demonstrated_transitions(env, plans)
    for state, action, reward, following, terminated in transitions:
        memory.add(
            agent.encoder(state_to_vector(state, env.n_atoms)),
            action,
            agent.chooser.used(action),
            reward,
            agent.encoder(state_to_vector(following, env.n_atoms)),
            terminated,
        )
    return len(transitions)


def kept_demonstrations(env, agent, plans: list[tuple[int, list[int]]]):
    """A uniform memory holding exactly the plans' transitions (what ``demo_batch`` draws from);
    None when the plans have no step (a goal the planner found unreachable, or holding already)."""
    from hybrid.learn.memory import UniformReplay

    steps = sum(len(operators) for _, operators in plans)
    if not steps:
        return None
    memory = UniformReplay(steps, agent.encoder.size, len(agent.chooser.sizes))
    add_demonstrations(memory, env, agent, plans)
    return memory
