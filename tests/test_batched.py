"""The batched learner: each of K agents trained together is the single-agent learner's run."""

from __future__ import annotations

import dataclasses
from itertools import pairwise

import numpy as np
import pytest
import torch

from hybrid.errors import UsageError
from hybrid.learn.batched import BatchedTrainer, train_batched
from hybrid.learn.config import TrainConfig
from hybrid.learn.dqn import train
from hybrid.learn.runs import MemoryLog
from hybrid.model import load_task
from tests.conftest import project_paths


@pytest.fixture(scope="module")
def paper_task():
    return load_task(*project_paths("kitchen", "boil-water-paper"))


def single_run(task, config):
    """train() with its metrics records kept (a MemoryLog)."""
    log = MemoryLog()
    result = train(task, config, log=log)
    return result, log.records


def weights(agent) -> list[torch.Tensor]:
    return [p.detach().clone() for p in agent.network.parameters()]


def assert_same_run(single, single_records, batched, batched_records):
    fields = ("iterations", "episodes", "stopped", "success", "first_success_iteration", "optimal", "plan")
    for name in fields:
        assert getattr(single, name) == getattr(batched, name), name
    assert single_records == batched_records
    for a, b in zip(weights(single.agent), weights(batched.agent), strict=True):
        assert torch.equal(a, b)  # CPU: bit for bit


CASES = {
    "ir-local-uer-trainable": {},
    "otr-global-per-target": {
        "reward": "otr",
        "estimate": "global",
        "memory": "per",
        "source": "target",
        "target_update": 100,
    },
    "pbr-double-masked-random-starts": {
        "reward": "pbr",
        "double": True,
        "mask": "applicable",
        "starts": "random",
    },
    "reachable-starts-epsilon-decay": {"starts": "reachable", "epsilon_start": 1.0, "epsilon_decay": 400},
    "per-schema-heads-mean-estimate": {"heads": "per-schema", "estimate": "mean"},
    "heuristic-reward": {"reward": "hpbr"},
}


@pytest.mark.parametrize("case", list(CASES))
def test_each_agent_is_the_single_agent_run(paper_task, case):
    """Two seeds of a configuration, batched, against two train() calls: the same records
    (every train and test episode), the same result and bit-identical weights after ~600 updates."""
    base = TrainConfig(iterations=640, stop="none", test_every=2, max_episode_steps=60, **CASES[case])
    configs = [dataclasses.replace(base, seed=s) for s in (0, 1)]
    logs = [MemoryLog() for _ in configs]
    results = train_batched(paper_task, configs, loggers=logs)
    for config, result, log in zip(configs, results, logs, strict=True):
        single, records = single_run(paper_task, config)
        assert_same_run(single, records, result, log.records)


def test_mixed_factors_in_one_batch_and_agents_leaving(paper_task):
    """The study's factors side by side in one batch; agents stop at different iterations (their caps
    and the first-success rule) and leave; each still matches its own single-agent run."""
    base = TrainConfig(max_episode_steps=40, test_every=1)
    configs = [
        dataclasses.replace(base, iterations=300, stop="none", seed=3),
        dataclasses.replace(base, iterations=500, reward="otr", estimate="global", seed=4),
        dataclasses.replace(base, iterations=420, memory="per", source="target", target_update=50, seed=5),
        dataclasses.replace(base, iterations=2000, stop="first-success", mask="applicable", seed=6),
    ]
    logs = [MemoryLog() for _ in configs]
    results = train_batched(paper_task, configs, loggers=logs)
    assert len({r.iterations for r in results}) > 2
    for config, result, log in zip(configs, results, logs, strict=True):
        single, records = single_run(paper_task, config)
        for name in ("iterations", "episodes", "stopped", "success", "first_success_iteration", "plan"):
            assert getattr(single, name) == getattr(result, name), (config.label(), name)
        assert records == log.records
        for a, b in zip(weights(single.agent), weights(result.agent), strict=True):
            assert torch.equal(a, b)


