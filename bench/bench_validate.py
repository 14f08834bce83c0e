"""The policy check's cost on VEIL-500 rooms: hybrid.validate.check_policy with a relational room agent.

A room agent's greedy step costs about a second of CPU in a VEIL-500 room (the value of every
successor), so the policy check on a sampled start-state pool is dominated by the policy's steps
and, before the judge was made lazy, by one A* per successor of every state a rollout passed.
This benchmark checks the room agent bench/bench_rooms.py trained (its work folder) on the first
test goal (environments 9 and 10) of each of ``--goals`` objectives, from ``--sample`` start
states each, as each way of calling the check does it, one fresh process per way and goal list
(the agent's value cache and the searches start empty in each):

* ``full``: ``check_policy(task, policy, starts=pool)``, every rollout to its end;
* ``optimal-only``: ``check_policy(..., optimal_only=True)``, each rollout stopped at its first step
  off the optimal operators (the same optimal share and first bad decisions);
* ``before`` (with ``--before DIR``, a checkout of earlier code): the full check as that code runs it.

CPU seconds of each check, its start states included (process time; the machine is shared). The
figures (objectives, counts, shares, seconds: nothing of the corpus's text) go to
bench/results/validate-rooms.json and docs/validate.md's "cost" section.

    nice -n 10 python -m bench.bench_validate --goals 2 --sample 3
    nice -n 10 python -m bench.bench_validate --goals 2 --sample 3 --before DIR
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from bench.common import RESULTS, ROOT, cpu_description, subprocess_lines, write_docs

RESULT_FILE = RESULTS / "validate-rooms.json"
DOCS_PAGE = ROOT / "docs" / "validate.md"
SECTION = "validate-rooms"
AGENT = "veil500-agent-22-6-0-db2119ced7"  # bench_rooms' VEIL-500 agent (22 training goals, 6 successors)

# one measurement in a fresh process, on whatever code its PYTHONPATH holds: argv is the work
# folder, the agent's folder name, the way ("full" or "optimal-only"), the sample, the seed and the
# goals' indices among the test goals; one JSON line per goal
CHILD = """
import json, sys, time
from pathlib import Path
from hybrid.general.rooms import RoomPolicy
from hybrid.validate import check_policy, start_states
from hybrid.veil500.room_goals import room_goals

work, agent, way, sample, seed, *indices = sys.argv[1:]
goals = room_goals(Path(work) / "veil500-import", "test")
for index in map(int, indices):
    task = goals[index].task
    policy = RoomPolicy.load(Path(work) / agent, frozen=True)
    start_states(task, max_states=1, sample=1, seed=int(seed) + 1)  # untimed: imports, first search
    began = time.process_time()
    pool = start_states(task, max_states=1, sample=int(sample), seed=int(seed))
    options = {"optimal_only": True} if way == "optimal-only" else {}
    calls = []
    def choose(state):
        calls.append(state)
        return policy.choose(task, state)
    result = check_policy(task, choose, starts=pool, **options)
    print(json.dumps({
        "index": index, "objective": goals[index].objective, "atoms": len(task.atoms),
        "operators": len(task.operators), "states": result.states,
        "optimal": result.cost_optimal, "failures": result.failures_total,
        "policy_steps": len(calls), "cpu_s": round(time.process_time() - began, 2),
    }), flush=True)
