"""Benchmark the batched learner: K agents as one computation against one agent and against SB3's DQN.

Agent-iterations per second (one agent's environment step plus its batch-32 update) of
``train_batched`` at K = 10, 40 and 160 agents (the paper's default configuration, seeds 0..K-1),
beside one run (``train``: the same engine with K = 1) and Stable-Baselines3's DQN (hidden layers
128-128, the same task), all in the same process with one torch thread, interleaved over rounds (medians; this
machine is shared). The fraction of the matrix-product FLOP rate: the learner's FLOPs per
agent-iteration (forward over the batch's s and s', the backward pass, the acting forward), counted
from the network's shape, times agent-iterations/s, over the rate of a 1,024 x 1,024 float32 matrix
product measured in the same run.

    .venv/bin/python -m bench.bench_batched            # ~4 minutes
    .venv/bin/python -m bench.bench_batched --quick    # a smoke run
    .venv/bin/python -m bench.bench_batched --before DIR   # this code against a checkout of earlier code
    .venv/bin/python -m bench.bench_batched --update-orders   # an update's maths, the engine's and two others
    .venv/bin/python -m bench.bench_batched --layouts   # the update's maths phase by phase, the engine's layouts and others
    .venv/bin/python -m bench.bench_batched --shares    # the maths' share of a K = 40 batch's CPU
    .venv/bin/python -m bench.bench_batched --bisect DIR...   # one network's batch along checkouts of commits
    .venv/bin/python -m bench.bench_batched --phases DIR...   # a batch's CPU phase by phase, each DIR's code and this

Writes bench/results/batched.json and the "batched" section of docs/benchmarks.md. ``--before DIR``
(a checkout of earlier code, a ``git worktree`` say) times K = 40 batches of DRL1, DRL2 and DRL4 on
make-ramen-paper with rank-based PER (the study's heaviest memory) under both codes, alternately, a
fresh process each (``python -c`` in the checkout's folder and in this one, same seeds), and
reports agent-iterations per CPU second of the batch's run and the ratio; it writes
bench/results/batched_before_after.json and the "batched-before-after" section.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import time
from pathlib import Path

import torch

from bench.common import (
    RESULTS,
    ROOT,
    before_and_after,
    cpu_description,
    sb3_dqn_rate,
    subprocess_lines,
    subprocess_rate,
    timed,
    write_docs,
)
from hybrid.domains import resolve
from hybrid.learn import TrainConfig, train
from hybrid.learn.batched import BatchedTrainer, fused_adam
from hybrid.model import load_task

TASKS = {"boil-water": ("kitchen", "boil-water")}
AGENTS = (10, 40, 160)
TARGETS = {"agent_iterations_per_s_per_core": 6_000, "vs_sb3": 8.0}


def batched_rate(
    task, agents: int, iterations: int, memory: str = "uer"
) -> tuple[tuple[float, float], BatchedTrainer]:
    """Agent-iterations per wall second and per CPU second of K agents trained as one batch."""
    base = TrainConfig(iterations=iterations, stop="none", checkpoint_every=10**9, memory=memory)
    configs = [dataclasses.replace(base, seed=s) for s in range(agents)]
    trainer = BatchedTrainer(task, configs)
    wall, cpu, results = timed(trainer.run)
    total = sum(r.iterations for r in results)
    return (total / wall, total / cpu), trainer


def single_rate(task, iterations: int) -> tuple[float, float]:
    """train() alone: its training loop's rate (``training_seconds``: the reference plan and exact
    values it computes first are left out), per wall second and, scaled by the CPU share this
    process got during the call, per CPU second."""
    config = TrainConfig(iterations=iterations, stop="none", checkpoint_every=10**9)
    wall, cpu, result = timed(lambda: train(task, config))
    per_wall = result.iterations / result.training_seconds
    return per_wall, per_wall * wall / cpu


def matmul_flops(seconds: float = 1.0) -> tuple[float, float]:
    """FLOP/s of a 1,024 x 1,024 float32 product, per wall second and per CPU second."""
    a, b = torch.rand(1024, 1024), torch.rand(1024, 1024)
    torch.mm(a, b)
    count, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        torch.mm(a, b)
        count += 1
    flops = count * 2 * 1024**3
    return flops / (time.perf_counter() - start), flops / (time.process_time() - cpu)


def flops_per_agent_iteration(trainer: BatchedTrainer) -> int:
    """Multiply-adds x 2 of one agent-iteration: forward over s and s' (2 x batch rows), the weight
    gradients over those rows, the input gradients of every layer but the first, one acting row."""
    shapes = [tuple(p.value().shape[1:]) for p in trainer.params[::2]]  # (in, out) per layer
    per_row = sum(o * i for o, i in shapes)
    rows = 2 * trainer.shared.batch_size
    first = shapes[0][0] * shapes[0][1]
    return 2 * (rows * per_row + rows * per_row + rows * (per_row - first) + per_row)


def batch_script(body: str, imports: str = "") -> str:
    """A script for a fresh process of either code (:func:`bench.common.subprocess_lines`, run with
    ``net agents iterations`` as its arguments): the set-up both ways share (one torch thread, the
    K-agent PER batch's task and config, an untimed warm-up of 8 agents, since numba's compiled code
    loads on its first call, a second or two once a process: the heaps' from numba's cache, the
    generators' draws compiled, which the engine uses from 8 agents on), then ``body``; ``imports``: more import
    lines first. Only the API both codes have (BatchedTrainer, TrainConfig) is used."""
    return (
        "import dataclasses, json, sys, time, torch\n"
        + imports
        + """from hybrid.domains import resolve
from hybrid.learn.batched import BatchedTrainer
from hybrid.learn.config import TrainConfig
from hybrid.model import load_task
torch.set_num_threads(1)
net, agents, iterations = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
task = load_task(*resolve("kitchen", "make-ramen-paper"))
base = TrainConfig(iterations=iterations, stop="none", checkpoint_every=10**9, memory="per", net=net)
BatchedTrainer(task, [dataclasses.replace(base, seed=s, iterations=60) for s in range(8)]).run()
"""
        + body
    )


# what one timed batch is, in a fresh process of either code
ONE_BATCH = batch_script("""
trainer = BatchedTrainer(task, [dataclasses.replace(base, seed=s) for s in range(agents)])
start = time.process_time()
results = trainer.run()
print(json.dumps({"cpu": time.process_time() - start, "agent_iterations": sum(r.iterations for r in results)}))
""")
BEFORE_AFTER_NETS = ("drl1", "drl2", "drl4")

# one K-agent PER batch on make-ramen-paper with each phase's thread CPU apart, in a fresh process of
# either code: the engine's functions wrapped by name (a name the code does not have is skipped),
# each phase's time its own, less the wrapped calls inside it (the forward pass inside the acting,
# say); what no wrapper holds is "(the loop)"
PHASES = batch_script(
    """
spent, inside = {}, []
def clocked(owner, name, phase):
    function = getattr(owner, name, None)
    if function is None:
        return
    def call(*args, **kwargs):
        inside.append(0.0)
        start = time.thread_time()
        try:
            return function(*args, **kwargs)
        finally:
            total = time.thread_time() - start
            spent[phase] = spent.get(phase, 0.0) + total - inside.pop()
            if inside:
                inside[-1] += total
    setattr(owner, name, call)
for name, phase in (("_act", "act"), ("_sample", "replay sample"), ("_update", "replay gather and encode"),
                    ("_learn", "loss and the rest of the update"), ("_gather", "environment rows"),
                    ("_reset_copies", "episode starts"), ("_end_episode", "episode ends and test episodes"),
                    ("_finish", "results"), ("_sync_target", "target syncs")):
    clocked(BatchedTrainer, name, phase)
clocked(vector.HybridVectorEnv, "step", "environment step")
clocked(vector.HybridVectorEnv, "step_rewards", "environment step")  # the learner's step since ef602a2
clocked(memory.StackedReplay, "add", "replay add")
clocked(memory.StackedReplay, "draw", "replay sample")
clocked(memory.StackedReplay, "update_priorities", "PER update")
clocked(batched, "stacked_forward", "forward")
clocked(batched, "stacked_backward", "backward")
clocked(torch.autograd, "backward", "backward")
clocked(torch.autograd, "grad", "loss gradient")
clocked(batched, "adam_step", "Adam")
clocked(torch.optim.Adam, "step", "Adam")
trainer = BatchedTrainer(task, [dataclasses.replace(base, seed=s) for s in range(agents)])
spent.clear()
start = time.process_time()
results = trainer.run()
cpu = time.process_time() - start
spent["(the loop)"] = cpu - sum(spent.values())
print(json.dumps({"cpu": cpu, "agent_iterations": sum(r.iterations for r in results), "phases": spent}))
""",
    imports="import hybrid.vector as vector\nfrom hybrid.learn import batched, memory\n",
)


def maths_shares(agents: int, iterations: int) -> dict:
    """The share of a K-agent batch's CPU time inside the maths (the stacked forward products,
    the written-out backward pass with the loss's gradient in Q, the fused Adam call) and outside
    it, per network of :data:`BEFORE_AFTER_NETS`, on the before/after task (PER, seeds 0..K-1).
    Each maths call is timed by the thread's CPU clock around it (wrappers on the engine's module
    names), the batch's run by the process's."""
    from hybrid.learn import batched

    task = load_task(*resolve("kitchen", "make-ramen-paper"))
    spent = {"maths": 0.0, "depth": 0}

    def clocked(function):
        """``function`` with its thread CPU time added to the maths' (the outermost call only: the
        engine steps Adam inside the backward pass)."""

        def call(*args, **kwargs):
            spent["depth"] += 1
            start = time.thread_time()
            try:
                return function(*args, **kwargs)
            finally:
                spent["depth"] -= 1
                if not spent["depth"]:
                    spent["maths"] += time.thread_time() - start

        return call

    names = ("stacked_forward", "stacked_backward", "adam_step")
    originals = {name: getattr(batched, name) for name in names}
    grad = torch.autograd.grad
    out = {}
    try:
        for name in names:
            setattr(batched, name, clocked(originals[name]))
        torch.autograd.grad = clocked(grad)  # the loss's gradient in Q
        for net in BEFORE_AFTER_NETS:
            base = TrainConfig(
                iterations=iterations, stop="none", checkpoint_every=10**9, memory="per", net=net
            )
            if net == BEFORE_AFTER_NETS[0]:  # warm-up, untimed: numba's code loads on its first call
                warm = [dataclasses.replace(base, seed=s, iterations=60) for s in range(8)]
                BatchedTrainer(task, warm).run()
            trainer = BatchedTrainer(task, [dataclasses.replace(base, seed=s) for s in range(agents)])
            spent["maths"] = 0.0
            _, cpu, results = timed(trainer.run)
            rate = sum(r.iterations for r in results) / cpu
            out[net] = {
                "maths_share": round(spent["maths"] / cpu, 3),
                "agent_iterations_per_cpu_s": round(rate, 1),
            }
            print(net, out[net], flush=True)
    finally:
        for name, function in originals.items():
            setattr(batched, name, function)
        torch.autograd.grad = grad
    return out


# -- the maths' layouts (--layouts) ------------------------------------------------------------


def _weight_gradients(way: str, inputs: list, upstream: list, out: list) -> None:
    """Every layer's weight gradient ``input^T @ g`` (K, in, out) into ``out``, the products laid
    out as ``way`` says (the engine's: :func:`~hybrid.learn.batched.stacked_backward`'s)."""
    for x, g, o in zip(inputs, upstream, out, strict=True):
        if way == "engine: bmm(X^T view, G)":
            torch.bmm(x.transpose(1, 2), g, out=o)
        elif way == "X's rows copied contiguous":
            torch.bmm(x.contiguous().transpose(1, 2), g, out=o)
        elif way == "X^T copied contiguous":
            torch.bmm(x.transpose(1, 2).contiguous(), g, out=o)
        elif way == "(G^T X)^T":
            o.copy_(torch.bmm(g.transpose(1, 2), x).transpose(1, 2))
        elif way == "one mm per agent":
            for k in range(x.shape[0]):
                torch.mm(x[k].t(), g[k], out=o[k])
        elif way == "einsum":
            o.copy_(torch.einsum("kri,kro->kio", x, g))


def _input_gradients(way: str, params: list, inputs: list, upstream: list, out: list) -> None:
    """Every layer's but the first input gradient ``g @ W^T``, zero where the ReLU's output was 0,
    into ``out`` (products, then gradients), laid out as ``way`` says."""
    for i in range(1, len(inputs)):
        g, w, (product, gradient) = upstream[i], params[2 * i], out[i]
        if way == "engine: bmm(G, W^T view)":
            torch.bmm(g, w.transpose(1, 2), out=product)
        elif way == "W^T copied contiguous":
            torch.bmm(g, w.transpose(1, 2).contiguous(), out=product)
        elif way == "(W G^T)^T":
            product.copy_(torch.bmm(w, g.transpose(1, 2)).transpose(1, 2))
        elif way == "one mm per agent":
            for k in range(g.shape[0]):
                torch.mm(g[k], w[k].t(), out=product[k])
        torch.ops.aten.threshold_backward.grad_input(product, inputs[i], 0, grad_input=gradient)


def _forward(way: str, params: list, x: torch.Tensor, workspace) -> torch.Tensor:
    """The forward pass over ``x`` (K, rows, in), laid out as ``way`` says."""
    from hybrid.learn.nets import stacked_forward

    if way == "engine: baddbmm(b, X, W, out=)":
        return stacked_forward(params, x, [], workspace)
    last = len(params) // 2 - 1
    for i in range(last + 1):
        weight, bias = params[2 * i], params[2 * i + 1]
        out = workspace.get(("forward", i), (*x.shape[:2], weight.shape[2]), x)
        if way == "bmm, then the bias added":
            torch.bmm(x, weight, out=out).add_(bias.unsqueeze(1))
        elif way == "one addmm per agent":
            for k in range(x.shape[0]):
                torch.addmm(bias[k], x[k], weight[k], out=out[k])
        x = out.relu_() if i < last else out
    return x


def _flat_adam(flat: dict, blocks: list, steps: list, learning_rate: float, per_agent: bool) -> None:
    """One fused Adam call over the agents' parameters laid out flat, (K, P) a buffer of each of
    values, gradients and moments: a tensor per agent (``per_agent``: each agent's last elements
    end where its own buffer does) or per block of agents."""
    columns: tuple[list, ...] = ([], [], [], [], [])
    for (a, b), step in zip(blocks, steps, strict=True):
        for column, name in zip(columns, ("values", "grads", "exp_avg", "exp_avg_sq"), strict=False):
            column.extend(flat[name][a:b].unbind(0) if per_agent else (flat[name][a:b],))
        columns[4].extend([step] * (b - a if per_agent else 1))
    fused_adam(*columns, learning_rate)


LAYOUT_WAYS = {
    "acting forward": ("engine: baddbmm(b, X, W), 1 row",),
    "forward": (
        "engine: baddbmm(b, X, W, out=)",
        "bmm, then the bias added",
        "one addmm per agent",
    ),
    "weight gradients": (
        "engine: bmm(X^T view, G)",
        "X's rows copied contiguous",
        "X^T copied contiguous",
        "(G^T X)^T",
        "one mm per agent",
        "einsum",
    ),
    "input gradients": (
        "engine: bmm(G, W^T view)",
        "W^T copied contiguous",
        "(W G^T)^T",
        "one mm per agent",
    ),
    "bias gradients": ("engine: sum over the rows",),
    "whole backward": ("engine: stacked_backward",),
    "Adam": (
        "engine: adam_step (a tensor per parameter and block)",
        "adam_step, no parameter stepped row by row",
        "one flat buffer, a tensor per agent",
        "one flat buffer, a tensor per block",
    ),
}


def maths_layouts(agents: int = 40, rounds: int = 15, calls: int = 10) -> dict:
    """The update's maths phase by phase for ``agents`` stacked networks of each of
    :data:`BEFORE_AFTER_NETS` on make-ramen-paper (a real batch's stacks and Adam blocks, 32 rows a
    batch): the forward pass over s and s' (64 rows), the backward pass's weight gradients, input
    gradients (with the ReLU's) and bias sums apart and whole, and the fused Adam step, each the
    engine's way and the other ways of :data:`LAYOUT_WAYS` for the same products, interleaved in one
    process: the least thread CPU time of ``rounds`` rounds of ``calls`` calls, and the rate
    (GFLOP/s from the shapes; Adam in GB/s of the 7 floats a parameter it reads and writes), and the
    acting row's forward pass (the engine's only). Each
    way's result compared with the engine's bit for bit (Adam's after one step from the same state)."""
    task = load_task(*resolve("kitchen", "make-ramen-paper"))
    generator = torch.Generator().manual_seed(0)
    out = {}
    for net in BEFORE_AFTER_NETS:
        out[net] = _layouts_of_net(task, net, agents, rounds, calls, generator)
        print(net, json.dumps(out[net]["phases"]), flush=True)
    return out


def _layouts_of_net(task, net: str, agents: int, rounds: int, calls: int, generator: torch.Generator) -> dict:
    """:func:`maths_layouts` for one network."""
    import copy

    from hybrid.learn.batched import adam_step, stacked_backward
    from hybrid.learn.nets import Workspace, denormals_flushed, stacked_forward

    config = TrainConfig(net=net, memory="per", iterations=10, stop="none")
    trainer = BatchedTrainer(task, [dataclasses.replace(config, seed=s) for s in range(agents)])
    live = [p.value() for p in trainer.params]
    rows, inputs_size, outputs = config.batch_size, live[0].shape[1], live[-1].shape[1]
    both = (torch.rand(agents, 2 * rows, inputs_size, generator=generator) < 0.3).float()
    acting = both[:, :1].contiguous()
    gradient = 0.01 * torch.randn(agents, rows, outputs, generator=generator)
    workspace = Workspace()
    activations: list[torch.Tensor] = []
    stacked_forward(live, both, activations, Workspace())
    kept = [a[:, :rows] for a in activations]
    # each layer's output gradient, as the engine's backward pass computes it
    upstream = [gradient] * len(kept)
    for i in range(len(kept) - 1, 0, -1):
        product = torch.bmm(upstream[i], live[2 * i].transpose(1, 2))
        upstream[i - 1] = torch.ops.aten.threshold_backward(product, kept[i], 0)
    weight_out = {w: [torch.empty_like(p) for p in live[::2]] for w in LAYOUT_WAYS["weight gradients"]}
    input_out = {
        w: [None] + [(torch.empty_like(kept[i]), torch.empty_like(kept[i])) for i in range(1, len(kept))]
        for w in LAYOUT_WAYS["input gradients"]
    }
    forward_space = {w: Workspace() for w in LAYOUT_WAYS["forward"]}
    forward_out: dict[str, torch.Tensor] = {}
    bias_out = [torch.empty(agents, p.shape[2]) for p in live[::2]]
    gradients = stacked_backward(live, kept, gradient)
    blocks, steps = trainer._adam_blocks(None)
    stacks = {w: copy.deepcopy(trainer.params) for w in LAYOUT_WAYS["Adam"][:2]}
    for stack in stacks[LAYOUT_WAYS["Adam"][1]]:
        stack.split = False
    flat = {
        name: torch.cat([t.reshape(agents, -1) for t in tensors], dim=1).contiguous()
        for name, tensors in (
            ("values", live),
            ("grads", gradients),
            ("exp_avg", [p.exp_avg for p in trainer.params]),
            ("exp_avg_sq", [p.exp_avg_sq for p in trainer.params]),
        )
    }
    flats = {w: {k: v.clone() for k, v in flat.items()} for w in LAYOUT_WAYS["Adam"][2:]}
    learning_rate = config.learning_rate

    def run(phase: str, way: str) -> None:
        if phase == "acting forward":
            stacked_forward(live, acting)
        elif phase == "forward":
            forward_out[way] = _forward(way, live, both, forward_space[way])
        elif phase == "weight gradients":
            _weight_gradients(way, kept, upstream, weight_out[way])
        elif phase == "input gradients":
            _input_gradients(way, live, kept, upstream, input_out[way])
        elif phase == "bias gradients":
            for g, o in zip(upstream, bias_out, strict=True):
                torch.sum(g, dim=1, out=o)
        elif phase == "whole backward":
            stacked_backward(live, kept, gradient, workspace)
        elif way in stacks:
            adam_step(stacks[way], gradients, learning_rate, blocks, steps)
        else:
            _flat_adam(flats[way], blocks, steps, learning_rate, per_agent="per agent" in way)

    # bit for bit: every way from the same state, one call (Adam: 5 steps, its moments grown; one
    # step gives the same floats in ways whose later steps differ)
    same: dict[str, dict[str, bool]] = {}
    with torch.no_grad(), denormals_flushed():
        for phase, ways in LAYOUT_WAYS.items():
            for way in ways:
                for _ in range(5 if phase == "Adam" else 1):
                    run(phase, way)

        def flat_of(stacked: list) -> torch.Tensor:
            return torch.cat([s.value().reshape(agents, -1) for s in stacked], dim=1)

        engine_adam = flat_of(stacks[LAYOUT_WAYS["Adam"][0]])
        same["forward"] = {
            w: torch.equal(forward_out[w], forward_out[LAYOUT_WAYS["forward"][0]])
            for w in LAYOUT_WAYS["forward"][1:]
        }
        same["weight gradients"] = {
            w: all(
                torch.equal(a, b)
                for a, b in zip(weight_out[w], weight_out[LAYOUT_WAYS["weight gradients"][0]], strict=True)
            )
            for w in LAYOUT_WAYS["weight gradients"][1:]
        }
        same["input gradients"] = {
            w: all(
                torch.equal(a[1], b[1])
                for a, b in zip(
                    input_out[w][1:], input_out[LAYOUT_WAYS["input gradients"][0]][1:], strict=True
                )
            )
            for w in LAYOUT_WAYS["input gradients"][1:]
        }
        same["Adam"] = {
            w: torch.equal(flats[w]["values"] if w in flats else flat_of(stacks[w]), engine_adam)
            for w in LAYOUT_WAYS["Adam"][1:]
        }
        best = {(p, w): float("inf") for p, ways in LAYOUT_WAYS.items() for w in ways}
        for _ in range(rounds):
            for phase, way in best:
                start = time.thread_time()
                for _ in range(calls):
                    run(phase, way)
                best[phase, way] = min(best[phase, way], (time.thread_time() - start) / calls)
    shapes = [tuple(p.shape[1:]) for p in live[::2]]
    per_row = sum(i * o for i, o in shapes)
    parameters = sum(p[0].numel() for p in live)
    work = {  # FLOP, or (Adam) bytes
        "acting forward": 2 * agents * per_row,
        "forward": 2 * agents * 2 * rows * per_row,
        "weight gradients": 2 * agents * rows * per_row,
        "input gradients": 2 * agents * rows * (per_row - shapes[0][0] * shapes[0][1]),
        "bias gradients": agents * rows * sum(o for _, o in shapes),
        "whole backward": 2 * agents * rows * (2 * per_row - shapes[0][0] * shapes[0][1]),
        "Adam": 7 * 4 * agents * parameters,
    }
    phases_out = {}
    for phase, ways in LAYOUT_WAYS.items():
        phases_out[phase] = {
            way: {
                "ms": round(1000 * best[phase, way], 3),
                ("GB/s" if phase == "Adam" else "GFLOP/s"): round(work[phase] / best[phase, way] / 1e9, 1),
                **({"bit_identical": same[phase][way]} if way in same.get(phase, {}) else {}),
            }
            for way in ways
        }
    return {"layers": shapes, "parameters_per_agent": parameters, "phases": phases_out}


def _forward_out_of_place(params: list, x: torch.Tensor, inputs: list | None = None) -> torch.Tensor:
    """stacked_forward with each ReLU a new tensor (the engine's ReLU is in place)."""
    last = len(params) // 2 - 1
    for i in range(last + 1):
        if inputs is not None:
            inputs.append(x)
        x = torch.baddbmm(params[2 * i + 1].unsqueeze(1), x, params[2 * i])
        if i < last:
            x = torch.relu(x)
    return x


def _backward_adam_by_layer(
    trainer: BatchedTrainer, kept: list, gradient: torch.Tensor, learning_rate: float
) -> None:
    """stacked_backward's pass with each layer's Adam step as soon as the pass has read that
    layer's weights for the last time (while they may still be in the cache), not one call after it."""
    from hybrid.learn.batched import adam_step

    params = [p.value() for p in trainer.params]
    blocks, steps = trainer._adam_blocks(None)
    for i in range(len(kept) - 1, -1, -1):
        layer = [torch.bmm(kept[i].transpose(1, 2), gradient), gradient.sum(dim=1)]
        if i:
            product = torch.bmm(gradient, params[2 * i].transpose(1, 2))
            gradient = torch.ops.aten.threshold_backward(product, kept[i], 0)
        adam_step(trainer.params[2 * i : 2 * i + 2], layer, learning_rate, blocks, steps)


def update_orders(agents: int = 40, rounds: int = 12, calls: int = 10) -> dict:
    """An update's maths for 40 agents with a target network on make-ramen-paper (the forward pass
    over s with the live networks and s' with the targets, the written-out backward pass, Adam) as
    the engine computes it and two other ways, interleaved in one process, each on its own trainer's
    stacks of the same seeds: the ReLU out of place (a new tensor each), and each layer's Adam step
    inside the backward pass (:func:`_backward_adam_by_layer`). Least and mean thread CPU time of
    ``rounds`` rounds of ``calls`` updates; the trainers' weights compared bit for bit after them."""
    from hybrid.learn.batched import adam_step, stacked_backward
    from hybrid.learn.nets import denormals_flushed, stacked_forward

    task = load_task(*resolve("kitchen", "make-ramen-paper"))
    generator = torch.Generator().manual_seed(0)
    learning_rate = TrainConfig().learning_rate  # the paper's, every network's
    out = {}
    for net in ("drl1", "drl2", "drl3", "drl4"):
        config = TrainConfig(net=net, source="target", iterations=10, stop="none")
        names = ("engine", "ReLU out of place", "Adam layer by layer")
        trainers = {
            name: BatchedTrainer(task, [dataclasses.replace(config, seed=s) for s in range(agents)])
            for name in names
        }
        inputs = trainers["engine"].params[0].value().shape[1]
        outputs = trainers["engine"].params[-1].value().shape[1]
        rows = config.batch_size
        states = [(torch.rand(agents, rows, inputs, generator=generator) < 0.3).float() for _ in range(4)]
        errors = [0.01 * torch.randn(agents, rows, outputs, generator=generator) for _ in range(4)]

        def update(trainer: BatchedTrainer, x: torch.Tensor, gradient: torch.Tensor, way: str) -> None:
            live, kept = [p.value() for p in trainer.params], []
            forward = _forward_out_of_place if way == "ReLU out of place" else stacked_forward
            forward(live, x, kept)
            forward(trainer.targets, x)
            if way == "Adam layer by layer":
                _backward_adam_by_layer(trainer, kept, gradient, learning_rate)
                return
            gradients = stacked_backward(live, kept, gradient)
            blocks, steps = trainer._adam_blocks(None)
            adam_step(trainer.params, gradients, learning_rate, blocks, steps)

        least, total = dict.fromkeys(names, float("inf")), dict.fromkeys(names, 0.0)
        with torch.no_grad(), denormals_flushed():
            for _ in range(rounds):
                for name in names:
                    start = time.thread_time()
                    for j in range(calls):
                        update(trainers[name], states[j % 4], errors[j % 4], name)
                    spent = (time.thread_time() - start) / calls
                    least[name], total[name] = min(least[name], spent), total[name] + spent
        reference = trainers["engine"].params
        out[net] = {
            "least_ms": {k: round(1000 * v, 3) for k, v in least.items()},
            "mean_ms": {k: round(1000 * v / rounds, 3) for k, v in total.items()},
            "over_engine_least": {k: round(v / least["engine"], 3) for k, v in least.items()},
            "over_engine_mean": {k: round(v / total["engine"], 3) for k, v in total.items()},
            "bit_identical": {
                name: all(
                    torch.equal(a.value(), b.value())
                    for a, b in zip(reference, trainers[name].params, strict=True)
                )
                for name in names[1:]
            },
        }
        print(net, out[net], flush=True)
    return out


def one_batch(folder: Path, net: str, agents: int, iterations: int) -> float:
    """Agent-iterations per CPU second of one K-agent batch run by the code in ``folder``."""
    return subprocess_rate(folder, ONE_BATCH, net, agents, iterations)


def _commit_of(folder: Path) -> str:
    """The short commit of a checkout (or the COMMIT file of a copy without .git; "unknown")."""
    done = subprocess.run(
        ["git", "-C", str(folder), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    )
    if not done.stdout.strip() and (folder / "COMMIT").is_file():
        return (folder / "COMMIT").read_text().strip()
    return done.stdout.strip() or "unknown"


def bisect(folders: list[Path], net: str, rounds: int, iterations: int, agents: int = 40) -> dict:
    """One network's K-agent PER batch (:data:`ONE_BATCH`) under the code of each of ``folders``
    (checkouts of commits, oldest first) and this code, a fresh process each, in turn over
    ``rounds`` rounds: where along the commits the rate changes. Written to
    bench/results/batched_bisect.json after every sample."""
    codes = [*folders, ROOT]
    names = [_commit_of(f) for f in folders] + [f"{_commit_of(ROOT)} (this code)"]
    samples: dict[str, list[float]] = {name: [] for name in names}
    out = {
        "benchmark": "batched-bisect",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{cpu_description()}, Python {platform.python_version()}, torch {torch.__version__}, 1 thread",
        "task": "kitchen/make-ramen-paper",
        "net": net,
        "agents": agents,
        "iterations": iterations,
        "rounds": rounds,
        "load_average": [round(os.getloadavg()[0], 1)],
        "samples": samples,
    }
    path = RESULTS / "batched_bisect.json"
    for folder in codes:  # numba's compiled heap code cached in each checkout first
        one_batch(folder, "drl1", 2, 80)
    for _ in range(rounds):
        for name, folder in zip(names, codes, strict=True):
            samples[name].append(round(one_batch(folder, net, agents, iterations), 1))
            out["median"] = {n: statistics.median(v) for n, v in samples.items() if v}
            path.write_text(json.dumps(out, indent=2) + "\n")
        print({n: [round(x) for x in v] for n, v in samples.items()}, flush=True)
    out["load_average"].append(round(os.getloadavg()[0], 1))
    out["over_first"] = {n: round(m / out["median"][names[0]], 3) for n, m in out["median"].items()}
    path.write_text(json.dumps(out, indent=2) + "\n")
    return out


def phases(folders: list[Path], net: str, rounds: int, iterations: int, agents: int = 40) -> dict:
    """Where a K-agent PER batch's CPU goes under the code in each of ``folders`` (checkouts of
    earlier commits) and this code (:data:`PHASES`), a fresh process of each code in turn: each
    phase's median thread CPU per iteration (ms). Written to bench/results/batched_phases.json."""
    codes = {_commit_of(f): f for f in folders}
    codes[f"{_commit_of(ROOT)} (this code)"] = ROOT
    samples: dict[str, list[dict]] = {name: [] for name in codes}
    load_before = round(os.getloadavg()[0], 1)
    for folder in codes.values():
        one_batch(folder, "drl1", 2, 80)
    for _ in range(rounds):
        for name, folder in codes.items():
            samples[name].append(subprocess_lines(folder, PHASES, net, agents, iterations)[-1])
            print(name, round(samples[name][-1]["cpu"], 2), flush=True)
    table = {}
    for name, runs in samples.items():
        every = sorted({phase for run in runs for phase in run["phases"]})
        table[name] = {
            "agent_iterations_per_cpu_s": round(
                statistics.median(r["agent_iterations"] / r["cpu"] for r in runs), 1
            ),
            "ms_per_iteration": {
                phase: round(
                    1000 * statistics.median(r["phases"].get(phase, 0.0) for r in runs) / iterations, 3
                )
                for phase in every
            },
        }
    out = {
        "benchmark": "batched-phases",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{cpu_description()}, Python {platform.python_version()}, torch {torch.__version__}, 1 thread",
        "task": "kitchen/make-ramen-paper",
        "net": net,
        "agents": agents,
        "iterations": iterations,
        "rounds": rounds,
        "load_average": [load_before, round(os.getloadavg()[0], 1)],
        "codes": table,
        "samples": samples,
    }
    (RESULTS / "batched_phases.json").write_text(json.dumps(out, indent=2) + "\n")
    return out


def before_after(before: Path, rounds: int, iterations: int, agents: int = 40) -> dict:
    """This code against the code in ``before``, alternately (see the module docstring)."""
    load_before = round(os.getloadavg()[0], 1)
    for folder in (before, ROOT):  # numba's compiled heap code cached in each checkout first
        one_batch(folder, "drl1", 2, 80)
    samples = before_and_after(
        before,
        rounds,
        lambda folder, net: one_batch(folder, net, agents, iterations),
        BEFORE_AFTER_NETS,
        report=lambda _, net, by: print(net, {k: [round(x) for x in v] for k, v in by.items()}, flush=True),
    )
    rates = {net: {k: statistics.median(v) for k, v in by.items()} for net, by in samples.items()}
    return {
        "benchmark": "batched-before-after",
        "before": _commit_of(before),
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{cpu_description()}, Python {platform.python_version()}, torch {torch.__version__}, 1 thread",
        "task": "kitchen/make-ramen-paper",
        "agents": agents,
        "iterations": iterations,
        "rounds": rounds,
        "load_average": [load_before, round(os.getloadavg()[0], 1)],  # at the start and the end
        "agent_iterations_per_cpu_s": {
            net: {k: round(v, 1) for k, v in r.items()} for net, r in rates.items()
        },
        "after_over_before": {net: round(r["after"] / r["before"], 3) for net, r in rates.items()},
        "samples": samples,
    }


def before_after_section(out: dict) -> str:
    lines = [
        f"Command: `.venv/bin/python -m bench.bench_batched --before DIR` ({out['date']}; {out['machine']}), DIR a "
        f"checkout of commit {out['before']} (the code before). K = "
        f"{out['agents']} agents, {out['iterations']:,} iterations each, on {out['task']} with rank-based PER "
        f"(the paper's other settings), seeds 0..{out['agents'] - 1}; each batch a fresh process of either code, "
        f"alternately, medians of {out['rounds']} rounds; agent-iterations per CPU second of the batch's run "
        "(the machine is shared: CPU time, not wall time)"
        + (
            f"; load average {out['load_average'][0]} at the start, {out['load_average'][1]} at the end."
            if "load_average" in out
            else "."
        ),
        "",
        "| network | before | after | after / before |",
        "|---|---|---|---|",
    ]
    for net, rate in out["agent_iterations_per_cpu_s"].items():
        lines.append(
            f"| {net.upper()} | {rate['before']:,.0f} | {rate['after']:,.0f} | {out['after_over_before'][net]:.2f}x |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-docs", action="store_true")
    parser.add_argument("--before", type=Path, help="a checkout of earlier code to time against (see above)")
    parser.add_argument("--rounds", type=int, default=3, help="--before: rounds (default 3)")
    parser.add_argument(
        "--iterations", type=int, default=300, help="--before: iterations per agent (default 300)"
    )
    parser.add_argument(
        "--shares",
        action="store_true",
        help="only the maths' share of a K = 40 batch's CPU time (see maths_shares)",
    )
    parser.add_argument(
        "--layouts",
        action="store_true",
        help="only the update's maths phase by phase, the engine's layouts and others (see maths_layouts)",
    )
    parser.add_argument(
        "--update-orders",
        action="store_true",
        help="only an update's maths as the engine computes it and two other ways (see update_orders)",
    )
    parser.add_argument(
        "--bisect",
        type=Path,
        nargs="+",
        metavar="DIR",
        help="checkouts of commits, oldest first: one network's batch under each and this code (see bisect)",
    )
    parser.add_argument(
        "--phases",
        type=Path,
        nargs="+",
        metavar="DIR",
        help="where a batch's CPU goes, phase by phase, under the code in each DIR and this code (see phases)",
    )
    parser.add_argument("--net", default="drl4", help="--bisect, --phases: the network (default drl4)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.bisect:
        bisect([f.resolve() for f in args.bisect], args.net, args.rounds, args.iterations)
        return
    if args.phases:
        out = phases([f.resolve() for f in args.phases], args.net, args.rounds, args.iterations)
        print(json.dumps(out["codes"], indent=2))
        return
    if args.update_orders:
        machine = (
            f"{cpu_description()}, Python {platform.python_version()}, torch {torch.__version__}, 1 thread"
        )
        record = {"benchmark": "batched-update-orders", "date": time.strftime("%Y-%m-%d"), "machine": machine}
        record.update(agents=40, load_average=round(os.getloadavg()[0], 1), networks=update_orders())
        (ROOT / "bench" / "results" / "batched_update_orders.json").write_text(
            json.dumps(record, indent=2) + "\n"
        )
        return
    if args.layouts:
        machine = (
            f"{cpu_description()}, Python {platform.python_version()}, torch {torch.__version__}, 1 thread"
        )
        record = {"benchmark": "batched-layouts", "date": time.strftime("%Y-%m-%d"), "machine": machine}
        record.update(agents=40, rows=32, load_average=round(os.getloadavg()[0], 1), networks=maths_layouts())
        (ROOT / "bench" / "results" / "batched_layouts.json").write_text(json.dumps(record, indent=2) + "\n")
        return
    if args.shares:
        shares = maths_shares(40, args.iterations)
        path = ROOT / "bench" / "results" / "batched_shares.json"
        machine = (
            f"{cpu_description()}, Python {platform.python_version()}, torch {torch.__version__}, 1 thread"
        )
        record = {"benchmark": "batched-shares", "date": time.strftime("%Y-%m-%d"), "machine": machine}
        record.update(agents=40, iterations=args.iterations, load_average=round(os.getloadavg()[0], 1))
        path.write_text(json.dumps({**record, "networks": shares}, indent=2) + "\n")
        return
    if args.before is not None:
        out = before_after(args.before.resolve(), args.rounds, args.iterations)
        (ROOT / "bench" / "results" / "batched_before_after.json").write_text(
            json.dumps(out, indent=2) + "\n"
        )
        if not args.no_docs:
            write_docs(
                before_after_section(out), "batched-before-after", heading="Batched engine: before and after"
            )
        return
    iterations = {10: 2_000, 40: 1_500, 160: 600} if not args.quick else {10: 300, 40: 200, 160: 100}
    single_iterations = 300 if args.quick else 2_000
    rounds = 1 if args.quick else 2
    systems = ["single", "sb3_dqn", *(f"batched_{k}" for k in AGENTS), "batched_40_per"]
    results = {}
    for name, (domain, problem) in TASKS.items():
        task = load_task(*resolve(domain, problem))
        samples: dict[str, list[tuple[float, float]]] = {key: [] for key in [*systems, "matmul_flops"]}
        flops = 0
        for _ in range(rounds):
            samples["matmul_flops"].append(matmul_flops())
            samples["single"].append(single_rate(task, single_iterations))
            samples["sb3_dqn"].append(sb3_dqn_rate(task, single_iterations))
            for k in AGENTS:
                rate, trainer = batched_rate(task, k, iterations[k])
                samples[f"batched_{k}"].append(rate)
                flops = flops_per_agent_iteration(trainer)
            samples["batched_40_per"].append(batched_rate(task, 40, iterations[40], memory="per")[0])
            print(name, {key: [round(x) for x in v[-1]] for key, v in samples.items()}, flush=True)
        wall = {key: statistics.median(x[0] for x in v) for key, v in samples.items()}
        cpu = {key: statistics.median(x[1] for x in v) for key, v in samples.items()}
        results[name] = {
            "agent_iterations_per_s": {key: round(wall[key], 1) for key in systems},
            "agent_iterations_per_cpu_s": {key: round(cpu[key], 1) for key in systems},
            "matmul_gflops_per_cpu_s": round(cpu["matmul_flops"] / 1e9, 2),
            "flops_per_agent_iteration": flops,
            "fraction_of_matmul_rate": {
                f"batched_{k}": round(cpu[f"batched_{k}"] * flops / cpu["matmul_flops"], 3) for k in AGENTS
            },
            "vs_single": {f"batched_{k}": round(cpu[f"batched_{k}"] / cpu["single"], 2) for k in AGENTS},
            "vs_sb3": {f"batched_{k}": round(cpu[f"batched_{k}"] / cpu["sb3_dqn"], 2) for k in AGENTS},
            # rank-based PER's cost at K = 40: its heaps are updated agent by agent (compiled)
            "per_overhead_40": round(cpu["batched_40"] / cpu["batched_40_per"] - 1, 3),
            "load_average": round(os.getloadavg()[0], 1),
            "atoms": len(task.atoms),
        }
        best = max(cpu[f"batched_{k}"] for k in AGENTS if k >= 40)
        results[name]["targets_met"] = {
            "agent_iterations_per_s_per_core": best >= TARGETS["agent_iterations_per_s_per_core"],
            "vs_sb3": best / cpu["sb3_dqn"] >= TARGETS["vs_sb3"],
        }
        print(name, json.dumps(results[name]), flush=True)
    out = {
        "benchmark": "batched",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{cpu_description()}, Python {platform.python_version()}, torch {torch.__version__}, 1 thread",
        "iterations": iterations,
        "single_iterations": single_iterations,
        "rounds": rounds,
        "targets": TARGETS,
        "results": results,
    }
    path = ROOT / "bench" / "results" / ("batched_quick.json" if args.quick else "batched.json")
    if path.exists():  # the figures of other CPUs stay beside this one's
        previous = json.loads(path.read_text())
        earlier = [previous, *previous.pop("earlier", [])]
        out["earlier"] = [e for e in earlier if e.get("machine") != out["machine"]][:3]
    path.write_text(json.dumps(out, indent=2) + "\n")
    if not (args.no_docs or args.quick):
        write_docs(section(out), "batched")


def section(out: dict) -> str:
    """The docs/benchmarks.md section of a result (bench/results/batched.json)."""
    results, rounds, iterations = out["results"], out["rounds"], out["iterations"]
    single_iterations = out["single_iterations"]
    lines = [
        f"Command: `.venv/bin/python -m bench.bench_batched` ({out['date']}; {out['machine']}). An agent-iteration "
        "is one agent's environment step and batch-32 update (the paper's default configuration, hidden "
        f"128-128); medians of {rounds} interleaved rounds; iterations per agent: "
        f"{', '.join(f'K={k}: {int(v):,}' for k, v in iterations.items())}; the "
        f"single learner and SB3 {single_iterations:,}. Test episodes are included for hybrid, none for SB3. "
        "Rates per CPU second of the process (what one core gives; the machine is shared, load average "
        f"{results[next(iter(results))]['load_average']} on 2 cores), wall-clock rates in the JSON. The batched "
        "learner flushes float32 denormals during its run (its default, see docs/vector.md); train() and SB3 "
        "do not.",
        "",
        "| task | single (it/s) | SB3 DQN | K=10 | K=40 | K=160 | K=40 / SB3 | K=160 / SB3 | FLOP/agent-it | "
        "matmul GFLOP/s | share of it K=40 / K=160 | K=40, PER | PER's cost at K=40 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        rate = r["agent_iterations_per_cpu_s"]
        share = r["fraction_of_matmul_rate"]
        lines.append(
            f"| {name} | {rate['single']:,.0f} | {rate['sb3_dqn']:,.0f} | {rate['batched_10']:,.0f} | "
            f"{rate['batched_40']:,.0f} | {rate['batched_160']:,.0f} | {r['vs_sb3']['batched_40']:.1f}x | "
            f"{r['vs_sb3']['batched_160']:.1f}x | {r['flops_per_agent_iteration'] / 1e6:.2f}M | "
            f"{r['matmul_gflops_per_cpu_s']:.0f} | {share['batched_40']:.0%} / {share['batched_160']:.0%} | "
            + (
                f"{rate['batched_40_per']:,.0f} | {r['per_overhead_40']:+.0%} |"
                if "batched_40_per" in rate
                else "not run | |"
            )
        )
        met = ", ".join(f"{k} {'met' if v else 'missed'}" for k, v in r["targets_met"].items())
        lines.append("")
        lines.append(
            f"Targets on {name} (>= {TARGETS['agent_iterations_per_s_per_core']:,} agent-iterations/s on one core "
            f"at K >= 40, >= {TARGETS['vs_sb3']:.0f}x SB3): {met}."
        )
    for earlier in out.get("earlier", []):
        for name, r in earlier["results"].items():
            rate = r["agent_iterations_per_cpu_s"]
            lines.append(
                f"Earlier, on {earlier['machine']} ({earlier['date']}), {name}: single {rate['single']:,.0f}, "
                f"K=40 {rate['batched_40']:,.0f}, K=160 {rate['batched_160']:,.0f} agent-iterations per CPU "
                f"second; K=40 / SB3 {r['vs_sb3']['batched_40']:.1f}x; matmul {r['matmul_gflops_per_cpu_s']:.0f} GFLOP/s."
            )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
