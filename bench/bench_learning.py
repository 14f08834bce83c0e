"""Learning results as distributions over seeds: hybrid's factored DQN beside SB3's agents.

Each job is one (task, agent configuration, seed) run with the iteration cap and the test
protocol of the paper (a greedy test episode every 5 episodes; success: a test episode reaches the
goal; first-optimal: the first test plan of optimal length). hybrid's runs end with the policy check
(the greedy policy from every reachable state against the exact distances). Results are appended
to bench/results/learning.jsonl as each run finishes, so the benchmark resumes where it stopped;
the summary (success rate, median and interquartile range of the iterations, policy-check shares)
goes to bench/results/learning.json and the "learning" section of docs/benchmarks.md.

    .venv/bin/python -m bench.bench_learning                   # the default job list, 2 workers
    .venv/bin/python -m bench.bench_learning --only default    # one group of jobs
    .venv/bin/python -m bench.bench_learning --summary         # rewrite the summary only
    .venv/bin/python -m bench.bench_learning --batched         # hybrid's seeds of a group as one batch

With ``--batched``, the remaining seeds of each (group, task) whose options the batched learner
supports are trained as one batched computation (hybrid.learn.batched, bit-identical to train()
for each seed: tests/test_batched.py); their ``iterations_per_s`` is then the batch's
agent-iterations per second.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import platform
import time

from bench.common import ROOT, quartiles

RESULTS = ROOT / "bench" / "results" / "learning.jsonl"
SUMMARY = ROOT / "bench" / "results" / "learning.json"

PAPER_TASKS = ["boil-water-paper", "make-ramen-paper"]
OUR_TASKS = ["boil-water", "make-ramen"]
PAPER_BEST = {}  # the paper's default: IR, UER, local, DRL2, trainable (TrainConfig's defaults)
IR_G_PER_TARGET = {"estimate": "global", "memory": "per", "source": "target"}
CAP = 150_000
# hybrid's own options (docs/learning.md): potential-based reward, the mean estimate, 50 of the
# planner's plans in the replay memory before training
PBR_MEAN_DEMOS = {"reward": "pbr", "estimate": "mean", "demonstrations": 50}
# the paper's configuration with DQfD's kept demonstrations and large-margin loss (hybrid.learn.demos)
DQFD = {"demonstrations": 50, "demo_batch": 16, "margin": 1.0}

# group -> (agent, tasks, options, seeds)
GROUPS: dict[str, tuple[str, list[str], dict, int]] = {
    "default": ("hybrid", PAPER_TASKS, PAPER_BEST, 10),
    "otr": ("hybrid", PAPER_TASKS, {"reward": "otr"}, 10),
    "pbr": ("hybrid", PAPER_TASKS, {"reward": "pbr"}, 10),
    "ir-g-per-target": ("hybrid", PAPER_TASKS, IR_G_PER_TARGET, 10),
    "sb3-dqn": ("sb3-dqn", PAPER_TASKS, {}, 10),
    "sb3-maskable-ppo": ("sb3-maskable-ppo", PAPER_TASKS, {}, 10),
    "mask-applicable": ("hybrid", PAPER_TASKS, {"mask": "applicable"}, 10),
    "pbr-random-starts": ("hybrid", PAPER_TASKS, {"reward": "pbr", "starts": "random"}, 10),
    "default-tensor": ("hybrid", PAPER_TASKS, {**PAPER_BEST, "observation": "tensor"}, 10),
    "ir-g-per-target-tensor": ("hybrid", PAPER_TASKS, {**IR_G_PER_TARGET, "observation": "tensor"}, 10),
    "default-ours": ("hybrid", OUR_TASKS, PAPER_BEST, 10),
    "default-tensor-ours": ("hybrid", OUR_TASKS, {**PAPER_BEST, "observation": "tensor"}, 10),
    "ir-g-per-target-ours": ("hybrid", OUR_TASKS, IR_G_PER_TARGET, 10),
    "ir-g-per-target-tensor-ours": ("hybrid", OUR_TASKS, {**IR_G_PER_TARGET, "observation": "tensor"}, 10),
    "otr-ours": ("hybrid", OUR_TASKS, {"reward": "otr"}, 10),
    "sb3-dqn-ours": ("sb3-dqn", OUR_TASKS, {}, 10),
    "sb3-maskable-ppo-ours": ("sb3-maskable-ppo", OUR_TASKS, {}, 10),
    "demos": ("hybrid", PAPER_TASKS, {"demonstrations": 50}, 10),
    "pbr-demos": ("hybrid", PAPER_TASKS, {"reward": "pbr", "demonstrations": 50}, 10),
    "pbr-mean-demos": ("hybrid", PAPER_TASKS, PBR_MEAN_DEMOS, 10),
    "pbr-mean-demos-everywhere": (
        "hybrid",
        PAPER_TASKS,
        {**PBR_MEAN_DEMOS, "starts": "reachable", "stop": "optimal-policy"},
        5,
    ),
    "pbr-mean-demos-ours": ("hybrid", OUR_TASKS, PBR_MEAN_DEMOS, 10),
    "dqfd": ("hybrid", PAPER_TASKS, DQFD, 10),
    "dqfd-ours": ("hybrid", OUR_TASKS, DQFD, 10),
    "mean": ("hybrid", PAPER_TASKS[:1], {"estimate": "mean"}, 10),
    "pbr-mean": ("hybrid", PAPER_TASKS[:1], {"reward": "pbr", "estimate": "mean"}, 10),
}


def jobs(groups: list[str], cap: int) -> list[dict]:
    """Seed by seed across the groups, boiling water first: a stopped benchmark has every group
    with a few seeds rather than a few groups with all of them."""
    out = []
    for task_index in range(2):
        for seed in range(max(GROUPS[g][3] for g in groups)):
            for group in groups:
                agent, tasks, options, seeds = GROUPS[group]
                if seed < seeds and task_index < len(tasks):
                    job = {"group": group, "agent": agent, "task": tasks[task_index], "options": options}
                    out.append({**job, "seed": seed, "cap": cap})
    return out


def job_key(job: dict) -> str:
    return f"{job['group']}|{job['task']}|{job['seed']}|{job['cap']}"


def batchable(job: dict) -> bool:
    """Whether the batched learner trains this job (it refuses demonstrations, per-schema heads
    and the mean estimate; the optimal-policy stop rule checks policies one agent at a time)."""
    options = job["options"]
    return (
        job["agent"] == "hybrid"
        and not options.get("demonstrations")
        and options.get("heads", "shared") == "shared"
        and options.get("estimate") != "mean"
        and options.get("stop", "first-optimal") != "optimal-policy"
    )


def _record(job: dict, result, task, config, seconds: float, iterations_per_s: float) -> dict:
    from hybrid.learn.check import check_policy

    policy = check_policy(task, result.agent, max_steps=config.max_episode_steps, seed=job["seed"])
    record = {
        "success": result.success,
        "first_success_iteration": result.first_success_iteration,
        "first_optimal_iteration": result.first_optimal_iteration,
        "iterations": result.iterations,
        "policy_reaches_goal": policy.reaches_goal,
        "policy_optimal": policy.optimal,
        "policy_states": policy.states,
        "iterations_per_s": iterations_per_s,
    }
    return _stamp(record, job, seconds)


def _stamp(record: dict, job: dict, seconds: float) -> dict:
    record.update(
        key=job_key(job),
        group=job["group"],
        task=job["task"],
        seed=job["seed"],
        cap=job["cap"],
        seconds=round(seconds, 2),
    )
    return record


def run_bundle(bundle: list[dict]) -> list[dict]:
    """One (group, task, cap)'s seeds trained as one batch."""
    import torch

    torch.set_num_threads(1)
    from hybrid.domains import resolve
    from hybrid.learn import TrainConfig
    from hybrid.learn.batched import train_batched
    from hybrid.model import load_task

    task = load_task(*resolve("kitchen", bundle[0]["task"]))
    configs = [TrainConfig(iterations=j["cap"], seed=j["seed"], **j["options"]) for j in bundle]
    started = time.perf_counter()
    results = train_batched(task, configs)
    seconds = time.perf_counter() - started
    rate = sum(r.iterations for r in results) / max(results[0].training_seconds, 1e-9)
    records = []
    for job, config, result in zip(bundle, configs, results, strict=True):
        record = _record(job, result, task, config, seconds, rate)
        record["batch"] = len(bundle)
        records.append(record)
    return records


