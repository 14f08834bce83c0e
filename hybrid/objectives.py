"""Objectives: named goals on a domain's problems, read from ``domains/<name>/objectives.toml``.

An objective picks a problem and a goal: the problem's own, the state a reference plan ends in
(the paper derives its goals by executing the annotated minimal sequence), or a list of atoms.
:func:`task_for_objective` returns the task with that goal; :func:`goal_from_plan` is the
derivation on its own.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from hybrid.domains import DomainEntry, find_domain
from hybrid.errors import Location, PDDLSemanticError, PlanFileError, UsageError
from hybrid.model import load_task
from hybrid.model.task import Task, parse_atom
from hybrid.plans import PlanStep, read_plan
from hybrid.sim import simulator_of


@dataclass(frozen=True)
class Objective:
    name: str
    domain: str
    problem: str
    goal: str | tuple[str, ...]
    reference_plan: Path | None
    description: str = ""
    veil500: str | None = None
    source: str | None = None  # the objectives.toml it came from


KEYS = {"problem", "goal", "reference_plan", "description", "veil500"}


def load_objectives(entry: DomainEntry) -> dict[str, Objective]:
    """The objectives of a domain folder (empty when it has no objectives.toml)."""
    path = entry.folder / "objectives.toml"
    if not path.is_file():
        return {}
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        text = str(exc)
        match = re.search(r"line (\d+), column (\d+)", text)
        where = (
            Location(str(path), int(match.group(1)), int(match.group(2))) if match else Location(str(path))
        )
        raise UsageError(
            f"objectives file is not valid TOML: {re.sub(r' [(]at line.*', '', text)}", location=where
        ) from None
    problems = entry.problems()
    out = {}
    for name, spec in data.items():
        where = Location(str(path), _line_of(path, name))
        if not isinstance(spec, dict):
            raise UsageError(f'[{name}] must be a table of keys such as problem = "..."', location=where)
        unknown = sorted(set(spec) - KEYS)
        if unknown:
            raise UsageError(
                f"objective [{name}] has unknown key(s) {', '.join(unknown)}",
                location=where,
                hint=f"the keys are {', '.join(sorted(KEYS))}",
            )
        if "problem" not in spec:
            raise UsageError(f"objective [{name}] needs a 'problem'", location=where)
        if spec["problem"] not in problems:
            raise UsageError(
                f"objective [{name}] names problem {spec['problem']!r}, which {entry.name} does not have",
                location=where,
                hint=f"its problems: {', '.join(problems) or 'none'}",
            )
        goal = spec.get("goal", "problem")
        if isinstance(goal, list):
            for atom in goal:
                if not isinstance(atom, str) or not re.fullmatch(
                    r"\(\s*(not\s*\(\s*[^()\s]+[^()]*\)|[^()\s]+[^()]*)\s*\)", atom.strip()
                ):
                    raise UsageError(
                        f'objective [{name}]: {atom!r} is not an atom such as "(on a b)" or "(not (on a b))"',
                        location=where,
                    )
            goal = tuple(goal)
        elif goal not in ("problem", "plan"):
            raise UsageError(
                f'objective [{name}]: goal must be "problem", "plan" or a list of atoms', location=where
            )
        plan = spec.get("reference_plan")
        if goal == "plan" and not plan:
            raise UsageError(f'objective [{name}]: goal = "plan" needs a reference_plan', location=where)
        out[name] = Objective(
            name,
            entry.name,
            spec["problem"],
            goal,
            entry.folder / plan if plan else None,
            spec.get("description", ""),
            spec.get("veil500"),
            str(path),
        )
    return out


def _line_of(path: Path, name: str) -> int | None:
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if line.strip() in (f"[{name}]", f'["{name}"]'):
            return number
    return None


def find_objective(domain: str, name: str) -> Objective:
    entry = find_domain(domain)
    objectives = load_objectives(entry)
    if name not in objectives:
        raise UsageError(
            f"domain {domain!r} has no objective {name!r}",
            hint=f"its objectives: {', '.join(objectives) or 'none (no objectives.toml)'}",
        )
    return objectives[name]


def goal_from_plan(task: Task, steps: list[PlanStep]) -> tuple[int, int]:
    """Execute a reference plan; return (final state, goal mask: every atom true in it)."""
    state = task.initial_state
    for step in steps:
        if step.operator is None or not task.operators[step.operator].applicable(state):
            raise PlanFileError(
                f"reference plan step {step.name} does not apply", location=Location(None, step.line)
            )
        state = simulator_of(task).successor(state, step.operator)
    return state, state


def with_goal(task: Task, must_hold: int, must_not_hold: int = 0) -> Task:
    """The same task with a conjunctive goal given as masks."""
    return replace(task, goal=((must_hold, must_not_hold),))


def task_for_objective(objective: Objective) -> Task:
    from hybrid.domains import resolve

    task = load_task(*resolve(objective.domain, objective.problem))
    if objective.goal == "problem":
        return task
    if objective.goal == "plan":
        _, goal = goal_from_plan(task, read_plan(objective.reference_plan, task))
        return with_goal(task, goal)
    where = None
    if objective.source:
        where = Location(objective.source, _line_of(Path(objective.source), objective.name))
    return with_goal(task, *goal_masks(task, objective.goal, f"objective {objective.name}", where))


def goal_masks(
    task: Task, atoms: Sequence[str], label: str = "--goal", where: Location | None = None
) -> tuple[int, int]:
    """(must hold, must not hold) of a goal given as atoms such as ``"(on a b)"`` or
    ``"(not (on a b))"``; an atom the task cannot have as a goal is a PDDLSemanticError that says
    why (``label`` names where the atoms come from)."""
    pos = neg = 0
    for text in atoms:
        text = text.strip()
        negative = text.startswith("(not ")
        try:
            atom = parse_atom(text[5:-1] if negative else text)
        except ValueError:
            raise UsageError(
                f"{label}: {text!r} is not an atom", hint='write it as "(on a b)" or "(not (on a b))"'
            ) from None
        if atom not in task.atom_index:
            objects = {name for name, _ in task.objects}
            unknown = [a for a in atom.args if a not in objects]
            if unknown:
                why = f"{', '.join(unknown)} is not an object of {task.name}"
            elif atom.predicate not in dict(task.predicates):
                why = f"{atom.predicate} is not a predicate of {task.domain_name}"
            else:
                why = "it is a static fact or can never become true"
            raise PDDLSemanticError(f"{label}: {atom} cannot be a goal: {why}", location=where)
        bit = 1 << task.atom_index[atom]
        if negative:
            neg |= bit
        else:
            pos |= bit
    return pos, neg


def task_named(
    domain: str, problem: str | None, objective: str | None = None, goal: Sequence[str] | None = None
) -> tuple[Task, Objective | None]:
    """The task a user names as DOMAIN [PROBLEM] [--objective NAME] [--goal ATOM ...], and the
    objective if any. ``goal`` replaces the problem's goal with these atoms."""
    from hybrid.domains import resolve

    if goal:
        if objective:
            raise UsageError("give --objective or --goal, not both", hint="an objective has its own goal")
        if not problem:
            raise UsageError("--goal needs a PROBLEM", hint="see `hybrid domains` for the problems")
        task = load_task(*resolve(domain, problem))
        return with_goal(task, *goal_masks(task, goal)), None
    if objective:
        found = find_objective(domain, objective)
        if problem and problem != found.problem:
            raise UsageError(f"objective {found.name!r} is on problem {found.problem!r}, not {problem!r}")
        return task_for_objective(found), found
    if not problem:
        raise UsageError("name a PROBLEM or an --objective", hint="see `hybrid domains` for both")
    return load_task(*resolve(domain, problem)), None
