"""Plans as text: the IPC format, one ``(action arg ...)`` per line, ``;`` starts a comment.

:func:`read_plan` turns a plan file into operator indices of a task, with a
:class:`~hybrid.errors.PlanFileError` naming the line of an unknown action, a wrong arity or an
unknown object. Whether the plan is *valid* (applicable step by step) is the comparator's
question, not this module's.

Under action costs a plan file ends as Fast Downward writes it, ``; cost = 14 (general cost)``
(:func:`format_plan`); :func:`plan_cost_line` reads that comment back (the IPC's validators and
Fast Downward's plans carry it; a plan without it says nothing about its cost).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from hybrid.errors import Location, PlanFileError, read_text
from hybrid.model.task import Task
from hybrid.text import article, count


@dataclass(frozen=True)
class PlanStep:
    """One line of a plan. ``operator`` is None for a well-typed action the grounder pruned
    because no reachable state allows it (it can never be applied); ``line`` is None for a step
    that does not come from a file."""

    line: int | None
    schema: str
    args: tuple[str, ...]
    operator: int | None

    @property
    def name(self) -> str:
        return f"({' '.join((self.schema, *self.args))})"


def parse_plan_text(text: str, task: Task, path: str | None = None) -> list[PlanStep]:
    schemas = {s.name: s for s in task.schemas}
    objects = {name for name, _ in task.objects}
    steps: list[PlanStep] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        where = Location(path, number, 1)
        if not (line.startswith("(") and line.endswith(")")):
            # "0: (move a b) [1]" as some planners write it
            if ":" in line and "(" in line and ")" in line:
                line = line[line.index("(") : line.rindex(")") + 1]
            else:
                raise PlanFileError(f"expected '(action arg ...)', found {raw.strip()!r}", location=where)
        parts = line[1:-1].lower().split()
        if not parts:
            raise PlanFileError("empty action '()'", location=where)
        name, args = parts[0], tuple(parts[1:])
        if name not in schemas:
            raise PlanFileError(
                f"unknown action '{name}'",
                location=where,
                hint="actions of this domain: " + ", ".join(schemas),
            )
        schema = schemas[name]
        if len(args) != len(schema.parameters):
            signature = " ".join(f"{p.name} - {p.type}" for p in schema.parameters)
            raise PlanFileError(
                f"action '{name}' takes {count(len(schema.parameters), 'argument')}, found {len(args)}",
                location=where,
                hint=f"it is declared as ({name} {signature})".replace(" )", ")"),
            )
        for arg in args:
            if arg not in objects:
                raise PlanFileError(f"unknown object '{arg}' in ({name} {' '.join(args)})", location=where)
        key = (name, args)
        if key not in task.operator_index:
            types = dict(task.objects)
            wrong = [
                (a, p.type)
                for a, p in zip(args, schema.parameters, strict=True)
                if not task.is_subtype(types[a], p.type)
            ]
            if wrong:
                a, t = wrong[0]
                raise PlanFileError(
                    f"'{a}' is of type {types[a]}, but {name} needs {article(t)} there", location=where
                )
        steps.append(PlanStep(number, name, args, task.operator_index.get(key)))
    return steps


def read_plan(path: str | Path, task: Task) -> list[PlanStep]:
    """The steps of a plan file (see :class:`PlanStep`)."""
    return parse_plan_text(read_text(path, "plan"), task, str(path))


_COST_LINE = re.compile(r"^\s*;\s*cost\s*=\s*(\d+)\s*(?:\((unit|general) cost\))?\s*$", re.IGNORECASE)


def format_plan(task: Task, operators: list[int]) -> str:
    """The plan in the IPC format; under action costs a last line ``; cost = N (general cost)``
    (unit-cost tasks keep the plain list of actions)."""
    text = "".join(task.operators[i].name + "\n" for i in operators)
    if not task.unit_costs:
        text += f"; cost = {task.plan_cost(operators)} (general cost)\n"
    return text


def plan_cost_line(text: str) -> int | None:
    """The cost a plan file declares in a ``; cost = N (general cost)`` (or ``(unit cost)``)
    comment, the last one when there are several; None when it declares none."""
    found = None
    for raw in text.splitlines():
        match = _COST_LINE.match(raw)
        if match:
            found = int(match.group(1))
    return found
