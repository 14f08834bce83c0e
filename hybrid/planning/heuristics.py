"""Admissible heuristics on the shared task, for A*: blind, hmax and LM-cut.

All work on the delete relaxation of the :class:`~hybrid.model.task.Task`: one relaxed action per
precondition clause of an operator and one per conditional effect (its condition added to the
clause); a negative literal that something reads is an atom of its own (see :class:`RelaxedTask`). The goal becomes an artificial atom reached at cost 0 from any
goal clause. An axiom (derived predicates) is one more relaxed action of cost 0 per ground rule,
from its condition to its derived atom, as Fast Downward's relaxation heuristics treat axioms; the
negation of a derived atom is never an atom of its own here (it is dropped from conditions, which
only relaxes them further), so the heuristics stay admissible.

LM-cut (Helmert and Domshlak, 2009) with conditional effects: one application of an operator can
provide several of its relaxed actions at once, so the relaxed actions of one (operator, clause)
share one cost budget. A cut lowers the budget of each operator it touches once, by the cut's cost,
however many of the operator's relaxed actions it holds. Every landmark is still hit by every plan,
and an operator application is charged at most its cost in total, so the sum stays admissible
(it is the simple form of the conditional-effect LM-cut; Röger, Pommerening and Helmert 2014 refine
it by context splitting). A* in :mod:`hybrid.planning.planner` reopens nodes, so consistency is not needed.

Speed: the cuts look only at the goal zone's neighbourhood (:meth:`RelaxedTask.lmcut`), and A*'s
default, :class:`IncrementalLMCut`, starts a child's cuts from the landmarks of its parent that the
operator applied leaves intact (docs/planning.md has the arguments, tests/test_lmcut.py the checks).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from typing import NamedTuple

from hybrid.model.task import Task, set_bits

INF = math.inf


class Landmark(NamedTuple):
    """One cut of LM-cut: the budgets (operator, clause) it draws on, its cost, and its relaxed
    actions as a mask (which actions of an operator it holds decides whether a child keeps it)."""

    owners: tuple[int, ...]
    cost: int
    actions: int


def negated_conditions(task: Task) -> int:
    """The atoms whose negation a precondition, an effect condition, the goal or an axiom reads,
    derived atoms left out ("a derived atom is false" is dropped: the module docstring): those the
    delete relaxation gives an "is false" atom of their own."""
    negated = 0
    for op in task.operators:
        for _, neg in op.preconditions:
            negated |= neg
        for effect in op.conditional:
            negated |= effect.condition_false
    for _, neg in task.goal:
        negated |= neg
    for axiom in task.axioms:
        negated |= axiom.condition_false
    return negated & ~task.derived_atoms


class RelaxedTask:
    """The delete relaxation as index lists.

    Atoms 0..n-1 are the task's; a negative literal ``(not p)`` that some precondition, effect
    condition or the goal reads gets its own atom after them ("p is false", true in a state without
    p, reached by the operators that delete p), as Fast Downward's translator compiles negative
    conditions; then come the artificial goal and init atoms. Without those atoms a relaxed plan
    would never need to undo anything (in the fridge domain: to unscrew before removing a part).
    """

    def __init__(self, task: Task):
        n = len(task.atoms)
        negated = negated_conditions(task)
        negated_atoms = set_bits(negated)
        self.negated = negated
        self.false_atom = {a: n + k for k, a in enumerate(negated_atoms)}  # atom -> its "is false" atom
        false_atom = self.false_atom
        size = n + len(negated_atoms)
        self.n_atoms = size
        self.goal_atom = size
        self.init_atom = size + 1

        def atoms(pos: int, neg: int) -> list[int]:
            return set_bits(pos) + [false_atom[a] for a in set_bits(neg & negated)]

        pre: list[list[int]] = []
        add: list[list[int]] = []
        owner: list[int] = []  # the (operator, clause) budget each relaxed action draws on
        budget: list[int] = []
        operator_owners: list[frozenset[int]] = []

        def relaxed_action(pos: int, neg: int, adds: int, false_adds: int) -> None:
            """One relaxed action, unless it adds nothing its precondition does not already hold
            (it could never help: about a third of a Tell-Me-Dave kitchen's) or its condition
            contradicts itself (an effect condition against its clause: it never fires)."""
            if pos & neg:
                return
            effect = atoms(adds & ~pos, false_adds & ~neg)
            if effect:
                pre.append(sorted(atoms(pos, neg)) or [self.init_atom])
                add.append(effect)
                owner.append(len(budget))

        operator_actions: list[range] = []  # operator -> its relaxed actions (consecutive)
        for op in task.operators:
            first = len(budget)
            first_action = len(pre)
            for pos, neg in op.preconditions:
                relaxed_action(pos, neg, op.add, op.delete & negated)
                for effect in op.conditional:
                    relaxed_action(
                        pos | effect.condition_true,
                        neg | effect.condition_false,
                        effect.add,
                        effect.delete & negated,
                    )
                budget.append(op.cost)
            operator_owners.append(frozenset(range(first, len(budget))))
            operator_actions.append(range(first_action, len(pre)))
        for pos, neg in task.goal:
            pre.append(sorted(atoms(pos, neg)) or [self.init_atom])
            add.append([self.goal_atom])
            owner.append(len(budget))
            budget.append(0)
        for axiom in task.axioms:  # zero-cost rules, after the goal's (no operator owns them)
            if not axiom.condition_true >> axiom.atom & 1:
                pre.append(sorted(atoms(axiom.condition_true, axiom.condition_false)) or [self.init_atom])
                add.append([axiom.atom])
                owner.append(len(budget))
                budget.append(0)
        self.pre = pre  # each list ascending (the tie rule of _hmax and _lower relies on it)
        self.add = add
        self.owner = owner
        self.operator_owners = operator_owners  # operator -> the owners of its relaxed actions
        self.budget = budget
        self.n_actions = len(pre)
        self.operator_actions = operator_actions
        self.pre_mask = [sum(1 << p for p in pre_atoms) for pre_atoms in pre]  # over relaxed atoms
        self.false_bit = [(a, 1 << f) for a, f in false_atom.items()]
        self.pre_count = [len(p) for p in pre]
        consumers: list[list[int]] = [[] for _ in range(size + 2)]
        for a, pre_atoms in enumerate(pre):
            for p in pre_atoms:
                consumers[p].append(a)
        self.consumers = consumers

        achievers: list[list[int]] = [[] for _ in range(size + 2)]
        for a, add_atoms in enumerate(add):
            for q in add_atoms:
                achievers[q].append(a)
        self.achievers = achievers
        owned: list[list[int]] = [[] for _ in budget]
        for a, o in enumerate(owner):
            owned[o].append(a)
        self.owned = owned
        if any(b > 1 for b in budget):  # action costs: hmax by cost, not level by level
            self._hmax = self._hmax_by_cost

    def state_atoms(self, state: int) -> list[int]:
        """The relaxed atoms true in ``state``: its atoms, the negations it makes true, init."""
        false_atom = self.false_atom
        return [*set_bits(state), *(false_atom[a] for a in set_bits(self.negated & ~state)), self.init_atom]

    def fired(self, state: int, operator: int) -> int:
        """The relaxed actions of ``operator`` whose precondition holds in ``state`` (its clause and,
        for a conditional effect, the condition), as a mask over relaxed actions: what applying it
        in ``state`` gives a relaxed plan."""
        relaxed = state | (1 << self.init_atom)
        for atom, bit in self.false_bit:
            if not state >> atom & 1:
                relaxed |= bit
        mask = 0
        pre_mask = self.pre_mask
        for a in self.operator_actions[operator]:
            if pre_mask[a] & ~relaxed == 0:
                mask |= 1 << a
        return mask

    def _hmax(
        self,
        state_atoms: list[int],
        budget: list[int],
        chosen: list[int],
        pre_max: list[float],
        justified: list[list[int]],
    ) -> list[float]:
        """hmax of every atom under unit or zero action costs (``budget`` per owner), level by level.

        Fills in each reached action's precondition choice ``chosen``: of its preconditions of
        highest hmax, the lowest atom (LM-cut's justification graph), ``pre_max`` that
        precondition's hmax, and ``justified[p]`` the actions whose choice is p. :meth:`_lower`
        breaks ties the same way when costs fall.

        Any precondition of highest hmax keeps LM-cut admissible, but the choice decides which
        cuts it finds. Taking the one that enabled the action last merged, in a Tell-Me-Dave room,
        the grasp of the one item the goal needs with the grasps of the 19 items one could pour
        from (a cut of cost 1 where two were to be had); the lowest atom (the task's atoms come
        predicate by predicate, negations last) is stable and found 36 for a living-room goal of
        optimal length 36 where the other found 27.
        """
        owner, add, consumers, pre = self.owner, self.add, self.consumers, self.pre
        cost = [INF] * (self.n_atoms + 2)
        remaining = list(self.pre_count)
        for p in state_atoms:
            cost[p] = 0
        frontier = list(state_atoms)
        level = 0
        while frontier:
            upcoming: list[int] = []
            for p in frontier:  # zero-cost actions append to the list being read
                if cost[p] != level:
                    continue  # reached more cheaply after it was queued
                for a in consumers[p]:
                    left = remaining[a] - 1
                    remaining[a] = left
                    if left:
                        continue
                    for best in pre[a]:  # ascending: the lowest atom of those reached last
                        if cost[best] == level:
                            break
                    chosen[a] = best
                    pre_max[a] = level
                    justified[best].append(a)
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

    def _hmax_by_cost(
        self,
        state_atoms: list[int],
        budget: list[int],
        chosen: list[int],
        pre_max: list[float],
        justified: list[list[int]],
    ) -> list[float]:
        """:meth:`_hmax` under any non-negative integer costs (action costs): the same pass with a
        bucket per cost value instead of a list per level (Dijkstra), and the same tie rule."""
        owner, add, consumers, pre = self.owner, self.add, self.consumers, self.pre
        cost = [INF] * (self.n_atoms + 2)
        remaining = list(self.pre_count)
        for p in state_atoms:
            cost[p] = 0
        buckets: dict[int, list[int]] = {0: list(state_atoms)}
        levels = [0]
        while levels:
            level = heapq.heappop(levels)
            frontier = buckets.pop(level)
            for p in frontier:  # zero-cost actions append to the list being read
                if cost[p] != level:
                    continue  # reached more cheaply after it was queued
                for a in consumers[p]:
                    left = remaining[a] - 1
                    remaining[a] = left
                    if left:
                        continue
                    for best in pre[a]:  # ascending: the lowest atom of those reached last
                        if cost[best] == level:
                            break
                    chosen[a] = best
                    pre_max[a] = level
                    justified[best].append(a)
                    step = budget[owner[a]]
                    reach = level + step
                    for q in add[a]:
                        if cost[q] > reach:
                            cost[q] = reach
                            if not step:
                                frontier.append(q)
                            elif reach in buckets:
                                buckets[reach].append(q)
                            else:
                                buckets[reach] = [q]
                                heapq.heappush(levels, reach)
        return cost

    def hmax_value(self, state: int) -> float:
        actions = self.n_actions
        justified: list[list[int]] = [[] for _ in range(self.n_atoms + 2)]
        cost = self._hmax(self.state_atoms(state), self.budget, [-1] * actions, [INF] * actions, justified)
        return cost[self.goal_atom]

    def _lower(
        self,
        cost: list[float],
        chosen: list[int],
        pre_max: list[float],
        budget: list[int],
        lowered: list[int],
        justified: list[list[int]],
    ) -> None:
        """Update hmax (in place) after the owners in ``lowered`` got cheaper: only decreases
        propagate, in increasing order, from the cheaper actions' effects. ``justified[p]`` lists
        (with stale entries) the actions whose chosen precondition is p; it is kept up to date."""
        owner, add, pre, owned = self.owner, self.add, self.pre, self.owned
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
                for a in justified[q]:
                    if chosen[a] != q:
                        continue  # q was not a's costliest precondition: a's hmax is unchanged
                    best, best_cost = q, -1
                    for p in pre[a]:  # ascending: the lowest atom of highest cost
                        if cost[p] > best_cost:
                            best, best_cost = p, cost[p]
                    if best != q:
                        chosen[a] = best
                        justified[best].append(a)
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
        """LM-cut of ``state``: hmax once, then cut after cut, each followed by an incremental hmax
        update (:meth:`_lower`).

        A cut is the set of relaxed actions that lead from ``N0``, the atoms reachable from the
        state in the justification graph (every reached action under its chosen precondition)
        without entering the goal zone, into the zone. Instead of walking all of ``N0`` forward from
        the state after every cut, each cut looks only at the zone's achievers and asks whether
        their chosen precondition lies in ``N0`` (:meth:`_outside_zone`): every atom cheaper than
        the goal does (its cheapest justification runs through cheaper atoms only, and zone atoms
        cost at least the goal's hmax), so only the few others need a backward search. The work per
        cut is proportional to the zone and its neighbourhood, not to the reached relaxed task, and
        the cuts are the ones the forward walk finds.
        """
        return self._lmcut(state, list(self.budget), 0, None)

    def lmcut_from(
        self, state: int, parent_landmarks: list[Landmark], operator: int, parent: int
    ) -> tuple[float, list[Landmark]]:
        """LM-cut of ``state``, reached by ``operator`` from ``parent``, whose landmarks were
        ``parent_landmarks``, and the landmarks of ``state``.

        A landmark of the parent that holds none of the relaxed actions ``operator`` fires in the
        parent (:meth:`fired`) is one of ``state`` too: those fired actions followed by a relaxed
        plan from ``state`` make a relaxed plan from the parent (the relaxed state they reach holds
        ``state``), which hits the landmark, and not at ``operator``. Those are kept with their
        costs, taken off the budgets, and the cuts go on from there (Pommerening and Helmert 2013,
        incremental LM-cut): fewer cuts, the same hmax pass. The sum stays admissible (a cost
        partitioning over landmarks of ``state``); it can differ from :meth:`lmcut` either way.
        Asking for the fired actions, not all of the operator's, keeps the heating landmark of a
        kettle when a knob is turned under an empty burner (its effect on the kettle did not fire).
        """
        kept = self.kept(parent_landmarks, self.fired(parent, operator))
        budget = list(self.budget)
        total = 0
        for landmark in kept:
            total += landmark.cost
            for o in landmark.owners:
                budget[o] -= landmark.cost
        value = self._lmcut(state, budget, total, kept)
        return value, kept

    @staticmethod
    def kept(landmarks, fired: int) -> list[Landmark]:
        """The landmarks that hold none of the relaxed actions in ``fired``."""
        return [landmark for landmark in landmarks if not landmark.actions & fired]

    def lmcut_landmarks(self, state: int) -> tuple[float, list[Landmark]]:
        """LM-cut of ``state`` and its landmarks, one per cut."""
        found: list[Landmark] = []
        return self._lmcut(state, list(self.budget), 0, found), found

    def fact_landmarks(self, state: int) -> list[int] | None:
        """Causal fact landmarks: the relaxed atoms false in ``state`` that every relaxed plan from
        it needs as a precondition on its way to the goal, in ascending order (None: the goal is not
        reachable at all). The greatest fixpoint of label(q) = {q} | the intersection, over the
        reached actions a adding q, of the union of label(p) over a's preconditions p, from
        label(p) = {p} for the state's atoms (Keyder, Richter and Helmert 2010), read at the
        artificial goal. Every one is a landmark; an atom every relaxed plan only adds on the side
        is not found (removing each atom's achievers in turn, as Fast Downward's ``lm_exhaustive``,
        finds those too, at a reachability pass an atom: tests/test_lmcut.py)."""
        n = self.n_atoms
        label: list[int | None] = [None] * (n + 2)  # None: not reached (every atom)
        queue = []
        for p in self.state_atoms(state):
            label[p] = 1 << p if p < n else 0
            queue.append(p)
        remaining = list(self.pre_count)
        counted = [False] * (n + 2)  # whether an atom's consumers have counted it reached
        pre, add, consumers = self.pre, self.add, self.consumers
        head = 0
        while head < len(queue):
            p = queue[head]
            head += 1
            first = not counted[p]
            counted[p] = True
            for a in consumers[p]:
                if first:
                    remaining[a] -= 1
                if remaining[a]:
                    continue
                action_label = 0
                for r in pre[a]:
                    action_label |= label[r]
                for q in add[a]:
                    old = label[q]
                    new = action_label | (1 << q if q < n else 0)
                    if old is not None:
                        new &= old
                    if new != old:
                        label[q] = new
                        queue.append(q)
        goal = label[self.goal_atom]
        if goal is None:
            return None
        true = 0
        for p in self.state_atoms(state):
            true |= 1 << p
        return set_bits(goal & ~true)

    def lmcut_facts(self, state: int) -> float:
        """The fact landmarks of ``state`` (:meth:`fact_landmarks`) with a greedy cost partitioning,
        then LM-cut on the costs they leave: each landmark, those with the fewest owners of
        achievers first (then by atom), costs the least budget left among its achievers' owners,
        which each lose that much; the sum, plus :meth:`_lmcut` from the budgets left. Admissible:
        every plan from the state applies an achiever of each landmark, and the two parts count
        disjoint shares of each operator's cost (a cost partitioning)."""
        budget = list(self.budget)
        total = self._charge_fact_landmarks(state, budget, None)
        return INF if total == INF else self._lmcut(state, budget, total, None)

    def _charge_fact_landmarks(self, state: int, budget: list[int], found: list | None) -> float:
        """The fact landmarks of ``state`` charged from ``budget`` (in place) as :meth:`lmcut_facts`
        charges them: their total (INF: the goal is out of reach). Each charged more than 0 goes into
        ``found`` as a :class:`Landmark` (its achievers' owners and relaxed actions): every relaxed
        plan applies one of those actions, so it is an action landmark like a cut."""
        landmarks = self.fact_landmarks(state)
        if landmarks is None:
            return INF
        owners = [sorted({self.owner[a] for a in self.achievers[p]}) for p in landmarks]
        order = sorted(range(len(landmarks)), key=lambda k: (len(owners[k]), landmarks[k]))
        total = 0
        for k in order:
            smallest = min(budget[o] for o in owners[k])
            if not smallest:
                continue
            total += smallest
            for o in owners[k]:
                budget[o] -= smallest
            if found is not None:
                actions = sum(1 << a for a in self.achievers[landmarks[k]])
                found.append(Landmark(tuple(owners[k]), smallest, actions))
        return total

    def lmcut_facts_from(
        self, state: int, parent_landmarks: list[Landmark], operator: int, parent: int
    ) -> tuple[float, list[Landmark]]:
        """:meth:`lmcut_facts` of ``state``, reached by ``operator`` from ``parent``, after the
        landmarks of the parent that ``state`` keeps (:meth:`lmcut_from`'s rule), and the landmarks
        of ``state``: those kept at their costs, then its fact landmarks (each as a landmark of the
        achievers' relaxed actions, charged from what the kept ones leave), then the cuts.

        A fact landmark of the parent is kept like a cut: a relaxed plan from ``state`` after the
        actions ``operator`` fires makes one from the parent, which applies an achiever of the atom;
        where ``operator`` fires none, the plan from ``state`` does. So a child's key starts from most
        of the parent's value, not only its LM-cut part (lmcut-facts-incremental)."""
        kept = self.kept(parent_landmarks, self.fired(parent, operator))
        return self._facts_and_cuts(state, kept)

    def lmcut_facts_landmarks(self, state: int) -> tuple[float, list[Landmark]]:
        """:meth:`lmcut_facts` of ``state`` (the same value) and its landmarks: the fact landmarks
        charged, then the cuts."""
        return self._facts_and_cuts(state, [])

    def _facts_and_cuts(self, state: int, kept: list[Landmark]) -> tuple[float, list[Landmark]]:
        budget = list(self.budget)
        total = 0
        for landmark in kept:
            total += landmark.cost
            for o in landmark.owners:
                budget[o] -= landmark.cost
        found = list(kept)
        charged = self._charge_fact_landmarks(state, budget, found)
        if charged == INF:
            return INF, found
        return self._lmcut(state, budget, total + charged, found), found

    def _lmcut(self, state: int, budget: list[int], total: int, found: list | None) -> float:
        """The cuts from ``budget`` on, ``total`` already counted; each cut goes into ``found``."""
        owner, achievers = self.owner, self.achievers
        goal = self.goal_atom
        start = self.state_atoms(state)
        chosen = [-1] * self.n_actions
        pre_max: list[float] = [INF] * self.n_actions
        justified: list[list[int]] = [[] for _ in range(self.n_atoms + 2)]
        cost = self._hmax(start, budget, chosen, pre_max, justified)
        if cost[goal] == INF:
            return INF
        # what this cut knows of each atom (see _outside_zone): 3 * cut: in the goal zone;
        # 3 * cut + 1: reachable from the state outside the zone; 3 * cut + 2: not
        mark = [0] * (self.n_atoms + 2)
        cut = 0
        while cost[goal] != 0:
            cut += 3
            # the goal zone: atoms from which zero-cost justification edges lead to the goal
            mark[goal] = cut
            zone = [goal]
            for q in zone:  # grows while it is read
                for a in achievers[q]:
                    p = chosen[a]
                    if p < 0 or mark[p] == cut or budget[owner[a]] != 0:
                        continue
                    p = self._zone_supporter(a, p, cut, mark, cost, budget, chosen)
                    if p != chosen[a]:
                        chosen[a] = p
                        justified[p].append(a)
                    if mark[p] != cut:
                        mark[p] = cut
                        zone.append(p)
            goal_cost = cost[goal]
            cut_owners = set()
            cut_actions = 0
            for q in zone:
                for a in achievers[q]:
                    p = chosen[a]
                    if p < 0:
                        continue  # not reached
                    known = mark[p]
                    if known == cut or known == cut + 2:
                        continue  # inside the zone, or known not to be reachable outside it
                    if (
                        cost[p] < goal_cost
                        or known == cut + 1
                        or self._outside_zone(p, cut, mark, cost, goal_cost, chosen)
                    ):
                        cut_owners.add(owner[a])
                        cut_actions |= 1 << a
            if not cut_owners:
                return total  # cannot happen when the goal's hmax is finite and positive
            smallest = min(budget[o] for o in cut_owners)
            total += smallest
            for o in cut_owners:
                budget[o] -= smallest
            if found is not None:
                found.append(Landmark(tuple(cut_owners), smallest, cut_actions))
            self._lower(cost, chosen, pre_max, budget, list(cut_owners), justified)
        return total

    def _zone_supporter(
        self,
        action: int,
        supporter: int,
        cut: int,
        mark: list[int],
        cost: list[float],
        budget: list[int],
        chosen: list[int],
    ) -> int:
        """The precondition a zero-cost ``action`` of the goal zone is justified by while the zone is
        marked: of its preconditions of highest hmax (any keeps LM-cut admissible), one already in
        the zone (``mark[p] == cut``: the zone then grows no further through it), else ``supporter``
        (its choice so far) if it is on the zone's border, else the lowest such atom on the border,
        else ``supporter``. An atom is on the border when every reached relaxed action that adds it
        still costs something (:meth:`_on_border`): a cut there is new, where the zone would
        otherwise run on through zero-cost actions an earlier cut paid for and merge two landmarks
        into one. In visitall every cell's moves are then a landmark of their own: LM-cut 35 at the
        start of the IPC's 6 x 6 grid (the optimum) where the lowest-atom rule alone gave 20, as
        Fast Downward's ``goal_zone_detection`` and ``border_detection`` choose."""
        level = cost[supporter]
        tied = [p for p in self.pre[action] if cost[p] == level]
        if len(tied) == 1:
            return supporter
        for p in tied:
            if mark[p] == cut:
                return p
        if self._on_border(supporter, budget, chosen):
            return supporter
        for p in tied:
            if p != supporter and self._on_border(p, budget, chosen):
                return p
        return supporter

    def _on_border(self, atom: int, budget: list[int], chosen: list[int]) -> bool:
        """Whether every reached relaxed action adding ``atom`` has budget left (none is free)."""
        owner = self.owner
        return all(chosen[a] < 0 or budget[owner[a]] > 0 for a in self.achievers[atom])

    def _outside_zone(
        self, atom: int, cut: int, mark: list[int], cost: list[float], goal_cost: float, chosen: list[int]
    ) -> bool:
        """Whether ``atom`` (reached, not in the zone, costing at least the goal) is reachable from
        the state in the justification graph without entering the zone: a backward search over the
        chosen preconditions of its achievers, which succeeds at the first atom cheaper than the
        goal (those all are). ``mark`` caches the answers of this cut (``cut`` is 3 times its number:
        ``cut`` in the zone, ``cut + 1`` reachable, ``cut + 2`` not); a failed search proves every atom
        it visited unreachable."""
        achievers = self.achievers
        seen = {atom}
        stack = [atom]
        while stack:
            q = stack.pop()
            for a in achievers[q]:
                p = chosen[a]
                if p < 0 or p in seen:
                    continue
                known = mark[p]
                if known == cut or known == cut + 2:
                    continue  # in the zone, or known unreachable
                if known == cut + 1 or cost[p] < goal_cost:
                    mark[atom] = cut + 1
                    return True
                seen.add(p)
                stack.append(p)
        for q in seen:
            mark[q] = cut + 2
        return False


Heuristic = Callable[[int], float]


def blind(task: Task) -> Heuristic:
    """0 at the goal, else the cheapest operator's cost (1 under unit costs)."""
    goal = task.goal
    cheapest = 1 if task.unit_costs else min((op.cost for op in task.operators), default=0)

    def h(state: int) -> float:
        return 0 if any(state & p == p and not state & n for p, n in goal) else cheapest

    return h


def hmax(task: Task) -> Heuristic:
    return RelaxedTask(task).hmax_value


def lmcut(task: Task) -> Heuristic:
    return RelaxedTask(task).lmcut


def lmcut_facts(task: Task) -> Heuristic:
    return RelaxedTask(task).lmcut_facts


class IncrementalLMCut:
    """LM-cut that keeps every evaluated state's landmarks and starts a child's cuts from those of
    its parent that the operator applied does not touch (:meth:`RelaxedTask.lmcut_from`).

    A* calls it as ``h(state, parent, operator)`` (``uses_parent``); a state without a known parent
    gets the full LM-cut."""

    uses_parent = True

    def __init__(self, task: Task):
        self.relaxed = RelaxedTask(task)
        # per evaluated state; an inherited landmark is the parent's own tuple, so memory grows by
        # about one new cut per state
        self.landmarks: dict[int, tuple[Landmark, ...]] = {}

    def inherited(self, parent: int, operator: int) -> float:
        """The cost of the landmarks of ``parent`` (evaluated) that a child reached by ``operator``
        keeps: a lower bound on the child's distance, without a heuristic call."""
        kept = self.relaxed.kept(self.landmarks[parent], self.relaxed.fired(parent, operator))
        return sum(landmark.cost for landmark in kept)

    def __call__(self, state: int, parent: int | None = None, operator: int | None = None) -> float:
        known = self.landmarks.get(parent) if parent is not None else None
        if known is None:
            value, found = self._fresh(state)
        else:
            value, found = self._from_parent(state, known, operator, parent)
        self.landmarks[state] = tuple(found)
        return value

    def _fresh(self, state: int):
        """The state's value and landmarks from nothing."""
        return self.relaxed.lmcut_landmarks(state)

    def _from_parent(self, state: int, known, operator: int, parent: int):
        """The state's value and landmarks, started from its parent's ``known`` landmarks."""
        return self.relaxed.lmcut_from(state, known, operator, parent)


class MaxLMCutFacts(IncrementalLMCut):
    """The larger of the incremental LM-cut (its landmarks kept for the children, as
    :class:`IncrementalLMCut`'s) and :meth:`RelaxedTask.lmcut_facts` in each evaluated state.

    A* asks for the two apart (``lazy``): :meth:`first` when a state is first taken from the open
    list, :meth:`second` only when the first alone leaves the state's f at most its key, so that it
    would be expanded now; otherwise the state goes back at the first's f and is asked for the second
    when it is taken again (lazy A*'s rule for a maximum of heuristics, Tolpin et al. 2013). A state
    is expanded only with the larger of the two, as when both are computed at once; a state whose
    LM-cut alone sends it past the optimal cost never costs a fact-landmark pass."""

    lazy = True

    def __call__(self, state: int, parent: int | None = None, operator: int | None = None) -> float:
        value = self.first(state, parent, operator)
        return value if value == INF else max(value, self.second(state))

    def first(self, state: int, parent: int | None = None, operator: int | None = None) -> float:
        """The incremental LM-cut (the state's landmarks kept for its children)."""
        return super().__call__(state, parent, operator)

    def second(self, state: int) -> float:
        """The fact landmarks' value, :meth:`RelaxedTask.lmcut_facts`."""
        return self.relaxed.lmcut_facts(state)


class IncrementalLMCutFacts(IncrementalLMCut):
    """lmcut-facts with every evaluated state's landmarks kept (its fact landmarks among them) and a
    child's value started from those of its parent that the operator applied does not touch
    (:meth:`RelaxedTask.lmcut_facts_from`); a child's key on the open list gets the cost of those
    kept, as with :class:`IncrementalLMCut`."""

    def _fresh(self, state: int):
        return self.relaxed.lmcut_facts_landmarks(state)

    def _from_parent(self, state: int, known, operator: int, parent: int):
        return self.relaxed.lmcut_facts_from(state, known, operator, parent)


HEURISTICS: dict[str, Callable[[Task], Heuristic]] = {
    "blind": blind,
    "hmax": hmax,
    "lmcut": IncrementalLMCut,  # A*'s default: same cuts, fewer of them per state
    "lmcut-plain": lmcut,  # every state's cuts from scratch (for comparisons)
    # fact landmarks with a greedy cost partitioning, then LM-cut on the costs left (RelaxedTask.lmcut_facts)
    "lmcut-facts": lmcut_facts,
    "max-lmcut-facts": MaxLMCutFacts,  # the larger of the two, LM-cut's landmarks kept for the children
    # lmcut-facts with the landmarks (fact landmarks among them) kept for the children
    "lmcut-facts-incremental": IncrementalLMCutFacts,
}


def heuristic_for(task: Task) -> str:
    """The default heuristic of A*."""
    return "lmcut"
