"""``hybrid veil500 replay OUTDIR``: every annotated sequence in hybrid's simulator, in its room.

Each sequence of an import (:mod:`hybrid.veil500.importer`) runs step by step from its room's
initial state; ``wait`` steps are left out (they change nothing). A sequence replays cleanly when
every step is one of our actions and applies in turn. Otherwise its first failing step is reported
with the unmet precondition (the literals of the precondition clause closest to holding), and the
failures are grouped by cause: the schema and the unmet literals with the step's own arguments
written as the schema's parameters (``grasp ?x: needs (near robot ?x)``), so that one cause
gathers the same mistake on different objects.

With ``implied_moves``, a step whose only unmet preconditions are ``(near robot X)`` gets the
``(move_to X)`` steps it needs first (a person in the crowd-sourcing simulator acted on what they
could see; the annotations often leave out the walk): the replay then counts those moves.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from hybrid.model import load_task
from hybrid.model.task import Task
from hybrid.veil500.importer import Imported, ImportedSample, read_import


@dataclass(frozen=True)
class ReplayFailure:
    sample: int
    objective: str
    room: str
    step: int  # 1-based, counting the corpus's actions (waits included)
    corpus: str  # the action as the corpus wrote it
    action: str | None  # ours
    missing: tuple[str, ...]  # literals that had to hold and did not (or why there is no action)
    cause: str


@dataclass(frozen=True)
class SampleReplay:
    sample: ImportedSample
    clean: bool
    final_state: int  # the state after the last step that applied
    operators: tuple[int, ...]  # the steps that applied, in order (implied moves included)
    failure: ReplayFailure | None
    implied_moves: int = 0


@dataclass
class ReplayReport:
    samples: list[SampleReplay]
    implied_moves: bool = False
    tasks: dict[str, Task] = field(repr=False, default_factory=dict)

    @property
    def clean(self) -> int:
        return sum(1 for s in self.samples if s.clean)

    @property
    def failures(self) -> list[ReplayFailure]:
        return [s.failure for s in self.samples if s.failure is not None]

    def causes(self) -> list[tuple[str, int, list[int]]]:
        """(cause, how many sequences, their sample ids), most frequent first."""
        counts = Counter(f.cause for f in self.failures)
        return [
            (cause, n, [f.sample for f in self.failures if f.cause == cause])
            for cause, n in counts.most_common()
        ]

    def to_dict(self) -> dict:
        total = len(self.samples)
        return {
            "sequences": total,
            "clean": self.clean,
            "clean_fraction": round(self.clean / total, 4) if total else None,
            "failed": total - self.clean,
            "implied_moves": self.implied_moves,
            "moves_added": sum(s.implied_moves for s in self.samples),
            "causes": [{"cause": c, "sequences": n, "samples": ids} for c, n, ids in self.causes()],
            "failures": [f.__dict__ | {"missing": list(f.missing)} for f in self.failures],
        }


def room_tasks(imported: Imported) -> dict[str, Task]:
    """The grounded task of every room of an import."""
    folder = imported.folder
    return {
        name: load_task(folder / "domain.pddl", folder / "problems" / f"{name}.pddl")
        for name in imported.rooms
    }


def _generalise(literals: list[str], args: tuple[str, ...], parameters: tuple[str, ...]) -> str:
    names = dict(zip(args, parameters, strict=False))
    out = []
    for literal in literals:
        out.append(re.sub(r"[^\s()]+", lambda m: names.get(m.group(0), m.group(0)), literal))
    return " ".join(out)


def replay_sample(task: Task, sample: ImportedSample, implied_moves: bool = False) -> SampleReplay:
    state, applied, implied = task.initial_state, [], 0
    schemas = {s.name: tuple(f"?{p.name.lstrip('?')}" for p in s.parameters) for s in task.schemas}
    for number, step in enumerate(sample.steps, start=1):
        if step.action is None:
            if step.corpus.lower().startswith("wait"):
                continue
            reason = step.note or "no action of ours"
            cause = "not translated: " + re.sub(r" \S+ in \S+$", " ... in the room", reason)
            failure = ReplayFailure(
                sample.id, sample.objective, sample.room, number, step.corpus, None, (reason,), cause
            )
            return SampleReplay(sample, False, state, tuple(applied), failure)
        parts = step.action.strip("()").split()
        key = (parts[0], tuple(parts[1:]))
        parameters = schemas.get(parts[0], ())
        index = task.operator_index.get(key)
        if index is None:
            reason = (
                "no such ground action here: a static fact it needs is false (what the thing is or can do)"
            )
            cause = f"{parts[0]} {' '.join(parameters)}: never applicable in the room ({_kind(task, key)})"
            failure = ReplayFailure(
                sample.id, sample.objective, sample.room, number, step.corpus, step.action, (reason,), cause
            )
            return SampleReplay(sample, False, state, tuple(applied), failure)
        operator = task.operators[index]
        if implied_moves and not operator.applicable(state):
            moves = _moves_needed(task, operator, state)
            for move in moves:
                state = task.operators[move].apply(state)
                applied.append(move)
            implied += len(moves)
        if not operator.applicable(state):
            best = min(
                operator.preconditions,
                key=lambda c: (c[0] & ~state).bit_count() + (c[1] & state).bit_count(),
            )
            missing = task.describe(best[0] & ~state) + [f"(not {a})" for a in task.describe(best[1] & state)]
            cause = f"{parts[0]} {' '.join(parameters)}: needs {_generalise(missing, key[1], parameters)}"
            failure = ReplayFailure(
                sample.id,
                sample.objective,
                sample.room,
                number,
                step.corpus,
                step.action,
                tuple(missing),
                cause,
            )
            return SampleReplay(sample, False, state, tuple(applied), failure, implied)
        state = operator.apply(state)
        applied.append(index)
    return SampleReplay(sample, True, state, tuple(applied), None, implied)


def _moves_needed(task: Task, operator, state: int) -> list[int]:
    """The move_to operators that would make the operator applicable, when all it lacks is being
    near things (the precondition clause closest to holding); else none."""
    for must, must_not in sorted(
        operator.preconditions, key=lambda c: (c[0] & ~state).bit_count() + (c[1] & state).bit_count()
    ):
        if must_not & state:
            continue
        missing = task.state_atoms(must & ~state)
        if missing and all(a.predicate == "near" and a.args[0] == "robot" for a in missing):
            moves = [task.operator_index.get(("move_to", (a.args[1],))) for a in missing]
            if None not in moves:
                return moves
        return []
    return []


def _kind(task: Task, key: tuple[str, tuple[str, ...]]) -> str:
    """A short reason for an action the grounder left out."""
    schema, args = key
    types = dict(task.objects)
    if schema == "keep" and len(args) == 3:
        return f"{args[1]} supports nothing {args[2]} it" if types.get(args[1]) else "unknown place"
    if schema == "grasp":
        return "not graspable" if types.get(args[0]) != "item" else "never near"
    if schema in ("pour", "add", "squeeze", "scoop", "insert", "place", "add_scoop"):
        return "an argument is not graspable, or the items cannot carry what it needs"
    return "the thing cannot do it"


def replay_import(outdir: str | Path, implied_moves: bool = False, progress: bool = False) -> ReplayReport:
    """Replay every sequence of an import folder."""
    from tqdm import tqdm

    imported = read_import(outdir)
    tasks = room_tasks(imported)
    samples = [
        replay_sample(tasks[sample.room], sample, implied_moves)
        for sample in tqdm(imported.samples, desc="replay", unit="sequence", disable=not progress)
    ]
    return ReplayReport(samples, implied_moves, tasks)
