"""Benchmark VEIL-500 at full scale: import, replay and goals on the 20 rooms and 448 sequences.

    nice -n 10 .venv/bin/python -m bench.bench_veil500 [--corpus PATH] [--time-limit S] [--docs-only]

Imports the corpus (--corpus, else $HYBRID_VEIL500, else ../shared/data/veil500 beside the
project) into a temporary folder, times the import and the rooms' cold and cached loads, replays
every sequence strictly and with implied moves, then takes each replayed sequence's goal from the
state it reaches and plans it optimally (hybrid's A* with LM-cut, --time-limit seconds per search,
default 3). Writes bench/results/veil500.json (aggregate numbers only: no corpus text, no plans)
and the tables of docs/veil500.md between its veil500 markers (--docs-only: only those, from the
results file).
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
from statistics import median

from bench.common import ROOT, veil500_folder
from bench.common import write_docs as write_section
from hybrid.intent.corpora import ENVIRONMENT_VARIABLE

RESULTS = ROOT / "bench" / "results" / "veil500.json"
DOCS = ROOT / "docs" / "veil500.md"


def measure(corpus: Path, time_limit: float) -> dict:
    from hybrid.model import load_task_with_report
    from hybrid.veil500.goals import goals_report
    from hybrid.veil500.importer import import_corpus
    from hybrid.veil500.sequence_replay import replay_import

    with tempfile.TemporaryDirectory(prefix="hybrid-veil500-") as folder:
        os.environ["HYBRID_CACHE_DIR"] = str(Path(folder) / "cache")
        began = time.perf_counter()
        imported = import_corpus(corpus, Path(folder) / "import")
        import_seconds = time.perf_counter() - began
        loads = {}
        for name in imported.rooms:
            files = (imported.folder / "domain.pddl", imported.folder / "problems" / f"{name}.pddl")
            cold_began = time.perf_counter()
            task, _ = load_task_with_report(*files)
            cold = time.perf_counter() - cold_began
            warm_began = time.perf_counter()
            load_task_with_report(*files)
            warm = time.perf_counter() - warm_began
            loads[name] = {
                "objects": imported.rooms[name]["objects"],
                "atoms": len(task.atoms),
                "operators": len(task.operators),
                "cold_ms": round(1000 * cold, 1),
                "cached_ms": round(1000 * warm, 2),
            }
        replays = {}
        for mode in (False, True):
            began = time.perf_counter()
            report = replay_import(imported.folder, implied_moves=mode)
            data = report.to_dict()
            data.pop("failures")
            for cause in data["causes"]:
                cause.pop("samples")
            data["seconds"] = round(time.perf_counter() - began, 2)
            replays["implied_moves" if mode else "strict"] = data
        began = time.perf_counter()
        goals = goals_report(imported.folder, time_limit=time_limit, progress=sys.stderr.isatty())
        goals_seconds = time.perf_counter() - began
    verdicts = goals.verdicts
    solved = [v for v in verdicts if v.optimal_length is not None]
    searches = sorted({(v.room, tuple(v.goal)): v.planner_seconds for v in verdicts}.values())
    return {
        "run": time.strftime("%Y-%m-%d"),
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "command": f"python -m bench.bench_veil500 --time-limit {time_limit:g}",
        "import_seconds": round(import_seconds, 2),
        "rooms": loads,
        "replay": replays,
        "goals": {
            "time_limit_seconds": time_limit,
            "seconds": round(goals_seconds, 1),
            "sequences_with_goal": len(verdicts),
            "skipped": goals.skipped,
            "searches": goals.plans,
            "searches_under_1s": sum(1 for s in searches if s < 1.0),
            "search_seconds_median": round(median(searches), 3) if searches else None,
            "solved": len(solved),
            "optimal_human": sum(1 for v in solved if v.optimal),
            "human_over_optimal_median": round(median(v.human_length / v.optimal_length for v in solved), 2)
            if solved
            else None,
            "table": goals.table(),
        },
    }


def _span(values: list[int]) -> str:
    if not values:
        return "–"
    return str(values[0]) if values[0] == values[-1] else f"{values[0]}–{values[-1]}"


def docs_section(results: dict) -> str:
    strict, lenient, goals = results["replay"]["strict"], results["replay"]["implied_moves"], results["goals"]
    rooms = results["rooms"]
    lines = [
        f"Run {results['run']}, Python {results['python']}, {results['machine']}; `{results['command']}`; "
        "aggregate figures in `bench/results/veil500.json`.",
        "",
        f"Import: {results['import_seconds']:.2f} s for the 20 rooms and 448 sequences. Rooms: "
        f"{min(r['objects'] for r in rooms.values())}–{max(r['objects'] for r in rooms.values())} objects, "
        f"{min(r['atoms'] for r in rooms.values())}–{max(r['atoms'] for r in rooms.values())} atoms, "
        f"{min(r['operators'] for r in rooms.values())}–{max(r['operators'] for r in rooms.values())} operators; "
        f"cold load (parse + ground) {median(r['cold_ms'] for r in rooms.values()):.0f} ms median, "
        f"cached {median(r['cached_ms'] for r in rooms.values()):.1f} ms.",
        "",
        "| replay | clean | of | share | move_to steps added |",
        "|---|---|---|---|---|",
        f"| strict | {strict['clean']} | {strict['sequences']} | {100 * strict['clean_fraction']:.1f} % | – |",
        f"| with implied moves | {lenient['clean']} | {lenient['sequences']} | "
        f"{100 * lenient['clean_fraction']:.1f} % | {lenient['moves_added']} |",
        "",
        "Failures with implied moves, by cause (the first failing step of each sequence):",
        "",
        "| sequences | cause |",
        "|---|---|",
    ]
    lines += [f"| {c['sequences']} | `{c['cause']}` |" for c in lenient["causes"]]
    lines += [
        "",
        "Strict replay, by cause:",
        "",
        "| sequences | cause |",
        "|---|---|",
    ]
    lines += [f"| {c['sequences']} | `{c['cause']}` |" for c in strict["causes"]]
    skipped = "; ".join(f"{n} {why}" for why, n in goals["skipped"].items())
    lines += [
        "",
        f"Goals: {goals['sequences_with_goal']} sequences have one (left out: {skipped}). "
        f"{goals['searches']} distinct (room, goal) searches, {goals['searches_under_1s']} of them under a second "
        f"(median {goals['search_seconds_median']} s); {goals['solved']} sequences' goals solved optimally within "
        f"{goals['time_limit_seconds']:g} s; {goals['optimal_human']} human sequences are optimal; human length ÷ "
        f"optimal length, median {goals['human_over_optimal_median']}. Total {goals['seconds']:.0f} s.",
        "",
        "| objective | room | sequences | human lengths | optimal lengths | solved | optimal human | redundant steps (median) | slowest search s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in goals["table"]:
        redundant = "–" if row["redundant_steps_median"] is None else f"{row['redundant_steps_median']:g}"
        lines.append(
            f"| {row['objective']} | {row['room']} | {row['sequences']} | {_span(row['human_lengths'])} | "
            f"{_span(row['optimal_lengths'])} | {row['solved']} | {row['optimal_human']} | {redundant} | "
            f"{row['slowest_plan_seconds']:g} |"
        )
    return "\n".join(lines)


def write_docs(results: dict) -> None:
    write_section(docs_section(results), "veil500", DOCS)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--corpus", help="the VEIL-500 folder")
    parser.add_argument("--time-limit", type=float, default=3.0, help="seconds per search (default 3)")
    parser.add_argument(
        "--docs-only", action="store_true", help="rewrite the docs tables from the results file"
    )
    args = parser.parse_args()
    if args.docs_only:
        write_docs(json.loads(RESULTS.read_text(encoding="utf-8")))
        return 0
    corpus = veil500_folder(args.corpus)
    if not (corpus / "data.xml").is_file():
        print(
            f"VEIL-500 not found at {corpus}: give --corpus PATH or ${ENVIRONMENT_VARIABLE}", file=sys.stderr
        )
        return 3
    results = measure(corpus, args.time_limit)
    RESULTS.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    write_docs(results)
    print(docs_section(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
