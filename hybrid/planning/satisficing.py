"""Satisficing search: a plan fast where an optimal one is out of reach, then better ones.

* ``gbfs``: greedy best-first search with h_FF and preferred operators, lazy (a state is evaluated
  when it is taken from the open list, its successors queued under its parent's estimate) with two
  open lists, all successors and preferred ones, taken in turn, and the preferred list favoured for
  ``boost`` picks after each new best estimate, as LAMA's first iteration searches (Richter and
  Westphal 2010); ties go to the state queued last, so that a plateau (h_FF flat over many steps,
  as where fridges' screws must come off and on again) is crossed depth first instead of
  breadth first;
* ``wastar``: weighted A*, f = g + w h (``weight``, default 3; ``heuristic`` "ff" or an admissible
  one of :data:`~hybrid.planning.heuristics.HEURISTICS`), eager, with reopening;
* ``anytime``: gbfs, then weighted A* with weights 5, 3 and 2 pruned by the best plan's cost,
  then A* with LM-cut, each on the time that is left: it keeps the cheapest plan found, and it is
  proven optimal when a bounded weighted A* runs out of states (no cheaper plan exists) or the last
  A* finishes.

Every plan found is shortened before it is returned (:func:`shorten`: cycles cut, then action
elimination). Every plan is marked ``optimal`` only when an admissible search proved it (anytime's final A*);
the searches run on the relevant projection of the task as the optimal ones do
(:mod:`hybrid.planning.relevance`), with the same limits and the same time-limit alarm.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import replace

from hybrid.errors import UsageError
from hybrid.model.task import Task
from hybrid.planning.heuristics import HEURISTICS
from hybrid.planning.planner import (
    Limits,
    PlanResult,
    Status,
    TimeUp,
    _extract,
    _projected,
    astar,
    reporting,
)
from hybrid.planning.relaxed_plan import RelaxedPlanHeuristic
from hybrid.sim import simulator_of
from hybrid.text import count

INF = math.inf
NO_RELAXED_PLAN = "the initial state has no relaxed plan"
ANYTIME_WEIGHTS = (5, 3, 2)  # then A* with LM-cut, the better prover


def _bits(mask: int):
    while mask:
        low = mask & -mask
        mask ^= low
        yield low.bit_length() - 1


def shorten(task: Task, plan: tuple[int, ...], start: int | None = None) -> tuple[int, ...]:
    """The plan with its detours taken out, still valid and still reaching the goal: first every
    cycle (a state visited twice: the steps between go), then action elimination (Nakhost and
    Müller 2010): try leaving out each step in turn together with the later steps that stop
    applying without it, and keep the shorter plan when the goal is still reached. Its cost never
    grows (action costs are non-negative)."""
    sim = simulator_of(task)
    state = task.initial_state if start is None else start
    states, kept = [state], []
    seen = {state: 0}
    for op in plan:
        state = sim.successor(state, op)
        if state in seen:  # a cycle: back to where the plan was after seen[state] steps
            cut = seen[state]
            for dropped in states[cut + 1 :]:
                del seen[dropped]
            states, kept = states[: cut + 1], kept[:cut]
            continue
        seen[state] = len(states)
        states.append(state)
        kept.append(op)
    plan = tuple(kept)
    operators = task.operators
    i, before = 0, task.initial_state if start is None else start  # the state before step i
    while i < len(plan):
        state, remaining = before, []
        for op in plan[i + 1 :]:  # step i left out, and what stops applying without it
            if operators[op].applicable(state):
                state = sim.successor(state, op)
                remaining.append(op)
        if task.goal_reached(state):
            plan = plan[:i] + tuple(remaining)
        else:
            before = sim.successor(before, plan[i])
            i += 1
    return plan


def _solved(
    task: Task,
    start: int | None,
    planner: str,
    found: tuple[int, ...],
    expanded: int,
    generated: int,
    began: float,
    evaluations: int,
    clock: Callable[[], float],
) -> PlanResult:
    """A satisficing search's plan, shortened (:func:`shorten`), with what it found in its stats."""
    plan = shorten(task, found, start)
    stats = {"evaluations": evaluations, **({"found_length": len(found)} if len(plan) < len(found) else {})}
    return PlanResult(Status.SOLVED, planner, plan, False, expanded, generated, clock() - began, stats=stats)


def _limit_result(planner: str, expanded: int, generated: int, seconds: float, stats: dict) -> PlanResult:
    return PlanResult(
        Status.LIMIT,
        planner,
        expanded=expanded,
        generated=generated,
        seconds=seconds,
        message=f"stopped after {count(expanded, 'expansion')} and {seconds:.2f} s (limit)",
        stats=stats,
    )


