"""Partial-order reduction with strong stubborn sets (Alkhazraji et al. 2012; Wehrle and Helmert 2014).

When several applicable operators commute (put parcel 1 in the bag, put parcel 2 in the bag),
breadth-first search and A* need only one order of them. A strong stubborn set of a state holds an
achiever set of one unsatisfied goal literal, and is closed under: for an applicable operator, all
operators that interfere with it; for an inapplicable one, the achievers of one of its unsatisfied
precondition literals (one per clause). Expanding only its applicable operators keeps an optimal
plan reachable, so optimal searches stay optimal.

Interference masks take operators x operators bits; above ``PRECOMPUTE_OPERATORS`` operators
they are computed when a state asks for them (pddlgym's footwear has 140,000 operators).

With conditional effects, interference is taken conservatively: two operators interfere when one
may change an atom the other reads (precondition or effect condition) or may change, so applying
them in either order gives the same state and neither can disable the other.
"""

from __future__ import annotations

from hybrid.model.task import Task


def _bits(mask: int):
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


PRECOMPUTE_OPERATORS = 20_000  # up to here every interference mask is built at once (ops^2 bits)


class _LazyInterference:
    """``interferes[o]`` computed on first use, the last CACHE of them kept."""

    CACHE = 4096

    def __init__(self, compute):
        self.compute = compute
        self.cache: dict[int, int] = {}

    def __getitem__(self, o: int) -> int:
        mask = self.cache.get(o)
        if mask is None:
            if len(self.cache) >= self.CACHE:
                self.cache.pop(next(iter(self.cache)))
            mask = self.cache[o] = self.compute(o)
        return mask


class StubbornSets:
    """Strong stubborn sets over one task's operators, as operator bitmasks."""

    def __init__(self, task: Task):
        self.task = task
        n_atoms = len(task.atoms)
        ops = task.operators
        may_add, may_delete, reads = [], [], []
        for op in ops:
            add, delete, read = op.add, op.delete, 0
            for pos, neg in op.preconditions:
                read |= pos | neg
            for e in op.conditional:
                add |= e.add
                delete |= e.delete
                read |= e.condition_true | e.condition_false
            may_add.append(add)
            may_delete.append(delete)
            reads.append(read)
        adders = [0] * n_atoms
        deleters = [0] * n_atoms
        readers = [0] * n_atoms
        for o in range(len(ops)):
            bit = 1 << o
            for a in _bits(may_add[o]):
                adders[a] |= bit
            for a in _bits(may_delete[o]):
                deleters[a] |= bit
            for a in _bits(reads[o]):
                readers[a] |= bit
        self.adders = adders
        self.deleters = deleters
        self.readers = readers
        self.changes = [may_add[o] | may_delete[o] for o in range(len(ops))]
        self.reads = reads
        if len(ops) <= PRECOMPUTE_OPERATORS:
            self.interferes = [self._interference(o) for o in range(len(ops))]
        else:  # ops x ops bits would not fit: computed when asked, the recent ones kept
            self.interferes = _LazyInterference(self._interference)
        self.preconditions = [op.preconditions for op in ops]
        self.goal = task.goal

    def _interference(self, o: int) -> int:
        """The operators that interfere with operator ``o`` (as a mask)."""
        readers, adders, deleters = self.readers, self.adders, self.deleters
        mask = 0
        for a in _bits(self.changes[o]):
            mask |= readers[a] | adders[a] | deleters[a]
        for a in _bits(self.reads[o]):
            mask |= adders[a] | deleters[a]
        return mask & ~(1 << o)

    def _enablers(self, clauses, state: int) -> int:
        """Operators that can satisfy one chosen unsatisfied literal of every clause."""
        mask = 0
        for pos, neg in clauses:
            missing = pos & ~state
            if missing:
                mask |= self.adders[(missing & -missing).bit_length() - 1]
                continue
            present = neg & state
            if present:
                mask |= self.deleters[(present & -present).bit_length() - 1]
        return mask

    def prune(self, state: int, applicable: int) -> int:
        """The applicable operators of a strong stubborn set of ``state`` (not a goal state)."""
        if applicable & (applicable - 1) == 0:
            return applicable  # zero or one operator: nothing to reduce
        stubborn = todo = self._enablers(self.goal, state)
        interferes, preconditions = self.interferes, self.preconditions
        while todo:
            low = todo & -todo
            todo ^= low
            o = low.bit_length() - 1
            new = interferes[o] if applicable & low else self._enablers(preconditions[o], state)
            new &= ~stubborn
            if new:
                stubborn |= new
                todo |= new
            if applicable & ~stubborn == 0:
                break  # every applicable operator is in: no reduction possible
        return applicable & stubborn
