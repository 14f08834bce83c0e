"""The simulator's tables agree with the operators' own semantics, one state or a batch."""

from __future__ import annotations

import random

import numpy as np
import pytest

import hybrid.sim
from hybrid.model import load_task
from hybrid.model.encode import pack_states, unpack_states
from hybrid.model.task import memory_footprint
from hybrid.sim import Simulator, applicable_mask, simulator_of, successor
from hybrid.testing.generators import write_problem

from .conftest import ipc_params, ipc_paths, project_paths, project_problems


def _check(task, seed=0, steps=300, sim=None):
    sim = sim or simulator_of(task)
    rng = random.Random(seed)
    state = task.initial_state
    visited = []
    for _ in range(steps):
        naive = sum(1 << i for i, op in enumerate(task.operators) if op.applicable(state))
        assert sim.applicable_mask(state) == naive
        assert applicable_mask(task, state) == naive
        choices = sim.applicable(state)
        visited.append(state)
        if not choices:
            break
        op = rng.choice(choices)
        nxt = sim.successor(state, op)
        assert nxt == task.operators[op].apply(state) == successor(task, state, op)
        assert nxt == sim.successor(state, op)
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
    after = simulator_of(boil_water).successor(state, op)
    assert state == boil_water.initial_state and after != state


def test_random_walk_is_seeded(boil_water):
    sim = simulator_of(boil_water)
    assert sim.random_walk(random.Random(7), 50) == sim.random_walk(random.Random(7), 50)
    assert sim.random_walk(random.Random(7), 50) != sim.random_walk(random.Random(8), 50)


def _watch_lists_only(task, monkeypatch):
    """A simulator of ``task`` without byte tables (as for a task above TABLE_ATOMS atoms)."""
    monkeypatch.setattr(hybrid.sim, "TABLE_ATOMS", 0)
    sim = Simulator(task)
    assert sim._tables is None
    return sim


@pytest.mark.parametrize(("domain", "problem"), project_problems())
def test_project_domains_with_watch_lists(domain, problem, monkeypatch):
    """The watch-list path (large tasks) agrees with the operators too: disjunctive preconditions,
    negative ones, clauses requiring nothing and conditional effects included (the kitchen)."""
    task = load_task(*project_paths(domain, problem))
    _check(task, sim=_watch_lists_only(task, monkeypatch))


@pytest.mark.parametrize("case", ipc_params())
def test_ipc_cases_with_watch_lists(case, monkeypatch):
    task = load_task(*ipc_paths(case))
    _check(task, steps=150, sim=_watch_lists_only(task, monkeypatch))


def test_simulator_memory_is_linear_in_the_task(tmp_path):
    """Above TABLE_ATOMS atoms the simulator holds watch lists and flat arrays: at most about the
    task's own size, at 30 blocks as at 60 (the byte tables took 32 bits per atom and clause)."""
    ratios = []
    for n in (30, 60):
        task = load_task(*write_problem(tmp_path / str(n), "blocksworld", n), use_cache=False)
        sim = Simulator(task)
        assert sim._tables is None
        ratios.append(sim.memory_footprint() / memory_footprint(task))
    assert max(ratios) < 1.5, ratios


def test_empty_batches(boil_water):
    sim = simulator_of(boil_water)
    empty = np.zeros((0, sim.n_words), dtype=np.uint64)
    assert sim.applicable_batch(empty).shape == (0, sim.n_operators)
    assert sim.successor_batch(empty, np.zeros(0, dtype=np.int64)).shape == (0, sim.n_words)


def test_byte_tables_are_capped(tmp_path, monkeypatch):
    """Few atoms but many clauses (pddlgym's footwear: 287 atoms, 140,000 operators) would make
    the byte tables huge: past TABLE_BYTES the watch lists are used instead."""
    task = load_task(*write_problem(tmp_path, "gripper", 50), use_cache=False)
    with_tables = Simulator(task)
    assert with_tables._tables is not None
    monkeypatch.setattr(hybrid.sim, "TABLE_BYTES", 1 << 16)
    capped = Simulator(task)
    assert capped._tables is None
    assert capped.memory_footprint() < with_tables.memory_footprint()
    _check(task, steps=100, sim=capped)
