"""Benchmark optimal planning in VEIL-500's full rooms (36-41 objects): every distinct (room, goal)
that the annotated sequences give, planned by hybrid's A* with LM-cut.

    nice -n 10 .venv/bin/python -m bench.bench_veil500_planning [--corpus PATH] [--limit SECONDS]
        [--heuristic lmcut|lmcut-plain|hmax|blind]

Imports the corpus (--corpus, else $HYBRID_VEIL500, else ../shared/data/veil500 beside the project)
into a temporary folder, replays every sequence with implied moves and takes its goal the paper's
way (:func:`hybrid.veil500.goals.goal_mask`), then plans each distinct (room, goal) once with
``astar`` under --limit seconds (default 1: issue 10's target is a proven-optimal plan in under a
second, cached load included). Times are CPU seconds of this process (the machine is shared; wall
time mostly measures the neighbours), with the room's cached load added. Writes
bench/results/veil500_planning.json (counts and times only, no corpus text, no goals, no plans)
and the table of docs/benchmarks.md between its veil500-planning markers (--docs-only: only that).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from statistics import median

from bench.common import ROOT, veil500_folder
from bench.common import write_docs as write_section
from hybrid.intent.corpora import ENVIRONMENT_VARIABLE

RESULTS = ROOT / "bench" / "results" / "veil500_planning.json"


def import_rooms(corpus: Path, folder: Path):
    """Import the corpus under ``folder`` and replay its sequences with implied moves: each
    room's cached load in CPU seconds (the cache is filled first), the replay, and the
    distinct (room, goal) searches the sequences give."""
    from hybrid.model import load_task
    from hybrid.veil500.goals import distinct_goals
    from hybrid.veil500.importer import import_corpus
    from hybrid.veil500.sequence_replay import replay_import

    imported = import_corpus(corpus, folder / "import")
    cached_load: dict[str, float] = {}
    for room in imported.rooms:
        files = (imported.folder / "domain.pddl", imported.folder / "problems" / f"{room}.pddl")
        load_task(*files)  # fills the cache
        began = time.process_time()
        load_task(*files)
        cached_load[room] = time.process_time() - began
    replay = replay_import(imported.folder, implied_moves=True)
    return cached_load, replay, distinct_goals(replay)


def measure(corpus: Path, limit: float, heuristic: str) -> dict:
    from tqdm import tqdm

    from hybrid.objectives import with_goal
    from hybrid.planning.planner import Limits, astar

    with tempfile.TemporaryDirectory(prefix="hybrid-veil500-planning-") as folder:
        os.environ["HYBRID_CACHE_DIR"] = str(Path(folder) / "cache")
        cached_load, replay, searches = import_rooms(corpus, Path(folder))
        rows = []
        for (room, goal), objective in tqdm(
            sorted(searches.items()), desc="searches", unit="search", disable=not sys.stderr.isatty()
        ):
            task = with_goal(replay.tasks[room], *goal)
            began = time.process_time()
            result = astar(task, Limits(nodes=None, seconds=limit), heuristic=heuristic)
            seconds = time.process_time() - began + cached_load[room]
            rows.append(
                {
                    "objective": objective,
                    "room_kind": "kitchen" if room.startswith("kitchen") else "living room",
                    "status": result.status.value,
                    "optimal": result.optimal,
                    "length": result.length,
                    "expanded": result.expanded,
                    "evaluations": result.stats.get("evaluations"),
                    "goal_atoms": goal[0].bit_count() + goal[1].bit_count(),
                    "cpu_seconds": round(seconds, 4),
                }
            )
    by_objective: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        by_objective[row["objective"]].append(row)

    def summary(group: list[dict]) -> dict:
        solved = [r for r in group if r["optimal"]]
        return {
            "searches": len(group),
            "optimal": len(solved),
            "optimal_under_1s": sum(1 for r in solved if r["cpu_seconds"] < 1.0),
            "median_cpu_s_solved": round(median(r["cpu_seconds"] for r in solved), 3) if solved else None,
            "max_length_solved": max((r["length"] for r in solved), default=None),
        }

    return {
        "benchmark": "veil500_planning",
        "date": time.strftime("%Y-%m-%d"),
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "command": f"python -m bench.bench_veil500_planning --limit {limit:g} --heuristic {heuristic}",
        "limit_s": limit,
        "heuristic": heuristic,
        "cached_load_ms_median": round(1000 * median(cached_load.values()), 2),
        "all": summary(rows),
        "objectives": {name: summary(group) for name, group in sorted(by_objective.items())},
        "searches": rows,
    }


def markdown(report: dict) -> str:
    lines = [
        f"Run {report['date']}, Python {report['python']}, {report['machine']} (shared); "
        f"`{report['command']}`; raw figures in `bench/results/veil500_planning.json`. CPU seconds per "
        f"search, the room's cached load ({report['cached_load_ms_median']:.1f} ms median) included.",
        "",
        "| objective | searches | proven optimal | of which under 1 s | median s (solved) | longest optimum |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in [*report["objectives"].items(), ("all", report["all"])]:
        median_s = "–" if s["median_cpu_s_solved"] is None else f"{s['median_cpu_s_solved']:.2f}"
        lines.append(
            f"| {name} | {s['searches']} | {s['optimal']} | {s['optimal_under_1s']} | {median_s} | "
            f"{s['max_length_solved'] or '–'} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--corpus")
    parser.add_argument("--limit", type=float, default=1.0, help="seconds per search")
    parser.add_argument("--heuristic", default="lmcut")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--docs-only", action="store_true", help="only rewrite the docs table from --out")
    args = parser.parse_args(argv)
    if args.docs_only:
        write_docs(markdown(json.loads(args.out.read_text())))
        return 0
    corpus = veil500_folder(args.corpus)
    if not (corpus / "data.xml").is_file():
        print(f"no VEIL-500 corpus at {corpus} (give --corpus or ${ENVIRONMENT_VARIABLE})", file=sys.stderr)
        return 3
    report = measure(corpus, args.limit, args.heuristic)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(markdown(report))
    write_docs(markdown(report))
    return 0


def write_docs(table: str) -> None:
    """The table goes into docs/benchmarks.md between the veil500-planning markers."""
    write_section(table, "veil500-planning")


if __name__ == "__main__":
    sys.exit(main())
