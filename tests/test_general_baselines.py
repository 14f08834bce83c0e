"""The general-policy baselines (baselines/general.py) on tiny problems: they train on hybrid's own
labels (the optimum; A*'s where a space is sampled), the R-GNN trainer is seeded, its greedy plans
and the WL heuristic's GBFS plans replay on hybrid's task. Skipped when pymimir-rgnn or wlplan is not installed."""

from __future__ import annotations

import random

import numpy as np
import pytest

from baselines.general import (
    RgnnOptions,
    RgnnValuePolicy,
    WlLinearHeuristic,
    WlOptions,
    label_problems,
    missing_packages,
    replay_on_task,
)
from hybrid.errors import UsageError
from hybrid.general.generators import domain_file, write_problems
from hybrid.general.train import GeneralOptions, labelled_states, load_problems
from hybrid.model import load_task
from hybrid.planning.planner import Limits, astar

MISSING = missing_packages()
needs_rgnn = pytest.mark.skipif("rgnn" in MISSING, reason=MISSING.get("rgnn", ""))
needs_wl = pytest.mark.skipif("wl" in MISSING, reason=MISSING.get("wl", ""))
DOMAIN = domain_file("blocksworld")
TINY = RgnnOptions(embedding_size=8, layers=3, batch_size=8, max_steps=15)
STATES_OF_3_BLOCKS = 13 + 3 * 3  # hand empty: 13 sets of towers; holding one of 3: the other two's 3


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    folder = tmp_path_factory.mktemp("blocks")
    train = write_problems("blocksworld", 3, 3, seed=1, out=folder / "train")
    test = write_problems("blocksworld", 4, 2, seed=2, out=folder / "test")
    return train, test


@pytest.mark.skipif("rgnn" in MISSING and "wl" in MISSING, reason="neither baseline is installed")
def test_labels_are_hybrids_own(problems):
    train, _ = problems
    labels = label_problems(DOMAIN, train)
    assert labels.sampled == [] and labels.states == STATES_OF_3_BLOCKS * len(train)
    tasks = load_problems(DOMAIN, train)
    hybrids = labelled_states(tasks, GeneralOptions(), random.Random(0))
    assert [s.value for s in hybrids] == [d for p in labels.problems for d in p.distances]
    for labelled, task in zip(labels.problems, tasks, strict=True):
        initial = labelled.problem.get_initial_state()
        label = labelled.distances[labelled.states.index(initial)]
        assert label == astar(task, Limits(seconds=10)).length
        assert len(set(labelled.states)) == len(labelled.states)  # one pymimir state per hybrid state
    with pytest.raises(UsageError, match="no training problems given"):
        label_problems(DOMAIN, [])


@pytest.mark.skipif("rgnn" in MISSING and "wl" in MISSING, reason="neither baseline is installed")
def test_a_space_too_large_is_sampled_with_astar_labels(problems):
    train, _ = problems
    exact = label_problems(DOMAIN, train[:1]).problems[0]
    distance = {_atoms(state): d for state, d in zip(exact.states, exact.distances, strict=True)}
    labels = label_problems(DOMAIN, train[:1], max_states=5)
    assert labels.sampled == [str(train[0])]
    sampled = labels.problems[0]
    assert 1 <= len(sampled.states) <= STATES_OF_3_BLOCKS
    assert all(distance[_atoms(s)] == d for s, d in zip(sampled.states, sampled.distances, strict=True))


def _atoms(state) -> frozenset[str]:
    return frozenset(str(atom) for atom in state.get_atoms(ignore_static=True))


@pytest.fixture
def one_thread():
    """torch on one thread (on two loaded cores, two threads cost many times the CPU)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@needs_rgnn
def test_rgnn_trainer_is_seeded_and_its_plans_replay(problems, one_thread):
    train, test = problems
    first = RgnnValuePolicy.train(DOMAIN, train, seed=3, budget_s=None, options=TINY)
    again = RgnnValuePolicy.train(DOMAIN, train, seed=3, budget_s=None, options=TINY)
    assert first.training["steps"] == TINY.max_steps and first.training["states"] == 3 * STATES_OF_3_BLOCKS
    labels = label_problems(DOMAIN, test[:1]).problems[0]
    goal = labels.problem.get_goal_condition()
    assert np.array_equal(first.values(labels.states, goal), again.values(labels.states, goal))
    for path in test:
        outcome = first.rollout(path)
        assert outcome.solved == (outcome.plan is not None) == (outcome.stopped is None)
        assert outcome.stopped in (None, "cycle", "dead end", "step cap")
        if outcome.solved:
            assert replay_on_task(load_task(DOMAIN, path), outcome.plan)


@needs_wl
def test_wl_heuristic_gbfs_solves_and_replays(problems):
    train, test = problems
    heuristic = WlLinearHeuristic.train(DOMAIN, train, budget_s=60)
    assert heuristic.training["features"] > 0 and heuristic.training["training_mae"] < 1.0
    for path in test:
        outcome = heuristic.gbfs(path, seconds=30)
        assert outcome.solved and outcome.expanded >= 1  # GBFS is complete on a finite space
        task = load_task(DOMAIN, path)
        assert replay_on_task(task, outcome.plan)
        assert not replay_on_task(task, outcome.plan[:-1])  # the last step is needed: not a vacuous replay


@needs_rgnn
def test_rgnn_saved_and_loaded_gives_the_same_values_and_the_rollout_stops_at_its_limit(
    problems, one_thread, tmp_path
):
    train, test = problems
    policy = RgnnValuePolicy.train(DOMAIN, train, seed=3, budget_s=None, options=TINY)
    loaded = RgnnValuePolicy.load(policy.save(tmp_path / "rgnn"), DOMAIN)
    assert loaded.training == policy.training and loaded.options == TINY
    labels = label_problems(DOMAIN, test[:1]).problems[0]
    goal = labels.problem.get_goal_condition()
    assert np.array_equal(policy.values(labels.states, goal), loaded.values(labels.states, goal))
    assert loaded.rollout(test[0]).plan == policy.rollout(test[0]).plan
    stopped = policy.rollout(test[0], seconds=0.0)  # past the limit before the first step
    assert not stopped.solved and stopped.stopped == "limit"


@needs_wl
def test_wl_saved_and_loaded_searches_the_same(problems, tmp_path):
    train, test = problems
    heuristic = WlLinearHeuristic.train(DOMAIN, train, budget_s=60)
    loaded = WlLinearHeuristic.load(heuristic.save(tmp_path / "wl"), DOMAIN)
    assert loaded.training == heuristic.training and loaded.bias == heuristic.bias
    for path in test:
        first, again = heuristic.gbfs(path, seconds=30), loaded.gbfs(path, seconds=30)
        assert (first.plan, first.expanded) == (again.plan, again.expanded)


@needs_wl
def test_wl_fits_a_seeded_sample_when_the_feature_matrix_is_too_large(problems):
    train, test = problems
    small = WlOptions(max_matrix_bytes=8 * 1000 * 20)  # room for about 20 states' rows
    first = WlLinearHeuristic.train(DOMAIN, train, seed=4, budget_s=60, options=small)
    again = WlLinearHeuristic.train(DOMAIN, train, seed=4, budget_s=60, options=small)
    assert first.training["fitted_states"] < first.training["states"] == 3 * STATES_OF_3_BLOCKS
    assert np.array_equal(first.weights, again.weights)  # the sample is the seed's
    outcome = first.gbfs(test[0], seconds=30)
    assert outcome.solved and replay_on_task(load_task(DOMAIN, test[0]), outcome.plan)
