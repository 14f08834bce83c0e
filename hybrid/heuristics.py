"""Admissible heuristics on the shared task, for A*: blind, hmax and LM-cut.

All work on the delete relaxation of the :class:`~hybrid.model.task.Task`: one relaxed action per
precondition clause of an operator (negative literals are dropped) and one per conditional effect
(its condition added to the clause). The goal becomes an artificial atom reached at cost 0 from any
goal clause.

LM-cut (Helmert and Domshlak, 2009) with conditional effects: one application of an operator can
provide several of its relaxed actions at once, so the relaxed actions of one (operator, clause)
share one cost budget. A cut lowers the budget of each operator it touches once, by the cut's cost,
however many of the operator's relaxed actions it holds. Every landmark is still hit by every plan,
and an operator application is charged at most its cost in total, so the sum stays admissible
(it is the simple form of the conditional-effect LM-cut; Röger, Pommerening and Helmert 2014 refine
it by context splitting). A* in :mod:`hybrid.planner` reopens nodes, so consistency is not needed.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from hybrid.model.task import Task

INF = math.inf


def _bits(mask: int) -> list[int]:
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return out


class RelaxedTask:
    """The delete relaxation as index lists: atoms 0..n-1, then the artificial goal and init atoms."""

    def __init__(self, task: Task):
        n = len(task.atoms)
        self.n_atoms = n
        self.goal_atom = n
        self.init_atom = n + 1
        pre: list[list[int]] = []
        add: list[list[int]] = []
        owner: list[int] = []  # the (operator, clause) budget each relaxed action draws on
        budget: list[int] = []
        for op in task.operators:
            for pos, _ in op.preconditions:
                pre.append(_bits(pos) or [self.init_atom])
                add.append(_bits(op.add))
                owner.append(len(budget))
                for effect in op.conditional:
                    if effect.add:
                        pre.append(_bits(pos | effect.condition_true) or [self.init_atom])
                        add.append(_bits(effect.add))
                        owner.append(len(budget))
                budget.append(1)
        for pos, _ in task.goal:
            pre.append(_bits(pos) or [self.init_atom])
            add.append([self.goal_atom])
            owner.append(len(budget))
            budget.append(0)
        self.pre = pre
        self.add = add
        self.owner = owner
        self.budget = budget
        self.n_actions = len(pre)
        self.pre_count = [len(p) for p in pre]
        consumers: list[list[int]] = [[] for _ in range(n + 2)]
        for a, atoms in enumerate(pre):
            for p in atoms:
                consumers[p].append(a)
        self.consumers = consumers

        achievers: list[list[int]] = [[] for _ in range(n + 2)]
        for a, atoms in enumerate(add):
            for q in atoms:
                achievers[q].append(a)
        self.achievers = achievers
        owned: list[list[int]] = [[] for _ in budget]
        for a, o in enumerate(owner):
            owned[o].append(a)
        self.owned = owned

    def _hmax(
        self,
        state_atoms: list[int],
        budget: list[int],
        chosen: list[int] | None,
        pre_max: list[float] | None = None,
    ) -> list[float]:
        """hmax of every atom under unit or zero action costs (``budget`` per owner), level by level.

        When ``chosen`` is given, it receives each reached action's precondition choice: the
        precondition that enabled it last, one of highest hmax (LM-cut's justification graph), and
        ``pre_max`` that precondition's hmax.
        """
        owner, add, consumers = self.owner, self.add, self.consumers
        cost = [INF] * (self.n_atoms + 2)
        remaining = list(self.pre_count)
        for p in state_atoms:
            cost[p] = 0
        frontier = list(state_atoms)
        level = 0
        while frontier:
            upcoming: list[int] = []
            i = 0
            while i < len(frontier):
                p = frontier[i]
                i += 1
                if cost[p] != level:
                    continue  # reached more cheaply after it was queued
                for a in consumers[p]:
                    remaining[a] -= 1
                    if remaining[a]:
                        continue
                    if chosen is not None:
                        chosen[a] = p
                        pre_max[a] = level
                    if budget[owner[a]]:
                        reach = level + 1
                        for q in add[a]:
                            if cost[q] > reach:
                                cost[q] = reach
                                upcoming.append(q)
                    else:
                        for q in add[a]:
                            if cost[q] > level:
                                cost[q] = level
                                frontier.append(q)
            frontier = upcoming
            level += 1
        return cost

    def hmax_value(self, state: int) -> float:
        return self._hmax([*_bits(state), self.init_atom], self.budget, None)[self.goal_atom]

    def _lower(
        self,
        cost: list[float],
        chosen: list[int],
        pre_max: list[float],
        budget: list[int],
        lowered: list[int],
    ) -> None:
        """Update hmax (in place) after the owners in ``lowered`` got cheaper: only decreases
        propagate, in increasing order, from the cheaper actions' effects."""
        owner, add, pre, consumers, owned = self.owner, self.add, self.pre, self.consumers, self.owned
        buckets: dict[int, list[int]] = {}
        for o in lowered:
            for a in owned[o]:
                if chosen[a] < 0:
                    continue
                reach = pre_max[a] + budget[o]
                for q in add[a]:
                    if reach < cost[q]:
                        cost[q] = reach
                        buckets.setdefault(reach, []).append(q)
        while buckets:
            level = min(buckets)
            queue = buckets.pop(level)
            while queue:
                q = queue.pop()
                if cost[q] != level:
                    continue
                for a in consumers[q]:
                    if chosen[a] != q:
                        continue  # q was not a's costliest precondition: a's hmax is unchanged
                    best, best_cost = q, cost[q]
                    for p in pre[a]:
                        if cost[p] > best_cost:
                            best, best_cost = p, cost[p]
                    chosen[a] = best
                    if best_cost < pre_max[a]:
                        pre_max[a] = best_cost
                        reach = best_cost + budget[owner[a]]
                        for r in add[a]:
                            if reach < cost[r]:
                                cost[r] = reach
                                if reach == level:
                                    queue.append(r)
                                else:
                                    buckets.setdefault(reach, []).append(r)

    def lmcut(self, state: int) -> float:
        budget = list(self.budget)
        owner, add, consumers, achievers = self.owner, self.add, self.consumers, self.achievers
        goal = self.goal_atom
        start = [*_bits(state), self.init_atom]
        size = self.n_atoms + 2
        chosen = [-1] * self.n_actions
        pre_max: list[float] = [INF] * self.n_actions
        cost = self._hmax(start, budget, chosen, pre_max)
        total = 0
        while True:
            if cost[goal] == INF:
                return INF
            if cost[goal] == 0:
                return total
            # the goal zone: atoms from which zero-cost justification edges lead to the goal
            zone = [False] * size
            zone[goal] = True
            stack = [goal]
            while stack:
                q = stack.pop()
                for a in achievers[q]:
                    p = chosen[a]
                    if p >= 0 and not zone[p] and budget[owner[a]] == 0:
                        zone[p] = True
                        stack.append(p)
            # forward from the state without entering the zone; the cut: edges into the zone
            seen = [False] * size
            for p in start:
                seen[p] = True
            stack = list(start)
            cut_owners = set()
            while stack:
                p = stack.pop()
                for a in consumers[p]:
                    if chosen[a] != p:
                        continue
                    for q in add[a]:
                        if zone[q]:
                            cut_owners.add(owner[a])
                        elif not seen[q]:
                            seen[q] = True
                            stack.append(q)
            if not cut_owners:
                return total  # cannot happen when the goal's hmax is finite and positive
            smallest = min(budget[o] for o in cut_owners)
            total += smallest
            for o in cut_owners:
                budget[o] -= smallest
            self._lower(cost, chosen, pre_max, budget, list(cut_owners))


Heuristic = Callable[[int], float]


def blind(task: Task) -> Heuristic:
    goal = task.goal

    def h(state: int) -> float:
        return 0 if any(state & p == p and not state & n for p, n in goal) else 1

    return h


def hmax(task: Task) -> Heuristic:
    return RelaxedTask(task).hmax_value


def lmcut(task: Task) -> Heuristic:
    return RelaxedTask(task).lmcut


HEURISTICS: dict[str, Callable[[Task], Heuristic]] = {"blind": blind, "hmax": hmax, "lmcut": lmcut}


def heuristic_for(task: Task) -> str:
    """The default heuristic of A*."""
    return "lmcut"
