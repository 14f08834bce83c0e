"""Benchmark scale: grounding, memory, the simulator and A* with LM-cut on generated blocksworld and
gripper of growing size, against pyperplan, Fast Downward and pymimir.

    .venv/bin/python -m bench.bench_scale [--quick] [--limit SECONDS] [--no-docs]

* grounding: hybrid's ``ground`` on an already read lifted model, pyperplan's ``grounding.ground``
  on its parsed problem, pymimir's grounded ``Problem`` (parsing included: it has no separate
  step); the least CPU time of three runs each, in this process.
* memory: ``memory_footprint(task)`` and ``simulator_of(task).memory_footprint()``, and for pddlgym's
  footwear (when pddlgym is installed) the peak resident memory of a fresh process that loads it
  and builds the simulator.
* simulator: microseconds per state of ``applicable_mask`` (one Python int at a time) and of
  ``applicable_batch`` (256 states as one numpy array), the least CPU time of seven runs.
* search: A* with LM-cut: hybrid (``astar``, its relevance projection and stubborn sets
  included; its default incremental LM-cut, and ``lmcut-plain``, every state from scratch), pyperplan (``astar`` + ``lmcut``, after its grounding), Fast Downward
  (``astar(lmcut())``, its own "Search time" line), and pymimir's eager A* with its hmax heuristic
  (pymimir has no LM-cut) and its breadth-first search. Each call runs in a child process
  killed at the limit; a planner that misses the limit on a size is not run on larger ones.

Writes bench/results/scale.json and the "scale" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import ROOT, best_of, provenance

os.environ.setdefault("HYBRID_CACHE_DIR", "off")


from bench.common import quiet_stdout
from hybrid.testing.generators import write_problem

GROUND_SIZES = {"blocksworld": [10, 20, 40, 60, 80, 100], "gripper": [10, 50, 100, 200, 400]}
SIM_SIZES = {"blocksworld": [4, 10, 20, 40, 60, 100], "gripper": [10, 40, 100, 400]}
SEARCH_SIZES = {"blocksworld": list(range(4, 21, 2)), "gripper": list(range(4, 41, 4))}
QUICK = {
    "ground": {"blocksworld": [10, 20], "gripper": [10, 50]},
    "sim": {"blocksworld": [4, 20], "gripper": [10]},
    "search": {"blocksworld": [4, 6], "gripper": [4, 8]},
}
TARGETS = {"ground_vs_pyperplan_at_60_blocks": 2.0, "footwear_peak_mb": 1024}
FAST_DOWNWARD = None


# -- grounding and memory ---------------------------------------------------------------------


def measure_grounding(family: str, n: int, folder: Path) -> dict:
    from hybrid.model.ground import ground
    from hybrid.model.parse import parse_files
    from hybrid.model.task import memory_footprint

    domain, problem = write_problem(folder, family, n)
    lifted = parse_files(domain, problem).lifted
    task = ground(lifted)
    row = {
        "atoms": len(task.atoms),
        "operators": len(task.operators),
        "hybrid_ms": 1000 * best_of(lambda: ground(lifted), 3),
        "task_mb": memory_footprint(task) / 1e6,
    }
    from pyperplan import grounding
    from pyperplan.pddl.parser import Parser

    parser = Parser(str(domain), str(problem))
    pyperplan_problem = parser.parse_problem(parser.parse_domain())
    pyperplan_task = grounding.ground(pyperplan_problem)
    row["pyperplan_ms"] = 1000 * best_of(lambda: grounding.ground(pyperplan_problem), 3)
    row["pyperplan_operators"] = len(pyperplan_task.operators)
    row["hybrid_vs_pyperplan"] = row["hybrid_ms"] / row["pyperplan_ms"]
    try:
        import pymimir

        with quiet_stdout():
            row["pymimir_ms"] = 1000 * best_of(
                lambda: pymimir.Problem(pymimir.Domain(str(domain)), str(problem), mode="grounded"), 3
            )
    except ImportError:
        row["pymimir_ms"] = None
    return row


FOOTWEAR_SCRIPT = """
import json, resource, sys, time
from hybrid.model import load_task
from hybrid.model.task import memory_footprint
from hybrid.sim import simulator_of
start = time.perf_counter()
task = load_task(sys.argv[1], sys.argv[2], use_cache=False)
loaded = time.perf_counter() - start
sim = simulator_of(task)
print(json.dumps({"atoms": len(task.atoms), "operators": len(task.operators), "load_s": loaded,
                  "task_mb": memory_footprint(task) / 1e6, "simulator_mb": sim.memory_footprint() / 1e6,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def measure_footwear() -> dict:
    try:
        import pddlgym
    except ImportError:
        return {"status": "pddlgym not installed"}
    folder = Path(pddlgym.__file__).parent / "pddl"
    domain, problem = folder / "footwear.pddl", folder / "footwear" / "problem0.pddl"
    if not problem.is_file():
        return {"status": "no footwear problem0 in this pddlgym"}
    out = subprocess.run(
        [sys.executable, "-c", FOOTWEAR_SCRIPT, str(domain), str(problem)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=dict(os.environ, HYBRID_CACHE_DIR="off"),
        check=True,
    )
    return {
        "status": "loaded",
        "problem": "footwear/problem0",
        **json.loads(out.stdout.strip().splitlines()[-1]),
    }


# -- simulator --------------------------------------------------------------------------------


def measure_simulator(family: str, n: int, folder: Path) -> dict:
    import random

    from hybrid.model import load_task
    from hybrid.model.encode import pack_states
    from hybrid.model.task import memory_footprint
    from hybrid.sim import Simulator

    task = load_task(*write_problem(folder, family, n), use_cache=False)
    start = time.perf_counter()
    sim = Simulator(task)
    build = time.perf_counter() - start
    states = sim.random_walk(random.Random(0), 255)
    while len(states) < 256:
        states += states
    states = states[:256]
    packed = pack_states(states, sim.n_words)
    one = best_of(lambda: [sim.applicable_mask(s) for s in states], 7) / len(states)
    batch = best_of(lambda: sim.applicable_batch(packed), 7) / len(states)
    return {
        "atoms": len(task.atoms),
        "operators": len(task.operators),
        "byte_tables": sim._tables is not None,
        "build_ms": 1000 * build,
        "task_mb": memory_footprint(task) / 1e6,
        "simulator_mb": sim.memory_footprint() / 1e6,
        "one_state_us": 1e6 * one,
        "batch_us_per_state": 1e6 * batch,
        "batch_speedup": one / batch,
    }


# -- search (each call in a child process) ----------------------------------------------------


def worker(planner: str, domain: str, problem: str, limit: float) -> dict:
    """One search, run in this (child) process; prints nothing but the JSON result."""
    if planner in ("hybrid", "hybrid-lmcut-plain"):
        from hybrid.model import load_task
        from hybrid.planning.planner import Limits, astar
        from hybrid.sim import Simulator  # noqa: F401  (numpy's import is not search time)

        task = load_task(domain, problem, use_cache=False)
        heuristic = "lmcut-plain" if planner == "hybrid-lmcut-plain" else "lmcut"
        result = astar(task, Limits(seconds=limit), heuristic=heuristic)
        return {
            "status": result.status.value,
            "length": result.length,
            "search_s": result.seconds,
            "expanded": result.expanded,
        }
    if planner == "pyperplan":
        import logging

        from pyperplan import grounding
        from pyperplan.heuristics.lm_cut import LmCutHeuristic
        from pyperplan.pddl.parser import Parser
        from pyperplan.search import astar_search

        logging.disable(logging.CRITICAL)
        parser = Parser(domain, problem)
        task = grounding.ground(parser.parse_problem(parser.parse_domain()))
        start = time.perf_counter()
        plan = astar_search(task, LmCutHeuristic(task))
        return {
            "status": "solved" if plan is not None else "unsolvable",
            "length": len(plan) if plan is not None else None,
            "search_s": time.perf_counter() - start,
        }
    if planner in ("pymimir-astar-hmax", "pymimir-bfs"):
        import pymimir

        with quiet_stdout():
            task = pymimir.Problem(pymimir.Domain(domain), problem, mode="grounded")
            start = time.perf_counter()
            if planner == "pymimir-bfs":
                result = pymimir.brfs(task, task.get_initial_state(), max_time_seconds=limit)
            else:
                heuristic = pymimir.MaxHeuristic(task)
                result = pymimir.astar_eager(
                    task, task.get_initial_state(), heuristic, max_time_seconds=limit
                )
            seconds = time.perf_counter() - start
        solved = result.status == "solved"
        return {
            "status": "solved" if solved else str(result.status),
            "length": len(result.solution) if solved else None,
            "search_s": seconds,
        }
    if planner == "fd":
        driver = fast_downward()
        with tempfile.TemporaryDirectory() as folder:
            out = subprocess.run(
                [sys.executable, driver, domain, problem, "--search", "astar(lmcut())"],
                capture_output=True,
                text=True,
                cwd=folder,
            )
        search = re.findall(r"Search time: ([0-9.]+)s", out.stdout)
        length = re.findall(r"Plan length: (\d+) step", out.stdout)
        total = re.findall(r"Total time: ([0-9.]+)s", out.stdout)
        expanded = re.findall(r"Expanded (\d+) state", out.stdout)
        return {
            "status": "solved" if length else "failed",
            "length": int(length[-1]) if length else None,
            "search_s": float(search[-1]) if search else None,
            "total_s": float(total[-1]) if total else None,
            "expanded": int(expanded[-1]) if expanded else None,
        }
    raise ValueError(planner)


def fast_downward() -> str:
    import up_fast_downward

    return str(Path(up_fast_downward.__file__).parent / "downward" / "fast-downward.py")


PLANNERS = ["hybrid", "hybrid-lmcut-plain", "pyperplan", "fd", "pymimir-astar-hmax", "pymimir-bfs"]


def run_search(planner: str, domain: Path, problem: Path, limit: float) -> dict:
    command = [sys.executable, __file__, "--worker", planner, str(domain), str(problem), str(limit)]
    start = time.perf_counter()
    try:
        out = subprocess.run(command, capture_output=True, text=True, timeout=limit + 10, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"status": "limit", "wall_s": time.perf_counter() - start}
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    if out.returncode != 0 or not lines:
        return {"status": "error", "message": (out.stderr or out.stdout)[-300:]}
    result = json.loads(lines[-1])
    result["wall_s"] = time.perf_counter() - start
    if result.get("search_s") is not None and result["search_s"] > limit:
        result["status"] = "limit"
    return result


def measure_search(sizes: dict, limit: float, folder: Path) -> dict:
    rows: dict[str, dict] = {}
    for family, family_sizes in sizes.items():
        given_up: set[str] = set()
        for n in family_sizes:
            domain, problem = write_problem(folder, family, n)
            row = {}
            for planner in PLANNERS:
                if planner in given_up:
                    row[planner] = {"status": "skipped (missed the limit on a smaller size)"}
                    continue
                row[planner] = run_search(planner, domain, problem, limit)
                if row[planner]["status"] != "solved":
                    given_up.add(planner)
            lengths = {r["length"] for r in row.values() if r.get("status") == "solved"}
            row["lengths_agree"] = len(lengths) <= 1
            rows[f"{family}-{n}"] = row
            print(f"search {family}-{n}: " + json.dumps(row), file=sys.stderr, flush=True)
    return rows


# -- report -----------------------------------------------------------------------------------


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--limit", type=float, default=60.0, help="seconds per search call")
    parser.add_argument("--out", type=Path, default=ROOT / "bench/results/scale.json")
    parser.add_argument("--no-docs", action="store_true")
    parser.add_argument("--only", choices=["ground", "sim", "search", "footwear"], action="append")
    args = parser.parse_args(argv)
    sections = args.only or ["ground", "footwear", "sim", "search"]
    folder = Path(tempfile.mkdtemp(prefix="hybrid-scale-"))
    report = {
        "benchmark": "scale",
        **provenance(),
        "quick": args.quick,
        "search_limit_s": args.limit,
        "targets": TARGETS,
    }
    if args.out.is_file() and args.only:  # refresh some sections, keep the others
        report = {**json.loads(args.out.read_text()), **{k: report[k] for k in ("date", "quick")}}
    if "ground" in sections:
        sizes = QUICK["ground"] if args.quick else GROUND_SIZES
        report["grounding"] = {
            f"{family}-{n}": measure_grounding(family, n, folder / "ground")
            for family in sizes
            for n in sizes[family]
        }
        for name, row in report["grounding"].items():
            print(f"ground {name}: " + json.dumps(row), file=sys.stderr, flush=True)
    if "footwear" in sections:
        report["footwear"] = measure_footwear()
        print("footwear: " + json.dumps(report["footwear"]), file=sys.stderr, flush=True)
    if "sim" in sections:
        sizes = QUICK["sim"] if args.quick else SIM_SIZES
        report["simulator"] = {
            f"{family}-{n}": measure_simulator(family, n, folder / "sim")
            for family in sizes
            for n in sizes[family]
        }
        for name, row in report["simulator"].items():
            print(f"sim {name}: " + json.dumps(row), file=sys.stderr, flush=True)
    if "search" in sections:
        sizes = QUICK["search"] if args.quick else SEARCH_SIZES
        report["search"] = measure_search(sizes, args.limit, folder / "search")
    report["checks"] = checks(report)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    table = markdown(report)
    print(table)
    if not args.no_docs and not args.quick:
        from bench.common import write_docs

        write_docs(table, "scale")
    return 0


def checks(report: dict) -> dict:
    out = {}
    ground = report.get("grounding", {}).get("blocksworld-60")
    if ground:
        out["ground_within_2x_pyperplan_at_60_blocks"] = (
            ground["hybrid_vs_pyperplan"] <= TARGETS["ground_vs_pyperplan_at_60_blocks"]
        )
    footwear = report.get("footwear", {})
    if "peak_mb" in footwear:
        out["footwear_under_1_gb"] = footwear["peak_mb"] < TARGETS["footwear_peak_mb"]
    sims = report.get("simulator", {})
    if sims:
        out["batch_at_least_as_fast_per_state_everywhere"] = all(
            r["batch_speedup"] >= 1 for r in sims.values()
        )
    search = report.get("search", {})
    if search:
        out["search_lengths_agree"] = all(r["lengths_agree"] for r in search.values())
    return out


def markdown(report: dict) -> str:
    def num(value, digits=1):
        return "–" if value is None else f"{value:.{digits}f}"

    def search_cell(entry):
        if entry.get("status") != "solved":
            return entry.get("status", "–").split(" ")[0]
        return num(entry.get("search_s"), 2)

    lines = [
        f"Run {report['date']}, Python {report['python']}, {report['machine']} (shared with other work, so "
        "single figures are noisy); `python -m bench.bench_scale`; raw figures in `bench/results/scale.json`.",
        "",
        "Grounding (CPU milliseconds, best of 3; pymimir includes its parsing) and the task's memory:",
        "",
        "| task | atoms | operators | hybrid ground | pyperplan ground | hybrid ÷ pyperplan | pymimir load | task MB |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in report.get("grounding", {}).items():
        lines.append(
            f"| {name} | {r['atoms']} | {r['operators']} | {num(r['hybrid_ms'])} | {num(r['pyperplan_ms'])} | "
            f"{num(r['hybrid_vs_pyperplan'], 2)}x | {num(r['pymimir_ms'])} | {num(r['task_mb'])} |"
        )
    footwear = report.get("footwear", {})
    if "peak_mb" in footwear:
        lines += [
            "",
            f"pddlgym's {footwear['problem']}: {footwear['atoms']} atoms, {footwear['operators']} operators, "
            f"loaded in {footwear['load_s']:.1f} s; task {footwear['task_mb']:.0f} MB, simulator "
            f"{footwear['simulator_mb']:.0f} MB, peak resident memory of the process {footwear['peak_mb']:.0f} MB.",
        ]
    lines += [
        "",
        "Simulator: CPU microseconds per state, one Python int at a time against a batch of 256 (numpy); "
        "memory in MB:",
        "",
        "| task | atoms | operators | byte tables | one state | batch | batch speed-up | task MB | simulator MB |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in report.get("simulator", {}).items():
        lines.append(
            f"| {name} | {r['atoms']} | {r['operators']} | {'yes' if r['byte_tables'] else 'no'} | "
            f"{num(r['one_state_us'])} | {num(r['batch_us_per_state'])} | {num(r['batch_speedup'])}x | "
            f"{num(r['task_mb'])} | {num(r['simulator_mb'])} |"
        )

    def ratio(r, other):
        mine, theirs = r.get("hybrid", {}), r.get(other, {})
        if mine.get("status") != "solved" or theirs.get("status") != "solved":
            return "–"
        if not theirs.get("search_s"):
            return "–"
        return f"{mine['search_s'] / theirs['search_s']:.2g}x"

    lines += [
        "",
        f"A* with LM-cut, search seconds (limit {report['search_limit_s']:.0f} s per call; hybrid with its "
        "incremental LM-cut, A*'s default, and with `lmcut-plain`, every state from scratch; pymimir has no "
        "LM-cut: its A* runs with hmax, and its breadth-first search is shown too; ratios are hybrid's "
        "default against the other's search time):",
        "",
        "| task | optimum | hybrid A* | expanded | hybrid lmcut-plain | pyperplan A* | Fast Downward A* | "
        "FD expanded | hybrid ÷ FD | hybrid ÷ pyperplan | pymimir A*(hmax) | pymimir bfs |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in report.get("search", {}).items():
        lengths = {e["length"] for k, e in r.items() if isinstance(e, dict) and e.get("status") == "solved"}
        optimum = next(iter(lengths)) if len(lengths) == 1 else ("disagree" if lengths else "?")
        plain = r.get("hybrid-lmcut-plain", {"status": "not run"})
        lines.append(
            f"| {name} | {optimum} | {search_cell(r['hybrid'])} | {r['hybrid'].get('expanded') or '–'} | "
            f"{search_cell(plain)} | {search_cell(r['pyperplan'])} | {search_cell(r['fd'])} | "
            f"{r['fd'].get('expanded') or '–'} | {ratio(r, 'fd')} | {ratio(r, 'pyperplan')} | "
            f"{search_cell(r['pymimir-astar-hmax'])} | {search_cell(r['pymimir-bfs'])} |"
        )
    lines += [
        "",
        "Checks: "
        + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in report.get("checks", {}).items())
        + ".",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        planner, domain, problem, limit = sys.argv[2], sys.argv[3], sys.argv[4], float(sys.argv[5])
        print(json.dumps(worker(planner, domain, problem, limit)))
        sys.exit(0)
    sys.exit(main())
