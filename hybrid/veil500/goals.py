"""Goals from annotations, the paper's way, and the planner's optimum beside each human sequence.

Zamani et al. take a task's goal from the state its annotated sequence reaches. Here each sequence
that replays (:mod:`hybrid.veil500.sequence_replay`, with implied moves) gives a goal: the atoms of its
objective's *goal predicates* (:data:`GOAL_PREDICATES`) whose truth the sequence changed:

- an atom that was false at the start and is true at the end is a goal atom;
- a ``state`` atom that was true at the start and is false at the end is a negative goal atom
  (the TV switched off); leaving a place is not a goal, so ``on`` / ``in`` atoms are only positive.

``near`` and ``grasping`` are never goal predicates (where the robot ends up and what it still holds
are not what an objective asks for). A sequence that changes none of its objective's predicates has
no goal and is left out.

For each (objective, room) the planner (hybrid's A* with LM-cut through :func:`hybrid.registry.plan`,
under a time limit) finds the optimal length for each distinct goal, and the comparator judges
each human sequence (with its implied moves) against it: optimal or not, and how many of its steps
are redundant.
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path
from statistics import median

from hybrid.compare import compare
from hybrid.model.task import Task
from hybrid.objectives import with_goal
from hybrid.planning.planner import Limits, Status
from hybrid.registry import plan
from hybrid.veil500.sequence_replay import SampleReplay, replay_import

ANY = None
# objective -> (predicate, status or None for any second argument) patterns of its goal atoms
GOAL_PREDICATES: dict[str, tuple[tuple[str, str | None], ...]] = {
    "Boiling Water": (("state", "water"), ("state", "hot")),
    "Making Ramen": (("state", "ramen"), ("state", "water"), ("state", "hot")),
    "Making Affogato": (
        ("state", "icecream"),
        ("state", "coffee"),
        ("state", "chocolate"),
        ("state", "vanilla"),
    ),
    "Make Breakfast": (
        ("state", "egg"),
        ("state", "salt"),
        ("state", "ramen"),
        ("state", "icecream"),
        ("state", "coffee"),
        ("state", "chocolate"),
        ("state", "vanilla"),
        ("state", "hot"),
    ),
    "Clean the Kitchen": (("on", "sink"), ("state", "water"), ("in", ANY)),
    "Prepare Room for Game Night": (("state", "cd"), ("state", "switched_on"), ("on", ANY)),
    "Prepare Room for Study Night": (("state", "switched_on"), ("on", ANY)),
    "Clean the Room": (("on", ANY), ("in", ANY)),
    "Prepare Room for Movie Night": (
        ("state", "switched_on"),
        ("state", "volume"),
        ("state", "chips"),
        ("state", "open"),
        ("on", ANY),
    ),
    "Prepare Room for Party": (
        ("state", "switched_on"),
        ("state", "chips"),
        ("state", "open"),
        ("on", ANY),
        ("in", ANY),
    ),
}
for _channel in range(1, 7):
    GOAL_PREDICATES["Prepare Room for Movie Night"] += (("state", f"channel{_channel}"),)
    GOAL_PREDICATES["Prepare Room for Game Night"] += (("state", f"channel{_channel}"),)


def goal_mask(task: Task, objective: str, start: int, end: int) -> tuple[int, int]:
    """(must hold, must not hold): the objective's goal atoms the sequence changed from start to end."""
    patterns = GOAL_PREDICATES.get(objective.strip(), ())
    must, must_not = 0, 0
    for index, atom in enumerate(task.atoms):
        if not any(atom.predicate == p and (v is None or atom.args[-1] == v) for p, v in patterns):
            continue
        bit = 1 << index
        if end & bit and not start & bit:
            must |= bit
        elif start & bit and not end & bit and atom.predicate == "state":
            must_not |= bit
    return must, must_not


@dataclass
class SequenceVerdict:
    sample: int
    objective: str
    room: str
    human_length: int  # our steps, implied moves included, waits left out
    goal: list[str]
    optimal_length: int | None
    optimal: bool | None
    redundant_steps: int | None
    planner_status: str
    planner_seconds: float