def test_incompatible_configurations_are_split_or_refused(paper_task):
    a = TrainConfig(iterations=50, stop="none", seed=0)
    b = dataclasses.replace(a, net="drl1", seed=1)
    results = train_batched(paper_task, [a, b])
    assert [r.config["net"] for r in results] == ["drl2", "drl1"]
    with pytest.raises(UsageError, match="differ in net"):
        BatchedTrainer(paper_task, [a, b])
    with pytest.raises(UsageError, match=r"no CUDA GPU|unknown device"):
        train_batched(paper_task, [a], device="cuda" if not torch.cuda.is_available() else "tpu")
    with pytest.raises(UsageError, match="loggers"):
        train_batched(paper_task, [a], loggers=[])
    demonstrated = [dataclasses.replace(a, iterations=120, demonstrations=2, seed=s) for s in (0, 1)]
    with pytest.raises(UsageError, match="differ in seed"):  # each memory starts with its own plans
        BatchedTrainer(paper_task, demonstrated)
    logs = [MemoryLog() for _ in demonstrated]
    results = train_batched(paper_task, demonstrated, loggers=logs)
    for config, result, log in zip(demonstrated, results, logs, strict=True):
        assert_same_run(*single_run(paper_task, config), result, log.records)


def test_result_fields_are_train_results(paper_task):
    config = TrainConfig(iterations=120, stop="none", seed=0)
    (result,) = train_batched(paper_task, [config])
    single, _ = single_run(paper_task, config)
    assert set(result.to_dict()) == set(single.to_dict())
    assert result.to_dict()["config"] == single.to_dict()["config"]
    assert np.isfinite(result.training_seconds)


@pytest.mark.parametrize("flush", [True, False])
def test_denormal_flushing_is_scoped_to_the_run(paper_task, flush):
    """With or without flushing denormals the agents are their train() runs; the thread's setting
    is what it was before the call."""
    from hybrid.learn.nets import flushing_denormals

    before = flushing_denormals()
    config = TrainConfig(iterations=400, stop="none", max_episode_steps=50, seed=7)
    (result,) = train_batched(paper_task, [config], flush_denormal=flush)
    assert flushing_denormals() == before
    single, _ = single_run(paper_task, config)
    for a, b in zip(weights(single.agent), weights(result.agent), strict=True):
        assert torch.equal(a, b)


def test_states_of_several_words():
    """Tell Me Dave's living room (99 atoms: two-word states in the replay memory, conditional effects)."""
    task = load_task(*project_paths("tellmedave", "livingroom"))
    base = TrainConfig(iterations=300, stop="none", max_episode_steps=60, test_every=2)
    configs = [dataclasses.replace(base, seed=s) for s in (0, 1)]
    logs = [MemoryLog() for _ in configs]
    results = train_batched(task, configs, loggers=logs)
    for config, result, log in zip(configs, results, logs, strict=True):
        single, records = single_run(task, config)
        assert_same_run(single, records, result, log.records)


@pytest.mark.parametrize("every", [0.0, 1e9])
def test_progress_adds_up_to_the_agents_iterations_before_each_leaves(paper_task, every):
    """on_progress: the agent-iterations done since its last call, always given just before an
    agent leaves (so the sum so far covers the results handed on), and in all the batch's total."""
    configs = [TrainConfig(iterations=cap, seed=i, stop="none") for i, cap in enumerate((100, 600, 600))]
    events = []
    train_batched(
        paper_task,
        configs,
        finished=lambda i, result: events.append(("left", result.iterations)),
        on_progress=lambda n: events.append(("progress", n)),
        progress_every=every,
    )
    progress = [n for kind, n in events if kind == "progress"]
    assert sum(progress) == 100 + 600 + 600
    first_leaving = events.index(("left", 100))
    assert sum(n for kind, n in events[:first_leaving] if kind == "progress") == 3 * 100
    if every:  # never due by the clock: only the calls before agents leave
        assert events == [("progress", 300), ("left", 100), ("progress", 1000), ("left", 600), ("left", 600)]
    else:  # due every iteration
        assert len(progress) == 600 and progress[:100] == [3] * 100


def test_finished_reports_each_agent_as_it_leaves_and_never_an_interrupted_one(paper_task):
    """The callback gets an agent's result when its cap ends it; an interrupt (Ctrl-C) finishes
    the others as "interrupted" without the callback, which a study would store as done."""

    class Interrupting(MemoryLog):
        def log(self, record):
            super().log(record)
            if record["iteration"] >= 250:
                raise KeyboardInterrupt

    configs = [TrainConfig(iterations=cap, seed=i, stop="none") for i, cap in enumerate((100, 600, 600))]
    calls = []
    results = train_batched(
        paper_task,
        configs,
        loggers=[MemoryLog(), Interrupting(), MemoryLog()],
        finished=lambda i, result: calls.append((i, result.stopped, result.iterations)),
    )
    assert calls == [(0, "cap", 100)]
    assert [r.stopped for r in results] == ["cap", "interrupted", "interrupted"]


