"""Write a grounded task as a ground STRIPS domain and problem, for tools without conditional
effects or negative preconditions (PDDLGym). Used by the benchmarks only.

Every atom becomes a 0-ary predicate, with a complement predicate for "does not hold"; an operator
with conditional effects becomes one action per precondition clause and per truth assignment to
the atoms its effect conditions read, so the compiled task has the same transitions.
"""

from __future__ import annotations

import itertools
from pathlib import Path

from hybrid.model.task import Task


def _bits(mask: int) -> list[int]:
    out, i = [], 0
    while mask:
        if mask & 1:
            out.append(i)
        mask >>= 1
        i += 1
    return out


def export_strips(task: Task, folder: Path, max_variants: int = 256) -> tuple[Path, Path, dict[str, int]]:
    """Returns (domain file, problem file, action name -> operator index)."""
    folder.mkdir(parents=True, exist_ok=True)

    def name(i: int) -> str:
        atom = task.atoms[i]
        return "-".join((atom.predicate, *atom.args)).replace("_", "-")

    n = len(task.atoms)
    lines = ["(define (domain ground)", "  (:requirements :strips)", "  (:predicates"]
    lines += [f"    ({name(i)}) (not-{name(i)})" for i in range(n)]
    lines.append("  )")
    actions: dict[str, int] = {}
    for index, op in enumerate(task.operators):
        read = 0
        for e in op.conditional:
            read |= e.condition_true | e.condition_false
        for c, (pos, neg) in enumerate(op.preconditions):
            free = _bits(read & ~pos & ~neg)
            if 2 ** len(free) > max_variants:
                raise ValueError(f"{op.name}: too many variants to compile")
            for values in itertools.product((0, 1), repeat=len(free)):
                assumed = pos | sum(1 << b for b, v in zip(free, values, strict=True) if v)
                add, delete = op.add, op.delete
                for e in op.conditional:
                    if assumed & e.condition_true == e.condition_true and not assumed & e.condition_false:
                        add |= e.add
                        delete |= e.delete
                delete &= ~add
                pre = [f"({name(i)})" for i in _bits(assumed)]
                pre += [f"(not-{name(i)})" for i in _bits(neg | (sum(1 << b for b in free) & ~assumed))]
                eff = [f"({name(i)}) (not (not-{name(i)}))" for i in _bits(add)]
                eff += [f"(not ({name(i)})) (not-{name(i)})" for i in _bits(delete)]
                action = f"op{index}-c{c}-v{''.join(map(str, values)) or 'x'}"
                actions[action] = index
                lines.append(f"  (:action {action} :parameters ()")
                lines.append(f"    :precondition (and {' '.join(pre)})")
                lines.append(f"    :effect (and {' '.join(eff)}))")
    lines.append(")")
    domain = folder / "domain.pddl"
    domain.write_text("\n".join(lines) + "\n")
    init = [f"({name(i)})" if task.initial_state >> i & 1 else f"(not-{name(i)})" for i in range(n)]
    pos, neg = task.goal[0]
    goal = [f"({name(i)})" for i in _bits(pos)] + [f"(not-{name(i)})" for i in _bits(neg)]
    problem_dir = folder / "problems"
    problem_dir.mkdir(exist_ok=True)
    problem = problem_dir / "problem.pddl"
    problem.write_text(
        f"(define (problem ground-problem) (:domain ground)\n  (:objects)\n  (:init {' '.join(init)})\n"
        f"  (:goal (and {' '.join(goal)})))\n"
    )
    return domain, problem, actions
