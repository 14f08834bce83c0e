"""Benchmark the vector environment: HybridVectorEnv against gymnasium's SyncVectorEnv over HybridEnv.

Also the cost of gymnasium's harness itself: SyncVectorEnv's steps per copy against one HybridEnv
stepped on its own with the same actions (the target: as fast per copy).

Steps per second (copies x batched steps / s) at 1, 64 and 1,024 copies of boil-water and of
make-ramen, both systems in the same process, interleaved over rounds (medians; this machine is
shared). Both get the same actions: each copy names a uniformly drawn ground operator (applicable
or not: a random policy's mix of real and wasted steps), with next-step autoreset and the full info
(masks per group and per operator). SyncVectorEnv is given HybridEnv as it is (its info has one type
per key, so gymnasium batches it).

    .venv/bin/python -m bench.bench_vector            # ~1 minute
    .venv/bin/python -m bench.bench_vector --quick    # a smoke run

Writes bench/results/vector.json and the "vector" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np
from gymnasium.vector import SyncVectorEnv

from bench.common import ROOT, write_docs
from hybrid.env import HybridEnv
from hybrid.model import load_task
from hybrid.vector import HybridVectorEnv

TASKS = {"boil-water": ("kitchen", "boil-water"), "make-ramen": ("kitchen", "make-ramen")}
COPIES = (1, 64, 1024)
TARGETS = {"steps_per_s_1024_boil_water": 2_000_000, "vs_sync_1024_boil_water": 20.0}


def action_pool(env: HybridVectorEnv, n: int, size: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    operators = rng.integers(0, len(env.task.operators), size=(size, n))
    return np.maximum(env.groups.operator_codes[operators], 0)


def rate(env, pool: np.ndarray, seconds: float) -> tuple[float, float]:
    """Steps per wall-clock second and per CPU second of this process (the machine is shared: the
    CPU-time rate is what one core gives, the wall-clock rate what this run got)."""
    env.reset(seed=0)
    steps, start, cpu = 0, time.perf_counter(), time.process_time()
    while True:
        for actions in pool:
            env.step(actions)
        steps += len(pool)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return steps * env.num_envs / elapsed, steps * env.num_envs / (time.process_time() - cpu)


def single_rate(env: HybridEnv, pool: np.ndarray, seconds: float) -> tuple[float, float]:
    """``rate`` for one HybridEnv on its own (the pool's first copy), resetting when an episode ends."""
    env.reset(seed=0)
    steps, start, cpu = 0, time.perf_counter(), time.process_time()
    while True:
        for action in pool[:, 0]:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        steps += len(pool)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return steps / elapsed, steps / (time.process_time() - cpu)


def measure(task, n: int, rounds: int, seconds: float) -> dict:
    vector = HybridVectorEnv(task, n)
    sync = SyncVectorEnv([lambda: HybridEnv(task) for _ in range(n)])
    alone = HybridEnv(task)
    pool = action_pool(vector, n, max(8, 4096 // n), seed=n)
    ours, theirs, single = [], [], []
    for _ in range(rounds):
        ours.append(rate(vector, pool, seconds))
        theirs.append(rate(sync, pool[: max(2, len(pool) // 8)], seconds))
        single.append(single_rate(alone, pool, seconds))
    hybrid_wall, sync_wall = (statistics.median(r[0] for r in x) for x in (ours, theirs))
    hybrid_cpu, sync_cpu, alone_cpu = (statistics.median(r[1] for r in x) for x in (ours, theirs, single))
    return {
        "copies": n,
        "hybrid_steps_per_s": round(hybrid_wall),
        "sync_steps_per_s": round(sync_wall),
        "ratio": round(hybrid_wall / sync_wall, 1),
        "hybrid_steps_per_cpu_s": round(hybrid_cpu),
        "sync_steps_per_cpu_s": round(sync_cpu),
        "ratio_cpu": round(hybrid_cpu / sync_cpu, 1),
        "hybrid_env_alone_steps_per_cpu_s": round(alone_cpu),
        "sync_per_copy_vs_alone": round(sync_cpu / alone_cpu, 2),
    }


def table(results: dict, command: str) -> str:
    lines = [
        f"Run {time.strftime('%Y-%m-%d')}, Python {platform.python_version()}, {platform.machine()}, "
        f"one process; `{command}`; raw figures in `bench/results/vector.json`. Environment steps per "
        "second (copies x batched steps), random ground operators, next-step autoreset, full info; "
        "median of rounds; per wall-clock second of this run (load average "
        f"{results['load_average']} on 2 cores) and per CPU second of the process (what one core gives).",
        "",
        "| task | copies | HybridVectorEnv steps/s | SyncVectorEnv(HybridEnv) steps/s | ratio | "
        "HybridVectorEnv steps/CPU-s | SyncVectorEnv steps/CPU-s | ratio | HybridEnv alone steps/CPU-s | "
        "SyncVectorEnv per copy / HybridEnv alone |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, rows in results["tasks"].items():
        for row in rows:
            lines.append(
                f"| kitchen/{name} | {row['copies']:,} | {row['hybrid_steps_per_s']:,} | "
                f"{row['sync_steps_per_s']:,} | {row['ratio']}x | {row['hybrid_steps_per_cpu_s']:,} | "
                f"{row['sync_steps_per_cpu_s']:,} | {row['ratio_cpu']}x | "
                f"{row['hybrid_env_alone_steps_per_cpu_s']:,} | {row['sync_per_copy_vs_alone']} |"
            )
    met = ", ".join(f"{k} {'met' if v else 'missed'}" for k, v in results["targets_met"].items())
    lines += [
        "",
        "Targets at 1,024 copies of boil-water (>= 2,000,000 steps/s on one core, judged per CPU second; "
        f">= 20x SyncVectorEnv): {met}. One copy costs HybridVectorEnv a fixed ~100 numpy calls a step, "
        "more than one HybridEnv.step: below a few copies, use HybridEnv. The last column is gymnasium's "
        "own price: SyncVectorEnv steps each HybridEnv in turn and batches its info one key at a time "
        "(the target is 1.0, as fast per copy as HybridEnv alone).",
    ]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="one short round (a smoke run)")
    parser.add_argument("--no-docs", action="store_true", help="do not rewrite docs/benchmarks.md")
    args = parser.parse_args()
    rounds, seconds = (1, 0.2) if args.quick else (3, 1.5)
    results: dict = {
        "python": platform.python_version(),
        "load_average": round(os.getloadavg()[0], 1),
        "tasks": {},
    }
    for name, (domain, problem) in TASKS.items():
        task = load_task(
            ROOT / "domains" / domain / "domain.pddl",
            ROOT / "domains" / domain / "problems" / f"{problem}.pddl",
        )
        results["tasks"][name] = [measure(task, n, rounds, seconds) for n in COPIES]
        for row in results["tasks"][name]:
            print(name, row, flush=True)
    big = results["tasks"]["boil-water"][-1]
    results["targets_met"] = {
        "steps_per_s": big["hybrid_steps_per_cpu_s"] >= TARGETS["steps_per_s_1024_boil_water"],
        "vs_sync": big["ratio"] >= TARGETS["vs_sync_1024_boil_water"],
    }
    out = ROOT / "bench" / "results" / "vector.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    command = "python -m bench.bench_vector" + (" --quick" if args.quick else "")
    if not args.no_docs and not args.quick:
        write_docs(table(results, command), section="vector")
    print(table(results, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
