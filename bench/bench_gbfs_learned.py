"""The learned value as a search heuristic (issue 25, item 5): ``gbfs-learned`` against LM-cut A*.

For each size, ``--count`` blocksworld problems from ``hybrid generate``'s seeded generator; on each,
in one process run and one after the other, hybrid's greedy best-first search guided by a general
policy's V (:func:`hybrid.general.search.gbfs_learned`) and hybrid's A* with LM-cut (the registry's
``astar``), each within ``--limit`` CPU seconds (``Limits(cpu_time=True)``, as Fast Downward's
driver limits its search). Recorded per problem and planner: status, expansions, plan cost, CPU
seconds. The target: fewer expansions than A* on every problem of 12 blocks and more, and 30
blocks and more solved within 60 s.

    python -m bench.bench_gbfs_learned --model RUNDIR [--sizes 12,15,20,30] [--count 5] [--limit 60]

Rows go to bench/results/gbfs-learned.json as they come (a second run with the same model and limit
resumes; another model at the same limit keeps A*'s rows, which read no model; another limit
starts afresh); the table goes to docs/general.md between its markers (``--docs-only`` writes it again
from the JSON).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from bench.common import RESULTS, ROOT, cpu_description, write_docs

OUT = RESULTS / "gbfs-learned.json"
DOCS = ROOT / "docs" / "general.md"
SECTION = "gbfs-learned"


def _row(planner: str, result, cpu_s: float) -> dict:
    return {
        "planner": planner,
        "status": result.status.name.lower(),
        "expanded": result.expanded,
        "cost": None if result.plan is None else result.cost,
        "cpu_s": round(cpu_s, 2),
    }


def measure(
    model: Path, sizes: list[int], count: int, seed: int, limit_s: float, rows: list[dict]
) -> list[dict]:
    """Run both planners on every problem not in ``rows`` yet; each row saved as it comes."""
    from tqdm import tqdm

    from hybrid.general import GeneralPolicy, gbfs_learned
    from hybrid.general.generators import domain_file, write_problems
    from hybrid.model import load_task
    from hybrid.planning.planner import Limits, execute
    from hybrid.registry import plan

    policy = GeneralPolicy.load(model)
    domain = domain_file("blocksworld")
    done = {(r["problem"], r["planner"]) for r in rows}
    limits = Limits(nodes=None, seconds=limit_s, cpu_time=True)
    with tempfile.TemporaryDirectory() as folder:
        paths = [
            path
            for size in sizes
            for path in write_problems("blocksworld", size, count, seed + size, Path(folder) / str(size))
        ]
        for path in tqdm(paths, desc="problems", unit="problem"):
            task = load_task(domain, path)
            for planner in ("gbfs-learned", "astar"):
                if (path.stem, planner) in done:
                    continue
                began = time.process_time()
                if planner == "gbfs-learned":
                    result = gbfs_learned(task, limits, model=policy)
                else:
                    result = plan(task, "astar", limits)
                row = {
                    "problem": path.stem,
                    "blocks": len(task.objects),
                    **_row(planner, result, time.process_time() - began),
                }
                if result.plan is not None:  # every plan is replayed on the task
                    row["replays"] = bool(task.goal_reached(execute(task, result.plan)[-1]))
                rows.append(row)
                _save(model, limit_s, rows)
    return rows


def resumed_rows(before: dict, model: str, limit_s: float) -> list[dict]:
    """The rows of an earlier run that this one keeps: all of them for the same model and limit;
    for another model at the same limit, A*'s (it reads no model); none for another limit."""
    if before.get("limit_cpu_s") != limit_s:
        return []
    rows = before.get("rows", [])
    return rows if before.get("model") == model else [r for r in rows if r["planner"] == "astar"]


def _save(model: Path, limit_s: float, rows: list[dict]) -> None:
    OUT.parent.mkdir(parents=True, exist_ok=True)
    data = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": cpu_description(),
        "model": model.name,
        "limit_cpu_s": limit_s,
        "rows": rows,
    }
    OUT.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")


def table(data: dict) -> str:
    """The docs table: per size, each planner's problems solved, median expansions, and the
    problems where gbfs-learned expanded fewer states than A*."""
    rows = data["rows"]
    by = {(r["problem"], r["planner"]): r for r in rows}
    sizes = sorted({r["blocks"] for r in rows})
    lines = [
        f"Measured {data['date']} on {data['machine']}, limit {data['limit_cpu_s']:g} s of CPU per planner "
        f"and problem: `python -m bench.bench_gbfs_learned --model RUNDIR` (RUNDIR: `{data['model']}`, raw "
        "figures in `bench/results/gbfs-learned.json`).",
        "",
        "| blocks | problems | gbfs-learned solved | its expansions (median, max) | its CPU s (max) "
        "| A* LM-cut solved | A*'s expansions (median, solved) | gbfs-learned solved with fewer expansions or A* unsolved |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def median(values: list[int]) -> str:
        return f"{statistics.median(values):g}" if values else "-"

    for size in sizes:
        problems = sorted({r["problem"] for r in rows if r["blocks"] == size})
        gbfs = [by[p, "gbfs-learned"] for p in problems if (p, "gbfs-learned") in by]
        astar = [by[p, "astar"] for p in problems if (p, "astar") in by]
        solved_g = [r for r in gbfs if r["status"] == "solved"]
        solved_a = [r for r in astar if r["status"] == "solved"]
        # fewer: gbfs solved with fewer expansions than A* (an A* stopped at the limit, which does
        # not say how many it expanded, counts as more)
        fewer = sum(
            1
            for p in problems
            if (p, "astar") in by
            and (p, "gbfs-learned") in by
            and by[p, "gbfs-learned"]["status"] == "solved"
            and (
                by[p, "astar"]["status"] != "solved"
                or by[p, "gbfs-learned"]["expanded"] < by[p, "astar"]["expanded"]
            )
        )
        expansions = [r["expanded"] for r in solved_g]
        lines.append(
            f"| {size} | {len(problems)} | {len(solved_g)} | {median(expansions)}, {max(expansions, default='-')} "
            f"| {max((r['cpu_s'] for r in solved_g), default='-')} | {len(solved_a)} "
            f"| {median([r['expanded'] for r in solved_a])} | {fewer} of {len(problems)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--model", type=Path, help="a general policy's run folder (hybrid train --policy relational)"
    )
    parser.add_argument("--sizes", default="12,15,20,30", help="blocks per problem, comma-separated")
    parser.add_argument("--count", type=int, default=5, help="problems per size")
    parser.add_argument("--seed", type=int, default=300, help="the generator's seed is this plus the size")
    parser.add_argument("--limit", type=float, default=60.0, help="CPU seconds per planner and problem")
    parser.add_argument("--docs-only", action="store_true", help="write the table from the JSON, run nothing")
    args = parser.parse_args(argv)
    if not args.docs_only:
        if args.model is None:
            parser.error("--model RUNDIR is needed unless --docs-only")
        rows = resumed_rows(json.loads(OUT.read_text()) if OUT.is_file() else {}, args.model.name, args.limit)
        measure(args.model, [int(s) for s in args.sizes.split(",")], args.count, args.seed, args.limit, rows)
    write_docs(table(json.loads(OUT.read_text())), SECTION, DOCS)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