def test_a_batch_checkpointed_mid_run_resumes_to_the_uninterrupted_numbers(paper_task):
    """The trainer pickled between iterations (torch.save), the run abandoned there, and the
    pickle resumed in a fresh object: every agent ends with the uninterrupted run's records,
    results and weights, those that left before the checkpoint included."""
    import io

    base = TrainConfig(max_episode_steps=40, test_every=1, memory="per")
    configs = [
        dataclasses.replace(base, iterations=200, stop="none", seed=3),  # leaves before the checkpoint
        dataclasses.replace(base, iterations=700, stop="none", reward="otr", seed=4),
        dataclasses.replace(base, iterations=700, stop="none", source="target", target_update=50, seed=5),
    ]
    logs = [MemoryLog() for _ in configs]
    expected = train_batched(paper_task, configs, loggers=logs)

    class Abandon(Exception):
        pass

    saved = {}

    def checkpoint(trainer):
        if trainer.iteration >= 400:
            buffer = io.BytesIO()
            torch.save(trainer, buffer)
            saved["at"], saved["bytes"] = trainer.iteration, buffer.getvalue()
            raise Abandon

    first = BatchedTrainer(paper_task, configs, loggers=[MemoryLog() for _ in configs])
    first.set_checkpoint(checkpoint, every=0.0)
    with pytest.raises(Abandon):
        first.run()
    assert saved["at"] == 400
    trainer = torch.load(io.BytesIO(saved["bytes"]), weights_only=False)
    left: list[int] = []
    trainer.resume(finished=lambda number, result: left.append(number))
    assert trainer.iteration == 400 and len(trainer.agents) == 2
    results = trainer.run()
    assert sorted(left) == [1, 2]  # the agents that were still training (they leave together)
    for config, result, want, log in zip(configs, results, expected, logs, strict=True):
        for name in ("iterations", "episodes", "stopped", "success", "first_success_iteration", "plan"):
            assert getattr(result, name) == getattr(want, name), (config.label(), name)
        number = configs.index(config)
        (state,) = [a for a in trainer.agents_at_start if a.number == number]
        assert state.book.log.records == log.records
        for a, b in zip(weights(result.agent), weights(want.agent), strict=True):
            assert torch.equal(a, b)
    again = torch.load(io.BytesIO(saved["bytes"]), weights_only=False)
    again.resume(keep_numbers={2})  # only agent 2 trains on
    (only,) = [r for r in again.run() if r.config["seed"] == 5 and r.iterations == 700]
    assert only.plan == expected[2].plan


def test_a_stop_request_saves_the_checkpoint_at_the_iterations_end_and_stops(paper_task):
    """A stop request (a study worker's SIGTERM handler makes it): the looping trainer saves its checkpoint
    at the end of that iteration, however far off the next periodic one is, and stops with
    StoppedAfterCheckpoint (exit code 143); the checkpoint resumes to the uninterrupted numbers,
    and the request is spent (a later run trains to its end). With no checkpointing trainer
    looping, the request says so (the caller may exit at once)."""
    import io

    from hybrid.learn.batched import StoppedAfterCheckpoint, StopRequest

    base = TrainConfig(max_episode_steps=40, test_every=1, iterations=500, stop="none")
    configs = [dataclasses.replace(base, seed=7), dataclasses.replace(base, seed=8, memory="per")]
    expected = train_batched(paper_task, configs)

    saved = []
    request = StopRequest()
    trainer = BatchedTrainer(paper_task, configs, loggers=[RequestingOwn(request), MemoryLog()], stop=request)
    trainer.set_checkpoint(lambda t: saved.append((t.iteration, _pickled(t))), every=3600.0)
    with pytest.raises(StoppedAfterCheckpoint) as stopped:
        trainer.run()
    assert stopped.value.code == 143
    ((at, pickled),) = saved
    assert 0 < at < 500 and at == trainer.iteration
    assert not request.request()  # no trainer is looping now: nothing is asked
    resumed = torch.load(io.BytesIO(pickled), weights_only=False)
    resumed.resume()
    for result, want in zip(resumed.run(), expected, strict=True):
        assert (result.iterations, result.episodes, result.plan) == (
            want.iterations,
            want.episodes,
            want.plan,
        )
        for a, b in zip(weights(result.agent), weights(want.agent), strict=True):
            assert torch.equal(a, b)


