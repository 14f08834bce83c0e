"""A cached room agent answers on numpy alone (hybrid.general.rooms.RoomPolicy.load(frozen=True)).

``hybrid run "..." --general RUNDIR`` asks a trained room agent: the path loads its weights from
``weights.npz`` and computes values by :mod:`hybrid.general.frozen`, so torch (2-3 s of CPU to
import) is never imported. These tests run that command in a fresh interpreter and check that torch
stays out of ``sys.modules`` once the caches are filled (the intent classifier's first fit uses
torch) and that the answer is the torch network's greedy rollout.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from hybrid.errors import UsageError
from hybrid.general.frozen import FrozenNetwork
from hybrid.general.rooms import RoomPolicy, objective_goals, train_room_agent
from hybrid.pipeline import room_task
from tests.conftest import ROOT

TRAINING = {"steps": 5, "layers": 2, "width": 8, "batch_size": 4, "readout": "additive", "q_weight": 0.0}
INSTRUCTION, ROOM = "fill the kettle and boil the water", "boil-water-paper"
EPISODE_CHILD = """
import json, sys
from hybrid.cli import main  # what `hybrid run` imports before it asks the agent
from hybrid.pipeline import general_episode, room_task
from hybrid.general.rooms import objective_goals
goal = next(g for g in objective_goals("kitchen") if g.name == "boil-water")
names, _, agent = general_episode(room_task("kitchen", sys.argv[2], goal.task, goal.name), "kitchen",
                                  sys.argv[1], False, print)
print(json.dumps({"plan": names, "kind": agent["kind"], "torch": "torch" in sys.modules}))
"""
CHILD = """
import json, sys
from hybrid.cli import main
code = main(sys.argv[1:])
print(json.dumps({"exit": code, "torch": "torch" in sys.modules}), file=sys.stderr)
"""


@pytest.fixture(scope="module")
def agent_folder(tmp_path_factory):
    goals = [g for g in objective_goals("kitchen") if g.name == "boil-water"]
    folder = tmp_path_factory.mktemp("agent") / "kitchen"
    train_room_agent(goals, seed=0, out=folder, random_states=False, successors=1, **TRAINING)
    return folder


def test_a_frozen_load_builds_no_torch_network(agent_folder):
    policy = RoomPolicy.load(agent_folder, frozen=True)
    assert isinstance(policy.network, FrozenNetwork) and policy.frozen is policy.network
    assert policy.vocabulary.relations == tuple(RoomPolicy.load(agent_folder).vocabulary.relations)
    with pytest.raises(UsageError, match="no torch weights"):
        policy.save(agent_folder.parent / "copy")


def torch_rollout(agent_folder, objective: str) -> tuple[list[str], bool]:
    """The greedy rollout of the agent's torch network in ROOM (no numpy forward)."""
    goal = next(g for g in objective_goals("kitchen") if g.name == objective)
    task = room_task("kitchen", ROOM, goal.task, goal.name)
    with_torch = RoomPolicy.load(agent_folder)
    assert with_torch.frozen is None
    rollout = with_torch.rollout(task)
    return [task.operators[op].name for op in rollout.plan], rollout.solved


def test_the_general_agents_episode_imports_no_torch_and_equals_the_torch_rollout(agent_folder):
    command = [sys.executable, "-c", EPISODE_CHILD, str(agent_folder), ROOM]
    done = subprocess.run(
        command,
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert done.returncode == 0, done.stderr
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    assert answer["kind"] == "general" and answer["torch"] is False
    assert answer["plan"] == torch_rollout(agent_folder, "boil-water")[0]


@pytest.mark.slow  # the first call fits the intent classifier (about 10 s)
def test_the_cached_answer_imports_no_torch_and_equals_the_torch_rollout(agent_folder):
    command = [sys.executable, "-c", CHILD, "run", INSTRUCTION, "--general", str(agent_folder)]
    command += ["--room", ROOM, "--json"]
    environment = {**os.environ, "OMP_NUM_THREADS": "1"}
    # the first call fills the caches (the intent classifier is fitted once, with torch)
    subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False, env=environment)
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False, env=environment)
    child = json.loads(done.stderr.strip().splitlines()[-1])
    assert child == {"exit": 0, "torch": False}, done.stderr
    answer = json.loads(done.stdout)
    assert answer["agent"]["kind"] == "general" and answer["problem"] == ROOM
    learned = answer["plan"] if answer["source"] != "planner" else answer["learned_plan"]

    plan, solved = torch_rollout(agent_folder, answer["objective"])
    assert learned == plan and (answer["source"] == "planner") == (not solved)
