"""The simulator's tables agree with the operators' own semantics, one state or a batch."""

from __future__ import annotations

import random

import numpy as np
import pytest

from hybrid.model import load_task
from hybrid.model.encode import pack_states, unpack_states
from hybrid.sim import applicable_mask, successor

from .conftest import ipc_params, ipc_paths, project_paths, project_problems


def _check(task, seed=0, steps=300):
    sim = task.simulator
    rng = random.Random(seed)
    state = task.initial_state
    visited = []
    for _ in range(steps):
        naive = sum(1 << i for i, op in enumerate(task.operators) if op.applicable(state))
        assert sim.applicable_mask(state) == naive == applicable_mask(task, state)
        choices = sim.applicable(state)
        visited.append(state)
        if not choices:
            break
        op = rng.choice(choices)
        nxt = sim.successor(state, op)
        assert nxt == task.operators[op].apply(state) == successor(task, state, op)
        state = nxt
    packed = pack_states(visited, sim.n_words)
    batch_mask = sim.applicable_batch(packed)
    for row, s in zip(batch_mask, visited, strict=True):
        assert [i for i in np.nonzero(row)[0]] == list(sim.applicable(s))
    rows = [i for i, s in enumerate(visited) if sim.applicable(s)]
    ops = np.array([rng.choice(sim.applicable(visited[i])) for i in rows], dtype=np.int64)
    successors = sim.successor_batch(packed[rows], ops)
    assert unpack_states(successors) == [
        sim.successor(visited[i], int(o)) for i, o in zip(rows, ops, strict=True)
    ]
    goals = sim.goal_reached_batch(packed)
    assert list(goals) == [task.goal_reached(s) for s in visited]


@pytest.mark.parametrize(("domain", "problem"), project_problems())
def test_project_domains(domain, problem):
    _check(load_task(*project_paths(domain, problem)))


@pytest.mark.parametrize("case", ipc_params())
def test_ipc_cases(case):
    _check(load_task(*ipc_paths(case)), steps=150)


def test_states_are_immutable_ints(boil_water):
    state = boil_water.initial_state
    op = boil_water.operator("(move_to sink)")
    after = boil_water.simulator.successor(state, op)
    assert state == boil_water.initial_state and after != state


def test_random_walk_is_seeded(boil_water):
    sim = boil_water.simulator
    assert sim.random_walk(random.Random(7), 50) == sim.random_walk(random.Random(7), 50)
    assert sim.random_walk(random.Random(7), 50) != sim.random_walk(random.Random(8), 50)
