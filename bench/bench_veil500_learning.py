"""Learning at scale: the factored DQN on boil-water and make-ramen in VEIL-500's full kitchens.

    nice -n 10 .venv/bin/python -m bench.bench_veil500_learning [--corpus PATH] [--rooms kitchen1 ...]
        [--groups default best ...] [--seeds 5] [--cap 50000] [--check-sample 100] [--summary]

Imports the corpus (--corpus, else $HYBRID_VEIL500, else ../shared/data/veil500 beside the project)
into a temporary folder. The tasks are domains/tellmedave's objectives ``boiling-water`` (the kettle
holds water and is hot) and ``making-ramen`` (bowl_1 holds water and ramen and is hot) with their
goal atoms set on each chosen kitchen of the corpus (a kitchen without the objective's objects is
left out: only kitchen1 has bowl_1). Each group trains 5 seeds (the learner's test protocol: a greedy
test episode every 5 episodes, stop at the first optimal one, or at the cap); the default
configuration's seeds are trained as one batch (hybrid.learn.batched: bit-identical to train()
per seed). Every run ends with the policy check from a seeded sample of start states (the rooms
have far more states than can be enumerated: --check-sample states at the ends of random walks,
with the planner's distances; the same sample for every run on a task).

Results go to bench/results/veil500_learning.jsonl as runs finish (numbers only: no corpus text,
no states or plans), so the benchmark resumes where it stopped; the summary goes to
bench/results/veil500_learning.json and docs/veil500.md between its veil500-learning markers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from bench.common import ROOT, keep_measured_date, quartiles, veil500_folder
from bench.common import write_docs as write_section

RESULTS = ROOT / "bench" / "results" / "veil500_learning.jsonl"
SUMMARY = ROOT / "bench" / "results" / "veil500_learning.json"
DOCS = ROOT / "docs" / "veil500.md"
MARKERS = ("<!-- veil500-learning:start -->", "<!-- veil500-learning:end -->")

OBJECTIVES = {"boil-water": "boiling-water", "make-ramen": "making-ramen"}
BEST = {"reward": "pbr", "estimate": "mean", "demonstrations": 50}  # hybrid's best options (learning.md)
DQFD = {"demonstrations": 50, "demo_batch": 16, "margin": 1.0}
# group -> options on top of TrainConfig's defaults (the paper's best configuration)
GROUPS: dict[str, dict] = {
    "default": {},
    "default-tensor": {"observation": "tensor"},
    "best": BEST,
    "best-tensor": {**BEST, "observation": "tensor"},
    # the same with the greedy and random choice restricted to applicable operators
    "best-masked": {**BEST, "mask": "applicable"},
    "best-masked-tensor": {**BEST, "mask": "applicable", "observation": "tensor"},
    # and with the planner's LM-cut as the shaping potential instead of the goal atoms
    "hpbr-masked": {**BEST, "reward": "hpbr", "mask": "applicable"},
    # the paper's configuration with DQfD's kept demonstrations (16 in every update) and its
    # large-margin loss (hybrid.learn.demos); -kept: the kept demonstrations without the margin
    "dqfd": DQFD,
    "dqfd-tensor": {**DQFD, "observation": "tensor"},
    "dqfd-kept": {**DQFD, "margin": 0.0},
    # dqfd trained on to the cap (run with a lower --cap): does the policy check's share grow?
    "dqfd-to-cap": {**DQFD, "stop": "none"},
    # the same with a target network (the paper's "target" source, synced every 5,000 iterations)
    "dqfd-target-to-cap": {**DQFD, "source": "target", "stop": "none"},
    # sb3-contrib's MaskablePPO on the flat wrapper with the action mask (baselines/rl.py)
    "sb3-maskable-ppo": {},
}
BATCHABLE = {"default", "default-tensor"}


def objective_goal(task, name: str) -> tuple[int, int] | None:
    """The objective's goal atoms (domains/tellmedave/objectives.toml) as masks on ``task``; None
    when the room lacks one of its objects."""
    from hybrid.domains import find_domain
    from hybrid.model.task import parse_atom
    from hybrid.objectives import load_objectives

    objective = load_objectives(find_domain("tellmedave"))[name]
    must = must_not = 0
    for text in objective.goal:
        negative = text.startswith("(not ")
        atom = parse_atom(text[5:-1] if negative else text)
        if atom not in task.atom_index:
            return None
        if negative:
            must_not |= 1 << task.atom_index[atom]
        else:
            must |= 1 << task.atom_index[atom]
    return must, must_not


def job_key(job: dict) -> str:
    return f"{job['group']}|{job['task']}|{job['room']}|{job['seed']}|{job['cap']}"


def run_bundle(bundle: list[dict], task, checker, write) -> None:
    """One (group, task, room)'s seeds: batched where the learner allows it, else one by one; each
    run then goes through the policy check on the task's one sample of start states, and ``write``
    gets its record."""
    from hybrid.learn import TrainConfig, train
    from hybrid.learn.batched import train_batched

    configs = [TrainConfig(iterations=j["cap"], seed=j["seed"], **GROUPS[j["group"]]) for j in bundle]
    batched = bundle[0]["group"] in BATCHABLE
    if batched:
        began = time.perf_counter()
        results = train_batched(task, configs)
        spent = time.perf_counter() - began
        rate = sum(r.iterations for r in results) / max(results[0].training_seconds, 1e-9)
        runs = [(job, result, spent, rate) for job, result in zip(bundle, results, strict=True)]
    else:
        runs = None
    if bundle[0]["group"].startswith("sb3-"):
        _run_baselines(bundle, task, write)
        return
    for index, job in enumerate(bundle):
        if runs is not None:
            job, result, spent, rate = runs[index]
        else:
            began = time.perf_counter()
            result = train(task, configs[index])
            spent = time.perf_counter() - began
            rate = result.iterations / max(result.training_seconds, 1e-9)
        policy = checker(result.agent)
        write(
            _record(
                job,
                task,
                result.optimal_length,
                result,
                rate,
                len(bundle) if batched else 1,
                spent,
                (policy.states, policy.reaches_goal, policy.optimal),
            )
        )


def _record(
    job: dict, task, optimal_length, run, rate: float, batch: int, spent: float, policy: tuple
) -> dict:
    """One run's line of the results file (``run``: a TrainResult or a BaselineRun; ``policy``:
    the policy check's states, reaches-goal and optimal shares, or Nones)."""
    states, reaches, optimal = policy
    return {
        "key": job_key(job),
        "group": job["group"],
        "task": job["task"],
        "room": job["room"],
        "seed": job["seed"],
        "cap": job["cap"],
        "atoms": len(task.atoms),
        "operators": len(task.operators),
        "optimal_length": optimal_length,
        "success": run.success,
        "first_success_iteration": run.first_success_iteration,
        "first_optimal_iteration": run.first_optimal_iteration,
        "iterations": run.iterations,
        "policy_states": states,
        "policy_reaches_goal": reaches,
        "policy_optimal": optimal,
        "iterations_per_s": round(rate, 1),
        "batch": batch,
        "seconds": round(spent, 1),
    }


