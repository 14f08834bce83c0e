"""A plan checked on Fast Downward's translation of the PDDL files: a validator that shares nothing
with hybrid's reader and grounder.

unified-planning's validator (what ``bench/bench_ipc.py`` runs on every plan) reads the files with
unified-planning's own reader, which refuses some IPC domains: derived predicates, a type under two
parents, a predicate named like a keyword. Fast Downward's translator reads all of them. This runs
the translator alone (``fast-downward.py --translate``), reads the finite-domain task it writes
(``output.sas``, format version 3: variables with their axiom layers, the initial state, the goal,
operators with prevail conditions and conditional effects, axioms), and replays the plan on it by
names: each step's operator must be in the translation and applicable (one of them, where the
translator split an action into several of one name), its effects whose conditions
hold in the state before are applied, and the derived variables are computed again after every step
as Fast Downward does (every derived variable back to its default value, then layer by layer each
layer's rules until nothing changes). The plan is valid when the goal holds at the end; its cost is
the operators' costs under the task's metric (their count without one).

It checks hybrid's plans against an independent reading of the files, as unified-planning's
validator does where its reader takes them; it cannot check an operator the translator dropped as
unreachable or irrelevant (the answer then says so).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from hybrid.planning.downward import driver


@dataclass(frozen=True)
class SasOperator:
    name: str  # as Fast Downward writes it: "move a b"
    prevail: tuple[tuple[int, int], ...]
    effects: tuple[tuple[tuple[tuple[int, int], ...], int, int, int], ...]  # (conditions, var, pre, post)
    cost: int


@dataclass(frozen=True)
class SasTask:
    """The finite-domain task of an ``output.sas`` file."""

    metric: bool  # whether the operators' costs count (else each costs 1)
    layers: tuple[int, ...]  # each variable's axiom layer (-1: not derived)
    initial: tuple[int, ...]
    goal: tuple[tuple[int, int], ...]
    operators: dict[str, tuple[SasOperator, ...]]  # by name: the translator splits an action whose
    # precondition is a disjunction over a variable's values (``not (at ?x)``) into one per value
    rules: tuple[tuple[tuple[tuple[int, int], ...], int, int, int], ...]  # (conditions, var, pre, post)


@dataclass(frozen=True)
class SasCheck:
    """What replaying a plan on the translation said: ``valid`` (None: it could not be checked,
    ``message`` says why), the plan's ``cost`` there, and at which step it failed."""

    valid: bool | None
    cost: int | None = None
    message: str = ""


def read_sas(text: str) -> SasTask:
    """The task of an ``output.sas`` text (format version 3)."""
    lines = iter(text.split("\n"))

    def line() -> str:
        return next(lines).strip()

    def expect(word: str) -> None:
        found = line()
        if found != word:
            raise ValueError(f"output.sas: expected {word!r}, found {found!r}")

    def pairs(count: int) -> tuple[tuple[int, int], ...]:
        return tuple(tuple(map(int, line().split())) for _ in range(count))  # type: ignore[misc]

    def effect() -> tuple[tuple[tuple[int, int], ...], int, int, int]:
        numbers = list(map(int, line().split()))
        n = numbers[0]
        conditions = tuple((numbers[1 + 2 * k], numbers[2 + 2 * k]) for k in range(n))
        var, pre, post = numbers[1 + 2 * n :]
        return conditions, var, pre, post

    expect("begin_version")
    if line() != "3":
        raise ValueError("output.sas: only format version 3 is read")
    expect("end_version")
    expect("begin_metric")
    metric = line() == "1"
    expect("end_metric")
    layers = []
    for _ in range(int(line())):
        expect("begin_variable")
        line()  # its name
        layers.append(int(line()))
        for _ in range(int(line())):
            line()  # its values' names
        expect("end_variable")
    for _ in range(int(line())):  # mutex groups: not needed to replay a plan
        expect("begin_mutex_group")
        for _ in range(int(line())):
            line()
        expect("end_mutex_group")
    expect("begin_state")
    initial = tuple(int(line()) for _ in layers)
    expect("end_state")
    expect("begin_goal")
    goal = pairs(int(line()))
    expect("end_goal")
    operators: dict[str, tuple[SasOperator, ...]] = {}
    for _ in range(int(line())):
        expect("begin_operator")
        name = line()
        prevail = pairs(int(line()))
        effects = tuple(effect() for _ in range(int(line())))
        cost = int(line())
        expect("end_operator")
        operators[name] = (*operators.get(name, ()), SasOperator(name, prevail, effects, cost))
    rules = []
    for _ in range(int(line())):
        expect("begin_rule")
        conditions = pairs(int(line()))
        var, pre, post = map(int, line().split())
        expect("end_rule")
        rules.append((conditions, var, pre, post))
    return SasTask(metric, tuple(layers), initial, goal, operators, tuple(rules))


