"""h+, the cost of an optimal plan of the delete relaxation, found by search: a yardstick for the
admissible heuristics (blind <= hmax <= LM-cut <= h+ <= h*), not a heuristic to search with (one
value is a whole A* search; on VEIL-500's hardest goals 1-60 s of CPU, docs/planning.md).

The delete-free task is the relaxation :class:`~hybrid.planning.heuristics.RelaxedTask` reads: a
negative condition ``(not p)`` that a precondition, an effect condition or the goal reads becomes
an atom of its own ("p is false"), true where ``p`` is false at the start and added by every
operator that deletes ``p``; nothing is deleted. One operator per precondition clause, as
``RelaxedTask`` has one budget per clause, keeping the effects whose condition does not contradict
the clause; clauses and effects that contradict themselves never fire and are left out, as there.
A conditional effect stays conditional: it fires when its condition holds where the operator is
applied, as in the relaxed semantics of Fast Downward's h+ (an operator can be applied again, at
its cost again, once more of its conditions hold).

:func:`hplus` runs hybrid's A* with LM-cut on it (LM-cut is admissible on the delete-free task), so
its cost is h+ of the state exactly when the search is solved; a search stopped at a limit gives
the lower bound it proved.
"""

from __future__ import annotations

from dataclasses import replace

from hybrid.model.task import Atom, ConditionalEffect, Operator, Task, set_bits
from hybrid.planning.heuristics import negated_conditions


def delete_free(task: Task, state: int | None = None) -> Task:
    """The delete relaxation of ``task`` from ``state`` (default: its initial state) as a task of
    its own (see the module docstring). Tasks with derived predicates are refused (their negated
    derived atoms have no relaxed meaning here)."""
    if task.axioms:
        raise ValueError("delete_free: tasks with derived predicates (axioms) are not supported")
    state = task.initial_state if state is None else state
    n = len(task.atoms)
    negated = negated_conditions(task)
    false_atom = {atom: n + k for k, atom in enumerate(set_bits(negated))}

    def as_false_atoms(mask: int) -> int:
        out = 0
        for atom in set_bits(mask & negated):
            out |= 1 << false_atom[atom]
        return out

    operators = []
    for op in task.operators:
        for pos, neg in op.preconditions:
            if pos & neg:
                continue
            effects = tuple(
                ConditionalEffect(
                    effect.condition_true | as_false_atoms(effect.condition_false),
                    0,
                    effect.add | as_false_atoms(effect.delete),
                    0,
                )
                for effect in op.conditional
                if not (effect.condition_true | pos) & (effect.condition_false | neg)
            )
            operators.append(
                Operator(
                    op.schema,
                    op.args,
                    ((pos | as_false_atoms(neg), 0),),
                    op.add | as_false_atoms(op.delete),
                    0,
                    effects,
                    op.cost,
                )
            )
    atoms = task.atoms + tuple(Atom(f"not-{task.atoms[a].predicate}", task.atoms[a].args) for a in false_atom)
    return replace(
        task,
        atoms=atoms,
        operators=tuple(operators),
        initial_state=state | as_false_atoms(~state),
        goal=tuple((pos | as_false_atoms(neg), 0) for pos, neg in task.goal if not pos & neg),
    )


def hplus(task: Task, state: int | None = None, limits=None):
    """h+ of ``state`` (default: the initial state): hybrid's A* with LM-cut (the compiled core
    where it runs) on :func:`delete_free`'s task. A solved result's ``cost`` is h+; an unsolvable
    one says h+ is infinite (so is h*); a stopped one carries the bound it proved in
    ``stats["lower_bound"]``. Operators of the result are the delete-free task's (one per clause)."""
    from hybrid.planning.compiled import run_astar

    return run_astar(delete_free(task, state), limits, heuristic="lmcut")