def _pickled(trainer) -> bytes:
    import io

    buffer = io.BytesIO()
    torch.save(trainer, buffer)
    return buffer.getvalue()


def test_agents_with_a_target_network_lead_the_batch_and_results_keep_the_configurations_order(paper_task):
    """The trainer puts the agents with a target network first (their values of s' are then one
    product over the stacks' leading rows); results and callbacks still use the configurations'
    numbers, and each agent is still its own single-agent run."""
    base = TrainConfig(iterations=120, stop="none", max_episode_steps=40, test_every=1)
    configs = [
        dataclasses.replace(base, seed=0),
        dataclasses.replace(base, seed=1, source="target", target_update=30),
        dataclasses.replace(base, seed=2, reward="otr"),
        dataclasses.replace(base, seed=3, source="target", target_update=40, estimate="global"),
    ]
    trainer = BatchedTrainer(paper_task, configs)
    assert [a.number for a in trainer.agents] == [1, 3, 0, 2]
    assert trainer.target_prefix == 2
    results = trainer.run()
    assert [r.config["seed"] for r in results] == [0, 1, 2, 3]
    for config, result in zip(configs, results, strict=True):
        single, _ = single_run(paper_task, config)
        for a, b in zip(weights(single.agent), weights(result.agent), strict=True):
            assert torch.equal(a, b)


class RequestingOwn(MemoryLog):
    """Makes its own StopRequest when its agent's second episode ends (a module's class: pickled)."""

    def __init__(self, stop) -> None:
        super().__init__()
        self.stop = stop

    def log(self, record: dict) -> None:
        super().log(record)
        if record["kind"] == "train" and record["episode"] == 2:
            assert self.stop.request()


def test_a_trainer_watches_its_own_stop_request_and_refuses_older_checkpoints(paper_task):
    """A trainer given a StopRequest stops on it, and one given none owns one of its own (two
    trainers' requests are not one flag); a pickled trainer of another checkpoint format is
    refused on loading."""
    from hybrid.learn.batched import StoppedAfterCheckpoint, StopRequest

    stop = StopRequest()
    config = TrainConfig(max_episode_steps=40, test_every=1, iterations=300, stop="none")
    trainer = BatchedTrainer(paper_task, [config], loggers=[RequestingOwn(stop)], stop=stop)
    saved = []
    trainer.set_checkpoint(lambda t: saved.append(t.iteration), every=3600.0)
    with pytest.raises(StoppedAfterCheckpoint):
        trainer.run()
    assert len(saved) == 1 and not stop.requested and stop.watching == 0
    other = BatchedTrainer(paper_task, [config])
    assert other.stop is not stop and not other.stop.requested
    state = trainer.__getstate__()
    with pytest.raises(ValueError, match="older batched engine"):
        BatchedTrainer.__new__(BatchedTrainer).__setstate__({**state, "format": 1})


def test_runs_waiting_for_a_row_take_the_rows_of_runs_that_leave(paper_task):
    """Six runs trained two at a time (train_batched's max_batch: the trainer's slots): a run that
    leaves is followed in its row by a waiting run of the same replay kind and reward, which starts
    fresh (its own weights, zero Adam moments and step count, an empty memory, its iterations
    counted from its start); when none fits, the next ones start as a new batch. Each run is still
    its single-agent run, bit for bit."""
    base = TrainConfig(max_episode_steps=40, test_every=1)
    configs = [
        dataclasses.replace(base, iterations=150, stop="none", seed=3, memory="per"),
        dataclasses.replace(base, iterations=260, reward="otr", seed=4),
        dataclasses.replace(base, iterations=200, memory="per", source="target", target_update=50, seed=5),
        dataclasses.replace(
            base, iterations=300, stop="none", seed=6, memory="per", source="target", target_update=40
        ),
        dataclasses.replace(base, iterations=180, stop="none", reward="otr", seed=7),
        dataclasses.replace(base, iterations=220, stop="none", seed=8),
    ]
    logs = [MemoryLog() for _ in configs]
    trainer = BatchedTrainer(paper_task, configs, loggers=logs, slots=2)
    results = trainer.run()
    joined = {a.number: a.joined_at for a in trainer.agents_at_start}
    assert sorted(joined) == list(range(6)) and sum(at > 0 for at in joined.values()) >= 3
    for config, result, log in zip(configs, results, logs, strict=True):
        single, records = single_run(paper_task, config)
        assert_same_run(single, records, result, log.records)