"""


def first_goal_per_objective(work: Path, count: int) -> list[int]:
    """The index of the first test goal of each of the first ``count`` objectives (by name)."""
    from hybrid.veil500.room_goals import room_goals

    goals = room_goals(work / "veil500-import", "test")
    first: dict[str, int] = {}
    for index, goal in enumerate(goals):
        first.setdefault(goal.objective, index)
    return [first[name] for name in sorted(first)[:count]]


def measure(
    folder: Path, work: Path, agent: str, way: str, sample: int, seed: int, goals: list[int]
) -> list[dict]:
    return subprocess_lines(folder, CHILD, work, agent, way, sample, seed, *goals)


def docs_table(data: dict) -> str:
    ways = [w for w in ("before", "full", "optimal-only") if w in data["results"]]
    lines = [
        f"Command: `{data['command']}` ({data['date']}, {data['machine']}; a shared machine, process "
        "CPU seconds of each check with its start states). The room agent of bench/bench_rooms.py on the "
        f"first test goal of {len(data['goals'])} objectives, {data['sample']} sampled start states each; "
        "before: the code before the lazy judge (one A* per successor of every state a rollout passed); "
        "full: every rollout to its end, failing ones judged once they end; optimal-only: "
        "`check_policy(..., optimal_only=True)`, each rollout stopped at its first step off the optimal "
        "operators.",
        "",
        "| way | goals | start states | optimal share | policy steps | CPU s, total | CPU s per start state |",
        "|---|---|---|---|---|---|---|",
    ]
    for way in ways:
        rows = data["results"][way]
        states = sum(r["states"] for r in rows)
        optimal = sum(r["optimal"] * r["states"] for r in rows) / states if states else 0.0
        cpu = sum(r["cpu_s"] for r in rows)
        steps = sum(r.get("policy_steps", 0) for r in rows)
        lines.append(
            f"| {way} | {len(rows)} | {states} | {optimal:.0%} | {steps:,} | {cpu:.1f} | "
            f"{cpu / states if states else 0:.1f} |"
        )
    if "full" in data["results"] and "optimal-only" in data["results"]:
        ratio = sum(r["cpu_s"] for r in data["results"]["full"]) / sum(
            r["cpu_s"] for r in data["results"]["optimal-only"]
        )
        lines += ["", f"optimal-only costs 1/{ratio:.1f} of the full check's CPU in this run."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--work", help="bench_rooms' work folder (default: the cache directory's bench-rooms)"
    )
    parser.add_argument("--agent", default=AGENT, help="the room agent's folder in the work folder")
    parser.add_argument("--goals", type=int, default=2, help="objectives whose first test goal is checked")
    parser.add_argument("--sample", type=int, default=3, help="sampled start states per goal")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--before", type=Path, help="a checkout of earlier code: its full check beside")
    parser.add_argument(
        "--ways", nargs="*", default=["full", "optimal-only"], choices=["full", "optimal-only"]
    )
    parser.add_argument("--docs-only", action="store_true", help="rewrite the docs from the results")
    args = parser.parse_args(argv)
    if not args.docs_only:
        from bench.bench_rooms import work_folder

        work = work_folder(args.work)
        if not (work / args.agent / "done").is_file() or not (work / "veil500-import").is_dir():
            sys.exit(
                f"bench_validate: no trained room agent {args.agent} in {work} (run bench.bench_rooms first)"
            )
        goals = first_goal_per_objective(work, args.goals)
        results = {}  # the ways measured before on the same goals and sample are kept (resumable)
        if RESULT_FILE.is_file():
            earlier = json.loads(RESULT_FILE.read_text())
            if earlier["goals"] == goals and earlier["sample"] == args.sample:
                results = earlier["results"]
        if args.before:
            results["before"] = measure(args.before, work, args.agent, "full", args.sample, args.seed, goals)
            print("before", json.dumps(results["before"]), flush=True)
        for way in args.ways:
            results[way] = measure(ROOT, work, args.agent, way, args.sample, args.seed, goals)
            print(way, json.dumps(results[way]), flush=True)
        command = (  # the whole run, whichever parts of it this call measured (paths as DIR)
            f"nice -n 10 python -m bench.bench_validate --work DIR --goals {args.goals} "
            f"--sample {args.sample} --seed {args.seed}" + (" --before DIR" if "before" in results else "")
        )
        data = {
            "command": command.strip(),
            "date": time.strftime("%Y-%m-%d"),
            "machine": cpu_description(),
            "goals": goals,
            "sample": args.sample,
            "results": results,
            "cpu_s_median_per_state": {
                way: statistics.median(r["cpu_s"] / max(r["states"], 1) for r in rows)
                for way, rows in results.items()
            },
        }
        RESULT_FILE.write_text(json.dumps(data, indent=2) + "\n")
    data = json.loads(RESULT_FILE.read_text())
    write_docs(docs_table(data), SECTION, path=DOCS_PAGE, heading="The check's cost on a VEIL-500 room")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
