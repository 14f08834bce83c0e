"""The off-the-shelf RL baselines (baselines/rl.py): SB3's DQN and sb3-contrib's MaskablePPO on the
flat wrapper, judged by hybrid's test protocol."""

from __future__ import annotations

import tempfile

import pytest

pytest.importorskip("stable_baselines3", reason="the SB3 baselines need the baselines extra")
pytest.importorskip("sb3_contrib", reason="MaskablePPO needs the baselines extra")

from baselines.rl import RL_BASELINES, matched_dqn
from hybrid.domains import resolve
from hybrid.learn.dqn import reference_plan
from hybrid.model import load_task


@pytest.fixture(scope="module")
def paper_boil():
    task = load_task(*resolve("kitchen", "boil-water-paper"))
    return task, reference_plan(task)[1]


def test_maskable_ppo_learns_the_paper_size_task_optimally(paper_boil):
    """With the action mask, PPO reaches boil-water-paper's goal in its optimal length (seed 2: at
    2,211 steps in the learning benchmark); the run stops there."""
    task, optimal = paper_boil
    run = RL_BASELINES["sb3-maskable-ppo"](task, iterations=6_000, seed=2, optimal_length=optimal)
    assert run.success and run.optimal and run.test_length == optimal
    assert run.first_success_iteration <= run.first_optimal_iteration == run.iterations < 6_000


def test_dqn_runs_its_budget_deterministically_and_writes_no_log_folder(paper_boil, tmp_path, monkeypatch):
    task, optimal = paper_boil
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # SB3's default logger writes there
    runs = [
        RL_BASELINES["sb3-dqn"](task, iterations=600, seed=4, optimal_length=optimal, settings=matched_dqn(4))
        for _ in range(2)
    ]
    assert runs[0].iterations == 600
    assert {k: v for k, v in runs[0].to_dict().items() if k != "seconds"} == {
        k: v for k, v in runs[1].to_dict().items() if k != "seconds"
    }
    assert list(tmp_path.iterdir()) == []