def _gbfs(task: Task, limits: Limits = Limits(), start: int | None = None, boost: int = 1000) -> PlanResult:
    """Lazy greedy best-first search with h_FF and preferred operators (see the module docstring)."""
    began = limits.clock()
    planner = "gbfs(ff)"
    sim = simulator_of(task)
    h = RelaxedPlanHeuristic(task)
    goal = task.goal_reached
    initial = task.initial_state if start is None else start
    node_limit = limits.nodes if limits.nodes is not None else INF
    deadline = began + limits.seconds if limits.seconds is not None else INF
    parents: dict[int, tuple[int, int] | None] = {initial: None}
    if goal(initial):
        return PlanResult(Status.SOLVED, planner, (), False, 0, 1, limits.clock() - began)
    estimate, preferred = h(initial)
    evaluations = 1
    if estimate == INF:
        return PlanResult.unsolvable(planner, 0, 1, limits.clock() - began, NO_RELAXED_PLAN)
    lists: tuple[list, list] = ([], [])  # all successors, preferred ones: (h of parent, order, parent, op)
    picks = [0, 0]  # how often each list was taken from; the smaller goes next
    order = 0
    best = estimate
    expanded = 0

    def queue(state: int, value: float, preferred_ops: list[int]) -> None:
        nonlocal order
        mask = sim.applicable_mask(state)
        helpful = 0
        for op in preferred_ops:
            helpful |= 1 << op
        helpful &= mask
        for op in _bits(mask):
            order += 1
            heapq.heappush(lists[0], (value, -order, state, op))
            if helpful >> op & 1:
                heapq.heappush(lists[1], (value, -order, state, op))

    queue(initial, estimate, preferred)

    def stopped() -> PlanResult:
        return _limit_result(
            planner, expanded, len(parents), limits.clock() - began, {"evaluations": evaluations}
        )

    with reporting(stopped):  # an alarm stopping the search takes its figures so far
        expanded = 1
        while lists[0] or lists[1]:
            side = 1 if lists[1] and (not lists[0] or picks[1] <= picks[0]) else 0
            picks[side] += 1
            _, _, parent, op = heapq.heappop(lists[side])
            state = sim.successor(parent, op)
            if state in parents:
                continue
            parents[state] = (parent, op)
            if goal(state):
                return _solved(
                    task,
                    start,
                    planner,
                    _extract(parents, state),
                    expanded,
                    len(parents),
                    began,
                    evaluations,
                    limits.clock,
                )
            if expanded >= node_limit or limits.clock() > deadline:
                return stopped()
            estimate, preferred = h(state)
            evaluations += 1
            if estimate == INF:
                continue  # a relaxed dead end: no plan from here
            if estimate < best:
                best = estimate
                picks[1] -= boost  # progress: favour the preferred successors for a while
            expanded += 1
            queue(state, estimate, preferred)
        return PlanResult.unsolvable(
            planner,
            expanded,
            len(parents),
            limits.clock() - began,
            "every reachable state with a relaxed plan was expanded; none satisfies the goal",
            {"evaluations": evaluations},
        )


def _estimator(task: Task, heuristic: str) -> Callable[[int], float]:
    if heuristic == "ff":
        return RelaxedPlanHeuristic(task).value
    if heuristic not in HEURISTICS:
        raise UsageError(
            f"unknown heuristic {heuristic!r} for weighted A*",
            hint=f"choose ff or one of {', '.join(HEURISTICS)}",
        )
    return HEURISTICS[heuristic](task)


def _wastar(
    task: Task,
    limits: Limits = Limits(),
    start: int | None = None,
    weight: float = 3.0,
    heuristic: str = "ff",
    bound: float = INF,
) -> PlanResult:
    """Weighted A* (f = g + ``weight`` h), eager, reopening states reached more cheaply; states
    reached at a cost of ``bound`` or more (a plan's cost known already) are pruned, so a search
    that runs out of states proves that no plan is cheaper than ``bound`` (UNSOLVABLE, with the bound
    in its stats)."""
    if weight < 1:
        raise UsageError(f"weight must be at least 1, got {weight}")
    began = limits.clock()
    planner = f"wastar({heuristic}, w={weight:g})"
    sim = simulator_of(task)
    h = _estimator(task, heuristic)
    goal = task.goal_reached
    costs = [op.cost for op in task.operators]
    initial = task.initial_state if start is None else start
    node_limit = limits.nodes if limits.nodes is not None else INF
    deadline = began + limits.seconds if limits.seconds is not None else INF
    best_g: dict[int, int] = {initial: 0}
    parents: dict[int, tuple[int, int] | None] = {initial: None}
    h_value = {initial: h(initial)}
    if h_value[initial] == INF:
        return PlanResult.unsolvable(planner, 0, 1, limits.clock() - began, NO_RELAXED_PLAN)

    heap = [(weight * h_value[initial], h_value[initial], 0, initial)]
    order = expanded = 0

    def stopped() -> PlanResult:
        return _limit_result(
            planner, expanded, len(best_g), limits.clock() - began, {"evaluations": len(h_value)}
        )

    with reporting(stopped):  # an alarm stopping the search takes its figures so far
        while heap:
            _, _, _, state = heapq.heappop(heap)
            g = best_g[state]
            if goal(state):
                return _solved(
                    task,
                    start,
                    planner,
                    _extract(parents, state),
                    expanded,
                    len(best_g),
                    began,
                    len(h_value),
                    limits.clock,
                )
            if expanded >= node_limit or limits.clock() > deadline:
                return stopped()
            expanded += 1
            for op in _bits(sim.applicable_mask(state)):
                child = sim.successor(state, op)
                child_g = g + costs[op]
                if child_g >= best_g.get(child, INF):
                    continue
                estimate = h_value.get(child)
                if estimate is None:
                    estimate = h_value[child] = h(child)
                if estimate == INF or child_g >= bound:
                    continue
                best_g[child] = child_g
                parents[child] = (state, op)
                order += 1
                heapq.heappush(heap, (child_g + weight * estimate, estimate, order, child))
        return PlanResult.unsolvable(
            planner,
            expanded,
            len(best_g),
            limits.clock() - began,
            "every reachable state with a relaxed plan was expanded; none satisfies the goal"
            if bound == INF
            else f"no plan costs less than {bound:g}",
            {"evaluations": len(h_value), **({"bound": bound} if bound != INF else {})},
        )


