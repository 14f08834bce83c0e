"""Choosing a general policy's snapshot on validation problems (hybrid.general.selection): the best
snapshot is the one kept, the training itself does not change, and `hybrid train --validate`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from hybrid.cli import main
from hybrid.errors import UsageError
from hybrid.general import GeneralPolicy, train_general
from hybrid.general.graphs import ProblemGraphs
from hybrid.general.selection import Validation
from hybrid.general.train import GeneralOptions, learning_rate_at
from hybrid.model import load_task

FAST = {"steps": 100, "layers": 4, "width": 32, "learning_rate": 5e-3}


def _train(blocks: Path, **options) -> GeneralPolicy:
    return train_general(
        blocks / "domain.pddl", sorted(blocks.glob("train-*.pddl")), seed=0, **{**FAST, **options}
    )


def _weights(policy: GeneralPolicy) -> dict:
    return {k: v.clone() for k, v in policy.network.state_dict().items()}


def test_validation_changes_only_which_snapshot_is_kept(blocks):
    plain = _train(blocks)
    # validated only after the last step: the same weights as without validation
    once = _train(blocks, validation=sorted((blocks / "valid").glob("*.pddl")), validation_start=0.995)
    training = once.config["training"]
    assert [v["step"] for v in training["validations"]] == [100]
    assert training["validation_problems"] == 3 and training["kept_step"] == 100
    for key, value in _weights(plain).items():
        assert torch.equal(value, once.network.state_dict()[key]), key
    # validated along the way too: the training's draws are untouched, so the last step's weights
    # are the same again, whichever snapshot is kept
    along = _train(blocks, validation=sorted((blocks / "valid").glob("*.pddl")), validation_every=20)
    assert [v["step"] for v in along.config["training"]["validations"]] == [50, 70, 90, 100]
    last = along.config["training"]["validations"][-1]
    assert last == once.config["training"]["validations"][-1] | {"cpu_s": last["cpu_s"]}


def test_the_best_snapshot_is_restored_and_the_kept_one_scores_as_recorded(blocks):
    policy = _train(blocks)
    network = policy.network
    tasks = [load_task(blocks / "domain.pddl", p) for p in sorted(blocks.glob("train-*.pddl"))]
    tasks = [t for t in tasks if policy.rollout(t).solved]  # those the trained policy solves
    assert len(tasks) >= 2
    validation = Validation(
        [ProblemGraphs(t, policy.vocabulary) for t in tasks], every=1, start=0.0, steps=10,
        choice=policy.choice, rounds=policy.rounds,
    )  # fmt: skip
    good = validation.run(network, 0)
    assert good.solved == len(tasks) and good.complete
    trained = _weights(policy)
    with torch.no_grad():  # every value alike: the first operator each step, a cycle at once
        for parameter in network.parameters():
            parameter.zero_()
    worse = validation.run(network, 1)
    # its first problem failed: it can no longer solve them all, so it stops there
    assert (worse.solved, worse.complete) == (0, False)
    assert network.training  # left ready for the next step
    validation.finish(network, 1)
    assert validation.best.step == 0
    for key, value in trained.items():
        assert torch.equal(value, network.state_dict()[key]), key
    again = GeneralPolicy(network, policy.domain_text, choice=policy.choice, rounds=policy.rounds)
    rollouts = [again.rollout(t) for t in tasks]
    assert sum(r.solved for r in rollouts) == good.solved
    assert sum(len(r.plan) for r in rollouts if r.solved) == good.length


def test_ties_keep_the_later_snapshot(blocks):
    policy = _train(blocks)
    task = load_task(blocks / "domain.pddl", sorted(blocks.glob("train-*.pddl"))[0])
    validation = Validation(
        [ProblemGraphs(task, policy.vocabulary)], every=5, start=0.5, steps=10,
        choice=policy.choice, rounds=policy.rounds,
    )  # fmt: skip
    assert [s for s in range(12) if validation.due(s)] == [5, 10]
    validation.run(policy.network, 5)
    validation.run(policy.network, 10)
    assert validation.best.step == 10


def test_hybrid_train_validate(blocks, tmp_path, capsys):
    run = tmp_path / "run"
    argv = [
        "train",
        str(blocks / "domain.pddl"),
        "--problems",
        *map(str, sorted(blocks.glob("train-*.pddl"))),
    ]
    argv += ["--policy", "relational", "--steps", "40", "--layers", "3", "--validate", str(blocks / "valid")]
    argv += ["--option", "validation_every=10", "--out", str(run)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "validated 3 times on 3 problems" in out  # steps 20 and 30, then after step 40
    training = json.loads((run / "config.json").read_text())["training"]
    assert [v["step"] for v in training["validations"]] == [20, 30, 40]
    assert training["kept_step"] in (20, 30, 40)
    # a validation problem of another domain is refused before training
    other = tmp_path / "other.pddl"
    other.write_text("(define (problem p) (:domain gripper) (:objects) (:init) (:goal (and)))")
    assert main([*argv[:-2], "--validate", str(other), "--out", str(tmp_path / "x")]) != 0
    assert "other.pddl" in capsys.readouterr().err


def test_bad_validation_options_are_refused(blocks):
    with pytest.raises(UsageError, match="validation_start"):
        _train(blocks, validation=[blocks / "valid" / "v0.pddl"], validation_start=1.0)
    with pytest.raises(UsageError, match="validation_every"):
        _train(blocks, validation=[blocks / "valid" / "v0.pddl"], validation_every=0)


def test_a_dqn_run_refuses_validate(capsys):
    assert main(["train", "kitchen", "boil-water-paper", "--validate", "x.pddl"]) == 2
    assert "--validate" in capsys.readouterr().err


def test_the_weight_average_is_the_mean_of_the_weights_along_the_run(blocks):
    # without the Bellman term or a curriculum a run's first N steps are the N-step run
    along = [_weights(_train(blocks, steps=n)) for n in (50, 75, 100)]
    averaged = _train(blocks, steps=100, average_start=0.5, average_every=25)
    training = averaged.config["training"]
    assert (training["averaged"], training["averaged_from_step"]) == (3, 50)
    for key, value in averaged.network.state_dict().items():
        mean = sum(w[key] for w in along) / 3
        assert torch.allclose(value, mean, atol=1e-6), key
    assert not torch.equal(averaged.network.state_dict()[key], along[-1][key])
    # off by default: the last step's weights
    plain = _train(blocks, steps=100)
    assert "averaged" not in plain.config["training"]
    for key, value in along[-1].items():
        assert torch.equal(value, plain.network.state_dict()[key]), key


def test_a_validation_judges_the_average_once_it_has_begun(blocks):
    valid = sorted((blocks / "valid").glob("*.pddl"))
    both = _train(
        blocks, steps=100, average_start=0.5, average_every=25, validation=valid, validation_start=0.995
    )
    alone = _train(blocks, steps=100, average_start=0.5, average_every=25)
    # the one validation, after the last step, judged the mean: the weights kept are the mean's
    assert both.config["training"]["kept_step"] == 100
    for key, value in alone.network.state_dict().items():
        assert torch.equal(value, both.network.state_dict()[key]), key


def test_bad_average_options_are_refused(blocks):
    with pytest.raises(UsageError, match="average_start"):
        _train(blocks, average_start=1.5)
    with pytest.raises(UsageError, match="average_every"):
        _train(blocks, average_start=0.5, average_every=0)


def test_the_learning_rate_falls_from_the_decay_start_to_zero():
    for decay, middle in (("linear", 5e-4), ("cosine", 5e-4)):
        options = GeneralOptions(learning_rate=1e-3, lr_decay=decay, lr_decay_start=0.5)
        assert learning_rate_at(options, 0.0) == learning_rate_at(options, 0.5) == 1e-3
        assert learning_rate_at(options, 0.75) == pytest.approx(middle)
        assert learning_rate_at(options, 1.0) == pytest.approx(0.0, abs=1e-12)
    cosine = GeneralOptions(learning_rate=1e-3, lr_decay="cosine")
    assert learning_rate_at(cosine, 0.25) == pytest.approx(1e-3 * (2 + 2**0.5) / 4)  # above the line's
    assert learning_rate_at(GeneralOptions(learning_rate=1e-3), 0.9) == 1e-3  # off by default


def test_a_decayed_run_keeps_the_plain_run_until_the_decay_starts(blocks):
    plain = _weights(_train(blocks, steps=100))
    # a start the run never passes (step 99 of 100 is at 0.99): every step at the plain rate
    late = _train(blocks, steps=100, lr_decay="linear", lr_decay_start=0.99)
    for key, value in plain.items():
        assert torch.equal(value, late.network.state_dict()[key]), key
    decayed = _train(blocks, steps=100, lr_decay="cosine", lr_decay_start=0.5)
    assert decayed.config["options"]["lr_decay"] == "cosine"
    assert any(not torch.equal(v, decayed.network.state_dict()[k]) for k, v in plain.items())
    # the decayed run's last half moves the weights less than the plain run's does
    half = _weights(_train(blocks, steps=50))
    moved = {
        name: sum((w[k] - half[k]).abs().sum().item() for k in half)
        for name, w in (("plain", plain), ("decayed", _weights(decayed)))
    }
    assert moved["decayed"] < moved["plain"]
    with pytest.raises(UsageError, match="lr_decay_start"):
        _train(blocks, lr_decay="linear", lr_decay_start=1.0)
    with pytest.raises(UsageError, match="lr_decay"):
        _train(blocks, lr_decay="step")
