"""Partial-order reduction with strong stubborn sets (Alkhazraji et al. 2012; Wehrle and Helmert 2014).

When several applicable operators commute (put parcel 1 in the bag, put parcel 2 in the bag),
breadth-first search and A* need only one order of them. A strong stubborn set of a state holds an
achiever set of one unsatisfied goal literal, and is closed under: for an applicable operator, all
operators that interfere with it; for an inapplicable one, the achievers of one of its unsatisfied
precondition literals (one per clause). Expanding only its applicable operators keeps an optimal
plan reachable, so optimal searches stay optimal.

Interference masks take operators x operators bits; above ``PRECOMPUTE_OPERATORS`` operators
they are computed when a state asks for them (pddlgym's footwear has 140,000 operators).

Interference is the standard one, approximated from the operators alone: two operators interfere
when one may disable the other (deletes an atom the other's precondition needs, or adds one it
needs false) or they may not commute (one adds what the other deletes, or one changes an atom an
effect condition of the other reads). Operators that only add the same atoms, or only enable each
other, do not interfere: in either order they give the same state and neither disables the other.
That matters where many operators only add (a robot that stays near every place it visits: its 40
moves commute, and an earlier, coarser rule that also counted "both change the same atom" and
"one adds what the other reads" kept them all in every stubborn set).

Stubborn sets do not always pay: their closure costs more per expansion than a heuristic call on
some tasks, and where they keep nearly every applicable operator they buy little. A search
therefore measures what they prune over its first ``SwitchOff.after`` expansions and stops
computing them when the pruned share of the applicable operators is below
``SwitchOff.min_pruned`` (:class:`Pruning`; the same rule as Fast Downward's
``min_required_pruning_ratio``, in hybrid's own form). The rule reads counts only, never the clock,
so a search with it expands the same states on every run and on either core.
"""

from __future__ import annotations

from dataclasses import dataclass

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
        may_add, may_delete, need_true, need_false, condition_reads = [], [], [], [], []
        for op in ops:
            add, delete, true, false, condition = op.add, op.delete, 0, 0, 0
            for pos, neg in op.preconditions:
                true |= pos
                false |= neg
            for e in op.conditional:
                add |= e.add
                delete |= e.delete
                condition |= e.condition_true | e.condition_false
            may_add.append(add)
            may_delete.append(delete)
            need_true.append(true)
            need_false.append(false)
            condition_reads.append(condition)
        adders = [0] * n_atoms
        deleters = [0] * n_atoms
        true_readers = [0] * n_atoms  # operators whose precondition needs the atom true
        false_readers = [0] * n_atoms  # ... needs it false
        condition_readers = [0] * n_atoms  # operators with an effect condition on the atom
        for o in range(len(ops)):
            bit = 1 << o
            for table, mask in (
                (adders, may_add[o]),
                (deleters, may_delete[o]),
                (true_readers, need_true[o]),
                (false_readers, need_false[o]),
                (condition_readers, condition_reads[o]),
            ):
                for a in _bits(mask):
                    table[a] |= bit
        self.adders = adders
        self.deleters = deleters
        self.true_readers = true_readers
        self.false_readers = false_readers
        self.condition_readers = condition_readers
        self.may_add = may_add
        self.may_delete = may_delete
        self.need_true = need_true
        self.need_false = need_false
        self.condition_reads = condition_reads
        if len(ops) <= PRECOMPUTE_OPERATORS:
            self.interferes = [self._interference(o) for o in range(len(ops))]
        else:  # ops x ops bits would not fit: computed when asked, the recent ones kept
            self.interferes = _LazyInterference(self._interference)
        self.preconditions = [op.preconditions for op in ops]
        self.goal = task.goal

    def _interference(self, o: int) -> int:
        """The operators that interfere with operator ``o`` (as a mask): those ``o`` may disable or
        may not commute with, and those that may disable ``o`` or change what its effect
        conditions read (the relation is symmetric)."""
        adders, deleters = self.adders, self.deleters
        true_readers, false_readers, condition_readers = (
            self.true_readers,
            self.false_readers,
            self.condition_readers,
        )
        mask = 0
        for a in _bits(self.may_delete[o]):
            mask |= true_readers[a] | adders[a] | condition_readers[a]
        for a in _bits(self.may_add[o]):
            mask |= false_readers[a] | deleters[a] | condition_readers[a]
        for a in _bits(self.need_true[o]):
            mask |= deleters[a]
        for a in _bits(self.need_false[o]):
            mask |= adders[a]
        for a in _bits(self.condition_reads[o]):
            mask |= adders[a] | deleters[a]
        return mask & ~(1 << o)

    def _enablers(self, clauses, state: int, stubborn: int) -> int:
        """Operators that can satisfy one chosen unsatisfied literal of every clause (a necessary
        enabling set, or for the goal a disjunctive action landmark). Any choice keeps the set
        stubborn; the one taken adds the fewest operators not already in ``stubborn``, then the
        fewest achievers (a goal that twenty pourings could make true but one tap too picks the tap;
        a ``keep`` that needs the kettle held or the sink near picks the one the set already has)."""
        adders, deleters = self.adders, self.deleters
        mask = 0
        for pos, neg in clauses:
            best = None
            best_key = None
            for atom_mask, table in ((pos & ~state, adders), (neg & state, deleters)):
                while atom_mask:
                    low = atom_mask & -atom_mask
                    atom_mask ^= low
                    candidate = table[low.bit_length() - 1]
                    key = ((candidate & ~stubborn).bit_count(), candidate.bit_count())
                    if best_key is None or key < best_key:
                        best, best_key = candidate, key
                        if key[0] == 0:
                            break
                if best_key is not None and best_key[0] == 0:
                    break
            if best is not None:
                mask |= best
                stubborn |= best
        return mask

    def _closure(self, stubborn: int, state: int, applicable: int) -> int:
        """The strong stubborn set grown from the operators in ``stubborn``: interfering operators
        of its applicable ones, a necessary enabling set of its inapplicable ones."""
        todo = stubborn
        interferes, preconditions = self.interferes, self.preconditions
        while todo:
            low = todo & -todo
            todo ^= low
            o = low.bit_length() - 1
            new = interferes[o] if applicable & low else self._enablers(preconditions[o], state, stubborn)
            new &= ~stubborn
            if new:
                stubborn |= new
                todo |= new
            if applicable & ~stubborn == 0:
                break  # every applicable operator is in: no reduction possible
        return stubborn

    def prune(self, state: int, applicable: int) -> int:
        """The applicable operators of a strong stubborn set of ``state`` (not a goal state)."""
        if applicable & (applicable - 1) == 0:
            return applicable  # zero or one operator: nothing to reduce
        return applicable & self._closure(self._enablers(self.goal, state, 0), state, applicable)