def _holds(state: list[int], conditions) -> bool:
    return all(state[var] == value for var, value in conditions)


def _applicable(state: list[int], op: SasOperator) -> bool:
    return _holds(state, op.prevail) and all(pre == -1 or state[var] == pre for _, var, pre, _ in op.effects)


def derive(task: SasTask, state: list[int]) -> None:
    """The derived variables of ``state`` computed again in place: each back to its default (its
    initial value), then layer by layer every rule of the layer applied until none changes a value."""
    for var, layer in enumerate(task.layers):
        if layer >= 0:
            state[var] = task.initial[var]
    for layer in sorted({layer for layer in task.layers if layer >= 0}):
        rules = [rule for rule in task.rules if task.layers[rule[1]] == layer]
        changed = True
        while changed:
            changed = False
            for conditions, var, _, post in rules:
                if state[var] != post and _holds(state, conditions):
                    state[var] = post
                    changed = True


def replay(task: SasTask, plan: list[str]) -> SasCheck:
    """``plan`` (operator names, with or without parentheses, any case) replayed on ``task``."""
    state = list(task.initial)
    derive(task, state)
    cost = 0
    for step, written in enumerate(plan, 1):
        name = " ".join(written.strip().strip("()").lower().split())
        if name not in task.operators:
            return SasCheck(None, message=f"step {step}: ({name}) is not in the translation")
        op = next((op for op in task.operators[name] if _applicable(state, op)), None)
        if op is None:
            return SasCheck(False, message=f"step {step}: ({name}) is not applicable")
        before = list(state)
        for conditions, var, _, post in op.effects:
            if _holds(before, conditions):
                state[var] = post
        derive(task, state)
        cost += op.cost if task.metric else 1
    if not _holds(state, task.goal):
        return SasCheck(False, cost, "the goal does not hold at the end")
    return SasCheck(True, cost)


def translate(domain: str | Path, problem: str | Path, seconds: float = 300.0, memory: str = "4G") -> str:
    """The ``output.sas`` text of Fast Downward's translator on the files (``seconds`` of CPU,
    ``memory``); a RuntimeError saying why where it wrote none."""
    path = driver()
    if path is None:
        raise RuntimeError("up-fast-downward is not installed")
    with tempfile.TemporaryDirectory(prefix="hybrid-sas-") as folder:
        sas = Path(folder) / "output.sas"
        done = subprocess.run(
            [
                sys.executable,
                str(path),
                "--translate",
                "--sas-file",
                str(sas),
                "--translate-time-limit",
                f"{max(1, round(seconds))}s",
                "--overall-memory-limit",
                memory,
                str(Path(domain).resolve()),
                str(Path(problem).resolve()),
            ],
            cwd=folder,
            capture_output=True,
            text=True,
            timeout=2 * seconds + 60,
        )
        if not sas.is_file():
            raise RuntimeError(f"Fast Downward's translator wrote no task (exit code {done.returncode})")
        return sas.read_text()


def check_plan(domain: str | Path, problem: str | Path, plan: list[str], seconds: float = 300.0) -> SasCheck:
    """``plan`` (operator names) checked on Fast Downward's translation of the files (see the
    module docstring); ``valid`` None where the translator gave no task or dropped a step's operator."""
    try:
        task = read_sas(translate(domain, problem, seconds))
    except (RuntimeError, subprocess.TimeoutExpired, ValueError) as why:
        return SasCheck(None, message=str(why))
    return replay(task, plan)
