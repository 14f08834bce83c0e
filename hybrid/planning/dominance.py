"""Dominance pruning on positive atoms: a state that holds everything another holds, plus atoms that
can only help, reached as cheaply, makes the other one redundant.

An atom is *positive* when no precondition clause or the goal needs it false and no effect
condition reads it: only ever asked for true. A Tell-Me-Dave robot's ``(near robot x)`` is one:
only preconditions ask for it (and it is never deleted: the robot stays near what it visited). If
states ``s`` and ``t`` agree on every other atom and ``s`` holds all of ``t``'s positive atoms,
every plan from ``t`` applies from ``s`` unchanged (the same clauses hold, the same conditional
effects fire, and an effect deletes or adds an atom in both) and reaches the goal, the two states
still differing in positive atoms only, so ``h*(s) <= h*(t)``: ``s`` dominates ``t``.

A* may then drop ``t`` when it has stored such an ``s`` with ``g(s) <= g(t)`` (dominance pruning;
Torralba and Hoffmann 2015 compute a richer relation by simulation, this is a syntactic special
case). It stays optimal, with strong stubborn sets too: of the stored states ``x``
with ``g(x) + h*(x) = C*``, one that is least in (``h*(x)``, most positive atoms) order is still
open and undominated: a dominator would be smaller, and so would the child that the stubborn set
keeps on an optimal plan from ``x`` (or its dominator) had ``x`` been expanded.
``tests/test_dominance.py`` checks the lengths on random tasks against breadth-first search.

In a 40-object room the robot can reach the stove through nine moves (the stove, its four
burners, its four knobs); each gives ``(near robot stove)`` and one more atom, and every set of
things visited is another state. Dominance removes the visits that bring nothing a cheaper or
equally cheap state did not already have.
"""

from __future__ import annotations

from hybrid.model.task import Task


def positive_atoms(task: Task) -> int:
    """The atoms of ``task`` that are only ever asked for true (see the module docstring), as a mask."""
    everything = (1 << len(task.atoms)) - 1
    harmful = 0  # needed false, or read by an effect condition
    for op in task.operators:
        for _, neg in op.preconditions:
            harmful |= neg
        for effect in op.conditional:
            harmful |= effect.condition_true | effect.condition_false
    for _, neg in task.goal:
        harmful |= neg
    return everything & ~harmful


class Dominance:
    """The states A* has stored, grouped by their atoms other than the positive ones, to ask whether
    a state is dominated by one of them reached at most as expensively.

    Where no state can hold a strict superset of another's atoms (blocksworld: a block is on one
    thing only), every state falls into a few large groups and no check ever succeeds; after
    ``GIVE_UP`` checks without a pruned state the checks stop for the rest of the search (less
    pruning is always sound)."""

    GIVE_UP = 1_000

    def __init__(self, task: Task):
        self.positive = positive_atoms(task)
        self.other = ~self.positive
        self.groups: dict[int, list[int]] = {}
        self.checks = 0  # states compared, for the statistics
        self.calls = 0
        self.pruned = 0

    def __bool__(self) -> bool:
        return self.positive != 0

    def add(self, state: int) -> None:
        """Remember a newly stored state."""
        self.groups.setdefault(state & self.other, []).append(state)

    def dominated(self, state: int, g: int, best_g: dict[int, int]) -> bool:
        """Whether a stored state other than ``state`` holds all of its atoms (so it differs in
        positive atoms only) and was reached in at most ``g`` steps."""
        self.calls += 1
        if self.calls > self.GIVE_UP and not self.pruned:
            return False
        group = self.groups.get(state & self.other)
        if group is None:
            return False
        self.checks += len(group)
        for other in group:
            if other & state == state and other != state and best_g[other] <= g:
                self.pruned += 1
                return True
        return False