def run_job(job: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    from hybrid.domains import resolve
    from hybrid.model import load_task

    task = load_task(*resolve("kitchen", job["task"]))
    started = time.perf_counter()
    if job["agent"] == "hybrid":
        from hybrid.learn import TrainConfig, train

        config = TrainConfig(iterations=job["cap"], seed=job["seed"], **job["options"])
        result = train(task, config)
        rate = result.iterations / max(result.training_seconds, 1e-9)
        return _record(job, result, task, config, time.perf_counter() - started, rate)
    else:
        from baselines.rl import RL_BASELINES
        from hybrid.learn.dqn import reference_plan

        _, optimal_length = reference_plan(task)
        run = RL_BASELINES[job["agent"]](
            task, iterations=job["cap"], seed=job["seed"], optimal_length=optimal_length
        )
        record = {
            "success": run.success,
            "first_success_iteration": run.first_success_iteration,
            "first_optimal_iteration": run.first_optimal_iteration,
            "iterations": run.iterations,
        }
    return _stamp(record, job, time.perf_counter() - started)


def run_item(item: dict | list[dict]) -> list[dict]:
    return run_bundle(item) if isinstance(item, list) else [run_job(item)]


def done_keys() -> set[str]:
    if not RESULTS.exists():
        return set()
    return {json.loads(line)["key"] for line in RESULTS.read_text().splitlines() if line.strip()}


def summarise() -> dict:
    rows = (
        [json.loads(line) for line in RESULTS.read_text().splitlines() if line.strip()]
        if RESULTS.exists()
        else []
    )
    summary: dict[str, dict] = {}
    for row in rows:
        summary.setdefault(f"{row['group']}|{row['task']}|{row['cap']}", []).append(row)
    out = {}
    for key, runs in sorted(summary.items()):
        group, task, cap = key.split("|")
        entry = {
            "group": group,
            "task": task,
            "cap": int(cap),
            "runs": len(runs),
            "success_rate": sum(r["success"] for r in runs) / len(runs),
            "optimal_rate": sum(r["first_optimal_iteration"] is not None for r in runs) / len(runs),
            "first_success": quartiles([r["first_success_iteration"] for r in runs if r["success"]]),
            "first_optimal": quartiles(
                [r["first_optimal_iteration"] for r in runs if r["first_optimal_iteration"] is not None]
            ),
        }
        if "policy_optimal" in runs[0]:
            entry["policy_optimal"] = quartiles([r["policy_optimal"] for r in runs])
            entry["policy_reaches_goal"] = quartiles([r["policy_reaches_goal"] for r in runs])
        out[key] = entry
    data = {
        "benchmark": "learning",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, Python {platform.python_version()}",
        "results": out,
    }
    from bench.common import keep_measured_date

    data = keep_measured_date(data, SUMMARY)
    SUMMARY.write_text(json.dumps(data, indent=2) + "\n")
    return data


def _iqr(q: dict, scale: float = 1000.0, unit: str = "K") -> str:
    if q["median"] is None:
        return "—"
    return f"{q['median'] / scale:.1f}{unit} [{q['q1'] / scale:.1f}–{q['q3'] / scale:.1f}]"


def docs_table(data: dict) -> str:
    cap_values = sorted({e["cap"] for e in data["results"].values()})
    caps = ", ".join(f"{c:,}" for c in cap_values) or "?"
    cap_flag = str(cap_values[0]) if len(cap_values) == 1 else "N"
    lines = [
        f"Command: `.venv/bin/python -m bench.bench_learning --cap {cap_flag}` (figures of {data['date']}). "
        "Each row: runs over seeds 0..n-1, each stopped at its first optimal test episode or at the cap of "
        f"{caps} iterations; success: some greedy test episode reached the goal; optimal: one did in the "
        "planner's optimal length (the paper's success); iterations as "
        "median [interquartile range]; the policy check's share of reachable states solved optimally "
        "by the greedy policy (median [IQR] over runs).",
        "",
        "| agent | task | runs | success | optimal | first success | first optimal | policy: optimal share |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for entry in data["results"].values():
        policy = entry.get("policy_optimal")
        policy_text = (
            f"{policy['median']:.0%} [{policy['q1']:.0%}–{policy['q3']:.0%}]"
            if policy and policy["median"] is not None
            else "—"
        )
        lines.append(
            f"| {entry['group']} | {entry['task']} | {entry['runs']} | {entry['success_rate']:.0%} | "
            f"{entry['optimal_rate']:.0%} | {_iqr(entry['first_success'])} | {_iqr(entry['first_optimal'])} | "
            f"{policy_text} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=list(GROUPS), help="job groups to run (default: all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cap", type=int, default=CAP)
    parser.add_argument("--summary", action="store_true", help="only rewrite the summary and the docs")
    parser.add_argument(
        "--batched", action="store_true", help="train each group's remaining hybrid seeds as one batch"
    )
    args = parser.parse_args()
    if not args.summary:
        todo = [j for j in jobs(args.only or list(GROUPS), args.cap) if job_key(j) not in done_keys()]
        print(f"{len(todo)} runs to do", flush=True)
        items: list = []
        bundles: dict[tuple, list[dict]] = {}
        for job in todo:
            if args.batched and batchable(job):
                key = (job["group"], job["task"], job["cap"])
                if key not in bundles:
                    bundles[key] = []
                    items.append(bundles[key])
                bundles[key].append(job)
            else:
                items.append(job)
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        with multiprocessing.get_context("spawn").Pool(args.workers) as pool, open(RESULTS, "a") as out:
            for records in pool.imap_unordered(run_item, items):
                for record in records:
                    out.write(json.dumps(record) + "\n")
                    out.flush()
                    print(json.dumps(record), flush=True)
    data = summarise()
    from bench.common import write_docs

    write_docs(docs_table(data), "learning")


if __name__ == "__main__":
    main()
