"""Benchmark one learning agent's speed: hybrid's factored DQN against Stable-Baselines3's DQN.

An iteration is one environment step plus one batch-32 update. Both learners run on the same task
(SB3 on the flat wrapper of the same environment), with the same hidden sizes (128, 128), one
torch thread each, in the same process, interleaved over several rounds; the figures are medians
over rounds and the ratios compare systems measured side by side (this machine is shared).

    .venv/bin/python -m bench.bench_learn            # ~3 minutes
    .venv/bin/python -m bench.bench_learn --quick    # a smoke run

Writes bench/results/learn_speed.json and the "learn-speed" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import torch

from bench.common import ROOT, sb3_dqn_rate, write_docs
from hybrid.learn import TrainConfig, train
from hybrid.model import load_task

TASKS = {
    "boil-water-paper": ("kitchen", "boil-water-paper"),
    "boil-water": ("kitchen", "boil-water"),
}
TARGETS = {"uniform_vs_sb3": 1.5, "per_overhead": 0.20}


def hybrid_rate(task, iterations: int, **options) -> float:
    config = TrainConfig(iterations=iterations, stop="none", checkpoint_every=10**9, **options)
    result = train(task, config)
    return result.iterations / result.training_seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-docs", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    iterations = 600 if args.quick else 3_000
    rounds = 1 if args.quick else 3
    from hybrid.domains import resolve

    results = {}
    for name, (domain, problem) in TASKS.items():
        task = load_task(*resolve(domain, problem))
        samples = {"hybrid_uer": [], "hybrid_per": [], "hybrid_uer_tensor": [], "sb3_dqn": []}
        for _ in range(rounds):
            samples["hybrid_uer"].append(hybrid_rate(task, iterations))
            samples["hybrid_per"].append(hybrid_rate(task, iterations, memory="per"))
            samples["hybrid_uer_tensor"].append(hybrid_rate(task, iterations, observation="tensor"))
            samples["sb3_dqn"].append(sb3_dqn_rate(task, iterations)[0])
        rates = {k: statistics.median(v) for k, v in samples.items()}
        results[name] = {
            "iterations_per_s": {k: round(v, 1) for k, v in rates.items()},
            "uniform_vs_sb3": round(rates["hybrid_uer"] / rates["sb3_dqn"], 3),
            "per_overhead": round(rates["hybrid_uer"] / rates["hybrid_per"] - 1, 3),
            "tensor_vs_atoms": round(rates["hybrid_uer_tensor"] / rates["hybrid_uer"], 3),
            "atoms": len(task.atoms),
        }
        print(name, json.dumps(results[name]), flush=True)
    out = {
        "benchmark": "learn_speed",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, {platform.python_version()}, torch {torch.__version__}, 1 thread",
        "iterations_per_round": iterations,
        "rounds": rounds,
        "targets": TARGETS,
        "results": results,
    }
    path = ROOT / "bench" / "results" / ("learn_speed_quick.json" if args.quick else "learn_speed.json")
    path.write_text(json.dumps(out, indent=2) + "\n")
    if args.no_docs or args.quick:
        return
    lines = [
        f"Command: `.venv/bin/python -m bench.bench_learn` ({out['date']}; {out['machine']}). One iteration is "
        "one environment step and one batch-32 update; hidden layers 128-128; medians of "
        f"{rounds} interleaved rounds of {iterations:,} iterations. hybrid's figures include its greedy test "
        "episode every 5 episodes; SB3's include no evaluation. train() flushes float32 denormals during its run (hybrid.learn.nets.denormals_flushed); SB3 does not.",
        "",
        "| task | hybrid UER (it/s) | hybrid PER | hybrid UER, tensor input | SB3 DQN (matched) | UER / SB3 | PER cost |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        rate = r["iterations_per_s"]
        lines.append(
            f"| {name} | {rate['hybrid_uer']:,.0f} | {rate['hybrid_per']:,.0f} | {rate['hybrid_uer_tensor']:,.0f} | "
            f"{rate['sb3_dqn']:,.0f} | {r['uniform_vs_sb3']:.2f}x | {r['per_overhead']:+.0%} |"
        )
    lines.append("")
    lines.append(
        f"Targets: UER at least {TARGETS['uniform_vs_sb3']}x SB3; PER at most "
        f"{TARGETS['per_overhead']:.0%} slower than UER."
    )
    write_docs("\n".join(lines), "learn-speed")


if __name__ == "__main__":
    main()