@dataclass
class GoalsReport:
    verdicts: list[SequenceVerdict]
    skipped: dict[str, int] = field(default_factory=dict)  # why sequences are left out -> how many
    time_limit: float = 0.0
    plans: int = 0  # distinct (room, goal) searches

    def table(self) -> list[dict]:
        """One row per (objective, room)."""
        groups: dict[tuple[str, str], list[SequenceVerdict]] = defaultdict(list)
        for v in self.verdicts:
            groups[(v.objective, v.room)].append(v)
        rows = []
        for (objective, room), items in sorted(groups.items()):
            solved = [v for v in items if v.optimal_length is not None]
            rows.append(
                {
                    "objective": objective,
                    "room": room,
                    "sequences": len(items),
                    "human_lengths": sorted(v.human_length for v in items),
                    "optimal_lengths": sorted(v.optimal_length for v in solved),
                    "solved": len(solved),
                    "optimal_human": sum(1 for v in solved if v.optimal),
                    "redundant_steps_median": median(v.redundant_steps for v in solved) if solved else None,
                    "slowest_plan_seconds": round(max(v.planner_seconds for v in items), 3),
                }
            )
        return rows

    def to_dict(self) -> dict:
        solved = [v for v in self.verdicts if v.optimal_length is not None]
        return {
            "sequences_with_goal": len(self.verdicts),
            "skipped": self.skipped,
            "time_limit_seconds": self.time_limit,
            "searches": self.plans,
            "solved": len(solved),
            "optimal_human": sum(1 for v in solved if v.optimal),
            "table": self.table(),
            "sequences": [asdict(v) for v in self.verdicts],
        }


def sequence_goals(
    replay, objectives: set[str] | None = None, rooms: set[str] | None = None
) -> tuple[list[tuple[SampleReplay, tuple[int, int]]], dict[str, int]]:
    """Each replayed sequence of ``replay`` (a :func:`replay_import`) with its goal taken the
    paper's way (:func:`goal_mask`), and how many sequences were left out, by reason."""
    skipped: dict[str, int] = defaultdict(int)
    chosen: list[tuple[SampleReplay, tuple[int, int]]] = []
    for sr in replay.samples:
        objective = sr.sample.objective.strip()
        if (objectives and objective not in objectives) or (rooms and sr.sample.room not in rooms):
            continue
        if not sr.clean:
            skipped["does not replay"] += 1
            continue
        task = replay.tasks[sr.sample.room]
        goal = goal_mask(task, objective, task.initial_state, sr.final_state)
        if goal == (0, 0):
            skipped["changes none of its objective's predicates"] += 1
            continue
        chosen.append((sr, goal))
    return chosen, dict(skipped)


def distinct_goals(replay) -> dict[tuple[str, tuple[int, int]], str]:
    """Each distinct (room, goal) of the sequences' goals, with the objective that first gives it."""
    out: dict[tuple[str, tuple[int, int]], str] = {}
    for sr, goal in sequence_goals(replay)[0]:
        out.setdefault((sr.sample.room, goal), sr.sample.objective.strip())
    return out


def goals_report(
    outdir: str | Path,
    time_limit: float = 10.0,
    objectives: set[str] | None = None,
    rooms: set[str] | None = None,
    progress: bool = False,
) -> GoalsReport:
    """Goals from every replayed sequence of an import, the optimum for each, and the verdicts."""
    from tqdm import tqdm

    replay = replay_import(outdir, implied_moves=True)
    chosen, skipped = sequence_goals(replay, objectives, rooms)
    searches: dict[tuple[str, tuple[int, int]], tuple[Status, int | None, float]] = {}
    verdicts = []
    for sr, goal in tqdm(chosen, desc="goals", unit="sequence", disable=not progress):
        task = with_goal(replay.tasks[sr.sample.room], *goal)
        key = (sr.sample.room, goal)
        if key not in searches:
            began = time.perf_counter()
            result = plan(task, "astar", Limits(nodes=None, seconds=time_limit))
            length = result.length if result.optimal else None
            searches[key] = (result.status, length, time.perf_counter() - began)
        status, length, seconds = searches[key]
        verdict = compare(task, list(sr.operators), optimal_length=length) if length is not None else None
        verdicts.append(
            SequenceVerdict(
                sr.sample.id,
                sr.sample.objective.strip(),
                sr.sample.room,
                len(sr.operators),
                task.describe(goal[0]) + [f"(not {a})" for a in task.describe(goal[1])],
                length,
                verdict.optimal if verdict else None,
                len(verdict.redundant_steps) if verdict else None,
                status.value,
                round(seconds, 3),
            )
        )
    return GoalsReport(verdicts, skipped, time_limit, len(searches))
