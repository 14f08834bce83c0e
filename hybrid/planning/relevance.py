"""Relevance analysis: drop what cannot matter for the goal, keeping every plan's length.

An atom is relevant when the goal reads it, or a precondition of a relevant operator, or the
condition of a conditional effect that changes a relevant atom. An operator is relevant when one of
its effects changes a relevant atom. Irrelevant operators only change irrelevant atoms and nothing
relevant reads those, so removing them from any plan leaves a valid plan that reaches the goal, and
planning on the projection onto relevant atoms is sound and keeps optimal lengths. For the kitchen
this removes, say, the stove's burners from making breakfast, which divides the state space by 16.

With derived predicates, a relevant derived atom makes every atom its axioms read relevant (an
operator changes it only through them), and the projection keeps the axioms of relevant derived
atoms: a derived atom is a function of the state's other atoms, and those it depends on stay.

Before it, :func:`without_implied_clauses` drops the precondition clauses that imply another clause
of the same operator in every reachable state (near a burner implies near the stove), so that the
atoms only those clauses read become irrelevant too.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from hybrid.model.task import ConditionalEffect, Operator, Task, set_bits


@dataclass(frozen=True)
class Projection:
    """A task restricted to relevant atoms and operators; ``operators[i]`` is the original index of
    the projected task's operator i."""

    task: Task
    operators: tuple[int, ...]
    relevant_atoms: int

    def original_plan(self, plan) -> tuple[int, ...]:
        return tuple(self.operators[i] for i in plan)


def _changes(op: Operator) -> int:
    mask = op.add | op.delete
    for e in op.conditional:
        mask |= e.add | e.delete
    return mask


def relevant_projection(task: Task) -> Projection:
    relevant = 0
    for pos, neg in task.goal:
        relevant |= pos | neg
    chosen: set[int] = set()
    changed = True
    while changed:
        changed = False
        for axiom in task.axioms:
            if relevant >> axiom.atom & 1:
                read = axiom.condition_true | axiom.condition_false
                if read & ~relevant:
                    relevant |= read
                    changed = True
        for index, op in enumerate(task.operators):
            touches = op.add | op.delete
            read = 0
            for e in op.conditional:
                if (e.add | e.delete) & relevant:
                    touches |= e.add | e.delete
                    read |= e.condition_true | e.condition_false
            if not touches & relevant:
                continue
            for pos, neg in op.preconditions:
                read |= pos | neg
            if index not in chosen or read & ~relevant:
                chosen.add(index)
                if read & ~relevant:
                    relevant |= read
                    changed = True
    kept = tuple(sorted(chosen))
    operators = []
    for index in kept:
        op = task.operators[index]
        conditional = tuple(
            ConditionalEffect(e.condition_true, e.condition_false, e.add & relevant, e.delete & relevant)
            for e in op.conditional
            if (e.add | e.delete) & relevant
        )
        operators.append(
            Operator(
                op.schema,
                op.args,
                op.preconditions,
                op.add & relevant,
                op.delete & relevant,
                conditional,
                op.cost,
            )
        )
    axioms = tuple(axiom for axiom in task.axioms if relevant >> axiom.atom & 1)
    projected = replace(
        task,
        operators=tuple(operators),
        initial_state=task.initial_state & relevant,
        axioms=axioms,
        derived_atoms=task.derived_atoms & relevant,
    )
    return Projection(projected, kept, relevant)


def implied_atoms(task: Task, start: int | None = None) -> list[int]:
    """For each atom ``a``, a mask of atoms that hold in every reachable state where ``a`` holds:
    atoms never deleted that every effect adding ``a`` adds too (and the initial state has, if it
    has ``a``). A robot near a burner is near the stove: every move that gets it near the burner
    gets it near the stove, and nothing makes it leave. The rule is inductive, so it holds in every
    state reachable from a start state that satisfies it; ``start`` (a search from another state
    than the initial one, reachable or not) is held to it as the initial state is."""
    n = len(task.atoms)
    everything = (1 << n) - 1
    deleted = task.derived_atoms  # a derived atom may turn false after any step
    for op in task.operators:
        deleted |= op.delete
        for e in op.conditional:
            deleted |= e.delete
    kept = everything & ~deleted
    implied = [kept] * n
    for state in (task.initial_state,) if start is None else (task.initial_state, start):
        for a in set_bits(state):
            implied[a] &= state
    for op in task.operators:
        for together, added in (
            (op.add, op.add),
            *((op.add | e.add, e.add & ~op.add) for e in op.conditional),
        ):
            for a in set_bits(added):
                implied[a] &= together
    for a in set_bits(task.derived_atoms):  # no operator adds it: nothing is known to come with it
        implied[a] = 0
    return [mask & ~(1 << a) for a, mask in enumerate(implied)]


def without_implied_clauses(task: Task, start: int | None = None) -> Task:
    """``task`` without the precondition clauses that imply another clause of the same operator in
    every reachable state (:func:`implied_atoms`): the operator applies in exactly the same
    reachable states, so plans and their lengths are those of ``task``, operator by operator.

    ``keep kettle stovefire_1`` may be done near the burner or near the stove; being near the burner
    implies being near the stove, so the first clause goes. Then nothing reads "near the burner"
    any more, the relevance projection drops it, and the nine moves that get the robot near the
    stove (to it, a burner or a knob) lead to one state instead of nine. ``start``: the state a
    search begins in, when it is not the initial one (:func:`implied_atoms`).
    """
    implied = None
    operators = []
    changed = False
    for op in task.operators:
        if len(op.preconditions) < 2:
            operators.append(op)
            continue
        if implied is None:
            implied = implied_atoms(task, start)
        clauses = list(op.preconditions)
        index = 0
        while index < len(clauses):
            pos, neg = clauses[index]
            closure = pos
            for a in set_bits(pos):
                closure |= implied[a]
            if any(
                other != index and other_pos & ~closure == 0 and other_neg & ~neg == 0
                for other, (other_pos, other_neg) in enumerate(clauses)
            ):
                del clauses[index]  # another clause, still kept, holds whenever this one does
                changed = True
            else:
                index += 1
        operators.append(
            replace(op, preconditions=tuple(clauses)) if len(clauses) < len(op.preconditions) else op
        )
    return replace(task, operators=tuple(operators)) if changed else task
