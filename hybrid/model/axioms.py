"""Derived predicates: stratifying the axioms, and evaluating them in a state.

An axiom ``(:derived (above ?x ?y) CONDITION)`` says ``above`` holds of its arguments whenever the
condition does. A derived predicate is never changed by an action: after every step its atoms are
computed again from the state's other atoms, as the least fixpoint of the axioms, stratum by
stratum (PDDL 2.2's semantics, which Fast Downward implements too).

* :func:`stratify` (lifted, while the domain is checked): a derived predicate that an axiom reads
  negatively must be settled before that axiom's predicate, so it sits in a lower stratum; one that
  is read positively, in the same or a lower one. Negation inside a cycle of derived predicates has
  no stratification: a :class:`~hybrid.errors.PDDLSemanticError` names the axiom (file, line).
* :class:`AxiomEvaluator` (ground, on the task's bitmasks): a state with its derived atoms
  recomputed. Each stratum starts with its derived atoms false; every rule of the stratum is tried
  once, then only the rules that read an atom just derived (semi-naive), until nothing new holds.
  Negative conditions read only basic atoms and lower strata, which no longer change.

A task without axioms never builds an evaluator: the simulator and the searches take their
axiom-free paths unchanged (``task.axioms`` is empty).
"""

from __future__ import annotations

from collections.abc import Iterable

from hybrid.errors import Location, PDDLSemanticError
from hybrid.model.lifted import Axiom, Formula


def _dependencies(formula: Formula, derived: set[str], positive: bool, out: set[tuple[str, bool]]) -> None:
    """The derived predicates ``formula`` reads, each with whether it is read positively (under an
    even number of negations; ``imply`` is already ``(or (not A) B)`` in lifted formulas)."""
    kind = formula[0]
    if kind == "atom":
        if formula[1] in derived:
            out.add((formula[1], positive))
    elif kind == "not":
        _dependencies(formula[1], derived, not positive, out)
    elif kind in ("and", "or"):
        for part in formula[1]:
            _dependencies(part, derived, positive, out)
    elif kind in ("forall", "exists"):
        _dependencies(formula[2], derived, positive, out)


def reads(formula: Formula, derived: Iterable[str]) -> set[tuple[str, bool]]:
    """(derived predicate, read positively) pairs of ``formula``."""
    out: set[tuple[str, bool]] = set()
    _dependencies(formula, set(derived), True, out)
    return out


def stratify(axioms: tuple[Axiom, ...]) -> dict[str, int]:
    """Every derived predicate's stratum (0 first): strictly above the predicates its axioms read
    negatively, at least at those they read positively. Unstratifiable axioms (negation through a
    cycle) raise a :class:`PDDLSemanticError` at the first axiom whose negative reading closes one."""
    derived = {axiom.predicate for axiom in axioms}
    edges: dict[str, set[tuple[str, bool]]] = {name: set() for name in derived}
    for axiom in axioms:
        edges[axiom.predicate] |= reads(axiom.condition, derived)
    stratum = dict.fromkeys(derived, 0)
    # longest paths with negative edges weighing 1: more than len(derived) rounds of growth mean
    # a cycle through a negative edge
    for _ in range(len(derived) + 1):
        changed = False
        for name in sorted(derived):
            for other, positive in edges[name]:
                need = stratum[other] + (0 if positive else 1)
                if stratum[name] < need:
                    stratum[name] = need
                    changed = True
        if not changed:
            return stratum
    for axiom in axioms:
        for other, positive in sorted(reads(axiom.condition, derived)):
            if not positive and _reaches(edges, other, axiom.predicate):
                loop = "itself" if other == axiom.predicate else f"'{other}', which depends on it"
                raise PDDLSemanticError(
                    f"the axioms cannot be stratified: the axiom of '{axiom.predicate}' reads the "
                    f"negation of {loop}",
                    location=axiom.location or Location(None),
                    hint="a derived predicate may not depend on its own negation (through any "
                    "chain of axioms); rewrite the axioms so negation reads lower strata only",
                )
    raise AssertionError("strata kept growing without a negative cycle")  # pragma: no cover


def _reaches(edges: dict[str, set[tuple[str, bool]]], start: str, target: str) -> bool:
    """Whether ``start``'s axioms read ``target`` through some chain of axioms (or are it)."""
    seen, stack = {start}, [start]
    while stack:
        name = stack.pop()
        if name == target:
            return True
        for other, _ in edges[name]:
            if other not in seen:
                seen.add(other)
                stack.append(other)
    return False


class AxiomEvaluator:
    """``evaluator(state)``: ``state`` with its derived atoms recomputed from its other atoms.

    ``axioms`` are ground rules (:class:`~hybrid.model.task.Axiom`); ``derived`` the mask of every
    derived atom (those no rule derives are always false)."""

    def __init__(self, axioms, derived: int):
        self.derived = derived
        self.keep = ~derived
        strata: dict[int, list] = {}
        for axiom in axioms:
            strata.setdefault(axiom.stratum, []).append(
                (1 << axiom.atom, axiom.condition_true, axiom.condition_false)
            )
        self.strata = []
        for level in sorted(strata):
            rules = tuple(strata[level])
            heads = 0
            for head, _, _ in rules:
                heads |= head
            # per atom of this stratum: the rules whose positive condition reads it
            triggers: dict[int, list] = {}
            for rule in rules:
                inside = rule[1] & heads
                while inside:
                    low = inside & -inside
                    inside ^= low
                    triggers.setdefault(low, []).append(rule)
            self.strata.append((rules, {bit: tuple(r) for bit, r in triggers.items()}))

    def __call__(self, state: int) -> int:
        state &= self.keep
        for rules, triggers in self.strata:
            before = state
            for head, true, false in rules:
                if state & true == true and not state & false:
                    state |= head
            new = state & ~before
            while new and triggers:
                fresh = 0
                while new:
                    low = new & -new
                    new ^= low
                    for head, true, false in triggers.get(low, ()):
                        if not state & head and state & true == true and not state & false:
                            state |= head
                            fresh |= head
                new = fresh
        return state
