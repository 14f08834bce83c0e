"""VEIL-500's (room, goal) pairs for the goal-conditioned room agents (issue 25, item 4).

Each sequence of an import that replays (with implied moves) gives its goal the paper's way
(:func:`hybrid.veil500.goals.sequence_goals`); each distinct (room, goal) becomes one
:class:`~hybrid.general.rooms.RoomGoal`: the room's task with that goal, named after its room, its
objective and its rank among that objective's goals in the room. The corpus's own split
(:data:`hybrid.intent.corpora.TEST_ENVIRONMENTS`: environments 9 and 10 of each room) gives the
rooms a room agent is checked on and never trained on.
"""

from __future__ import annotations

import re
from pathlib import Path

from hybrid.general.rooms import RoomGoal
from hybrid.intent.corpora import TEST_ENVIRONMENTS
from hybrid.objectives import with_goal
from hybrid.veil500.goals import sequence_goals
from hybrid.veil500.sequence_replay import replay_import


def environment_of(room: str) -> int:
    """The environment number of an imported room's name (kitchen3 -> 3, livingroom10 -> 10)."""
    match = re.search(r"(\d+)$", room)
    if match is None:
        raise ValueError(f"{room!r} is not an imported VEIL-500 room's name")
    return int(match.group(1))


def room_goals(import_dir: str | Path, split: str = "all") -> list[RoomGoal]:
    """Every distinct (room, goal) of an import (``hybrid veil500 import``): ``split`` "train" (the
    rooms of environments 1-8), "test" (9 and 10) or "all"."""
    if split not in ("train", "test", "all"):
        raise ValueError(f"split must be 'train', 'test' or 'all', not {split!r}")
    replay = replay_import(import_dir, implied_moves=True)
    chosen, _ = sequence_goals(replay)
    seen: dict[tuple[str, tuple[int, int]], str] = {}
    for sample_replay, goal in chosen:
        seen.setdefault((sample_replay.sample.room, goal), sample_replay.sample.objective.strip())
    out, rank = [], {}
    for (room, goal), objective in sorted(seen.items(), key=lambda item: (item[0][0], item[1], item[0][1])):
        held_out = environment_of(room) in TEST_ENVIRONMENTS
        if (split == "train" and held_out) or (split == "test" and not held_out):
            continue
        rank[(room, objective)] = rank.get((room, objective), 0) + 1
        name = f"{room} {objective} #{rank[(room, objective)]}"
        out.append(RoomGoal(name, objective, room, with_goal(replay.tasks[room], *goal)))
    return out