def _run_baselines(bundle: list[dict], task, write) -> None:
    """An off-the-shelf agent's runs, judged by the same test protocol (no policy check: it has
    no factored greedy policy to roll out)."""
    from baselines.rl import RL_BASELINES
    from hybrid.learn.dqn import reference_plan

    _, optimal_length = reference_plan(task)
    for job in bundle:
        began = time.perf_counter()
        run = RL_BASELINES[job["group"]](
            task, iterations=job["cap"], seed=job["seed"], optimal_length=optimal_length
        )
        spent = time.perf_counter() - began
        write(
            _record(
                job,
                task,
                optimal_length,
                run,
                run.iterations / max(spent, 1e-9),
                1,
                spent,
                (None, None, None),
            )
        )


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
    grouped: dict[str, list[dict]] = {}
    first = {}
    for row in rows:  # one row per run: two processes may have run the same one
        first.setdefault(row["key"], row)
    for row in first.values():
        grouped.setdefault(f"{row['group']}|{row['task']}|{row['room']}|{row['cap']}", []).append(row)
    out = {}
    for key, runs in sorted(grouped.items()):
        group, task, room, cap = key.split("|")
        out[key] = {
            "group": group,
            "task": task,
            "room": room,
            "cap": int(cap),
            "runs": len(runs),
            "atoms": runs[0]["atoms"],
            "optimal_length": runs[0]["optimal_length"],
            "successes": sum(r["success"] for r in runs),
            "optimal": sum(r["first_optimal_iteration"] is not None for r in runs),
            "first_success": quartiles([r["first_success_iteration"] for r in runs if r["success"]]),
            "first_optimal": quartiles(
                [r["first_optimal_iteration"] for r in runs if r["first_optimal_iteration"] is not None]
            ),
            "policy_optimal": quartiles(
                [r["policy_optimal"] for r in runs if r["policy_optimal"] is not None]
            ),
            "policy_reaches_goal": quartiles(
                [r["policy_reaches_goal"] for r in runs if r["policy_reaches_goal"] is not None]
            ),
            "policy_states": runs[0]["policy_states"],
            "iterations_per_s": quartiles([r["iterations_per_s"] for r in runs]),
        }
    data = {
        "benchmark": "veil500-learning",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, Python {platform.python_version()}, {os.cpu_count()} cores",
        "results": out,
    }
    data = keep_measured_date(data, SUMMARY)
    SUMMARY.write_text(json.dumps(data, indent=2) + "\n")
    return data


def _iqr(q: dict) -> str:
    if q["median"] is None:
        return "—"
    return f"{q['median'] / 1000:.1f}K [{q['q1'] / 1000:.1f}–{q['q3'] / 1000:.1f}]"


def _share(q: dict) -> str:
    return "—" if q["median"] is None else f"{q['median']:.0%}"