@dataclass(frozen=True)
class SwitchOff:
    """When a search stops computing stubborn sets: after ``after`` expansions with them, if they
    pruned less than ``min_pruned`` of the applicable operators over those expansions (operators
    summed over the expansions, so a state with many operators weighs more)."""

    after: int = 1000
    """Expansions with stubborn sets before the check (Fast Downward's default too)."""
    min_pruned: float = 0.2
    """The pruned share below which they stop: 0 never stops them, above 1 stops them at the check."""

    def stops(self, applicable: int, kept: int) -> bool:
        """Whether the sets stop, given the applicable operators and those kept, summed over the
        first ``after`` expansions (the compiled core computes the same float comparison)."""
        return float(applicable - kept) < self.min_pruned * float(applicable)


SWITCH_OFF = SwitchOff()  # the searches' default rule


class Pruning:
    """One search's strong stubborn sets with the switch-off rule: call it with a state (not a goal
    state) and its applicable operators for the operators to expand. It counts the applicable and
    the kept operators of its first ``rule.after`` calls, then either goes on pruning or, from then
    on, returns every applicable operator (``rule=None``: it never stops)."""

    def __init__(self, sets: StubbornSets, rule: SwitchOff | None = SWITCH_OFF):
        self.sets = sets
        self.rule = rule
        self.calls = 0
        self.applicable = 0  # summed over the calls that pruned
        self.kept = 0
        self.off_after: int | None = None  # the calls after which the rule stopped the sets

    def __call__(self, state: int, applicable: int) -> int:
        if self.off_after is not None:
            return applicable
        kept = self.sets.prune(state, applicable)
        self.calls += 1
        self.applicable += applicable.bit_count()
        self.kept += kept.bit_count()
        rule = self.rule
        if rule is not None and self.calls == rule.after and rule.stops(self.applicable, self.kept):
            self.off_after = self.calls
        return kept

    def stats(self) -> dict:
        """What the sets did: the share of applicable operators they pruned while on, and after how
        many expansions the rule stopped them (absent: never)."""
        share = (self.applicable - self.kept) / self.applicable if self.applicable else 0.0
        return {
            "stubborn_sets": True,
            "pruned_share": round(share, 4),
            **({"stubborn_sets_off_after": self.off_after} if self.off_after is not None else {}),
        }
