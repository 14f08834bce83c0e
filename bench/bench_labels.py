"""Labelling sampled states, the slow part of training on problems too large to enumerate: the
Python A* against the compiled core with its set-up kept (``TaskPlanner``).

Two searches label the sampled states of one problem: :func:`hybrid.general.train._sampled` (the
general policy's training labels) and :func:`hybrid.learn.check.start_states` (the policy check's
sampled start states, the learner's demonstrations). Both used to run a search built from scratch
per state; they now share one :class:`hybrid.planning.compiled.TaskPlanner` per problem. For each
case the same states (ends of seeded random walks, as the trainer draws them) are labelled by both,
alternating in blocks within one process run, under the trainer's expansion limit; reported per
case: CPU milliseconds a state for each, their ratio, how many states each labelled, and whether
every state both labelled has the same optimal cost.

    python -m bench.bench_labels [--states 60] [--limit 5000]

The cases: generated problems of visitall, logistics and childsnack beyond the enumerable sizes,
and, where ../shared/data/ipc-opt is present, the first problem of elevators and of citycar (test
data: read in place, never copied). JSON to bench/results/labels.json, the table to
docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import random
import tempfile
import time
from pathlib import Path

from bench.common import RESULTS, ROOT, provenance, run_line, write_docs

OUT = RESULTS / "labels.json"
IPC = ROOT.parent / "shared" / "data" / "ipc-opt"
GENERATED = (("visitall", 5), ("logistics", 5), ("childsnack", 5))
IPC_CASES = ("elevators-opt08-strips", "citycar-opt14-adl")
BLOCK = 5  # states labelled by one search before the other takes the next block


def cases(folder: Path) -> list[tuple[str, object]]:
    from hybrid.general.generators import domain_file, write_problems
    from hybrid.model import load_task

    out = []
    for name, size in GENERATED:
        (path,) = write_problems(name, size, 1, 3, folder / name)
        out.append((f"{name}-{size} (generated, seed 3)", load_task(domain_file(name), path)))
    if IPC.is_dir():
        for name in IPC_CASES:
            problems = sorted(p for p in (IPC / name).glob("p*.pddl"))
            if problems:
                out.append((f"{name}/{problems[0].stem}", load_task(IPC / name / "domain.pddl", problems[0])))
    return out


def walk_states(task, count: int, seed: int) -> list[int]:
    """Ends of seeded random walks of 0..2 x objects steps (the trainer's draw)."""
    from hybrid.sim import simulator_of

    sim, rng = simulator_of(task), random.Random(seed)
    walk = max(5, 2 * len(task.objects))
    return [sim.random_walk(rng, rng.randrange(walk + 1))[-1] for _ in range(count)]


def measure(task, states: list[int], limit: int) -> dict:
    from hybrid.planning.compiled import TaskPlanner
    from hybrid.planning.planner import Limits, Status, astar

    limits = Limits(nodes=limit, seconds=None)
    planner = TaskPlanner(task)
    planner.plan(start=states[0], limits=limits)  # numba's load and the set-up: once a problem
    costs = {"python": [], "compiled": []}
    cpu = {"python": 0.0, "compiled": 0.0}
    searches = {
        "python": lambda s: astar(task, limits, start=s),
        "compiled": lambda s: planner.plan(start=s, limits=limits),
    }
    for first in range(0, len(states), BLOCK):
        block = states[first : first + BLOCK]
        order = ("python", "compiled") if first // BLOCK % 2 == 0 else ("compiled", "python")
        for name in order:
            began = time.process_time()
            results = [searches[name](s) for s in block]
            cpu[name] += time.process_time() - began
            costs[name] += [r.cost if r.status is Status.SOLVED else None for r in results]
    both = [
        (a, b)
        for a, b in zip(costs["python"], costs["compiled"], strict=True)
        if a is not None and b is not None
    ]
    return {
        "states": len(states),
        "python_ms": round(1000 * cpu["python"] / len(states), 2),
        "compiled_ms": round(1000 * cpu["compiled"] / len(states), 2),
        "ratio": round(cpu["python"] / cpu["compiled"], 1) if cpu["compiled"] else None,
        "python_labelled": sum(c is not None for c in costs["python"]),
        "compiled_labelled": sum(c is not None for c in costs["compiled"]),
        "both_labelled": len(both),
        "same_cost": sum(a == b for a, b in both),
    }


def table(report: dict) -> str:
    lines = [
        f"{run_line(report)}`python -m bench.bench_labels --states {report['states']} --limit "
        f"{report['limit']}`: sampled states labelled by the Python A* (a search built per state) and "
        "by the compiled core with its set-up kept (`TaskPlanner`, what `hybrid.general.train` and "
        "the policy check's sampled start states use), the same states, alternating in blocks of "
        f"{BLOCK}, at most {report['limit']} expansions a state (CPU ms a state; raw figures in "
        "`bench/results/labels.json`).",
        "",
        "| problem | Python A* ms | compiled ms | ratio | labelled (Python, compiled) | same optimal cost |",
        "|---|---|---|---|---|---|",
    ]
    for row in report["results"]:
        lines.append(
            f"| {row['case']} | {row['python_ms']} | {row['compiled_ms']} | {row['ratio']}x | "
            f"{row['python_labelled']}, {row['compiled_labelled']} | {row['same_cost']} of {row['both_labelled']} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--states", type=int, default=60, help="sampled states a problem (default 60)")
    parser.add_argument("--limit", type=int, default=5000, help="expansions a state (the trainer's default)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    from tqdm import tqdm

    report = {**provenance(), "states": args.states, "limit": args.limit, "results": []}
    with tempfile.TemporaryDirectory() as scratch:
        for name, task in tqdm(cases(Path(scratch)), desc="labels", unit="problem"):
            row = {"case": name, **measure(task, walk_states(task, args.states, args.seed), args.limit)}
            report["results"].append(row)
            print(json.dumps(row), flush=True)
    OUT.write_text(json.dumps(report, indent=2) + "\n")
    write_docs(table(report), "labels", heading="Labelling sampled states")
    print(table(report))


if __name__ == "__main__":
    main()