def docs_section(data: dict) -> str:
    caps = sorted({e["cap"] for e in data["results"].values()})
    lines = [
        f"Run {data['date']} ({data['machine']}); `nice -n 10 python -m bench.bench_veil500_learning"
        f" --cap {caps[0] if len(caps) == 1 else 'N'}`; figures in `bench/results/veil500_learning.json`. "
        "Groups: `default` is the paper's best configuration (IR, UER, local, DRL2, trainable), "
        "`best` adds hybrid's options (potential-based reward, the mean estimate, 50 demonstrations), "
        "`best-masked` restricts its choices to applicable operators (`--mask applicable`), "
        "`hpbr-masked` shapes by the planner's LM-cut instead (`--reward hpbr`), "
        "`dqfd` is the paper's configuration with DQfD's kept demonstrations and margin loss "
        "(`--demonstrations 50 --demo-batch 16 --margin 1`; `dqfd-kept`: without the margin loss; "
        "`dqfd-to-cap`: trained on to the cap, `--stop none`, `dqfd-target-to-cap` the same with a target network); "
        "`-tensor`: the paper's predicate x object x object input instead of one bit per reachable atom. "
        "Runs stop at the first optimal test episode or at the cap; iterations as median [IQR] over the "
        "runs that got there; the policy check runs from a seeded sample of start states (random walks, "
        "the planner's distances).",
        "",
        "| group | task | room | atoms | optimal length | cap | runs | success | optimal | first success "
        "| first optimal | policy: reaches goal | policy: optimal | it/s (a shared, loaded machine) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in data["results"].values():
        rate = e["iterations_per_s"]["median"]
        states = "" if e["policy_states"] is None else f" ({e['policy_states']} states)"
        lines.append(
            f"| {e['group']} | {e['task']} | {e['room']} | {e['atoms']} | {e['optimal_length']} | {e['cap']:,} "
            f"| {e['runs']} "
            f"| {e['successes']}/{e['runs']} | {e['optimal']}/{e['runs']} | {_iqr(e['first_success'])} "
            f"| {_iqr(e['first_optimal'])} | {_share(e['policy_reaches_goal'])} "
            f"| {_share(e['policy_optimal'])}{states} | {rate:.0f} |"
        )
    return "\n".join(lines)


def write_docs(section: str) -> None:
    write_section(section, "veil500-learning", DOCS)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--corpus", help="the VEIL-500 folder (default: $HYBRID_VEIL500, else ../shared/data/veil500)"
    )
    parser.add_argument(
        "--rooms", nargs="*", default=["kitchen1"], help="kitchens to learn in (default: kitchen1)"
    )
    parser.add_argument("--tasks", nargs="*", default=list(OBJECTIVES), choices=list(OBJECTIVES))
    parser.add_argument(
        "--groups",
        nargs="*",
        default=["default", "best-masked", "default-tensor", "best-masked-tensor"],
        choices=list(GROUPS),
    )
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--cap", type=int, default=50_000)
    parser.add_argument("--check-sample", type=int, default=100, help="start states of the policy check")
    parser.add_argument("--summary", action="store_true", help="only rewrite the summary and the docs")
    args = parser.parse_args()
    if not args.summary:
        corpus = veil500_folder(args.corpus)
        if not (corpus / "data.xml").exists():
            print(f"no VEIL-500 corpus at {corpus}: give --corpus or set HYBRID_VEIL500", file=sys.stderr)
            return 3
        import torch

        from hybrid.learn.check import PolicyChecker
        from hybrid.model import load_task
        from hybrid.objectives import with_goal
        from hybrid.veil500.importer import import_corpus

        torch.set_num_threads(1)
        done = done_keys()
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="hybrid-veil500-") as folder, open(RESULTS, "a") as out:

            def write(record: dict) -> None:
                out.write(json.dumps(record) + "\n")
                out.flush()
                print(json.dumps(record), flush=True)

            imported = import_corpus(corpus, Path(folder) / "import")
            for task_name in args.tasks:
                for room in args.rooms:
                    loaded = load_task(
                        imported.folder / "domain.pddl", imported.folder / "problems" / f"{room}.pddl"
                    )
                    goal = objective_goal(loaded, OBJECTIVES[task_name])
                    if goal is None:
                        print(f"{task_name}: {room} lacks the objective's objects; left out", flush=True)
                        continue
                    task, checker = with_goal(loaded, *goal), None
                    for group in args.groups:
                        jobs = [
                            {"group": group, "task": task_name, "room": room, "seed": seed, "cap": args.cap}
                            for seed in range(args.seeds)
                        ]
                        jobs = [j for j in jobs if job_key(j) not in done]
                        if not jobs:
                            continue
                        if checker is None:  # one sample of start states per task, for every run on it
                            began = time.perf_counter()
                            checker = PolicyChecker(task, sample=args.check_sample, seed=0)
                            print(
                                f"{task_name} in {room}: policy check set up in {time.perf_counter() - began:.0f} s",
                                flush=True,
                            )
                        print(f"{group} on {task_name} in {room}: {len(jobs)} runs", flush=True)
                        run_bundle(jobs, task, checker, write)
    write_docs(docs_section(summarise()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
