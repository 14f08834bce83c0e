"""Claims' benchmark: one small study done by one `hybrid study` process alone, and by three
processes on one store at once (a job array, three terminals), side by side in one run.

The study is tests/test_claims.py's tiny one at 6 trials: 4 configurations x 6 seeds = 24 runs of
boil-water-paper, cap ``--cap`` iterations. Alone: one process with ``--workers 3``; shared: three
processes with ``--workers 1`` each, started together on one store, so both ways train on three
worker processes and the difference is what three study processes and their claims cost. Each way
runs ``--rounds`` times, the two interleaved (alone first, then shared first, and so on).
Measured: the CPU seconds of every process of each way (the study processes and their workers,
from the children's resource usage), the wall clock, and the runs trained twice (the rows the
processes received, stored or found stored already, less the runs in the store). Targets: shared within 10 % of alone's CPU, no run trained twice.

    nice -n 10 .venv/bin/python -m bench.bench_claims             # 4 rounds, cap 1,000 (~10 minutes)
    .venv/bin/python -m bench.bench_claims --rounds 1 --cap 200   # a smoke run
    .venv/bin/python -m bench.bench_claims --summary              # the docs section from the JSON

Writes bench/results/claims.json and the "claims" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import ROOT, write_docs
from hybrid.study.job import cpu_description
from hybrid.testing.studies import tiny_study_text

RESULTS = ROOT / "bench" / "results" / "claims.json"
TARGETS = {"cpu_ratio_at_most": 1.10, "trained_twice": 0}
PROCESSES = 3


def children_cpu() -> float:
    """CPU seconds (user + system) of this process's finished children and theirs."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def study_command(study: Path, store: Path, workers: int) -> list[str]:
    command = [sys.executable, "-m", "hybrid.cli", "study", str(study), "--store", str(store)]
    return [*command, "--workers", str(workers), "--json"]


def one_way(study: Path, store: Path, processes: int, workers: int) -> dict:
    """``processes`` `hybrid study` processes of ``workers`` workers each, started together on
    ``store``: their CPU seconds, the wall clock, and what each one's --json says."""
    load = os.getloadavg()[0]
    cpu, started = children_cpu(), time.perf_counter()
    running = [
        subprocess.Popen(
            study_command(study, store, workers),
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(processes)
    ]
    outcomes = []
    for process in running:
        out, err = process.communicate()
        if process.returncode != 0:
            raise SystemExit(f"hybrid study exited {process.returncode}:\n{err}")
        outcomes.append(json.loads(out))
    wall, cpu = time.perf_counter() - started, children_cpu() - cpu
    with sqlite3.connect(store) as connection:
        stored, iterations = connection.execute(
            "SELECT COUNT(DISTINCT key), SUM(iterations) FROM results"
        ).fetchone()
        claims_left = connection.execute("SELECT COUNT(*) FROM claims").fetchone()[0]
    received = sum(o["ran"] + o["duplicates"] for o in outcomes)
    return {
        "cpu_s": round(cpu, 2),
        "wall_s": round(wall, 2),
        "ran_by_process": [o["ran"] for o in outcomes],
        "duplicates": sum(o["duplicates"] for o in outcomes),
        "trained_twice": received - stored,
        "stored": stored,
        "agent_iterations": iterations,
        "claims_left": claims_left,
        "complete": any(o["complete"] for o in outcomes),
        "load_average_before": round(load, 1),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=4, help="times each way runs, interleaved (default 4)")
    parser.add_argument("--cap", type=int, default=1000, help="iterations per run (default 1,000)")
    parser.add_argument("--no-docs", action="store_true", help="write the JSON only")
    parser.add_argument("--summary", action="store_true", help="rewrite the docs section from the JSON only")
    args = parser.parse_args(argv)
    if args.summary:
        write_docs(markdown(json.loads(RESULTS.read_text())), section="claims")
        return 0
    load_before = os.getloadavg()[0]
    rounds = []
    with tempfile.TemporaryDirectory(prefix="bench-claims-") as scratch:
        folder = Path(scratch)
        study = folder / "claims-bench.toml"
        study.write_text(tiny_study_text(cap=args.cap, trials=6, name="claims-bench"), encoding="utf-8")
        for number in range(args.rounds):  # alone first, then shared first: a drift in the load evens out
            ways = {"alone": (1, PROCESSES), "shared": (PROCESSES, 1)}
            order = list(ways) if number % 2 == 0 else list(ways)[::-1]
            measured = {way: one_way(study, folder / f"{way}-{number}.sqlite", *ways[way]) for way in order}
            alone, shared = measured["alone"], measured["shared"]
            rounds.append({"first": order[0], "alone": alone, "shared": shared})
            print(
                f"round {number + 1}: alone {alone['cpu_s']:.1f} CPU s ({alone['wall_s']:.0f} s), "
                f"three processes {shared['cpu_s']:.1f} CPU s ({shared['wall_s']:.0f} s), ran "
                f"{shared['ran_by_process']}, trained twice {shared['trained_twice']}",
                file=sys.stderr,
            )
    alone_cpu = statistics.median(r["alone"]["cpu_s"] for r in rounds)
    shared_cpu = statistics.median(r["shared"]["cpu_s"] for r in rounds)
    twice = sum(r[way]["trained_twice"] for r in rounds for way in ("alone", "shared"))
    every_run = all(
        r[way]["stored"] == 24 and r[way]["complete"] for r in rounds for way in ("alone", "shared")
    )
    results = {
        "alone_cpu_s": alone_cpu,
        "shared_cpu_s": shared_cpu,
        "cpu_ratio": round(shared_cpu / alone_cpu, 3),
        "cpu_ratio_by_round": [round(r["shared"]["cpu_s"] / r["alone"]["cpu_s"], 3) for r in rounds],
        "alone_wall_s": statistics.median(r["alone"]["wall_s"] for r in rounds),
        "shared_wall_s": statistics.median(r["shared"]["wall_s"] for r in rounds),
        "trained_twice": twice,
        "every_run_stored": every_run,
        "claims_left": sum(r[way]["claims_left"] for r in rounds for way in ("alone", "shared")),
    }
    results["met"] = bool(
        results["cpu_ratio"] <= TARGETS["cpu_ratio_at_most"]
        and twice == TARGETS["trained_twice"]
        and every_run
    )
    data = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{cpu_description()}, Python {platform.python_version()}",
        "command": "nice -n 10 .venv/bin/python -m bench.bench_claims"
        + ("" if (args.rounds, args.cap) == (4, 1000) else f" --rounds {args.rounds} --cap {args.cap}"),
        "study": {"runs": 24, "cap": args.cap, "processes": PROCESSES},
        "load_average_before": round(load_before, 1),
        "targets": TARGETS,
        "rounds": rounds,
        "results": results,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(data, indent=2) + "\n")
    if not args.no_docs:
        write_docs(markdown(data), section="claims")
    print(json.dumps(results, indent=2))
    return 0


