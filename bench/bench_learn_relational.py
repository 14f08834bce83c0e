"""Benchmark ``--net relational`` against the flat DRL2 in the one learner, side by side in one run.

Both networks are trained by the same engine with the same options, ``--mask applicable`` for both
(the relational network needs a mask; hybrid.learn.relational), on blocks (tower-3, invert-4) and
the kitchen (boil-water-paper, make-ramen-paper), over seeds:

* speed: the paper's options (no demonstrations, episodes from the initial state), a fixed number
  of iterations without a stop rule; training iterations per CPU second of this process (the
  engine's set-up, one planner call, included), the two networks alternating task by task;
* learning: ``hybrid train``'s default (the hybrid preset) to its stop rule or ``--cap``; the
  iterations and CPU seconds it took, whether the plan from the initial state is optimal, and the
  policy check's optimal share of the final network (``hybrid check``'s);
* transfer (relational only): the weights learned on invert-4 run greedily through hybrid.general's
  policy (``choice="q"``) on generated blocks problems of 3 and 5 blocks (other goals, other object
  counts; ``hybrid.general.evaluate``): the share solved.

    .venv/bin/python -m bench.bench_learn_relational               # 3 seeds
    .venv/bin/python -m bench.bench_learn_relational --quick       # 1 seed, small caps: a smoke run

Results are appended to bench/results/learn_relational.json as they come (a stopped run resumes
where it was); the table goes to docs/learning.md's and docs/benchmarks.md's learn-relational
sections.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from bench.common import BENCHMARKS_PAGE, RESULTS, ROOT, cpu_description, write_docs
from hybrid.learn.config import TrainConfig
from hybrid.model import load_task

TASKS = (
    ("blocksworld", "tower-3"),
    ("blocksworld", "invert-4"),
    ("kitchen", "boil-water-paper"),
    ("kitchen", "make-ramen-paper"),
)
NETS = ("drl2", "relational")
SPEED_ITERATIONS = {"drl2": 1000, "relational": 200}
TRANSFER = {"train": ("blocksworld", "invert-4"), "sizes": (3, 5), "count": 10, "seed": 100}
OUT = RESULTS / "learn_relational.json"
QUICK_OUT = RESULTS / "learn_relational-quick.json"  # a smoke run's, kept apart from the figures
SECTION = "learn-relational"
HEADING = "Learning: --net relational beside DRL2 (python -m bench.bench_learn_relational)"


def _task(domain: str, problem: str):
    folder = ROOT / "domains" / domain
    return load_task(folder / "domain.pddl", folder / "problems" / f"{problem}.pddl")


def speed(task, net: str, seed: int, iterations: int) -> dict:
    from hybrid.learn.dqn import train

    config = TrainConfig(net=net, mask="applicable", seed=seed, iterations=iterations, stop="none")
    began = time.process_time()
    result = train(task, config)
    cpu = time.process_time() - began
    return {"iterations": result.iterations, "cpu_s": round(cpu, 3), "rate": result.iterations / cpu}


def learning(task, net: str, seed: int, cap: int) -> tuple[dict, object]:
    from hybrid.learn.check import check_policy
    from hybrid.learn.dqn import train

    config = TrainConfig.preset(net=net, mask="applicable", seed=seed, iterations=cap)
    began = time.process_time()
    result = train(task, config)
    cpu = time.process_time() - began
    policy = check_policy(
        task, result.agent, max_steps=config.max_episode_steps, seed=seed, sample=config.check_sample
    )
    row = {
        "iterations": result.iterations,
        "cpu_s": round(cpu, 3),
        "stopped": result.stopped,
        "plan_optimal": bool(result.optimal),
        "policy_optimal": policy.optimal,
        "policy_reaches_goal": policy.reaches_goal,
    }
    return row, result.agent


def transfer(agent, seed: int) -> dict:
    """The agent's weights through hybrid.general's greedy policy on generated problems."""
    from hybrid.general import evaluate
    from hybrid.general.generators import domain_file, write_problems
    from hybrid.learn.relational import general_policy

    domain = domain_file("blocksworld")
    policy = general_policy(agent.network, domain.read_text())
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        for size in TRANSFER["sizes"]:
            paths = write_problems(
                "blocksworld", size, TRANSFER["count"], TRANSFER["seed"], Path(folder) / str(size)
            )
            checked = evaluate(policy, domain, paths, optimal_limit_s=10.0, satisficing_limit_s=0.0)
            out[str(size)] = {
                "coverage": checked["coverage"],
                "mean_length_ratio": checked["mean_length_ratio"],
            }
    return out


def _load(path: Path) -> dict:
    if path.is_file():
        return json.loads(path.read_text())
    return {"rows": []}


def _save(data: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")


def _seed_file(seed: int) -> Path:
    return RESULTS / f"learn_relational-seed{seed}.json"


def _merged() -> dict:
    """The results file with the rows of the seeds run on their own (``--only-seed``) added."""
    data = _load(OUT)
    keys = {(r["kind"], r["task"], r["net"], r["seed"]) for r in data["rows"]}
    for path in sorted(RESULTS.glob("learn_relational-seed*.json")):
        for row in _load(path)["rows"]:
            if (row["kind"], row["task"], row["net"], row["seed"]) not in keys:
                data["rows"].append(row)
    return data


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _transferred(result: dict) -> str:
    ratio = result["mean_length_ratio"]
    return f"{result['coverage']:.0%}" + (f" ({ratio:.2f}x the optimal length)" if ratio else "")


def table(data: dict) -> str:
    rows = data["rows"]
    lines = [
        f"Measured {data.get('date', '?')} on {data.get('machine', '?')} with `{data.get('command', '')}` "
        f"(seeds {', '.join(str(s) for s in sorted({r['seed'] for r in rows}))}; medians over the seeds a row "
        "has run (its optimal plans say how many); --mask applicable "
        f"for both networks; learning: the hybrid preset to its stop rule, cap {data.get('cap', '?'):,}).",
        "",
        "| task | network | iterations / CPU s (speed) | relational / drl2 | learning: iterations | CPU s "
        "| optimal plan | policy check optimal |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for domain, problem in TASKS:
        name = f"{domain}/{problem}"
        rates = {}
        for net in NETS:
            speed_rows = [r for r in rows if r["task"] == name and r["net"] == net and r["kind"] == "speed"]
            rates[net] = _median([r["rate"] for r in speed_rows])
        for net in NETS:
            learned = [r for r in rows if r["task"] == name and r["net"] == net and r["kind"] == "learning"]
            if not learned and rates[net] is None:
                continue
            ratio = (
                f"{rates['relational'] / rates['drl2']:.3f}"
                if net == "relational" and rates["relational"] and rates["drl2"]
                else ""
            )
            speed_cell = f"{rates[net]:,.0f}" if rates[net] is not None else ""
            learning_cells = "| | |"
            if learned:
                shares = ", ".join(f"{r['policy_optimal']:.1%}" for r in learned)
                learning_cells = (
                    f"{_median([r['iterations'] for r in learned]):,.0f} | "
                    f"{_median([r['cpu_s'] for r in learned]):.1f} | "
                    f"{sum(r['plan_optimal'] for r in learned)} of {len(learned)} | {shares}"
                )
            lines.append(f"| {name} | {net} | {speed_cell} | {ratio} | {learning_cells} |")
    moved = [r for r in rows if r["kind"] == "transfer"]
    if moved:
        lines += [
            "",
            "Transfer of the relational weights learned on blocksworld/invert-4 (one goal, 4 blocks) "
            'through hybrid.general\'s greedy policy (`choice="q"`) to '
            f"{TRANSFER['count']} generated problems of each size (seed {TRANSFER['seed']}): share solved, "
            "per training seed: "
            + "; ".join(
                f"{size} blocks " + ", ".join(_transferred(r["result"][size]) for r in moved)
                for size in (str(s) for s in TRANSFER["sizes"])
            )
            + ".",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--cap", type=int, default=5_000, help="the learning runs' iteration cap")
    parser.add_argument("--quick", action="store_true", help="1 seed, cap 500, short speed runs")
    parser.add_argument("--fresh", action="store_true", help="start over rather than resume")
    parser.add_argument("--docs-only", action="store_true", help="write the table from the results files")
    parser.add_argument(
        "--only-seed",
        type=int,
        help="run this seed alone, into its own results file (seeds side by side in processes of their own)",
    )
    args = parser.parse_args(argv)
    if args.docs_only:
        rendered = table(_merged())
        print(rendered)
        write_docs(rendered, SECTION, ROOT / "docs" / "learning.md")
        write_docs(rendered, SECTION, BENCHMARKS_PAGE, heading=HEADING)
        return
    seeds = [args.only_seed] if args.only_seed is not None else list(range(1 if args.quick else args.seeds))
    cap = 500 if args.quick else args.cap
    speed_iterations = {net: n // (5 if args.quick else 1) for net, n in SPEED_ITERATIONS.items()}
    out = QUICK_OUT if args.quick else OUT if args.only_seed is None else _seed_file(args.only_seed)
    data = {"rows": []} if args.fresh else _load(out)
    command = "python -m bench.bench_learn_relational" + (" --quick" if args.quick else "")
    if data.get("command") != command or data.get("cap") != cap:
        data = {"rows": []}
    data.update(command=command, cap=cap, seeds=seeds, machine=cpu_description())
    done = {(r["kind"], r["task"], r["net"], r["seed"]) for r in data["rows"]}

    def record(row: dict) -> None:
        data["rows"].append(row)
        data["date"] = time.strftime("%Y-%m-%d")
        _save(data, out)
        print(json.dumps(row), flush=True)

    for seed in seeds:
        for domain, problem in TASKS:
            task, name = _task(domain, problem), f"{domain}/{problem}"
            for net in NETS:
                if ("speed", name, net, seed) not in done:
                    record(
                        {
                            "kind": "speed",
                            "task": name,
                            "net": net,
                            "seed": seed,
                            **speed(task, net, seed, speed_iterations[net]),
                        }
                    )
            for net in NETS:
                if ("learning", name, net, seed) in done:
                    continue
                row, agent = learning(task, net, seed, cap)
                record({"kind": "learning", "task": name, "net": net, "seed": seed, **row})
                if net == "relational" and (domain, problem) == TRANSFER["train"]:
                    record(
                        {
                            "kind": "transfer",
                            "task": name,
                            "net": net,
                            "seed": seed,
                            "result": transfer(agent, seed),
                        }
                    )
    rendered = table(data if args.quick else _merged())
    print(rendered)
    if not args.quick:
        write_docs(rendered, SECTION, ROOT / "docs" / "learning.md")
        write_docs(rendered, SECTION, BENCHMARKS_PAGE, heading=HEADING)


if __name__ == "__main__":
    main()
