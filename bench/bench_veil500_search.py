"""Benchmark hybrid's A* on VEIL-500's full rooms, side by side with the planner of an earlier commit.

    nice -n 10 .venv/bin/python -m bench.bench_veil500_search [--corpus PATH] [--baseline REV]
        [--limit SECONDS] [--only N]

Imports the corpus (--corpus, else $HYBRID_VEIL500, else ../shared/data/veil500 beside the project)
into a temporary folder, takes every replayed sequence's goal the paper's way (as
``hybrid veil500 goals`` does) and plans each distinct (room, goal) twice in this process: with
the working tree's ``hybrid.planning`` and with ``hybrid/planning/`` as it was at --baseline
(default 5e84a11, before the dominance, symmetry, tie-breaking and implied-clause work; read with
``git show`` into a temporary package, the rest of hybrid shared). Each search runs under
--limit seconds (default 3) and is timed in CPU seconds of this process (the machine is shared;
wall time mostly measures the neighbours); the room's cached load is timed once and added, since
the issue's target (a proven optimum in under a second) counts it. Writes
bench/results/veil500_search.json (counts and times only: no goals, no plans, no corpus text) and
prints a summary with the ratios.

With ``--compiled`` the two planners are the working tree's Python A* ("baseline") and hybrid's A*
with the compiled core (:mod:`hybrid.planning.compiled`, "current"; numba's compile or cache load
done once before the first search), into bench/results/veil500_compiled.json; the summary also
lists the searches over 1 s with either.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median

from bench.bench_veil500_planning import import_rooms
from bench.common import ROOT, veil500_folder
from hybrid.intent.corpora import ENVIRONMENT_VARIABLE

RESULTS = ROOT / "bench" / "results" / "veil500_search.json"
BASELINE = "5e84a11"


def baseline_planner(revision: str, folder: Path):
    """``astar`` of ``hybrid/planning/`` at ``revision``, as a package of its own under ``folder``."""
    listing = subprocess.run(
        ["git", "-C", str(ROOT), "ls-tree", "--name-only", f"{revision}:hybrid/planning"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    package = folder / "baseline_planning"
    package.mkdir()
    for name in listing:
        if not name.endswith(".py"):
            continue
        source = subprocess.run(
            ["git", "-C", str(ROOT), "show", f"{revision}:hybrid/planning/{name}"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        (package / name).write_text(source.replace("hybrid.planning", "baseline_planning"))
    sys.path.insert(0, str(folder))
    return importlib.import_module("baseline_planning.planner")


class _CompiledCore:
    """The compiled core with the planner module's face (``astar``, ``Limits``)."""

    def __init__(self, heuristic: str | None = None):
        from hybrid.planning.compiled import run_astar, warm_up
        from hybrid.planning.planner import Limits

        self.jit_seconds = warm_up()
        self.Limits = Limits
        self.astar = lambda task, limits: run_astar(task, limits, heuristic=heuristic)


