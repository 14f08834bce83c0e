"""The learned value as a search heuristic: greedy best-first search guided by a general policy's V.

``gbfs-learned`` in :mod:`hybrid.registry` (``hybrid plan --planner gbfs-learned --model RUNDIR``).
Eager GBFS: the state of least V is expanded next (ties: the one queued first), all its successors
evaluated by the network in one batch, duplicates dropped. The batch goes through the network's
numpy copy (:class:`~hybrid.general.frozen.FrozenNetwork`, equal to torch's within float32
rounding): on one expansion's few dozen small graphs numpy's per-call cost is below torch's. Not
optimal; the plan is shortened as the other satisficing plans are
(:func:`hybrid.planning.satisficing.shorten`).
"""

from __future__ import annotations

import heapq
import math
from pathlib import Path

import numpy as np

from hybrid.errors import UsageError
from hybrid.general.frozen import FrozenNetwork
from hybrid.general.policy import GeneralPolicy, rounds_for
from hybrid.model.task import Task, set_bits
from hybrid.planning.planner import Limits, PlanResult, Status, _extract
from hybrid.planning.satisficing import shorten
from hybrid.sim import simulator_of

PLANNER = "gbfs-learned"


def gbfs_learned(
    task: Task,
    limits: Limits = Limits(),
    model: str | Path | GeneralPolicy | None = None,
    start: int | None = None,
) -> PlanResult:
    """GBFS on ``task`` guided by ``model`` (a run folder or a loaded :class:`GeneralPolicy`)."""
    if model is None:
        raise UsageError(
            "--planner gbfs-learned needs the trained policy",
            hint="give --model RUNDIR (hybrid train --policy relational --out RUNDIR)",
        )
    policy = model if isinstance(model, GeneralPolicy) else GeneralPolicy.load(model)
    graphs = policy.graphs(task, task.source.get("problem", task.name))
    # an ensemble's value is its members' mean (hybrid.general.policy.PolicyEnsemble), each
    # member's network run with its own rounds
    networks = []
    for member in getattr(policy, "members", [policy]):
        network = member.network
        frozen = network if isinstance(network, FrozenNetwork) else FrozenNetwork.of(network)
        networks.append((frozen, rounds_for(member.rounds, frozen.layers, task)))

    def values(states: list[int]):
        batch = [(graphs, state) for state in states]
        return np.mean([network.values(batch, rounds) for network, rounds in networks], axis=0)

    began = limits.clock()
    sim = simulator_of(task)
    initial = task.initial_state if start is None else start
    node_limit = limits.nodes if limits.nodes is not None else math.inf
    deadline = began + limits.seconds if limits.seconds is not None else math.inf
    parents: dict[int, tuple[int, int] | None] = {initial: None}
    if task.goal_reached(initial):
        return PlanResult(Status.SOLVED, PLANNER, (), False, 0, 1, limits.clock() - began)
    heap = [(float(values([initial])[0]), 0, initial)]
    order, expanded, evaluations = 0, 0, 1
    while heap:
        if expanded >= node_limit or limits.clock() > deadline:
            return PlanResult(
                Status.LIMIT, PLANNER, None, False, expanded, len(parents), limits.clock() - began,
                "stopped at the limit", {"evaluations": evaluations},
            )  # fmt: skip
        _, _, state = heapq.heappop(heap)
        expanded += 1
        children = []
        for op in set_bits(sim.applicable_mask(state)):
            child = sim.successor(state, op)
            if child in parents:
                continue
            parents[child] = (state, op)
            if task.goal_reached(child):
                plan = shorten(task, _extract(parents, child), start)
                return PlanResult(
                    Status.SOLVED, PLANNER, plan, False, expanded, len(parents), limits.clock() - began,
                    "", {"evaluations": evaluations}, cost=task.plan_cost(plan),
                )  # fmt: skip
            children.append(child)
        if children:
            evaluations += len(children)
            for child, value in zip(children, values(children), strict=True):
                order += 1
                heapq.heappush(heap, (float(value), order, child))
    return PlanResult(
        Status.UNSOLVABLE, PLANNER, None, False, expanded, len(parents), limits.clock() - began,
        "every reachable state was expanded; none satisfies the goal", {"evaluations": evaluations},
    )  # fmt: skip