def markdown(data: dict) -> str:
    results, cap = data["results"], data["study"]["cap"]
    lines = [
        f"Command: `{data['command']}` ({data['date']}; {data['machine']}; load average {data['load_average_before']} "
        f"on the 2 cores before the run: other work shared the machine). The study: 4 configurations x 6 seeds of "
        f"boil-water-paper = 24 runs, cap {cap:,} iterations (tests/test_claims.py's tiny study), "
        f"`--executor local`. Alone: one `hybrid study` process with `--workers 3`; shared: three processes with "
        f"`--workers 1` each, started together on one store, each claiming its runs as its worker starts them. "
        f"CPU seconds of every process of each way (study processes and workers), medians of "
        f"{len(data['rounds'])} interleaved rounds; raw figures in `bench/results/claims.json`.",
        "",
        "| way | CPU seconds | wall clock | runs trained by each process | runs trained twice |",
        "|---|---|---|---|---|",
    ]
    last = data["rounds"][-1]
    lines.append(
        f"| one process alone | {results['alone_cpu_s']:.1f} | {results['alone_wall_s']:.0f} s | "
        f"{' / '.join(map(str, last['alone']['ran_by_process']))} | "
        f"{sum(r['alone']['trained_twice'] for r in data['rounds'])} |"
    )
    lines.append(
        f"| three processes, one store | {results['shared_cpu_s']:.1f} | {results['shared_wall_s']:.0f} s | "
        f"{' / '.join(map(str, last['shared']['ran_by_process']))} (last round) | "
        f"{sum(r['shared']['trained_twice'] for r in data['rounds'])} |"
    )
    verdict = "met" if results["met"] else "missed"
    by_round = ", ".join(f"{ratio:.2f}" for ratio in results["cpu_ratio_by_round"])
    lines += [
        "",
        f"Three processes / one: {results['cpu_ratio']:.3f} of the CPU seconds (target at most 1.10; "
        f"round by round {by_round}), "
        f"{results['trained_twice']} runs trained twice (target 0), every run stored in every store: "
        f"{results['every_run_stored']}; claims left in the stores: {results['claims_left']}. Targets {verdict}.",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
