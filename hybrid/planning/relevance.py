"""Relevance analysis: drop what cannot matter for the goal, keeping every plan's length.

An atom is relevant when the goal reads it, or a precondition of a relevant operator, or the
condition of a conditional effect that changes a relevant atom. An operator is relevant when one of
its effects changes a relevant atom. Irrelevant operators only change irrelevant atoms and nothing
relevant reads those, so removing them from any plan leaves a valid plan that reaches the goal, and
planning on the projection onto relevant atoms is sound and keeps optimal lengths. For the kitchen
this removes, say, the stove's burners from making breakfast, which divides the state space by 16.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from hybrid.model.task import ConditionalEffect, Operator, Task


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
                op.schema, op.args, op.preconditions, op.add & relevant, op.delete & relevant, conditional
            )
        )
    projected = replace(task, operators=tuple(operators), initial_state=task.initial_state & relevant)
    return Projection(projected, kept, relevant)