def test_the_update_writes_into_its_workspace_the_floats_it_computes_without_one():
    """stacked_forward and stacked_backward with a Workspace: the same floats as new tensors give,
    written into the same tensors at every call of one shape (no fresh memory), new ones once the
    batch has fewer agents."""
    from hybrid.learn.batched import stacked_backward
    from hybrid.learn.nets import Workspace, stacked_forward

    generator = torch.Generator().manual_seed(0)
    sizes, agents, rows = [7, 16, 16, 5], 3, 4
    params = []
    for fan_in, fan_out in pairwise(sizes):
        params += [
            torch.randn(agents, fan_in, fan_out, generator=generator),
            torch.randn(agents, fan_out, generator=generator),
        ]
    x = (torch.rand(agents, rows, sizes[0], generator=generator) < 0.5).float()
    gradient = torch.randn(agents, rows, sizes[-1], generator=generator)
    kept: list[torch.Tensor] = []
    q = stacked_forward(params, x, kept)
    reference = stacked_backward(params, kept, gradient)
    workspace = Workspace()
    pointers = None
    for _ in range(2):
        kept_here: list[torch.Tensor] = []
        assert torch.equal(stacked_forward(params, x, kept_here, workspace), q)
        gradients = stacked_backward(params, kept_here, gradient, workspace)
        assert all(torch.equal(a, b) for a, b in zip(gradients, reference, strict=True))
        now = [g.data_ptr() for g in gradients]
        assert pointers is None or now == pointers
        pointers = now
    fewer = [p[:2] for p in params]
    kept_fewer: list[torch.Tensor] = []
    stacked_forward(fewer, x[:2], kept_fewer, workspace)
    smaller = stacked_backward(fewer, kept_fewer, gradient[:2], workspace)
    assert all(torch.equal(a, b[:2]) for a, b in zip(smaller, reference, strict=True))


@pytest.mark.slow
def test_bench_batch_scripts_run_in_a_fresh_process():
    """bench_batched's two scripts for a fresh process of either code (one set-up, two bodies) run
    on this code: each prints its agent-iterations, PHASES its phases beside them."""
    from bench.bench_batched import ONE_BATCH, PHASES
    from bench.common import ROOT, subprocess_lines

    (one,) = subprocess_lines(ROOT, ONE_BATCH, "drl1", 2, 120)
    assert one["agent_iterations"] == 240 and one["cpu"] > 0
    (phases,) = subprocess_lines(ROOT, PHASES, "drl1", 2, 120)
    assert phases["agent_iterations"] == 240
    assert {"act", "forward", "backward", "Adam", "environment step", "(the loop)"} <= set(phases["phases"])


def test_a_batch_of_compiled_draws_and_passes_is_the_batch_without_them(paper_task, monkeypatch):
    """Eight agents (the generators' draws compiled from 8 on), PER, epsilon decaying: the batch
    with the compiled per-agent passes (the epsilon draws, the random and greedy actions, the
    memories' writes and the unpacked gather) trains what the same batch does with numpy and one
    call per generator: the same records and bit-identical weights."""
    from hybrid.learn import batched, generators, memory

    base = TrainConfig(
        iterations=300,
        stop="none",
        test_every=2,
        max_episode_steps=60,
        memory="per",
        epsilon_start=1.0,
        epsilon_decay=200,
    )
    configs = [dataclasses.replace(base, seed=s) for s in range(8)]
    runs = []
    for compiled in (True, False):
        if not compiled:
            monkeypatch.setattr(generators.Generators, "COMPILED_FROM", 10**9)
            monkeypatch.setattr(batched, "compiled_greedy_unmasked_rows", None)
            monkeypatch.setattr(memory, "COMPILED", False)
        logs = [MemoryLog() for _ in configs]
        runs.append((train_batched(paper_task, configs, loggers=logs), logs))
    for (a, log_a), (b, log_b) in zip(*(zip(*run, strict=True) for run in runs), strict=True):
        assert_same_run(a, log_a.records, b, log_b.records)
