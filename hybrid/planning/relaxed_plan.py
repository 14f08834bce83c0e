"""The FF heuristic (Hoffmann and Nebel, 2001) and its preferred operators, for satisficing search.

On the same delete relaxation as hmax and LM-cut (:class:`~hybrid.planning.heuristics.RelaxedTask`:
negative literals as atoms of their own, conditional effects as relaxed actions, the goal as an
artificial atom): h_add picks each atom's cheapest achiever (its best supporter) by action cost, a
relaxed plan is read back from the goal through the best supporters, and h_FF is the cost of the
operators in it, each counted once. The relaxed plan's operators that apply in the state are its
preferred operators (helpful actions): the searches of :mod:`hybrid.planning.satisficing` try them
first. h_FF is not admissible; its plans are not proven optimal.
"""

from __future__ import annotations

import heapq
import math

from hybrid.model.task import Task
from hybrid.planning.heuristics import RelaxedTask

INF = math.inf


class RelaxedPlanHeuristic:
    """``h(state) -> (h_FF, preferred operators)``; INF and no operators for a relaxed dead end."""

    def __init__(self, task: Task):
        relaxed = RelaxedTask(task)
        self._relaxed = relaxed
        operator_of = [0] * relaxed.n_actions  # relaxed action -> its operator (-1: a goal clause, an axiom)
        for action in range(relaxed.n_actions):
            operator_of[action] = -1
        for operator, actions in enumerate(relaxed.operator_actions):
            for action in actions:
                operator_of[action] = operator
        self._operator_of = operator_of
        self._action_cost = [relaxed.budget[relaxed.owner[a]] for a in range(relaxed.n_actions)]
        self._operator_cost = [op.cost for op in task.operators]

    def __call__(self, state: int) -> tuple[float, list[int]]:
        found = self.relaxed_plan(state)
        if found is None:
            return INF, []
        in_plan, preferred = found
        operator_cost = self._operator_cost
        return float(sum(operator_cost[o] for o in in_plan)), preferred

    def relaxed_plan(self, state: int) -> tuple[set[int], list[int]] | None:
        """The operators of the relaxed plan from ``state`` and those of them that apply there
        (the preferred ones); None for a relaxed dead end."""
        relaxed = self._relaxed
        pre, add, consumers = relaxed.pre, relaxed.add, relaxed.consumers
        action_cost, operator_of = self._action_cost, self._operator_of
        cost = [INF] * (relaxed.n_atoms + 2)
        supporter = [-1] * (relaxed.n_atoms + 2)
        remaining = list(relaxed.pre_count)
        summed = [0.0] * relaxed.n_actions  # the sum of an action's preconditions' h_add
        reached = relaxed.state_atoms(state)
        true_now = set(reached)
        heap: list[tuple[float, int]] = []
        for p in reached:
            cost[p] = 0
            heap.append((0, p))
        goal = relaxed.goal_atom
        while heap:
            value, p = heapq.heappop(heap)
            if value > cost[p]:
                continue
            if p == goal:
                break
            for a in consumers[p]:
                summed[a] += value
                remaining[a] -= 1
                if remaining[a]:
                    continue
                reach = summed[a] + action_cost[a]
                for q in add[a]:
                    if reach < cost[q]:
                        cost[q] = reach
                        supporter[q] = a
                        heapq.heappush(heap, (reach, q))
        if cost[goal] == INF:
            return None
        # the relaxed plan: best supporters back from the goal, each operator once
        in_plan: set[int] = set()
        preferred: list[int] = []
        needed = [goal]
        seen = {goal}
        while needed:
            q = needed.pop()
            a = supporter[q]
            if a < 0:
                continue  # true in the state
            operator = operator_of[a]
            if operator >= 0 and operator not in in_plan:
                in_plan.add(operator)
                if all(p in true_now for p in pre[a]):  # applicable now (this clause holds)
                    preferred.append(operator)
            for p in pre[a]:
                if p not in seen:
                    seen.add(p)
                    needed.append(p)
        return in_plan, preferred

    def value(self, state: int) -> float:
        """h_FF alone."""
        return self(state)[0]