def measure(
    corpus: Path,
    revision: str,
    limit: float,
    only: int | None,
    compiled: bool = False,
    rooms: set[str] | None = None,
    min_goal_atoms: int = 0,
    heuristic: str | None = None,
) -> dict:
    from tqdm import tqdm

    from hybrid.objectives import with_goal
    from hybrid.planning import planner as current

    with tempfile.TemporaryDirectory(prefix="hybrid-veil500-search-") as folder:
        os.environ["HYBRID_CACHE_DIR"] = str(Path(folder) / "cache")
        if compiled:
            old, current = current, _CompiledCore(heuristic)
        else:
            old = baseline_planner(revision, Path(folder))
        cached_load, replay, searches = import_rooms(corpus, Path(folder))
        chosen = [
            ((room, goal), objective)
            for (room, goal), objective in sorted(searches.items())
            if (rooms is None or room in rooms)
            and goal[0].bit_count() + goal[1].bit_count() >= min_goal_atoms
        ][:only]
        rows = []
        for (room, goal), objective in tqdm(
            chosen, desc="searches", unit="search", disable=not sys.stderr.isatty()
        ):
            task = with_goal(replay.tasks[room], *goal)
            row = {
                "objective": objective,
                "room": room,
                "goal_atoms": goal[0].bit_count() + goal[1].bit_count(),
            }
            for name, module in (("baseline", old), ("current", current)):
                began = time.process_time()
                result = module.astar(task, module.Limits(nodes=None, seconds=limit))
                seconds = time.process_time() - began + cached_load[room]
                row[name] = {
                    "optimal": result.optimal,
                    "length": result.length,
                    "expanded": result.expanded,
                    "generated": result.generated,
                    "evaluations": result.stats.get("evaluations"),
                    "cpu_seconds": round(seconds, 4),
                }
            old_row, new_row = row["baseline"], row["current"]
            if old_row["optimal"] and new_row["optimal"] and old_row["length"] != new_row["length"]:
                raise SystemExit(f"{room} {objective}: optimal lengths differ: {row}")
            rows.append(row)

    def summary(name: str) -> dict:
        solved = [r[name] for r in rows if r[name]["optimal"]]
        return {
            "optimal": len(solved),
            "optimal_under_1s": sum(1 for r in solved if r["cpu_seconds"] < 1.0),
            "median_cpu_s_solved": round(median(r["cpu_seconds"] for r in solved), 3) if solved else None,
            "slowest_cpu_s_solved": round(max(r["cpu_seconds"] for r in solved), 3) if solved else None,
            "cpu_seconds_all": round(sum(r[name]["cpu_seconds"] for r in rows), 1),
        }

    both = [r for r in rows if r["baseline"]["optimal"] and r["current"]["optimal"]]
    ratios = {
        key: round(sum(r["baseline"][key] for r in both) / max(1, sum(r["current"][key] for r in both)), 2)
        for key in ("cpu_seconds", "expanded", "generated", "evaluations")
    }
    slow = [
        {
            "objective": r["objective"],
            "room": r["room"],
            **{name: (r[name]["cpu_seconds"], r[name]["optimal"]) for name in ("baseline", "current")},
        }
        for r in rows
        if max(r["baseline"]["cpu_seconds"], r["current"]["cpu_seconds"]) >= 1.0
    ]
    command = (
        f"python -m bench.bench_veil500_search --limit {limit:g}"
        + (" --compiled" if compiled else f" --baseline {revision}")
        + (f" --rooms {','.join(sorted(rooms))}" if rooms else "")
        + (f" --min-goal-atoms {min_goal_atoms}" if min_goal_atoms else "")
        + (f" --heuristic {heuristic}" if heuristic else "")
    )
    return {
        "benchmark": "veil500_compiled" if compiled else "veil500_search",
        "date": time.strftime("%Y-%m-%d"),
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "command": command,
        "baseline_revision": "the working tree's Python A*" if compiled else revision,
        **({"jit_or_cache_load_seconds": round(current.jit_seconds, 2)} if compiled else {}),
        "over_1s": slow,
        "limit_s": limit,
        "searches": len(rows),
        "cached_load_ms_median": round(1000 * median(cached_load.values()), 2),
        "baseline": summary("baseline"),
        "current": summary("current"),
        "solved_by_both": len(both),
        "baseline_over_current_on_both": ratios,
        "rows": rows,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--corpus")
    parser.add_argument("--baseline", default=BASELINE, help="git revision of the planner to compare with")
    parser.add_argument("--limit", type=float, default=3.0, help="seconds per search")
    parser.add_argument("--only", type=int, help="the first N searches only")
    parser.add_argument(
        "--compiled", action="store_true", help="the Python A* against the compiled core (not --baseline)"
    )
    parser.add_argument("--rooms", help="comma-separated rooms only (kitchen1,kitchen6)")
    parser.add_argument("--min-goal-atoms", type=int, default=0, help="goals of at least N atoms only")
    parser.add_argument(
        "--heuristic",
        help="--compiled: the compiled core's A* heuristic (default lmcut; written to veil500_compiled_NAME.json)",
    )
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    if args.heuristic and not args.compiled:
        parser.error("--heuristic is for --compiled (the compiled core's heuristic)")
    compiled_name = f"veil500_compiled_{args.heuristic}.json" if args.heuristic else "veil500_compiled.json"
    args.out = args.out or (RESULTS.with_name(compiled_name) if args.compiled else RESULTS)
    corpus = veil500_folder(args.corpus)
    if not (corpus / "data.xml").is_file():
        print(f"no VEIL-500 corpus at {corpus} (give --corpus or ${ENVIRONMENT_VARIABLE})", file=sys.stderr)
        return 3
    rooms = set(args.rooms.split(",")) if args.rooms else None
    report = measure(
        corpus,
        args.baseline,
        args.limit,
        args.only,
        args.compiled,
        rooms,
        args.min_goal_atoms,
        args.heuristic,
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps({k: v for k, v in report.items() if k != "rows"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