def _anytime(task: Task, limits: Limits = Limits(), start: int | None = None) -> PlanResult:
    """gbfs, then weighted A* with falling weights under the best cost, then A* (LM-cut) to prove
    the last plan optimal, each on the time left; the cheapest plan found (see the module docstring)."""
    began = limits.clock()
    deadline = began + limits.seconds if limits.seconds is not None else INF
    best: PlanResult | None = None
    improvements: list[dict] = []
    passes: list[tuple[str, Callable[[Limits], PlanResult]]] = [("gbfs", lambda lim: _gbfs(task, lim, start))]
    for weight in ANYTIME_WEIGHTS:
        passes.append(
            (
                f"wastar w={weight}",
                lambda lim, w=weight: _wastar(
                    task, lim, start, weight=w, bound=INF if best is None else best.cost
                ),
            )
        )
    passes.append(("astar", lambda lim: astar(task, lim, start=start, prune=False)))
    finished = ""
    expanded = 0

    def outcome() -> PlanResult:  # the cheapest plan so far, or none within the limit
        seconds = limits.clock() - began
        stats = {"improvements": improvements, **({"proven_by": finished} if finished else {})}
        if best is None:
            return PlanResult(
                Status.LIMIT,
                "anytime",
                expanded=expanded,
                seconds=seconds,
                message="no plan within the limit",
                stats=stats,
            )
        message = (
            "proven optimal"
            if best.optimal
            else "the cheapest plan found within the limit (not proven optimal)"
        )
        return PlanResult(
            Status.SOLVED,
            "anytime",
            best.plan,
            best.optimal,
            expanded=expanded,
            seconds=seconds,
            message=message,
            stats=stats,
        )

    for name, search in passes:
        left = None if deadline == INF else deadline - limits.clock()
        if left is not None and left <= 0:
            break
        try:
            result = search(replace(limits, seconds=left))
        except TimeUp as rang:  # anytime's own alarm or a caller's: the wrapper that armed it decides
            if rang.progress is not None:  # the interrupted pass's expansions
                expanded += rang.progress.expanded or 0
            rang.progress = outcome()
            raise
        expanded += result.expanded or 0
        if result.status is Status.UNSOLVABLE:
            if best is None:
                return PlanResult.unsolvable(
                    "anytime",
                    result.expanded,
                    result.generated,
                    limits.clock() - began,
                    result.message,
                )
            best = PlanResult(Status.SOLVED, "anytime", best.plan, True, cost=best.cost)
            finished = name  # a search under the best cost ran out of states: none is cheaper
            break
        if result.plan is not None:
            cost = task.plan_cost(result.plan)
            if best is None or cost < best.cost:
                improvements.append(
                    {"search": name, "cost": cost, "seconds": round(limits.clock() - began, 3)}
                )
                best = PlanResult(Status.SOLVED, "anytime", result.plan, result.optimal, cost=cost)
            if result.optimal:
                best = PlanResult(Status.SOLVED, "anytime", best.plan, True, cost=best.cost)
                finished = name
                break
    return outcome()


gbfs = _projected(_gbfs, lambda task, options: "gbfs(ff)")
wastar = _projected(
    _wastar,
    lambda task, options: f"wastar({options.get('heuristic', 'ff')}, w={options.get('weight', 3.0):g})",
)
anytime = _projected(_anytime, lambda task, options: "anytime")

SATISFICING: dict[str, Callable[..., PlanResult]] = {"gbfs": gbfs, "wastar": wastar, "anytime": anytime}
