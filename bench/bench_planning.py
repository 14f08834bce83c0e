"""Benchmark optimal planning: hybrid's BFS and A* against pyperplan (BFS, A* with LM-cut) and
Fast Downward (A* with LM-cut, or hmax with conditional effects), side by side in one process.

    .venv/bin/python -m bench.bench_planning [--quick]
    nice -n 10 .venv/bin/python -m bench.bench_planning --search [--rounds 3]
    nice -n 10 .venv/bin/python -m bench.bench_planning --switch-off
    nice -n 10 .venv/bin/python -m bench.bench_planning --before DIR [--rounds 5]   # DIR: earlier code
    nice -n 10 .venv/bin/python -m bench.bench_planning --task-planner [--steps 40] [--seed 0] [--veil500]
    nice -n 10 .venv/bin/python -m bench.bench_planning --veil500-hardest [--add-heuristic lmcut-facts]

Every planner solves the same task (same files; the baselines through unified-planning). Times are
medians of repeats of the planner call on an already parsed model; hybrid's grounding time is shown
beside its search so the comparison with pyperplan, which grounds inside its call, can include it.
Writes bench/results/planning.json and the "planning" table of docs/benchmarks.md.

``--search``: A* with LM-cut at blocks-12 and gripper-8 (hybrid.testing.generators, as bench_scale
writes them), two IPC cases and, from the optimal track, :data:`SEARCH_IPC_OPT` (compiled core and
Fast Downward only), interleaved round by round in this process: hybrid's A* with the
compiled core (hybrid.planning.compiled; strong stubborn sets until the switch-off rule of
hybrid.planning.pruning stops them, no dominance or orbit search), the core with the sets never
stopped (as it ran before the rule; the same search where the rule keeps them), the same
algorithm in Python with its reductions off (the reference), the Python A* as it runs by default
(its reductions on), and Fast Downward's ``astar(lmcut())`` (its "Search time" line, and the CPU of
its whole run, translator included). hybrid's figures are CPU seconds of the search call (the
machine is shared); the median over the rounds. Writes bench/results/planning_search.json and the
"planning-search" section of docs/benchmarks.md.

``--before DIR``: the compiled A* alone at blocks-12 and gripper-8, under a checkout of earlier
code in DIR and under this code, a fresh process each in turn (a change to the core's kernels
measured: the same expansions, the CPU ratio); writes bench/results/planning_before_after.json.

``--task-planner``: the compiled A* from every state of a seeded random walk on each kitchen
problem (with ``--veil500`` also on one VEIL-500 room search per objective), ``run_astar`` per start against one ``TaskPlanner`` per problem (its set-up built once),
start by start in turn; writes bench/results/planning_task_planner.json and the
"planning-task-planner" section of docs/planning.md.

``--veil500-hardest``: the VEIL-500 searches the compiled A* does not settle within 3,000
expansions, profiled (the initial state's LM-cut against the cost gbfs finds, the f-layer reached
after 300 to 10,000 expansions, the Python A* with orbit search beside it; then each searched to its
end, h+ of its initial state, and Fast Downward's optimal configurations on the same files;
``--add-heuristic NAME`` adds the compiled A* with another heuristic to the committed report); writes
bench/results/planning_veil500_hardest.json and the "planning-veil500-hardest" section of
docs/planning.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from bench.common import (
    BENCHMARKS_PAGE,
    ROOT,
    before_and_after,
    provenance,
    run_line,
    subprocess_lines,
    timed,
    write_docs,
)

os.environ.setdefault("HYBRID_CACHE_DIR", tempfile.mkdtemp(prefix="hybrid-bench-cache-"))

from baselines import BASELINES
from hybrid.model.ground import ground
from hybrid.model.parse import parse_files
from hybrid.planning.planner import Limits, Status, astar, bfs

IPC = ROOT.parent / "shared" / "data" / "ipc"
KITCHEN = ["boil-water", "make-ramen", "make-affogato", "clean-kitchen", "make-breakfast"]
TARGETS = {"kitchen_ms": 50, "vs_pyperplan": 5.0, "vs_fast_downward": 1.0}


def repeated(run, repeats):
    """``run()`` ``repeats`` times: its last result and the median of its results' ``seconds``."""
    results = [run() for _ in range(repeats)]
    return results[-1], statistics.median(r.seconds for r in results)


def cases():
    out = []
    for name in KITCHEN:
        out.append(
            (
                f"kitchen/{name}",
                ROOT / "domains/kitchen/domain.pddl",
                ROOT / f"domains/kitchen/problems/{name}.pddl",
                None,
            )
        )
    table = IPC / "cases.tsv"
    if table.is_file():
        with open(table) as handle:
            for row in csv.DictReader(handle, delimiter="\t"):
                out.append(
                    (
                        f"ipc/{row['id']}",
                        IPC / row["domain"],
                        IPC / row["problem"],
                        int(row["optimal_length"]),
                    )
                )
    else:
        print(f"note: {IPC} not found; kitchen problems only", file=sys.stderr)
    return out


def measure(domain: Path, problem: Path, known: int | None, repeats: int, limits: Limits) -> dict:
    parsed = parse_files(domain, problem)
    start = time.perf_counter()
    task = ground(parsed.lifted)
    object.__setattr__(task, "source", {"domain": str(domain), "problem": str(problem)})
    ground_seconds = time.perf_counter() - start
    strips = not any(op.conditional for op in task.operators) and all(
        len(op.preconditions) == 1 and not op.preconditions[0][1] for op in task.operators
    )
    row = {
        "atoms": len(task.atoms),
        "operators": len(task.operators),
        "known_optimum": known,
        "ground_ms": 1000 * ground_seconds,
        "strips": strips,
    }
    for label, search in (("bfs", bfs), ("astar", astar)):
        result, seconds = repeated(lambda search=search: search(task, limits), repeats)
        row[label] = {
            "status": result.status.value,
            "length": result.length,
            "optimal": result.optimal,
            "ms": 1000 * seconds,
            "expanded": result.expanded,
            "planner": result.planner,
        }
    for label in ("pyperplan", "pyperplan-astar", "fd"):
        baseline = BASELINES[label]
        first = baseline(task, limits, parsed=parsed)
        seconds = first.seconds
        if first.status is Status.SOLVED and first.seconds < 1.0 and repeats > 1:
            _, seconds = repeated(lambda baseline=baseline: baseline(task, limits, parsed=parsed), repeats)
        row[label] = {
            "status": first.status.value,
            "length": first.length,
            "optimal": first.optimal,
            "ms": 1000 * seconds,
            "planner": first.planner,
            "message": first.message[:160],
        }
    ours = [row[k]["ms"] for k in ("bfs", "astar") if row[k]["status"] == "solved"]
    row["hybrid_best_ms"] = min(ours) if ours else None
    if row["pyperplan"]["status"] == "solved" and row["bfs"]["status"] == "solved":
        row["bfs_vs_pyperplan_bfs"] = row["pyperplan"]["ms"] / row["bfs"]["ms"]
        row["bfs_plus_ground_vs_pyperplan_bfs"] = row["pyperplan"]["ms"] / (
            row["bfs"]["ms"] + row["ground_ms"]
        )
    if row["pyperplan-astar"]["status"] == "solved" and row["astar"]["status"] == "solved":
        row["astar_vs_pyperplan_astar"] = row["pyperplan-astar"]["ms"] / row["astar"]["ms"]
    if row["fd"]["status"] == "solved" and ours:
        row["best_vs_fast_downward"] = row["fd"]["ms"] / row["hybrid_best_ms"]
        row["astar_vs_fast_downward"] = row["fd"]["ms"] / row["astar"]["ms"]
    lengths = {
        row[k]["length"]
        for k in ("bfs", "astar", "pyperplan", "pyperplan-astar", "fd")
        if row[k]["status"] == "solved"
    }
    row["lengths_agree"] = len(lengths) == 1 and (known is None or lengths == {known})
    print(json.dumps({k: v for k, v in row.items() if not isinstance(v, dict)}), file=sys.stderr, flush=True)
    return row


SEARCH_CASES = (("blocksworld", 12), ("gripper", 8))
SEARCH_TARGET = 2.0  # issue 24: A* search time within 2x Fast Downward's at blocks-12 and gripper-8


SEARCH_IPC_OPT = ("openstacks-opt11-strips/p02", "psr-large/p03-s53-n4-l3-f30")  # compiled and FD only
"""IPC optimal-track cases beyond the Python A*'s reach in a round (openstacks p02: 80,000-190,000
expansions, the cost per node; psr-large p03: derived predicates in the core), read from
../shared/data/ipc-opt when it is there."""


def _search_tasks(folder: Path) -> list[tuple[str, Path, Path, bool]]:
    """(name, domain, problem, whether the Python A* runs it too) of every search case."""
    from bench.bench_ipc import IPC_OPT, read_cases
    from hybrid.testing.generators import write_problem

    out = []
    for family, n in SEARCH_CASES:
        domain, problem = write_problem(folder, family, n)
        out.append((f"{family}-{n}", domain, problem, True))
    for name in ("blocks-6-2", "depot-p02"):
        row = next((c for c in cases() if c[0] == f"ipc/{name}"), None)
        if row is not None:
            out.append((row[0], row[1], row[2], True))
    if (IPC_OPT / "cases.tsv").is_file():
        for case in read_cases(IPC_OPT):
            if case["id"] in SEARCH_IPC_OPT:
                out.append(
                    (f"ipc-opt/{case['id']}", IPC_OPT / case["domain"], IPC_OPT / case["problem"], False)
                )
    return out


def _fast_downward(domain: Path, problem: Path, limit: float, search: str = "astar(lmcut())") -> dict:
    import resource

    from hybrid.planning import downward

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = downward.run(domain, problem, search_seconds=limit, searches=(search,))
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    child_cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {
        "status": result.status,
        "message": result.message,
        "length": None if result.plan is None else len(result.plan),
        "cost": result.cost,
        "expanded": result.expanded,
        "search_s": result.search_seconds,
        "run_cpu_s": child_cpu,
    }


def measure_search(rounds: int, limit: float) -> dict:
    """Every search case, ``rounds`` times, the planners interleaved (see the module docstring)."""
    from hybrid.model import load_task
    from hybrid.planning.compiled import astar as compiled_astar
    from hybrid.planning.compiled import warm_up

    jit_seconds = warm_up()
    limits = Limits(nodes=None, seconds=limit, cpu_time=True)  # CPU seconds: the load changes no verdict
    planners = {
        "compiled": lambda task: compiled_astar(task, limits, heuristic="lmcut"),
        # the stubborn sets never stopped: the compiled core before the switch-off rule
        "compiled_sets_kept": lambda task: compiled_astar(task, limits, heuristic="lmcut", switch_off=None),
        "python_plain": lambda task: astar(
            task, limits, heuristic="lmcut", reduce=False, dominance=False, symmetry=False
        ),
        "python_default": lambda task: astar(task, limits, heuristic="lmcut"),
    }
    rows: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="hybrid-bench-search-") as folder:
        for name, domain, problem, with_python in _search_tasks(Path(folder)):
            task = load_task(domain, problem, use_cache=False)
            samples: dict[str, list] = {key: [] for key in (*planners, "fd")}
            for _ in range(rounds):
                for key, run in planners.items():
                    if (key.startswith("python") and not with_python) or (
                        key == "compiled_sets_kept" and task.axioms  # no stubborn sets with axioms
                    ):
                        samples[key].append({"status": "not run"})
                        continue
                    _, seconds, result = timed(lambda run=run, task=task: run(task))
                    samples[key].append(
                        {
                            "status": result.status.value,
                            "length": result.length,
                            "cost": result.cost,
                            "expanded": result.expanded,
                            "evaluations": result.stats.get("evaluations"),
                            "pruned_share": result.stats.get("pruned_share"),
                            "stubborn_sets_off_after": result.stats.get("stubborn_sets_off_after"),
                            "cpu_s": seconds,
                        }
                    )
                samples["fd"].append(_fast_downward(domain, problem, limit))
            row = {}
            for key, runs in samples.items():
                last = dict(runs[-1])
                for field in ("cpu_s", "search_s", "run_cpu_s"):
                    if field in last and all(r.get(field) is not None for r in runs):
                        last[field] = statistics.median(r[field] for r in runs)
                row[key] = last
            fd_search = row["fd"].get("search_s")
            if row["compiled"]["status"] == "solved" and fd_search:
                row["compiled_over_fd"] = row["compiled"]["cpu_s"] / fd_search
                row["compiled_us_per_expansion"] = (
                    1e6 * row["compiled"]["cpu_s"] / max(1, row["compiled"]["expanded"])
                )
                if row["fd"].get("expanded"):
                    row["fd_us_per_expansion"] = 1e6 * fd_search / row["fd"]["expanded"]
                if with_python:
                    row["python_default_over_fd"] = row["python_default"]["cpu_s"] / fd_search
                    row["python_plain_over_compiled"] = (
                        row["python_plain"]["cpu_s"] / row["compiled"]["cpu_s"]
                    )
            costs = {r["cost"] for r in row.values() if isinstance(r, dict) and r.get("status") == "solved"}
            row["costs_agree"] = len(costs) == 1
            rows[name] = row
            print(f"search {name}: " + json.dumps(row), file=sys.stderr, flush=True)
    targets = {
        name: rows[name].get("compiled_over_fd", float("inf")) <= SEARCH_TARGET
        for name in (f"{family}-{n}" for family, n in SEARCH_CASES)
        if name in rows
    }
    return {
        "benchmark": "planning-search",
        **provenance(),
        "command": f"python -m bench.bench_planning --search --rounds {rounds}",
        "rounds": rounds,
        "jit_or_cache_load_s": round(jit_seconds, 2),
        "target_compiled_within_2x_fd": targets,
        "results": rows,
    }


def search_markdown(report: dict) -> str:
    def per_node(r: dict) -> str:
        if "compiled_us_per_expansion" not in r:
            return "–"
        theirs = r.get("fd_us_per_expansion")
        return f"{r['compiled_us_per_expansion']:.1f} / " + (f"{theirs:.1f}" if theirs else "–")

    def cell(entry: dict, field: str = "cpu_s") -> str:
        if entry.get("status") != "solved":
            return entry.get("status", "?")
        value = entry.get(field)
        return f"{value:.3f}" if value is not None else "?"

    lines = [
        run_line(report)
        + f"`{report['command']}`; raw figures in `bench/results/planning_search.json`. A* with LM-cut; "
        "hybrid's columns are CPU seconds of the search call, Fast Downward's its own search time (and the "
        f"CPU of its whole run, translator included); medians of {report['rounds']} interleaved rounds; "
        "expansions beside each.",
        "",
        "| task | cost | compiled | expanded | stubborn sets | compiled, sets never stopped | expanded "
        "| Python, same algorithm | Python default (reductions) | expanded "
        "| Fast Downward search | FD run CPU | FD expanded | compiled ÷ FD | Python default ÷ FD "
        "| µs per expansion, compiled / FD |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def sets(entry: dict) -> str:
        if entry.get("pruned_share") is None:
            return "–"
        share = f"{100 * entry['pruned_share']:.0f} % pruned"
        off = entry.get("stubborn_sets_off_after")
        return f"{share}, off after {off}" if off else share

    for name, r in report["results"].items():
        c, plain, default, fd = r["compiled"], r["python_plain"], r["python_default"], r["fd"]
        kept = r.get("compiled_sets_kept", {})

        def ratio(key: str, r: dict = r) -> str:
            return f"{r[key]:.2f}x" if key in r else "–"

        lines.append(
            f"| {name} | {c.get('cost')} | {cell(c)} | {c.get('expanded')} | {sets(c)} | {cell(kept)} | "
            f"{kept.get('expanded')} | {cell(plain)} | {cell(default)} | "
            f"{default.get('expanded')} | {cell(fd, 'search_s')} | {cell(fd, 'run_cpu_s')} | {fd.get('expanded')} | "
            f"{ratio('compiled_over_fd')} | {ratio('python_default_over_fd')} | {per_node(r)} |"
        )
    met = report["target_compiled_within_2x_fd"]
    lines += [
        "",
        "Target (issue 24): the compiled A* within 2x Fast Downward's search time at blocks-12 and gripper-8: "
        + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in met.items())
        + f". Compiling the core the first time in a fresh environment, or loading numba's cache in a new "
        f"process: {report['jit_or_cache_load_s']} s here (not counted above).",
    ]
    return "\n".join(lines)


SWITCH_OFF_CASES = (
    "driverlog/p02",
    "gripper/prob04",
    "depot/p03",
    "openstacks-opt11-strips/p04",
    "sokoban-opt11-strips/p02",
    "visitall-opt14-strips/p-1-5",
    "floortile-opt11-strips/opt-p01-001",
    "logistics98/prob01",
    "hiking-opt14-strips/ptesting-1-2-4",
    "transport-opt08-strips/p03",
    "petri-net-alignment-opt18-strips/p02",
    "settlers-opt18-adl/p01",
    "quantum-layout-opt23-strips/p02",
    "mprime/prob02",
)
"""IPC optimal-track cases the compiled A* solves in 0.1-5 s, one per domain (``--switch-off``)."""


def measure_switch_off(limit: float) -> dict:
    """The stubborn sets' switch-off rule (hybrid.planning.pruning.SwitchOff) on SWITCH_OFF_CASES:
    the compiled A* (LM-cut) without the sets, with them throughout, and with them stopped at the
    rule's check whatever they pruned (so the share they pruned over the first ``after`` expansions
    is measured, and the search is the default rule's wherever that share is under its threshold);
    CPU seconds, one process, each case's three runs one after the other."""
    from bench.bench_ipc import IPC_OPT, read_cases
    from hybrid.model import load_task
    from hybrid.planning.compiled import astar as compiled_astar
    from hybrid.planning.compiled import warm_up
    from hybrid.planning.pruning import SWITCH_OFF, SwitchOff

    warm_up()
    limits = Limits(nodes=None, seconds=limit, cpu_time=True)
    ways = {
        "without": {"reduce": False},
        "throughout": {"switch_off": None},
        "stopped_at_check": {"switch_off": SwitchOff(after=SWITCH_OFF.after, min_pruned=2.0)},
    }
    known = {case["id"]: case for case in read_cases(IPC_OPT)} if (IPC_OPT / "cases.tsv").is_file() else {}
    rows = {}
    for case_id in SWITCH_OFF_CASES:
        if case_id not in known:
            continue
        case = known[case_id]
        task = load_task(IPC_OPT / case["domain"], IPC_OPT / case["problem"])
        row = {}
        for way, options in ways.items():
            _, seconds, result = timed(
                lambda options=options, task=task: compiled_astar(task, limits, **options)
            )
            row[way] = {
                "status": result.status.value,
                "cost": result.cost,
                "expanded": result.expanded,
                "cpu_s": round(seconds, 3),
                "pruned_share": result.stats.get("pruned_share"),
                "stubborn_sets_off_after": result.stats.get("stubborn_sets_off_after"),
            }
        rows[case_id] = row
        print(f"switch-off {case_id}: " + json.dumps(row), file=sys.stderr, flush=True)
    return {
        "benchmark": "planning-switch-off",
        **provenance(),
        "command": "python -m bench.bench_planning --switch-off",
        "rule": {"after": SWITCH_OFF.after, "min_pruned": SWITCH_OFF.min_pruned},
        "results": rows,
    }


def switch_off_markdown(report: dict) -> str:
    rule = report["rule"]
    lines = [
        run_line(report)
        + f"`{report['command']}`; raw figures in `bench/results/planning_switch_off.json`. The compiled A* "
        "with LM-cut, CPU seconds of the search call (expansions): without stubborn sets, with them "
        f"throughout, and stopped after {rule['after']:,} expansions; the share they pruned over those "
        f"expansions (the default rule stops them under {100 * rule['min_pruned']:.0f} %, so its search is "
        "the third column's where the share is below that, the second's elsewhere).",
        "",
        "| case | cost | without | with throughout | stopped at the check | pruned in the first "
        f"{rule['after']:,} |",
        "|---|---|---|---|---|---|",
    ]

    def cell(entry: dict) -> str:
        if entry["status"] != "solved":
            return entry["status"]
        return f"{entry['cpu_s']:.3f} ({entry['expanded']:,})"

    for case_id, row in report["results"].items():
        checked = row["stopped_at_check"]
        share = (
            f"{100 * checked['pruned_share']:.1f} %"
            if checked.get("stubborn_sets_off_after")
            else "no check (fewer expansions)"
        )
        lines.append(
            f"| {case_id} | {row['without'].get('cost')} | {cell(row['without'])} | {cell(row['throughout'])} "
            f"| {cell(checked)} | {share} |"
        )
    return "\n".join(lines)


# the compiled A* on SEARCH_CASES in a fresh process of the code in its working directory: one JSON
# line a case (the least CPU seconds of the search call over BEFORE_AFTER_REPEATS calls, after the
# kernels are compiled or loaded from cache)
BEFORE_AFTER_REPEATS = 5
_BEFORE_AFTER_SCRIPT = """
import json, sys, tempfile, time
from pathlib import Path
from hybrid.model import load_task
from hybrid.planning.compiled import astar, warm_up
from hybrid.planning.planner import Limits
from hybrid.testing.generators import write_problem
warm_up()
limits = Limits(nodes=None, seconds=float(sys.argv[1]), cpu_time=True)
for case in sys.argv[3:]:
    family, n = case.split("-")
    with tempfile.TemporaryDirectory() as folder:
        task = load_task(*write_problem(Path(folder), family, int(n)), use_cache=False)
    cpu = float("inf")
    for _ in range(int(sys.argv[2])):
        began = time.process_time()
        result = astar(task, limits, heuristic="lmcut")
        cpu = min(cpu, time.process_time() - began)
    print(json.dumps({"case": case, "status": result.status.value, "cost": result.cost,
                      "expanded": result.expanded, "cpu_s": cpu}))
"""


def measure_before_after(before: Path, rounds: int, limit: float) -> dict:
    """The compiled A* with LM-cut on SEARCH_CASES under the code in ``before`` (a checkout of
    earlier code) and under this code, a fresh process each, alternately for ``rounds`` rounds: each
    case's search call BEFORE_AFTER_REPEATS times in a process, its least CPU seconds there, the
    median of those over the rounds under each code, and after over before."""
    cases = [f"{family}-{n}" for family, n in SEARCH_CASES]

    def report(round_number: int, _, by_side: dict[str, list[list[dict]]]) -> None:
        for side, processes in by_side.items():
            for line in processes[-1]:
                print(f"round {round_number} {side}: {json.dumps(line)}", file=sys.stderr, flush=True)

    processes = before_and_after(
        before,
        rounds,
        lambda folder, _: subprocess_lines(folder, _BEFORE_AFTER_SCRIPT, limit, BEFORE_AFTER_REPEATS, *cases),
        report=report,
    )[None]
    samples: dict[str, dict[str, list[dict]]] = {"before": {}, "after": {}}
    for side, lines in processes.items():
        for line in (line for process in lines for line in process):
            samples[side].setdefault(line["case"], []).append(line)
    rows = {}
    for case in cases:
        row = {}
        for side in ("before", "after"):
            runs = samples[side][case]
            row[side] = {**runs[-1], "cpu_s": statistics.median(r["cpu_s"] for r in runs)}
            row[f"{side}_cpu_s_each"] = [round(r["cpu_s"], 3) for r in runs]
        row["same_search"] = all(
            r["expanded"] == row["before"]["expanded"] and r["cost"] == row["before"]["cost"]
            for side in ("before", "after")
            for r in samples[side][case]
        )
        row["after_over_before"] = row["after"]["cpu_s"] / row["before"]["cpu_s"]
        rows[case] = row
    return {
        "benchmark": "planning-before-after",
        **provenance(),
        "command": f"python -m bench.bench_planning --before DIR --rounds {rounds}",
        "rounds": rounds,
        "repeats": BEFORE_AFTER_REPEATS,
        "results": rows,
    }


def before_after_markdown(report: dict) -> str:
    lines = [
        run_line(report)
        + f"`{report['command']}`: the compiled A* with LM-cut, CPU seconds of the search call (the least "
        f"of {report['repeats']} calls in a process), median of {report['rounds']} rounds of a fresh "
        "process of each code in turn.",
        "",
        "| case | cost | expansions | before s | after s | after / before | same search |",
        "|---|---|---|---|---|---|---|",
    ]
    for case, row in report["results"].items():
        lines.append(
            f"| {case} | {row['after']['cost']} | {row['after']['expanded']:,} | {row['before']['cpu_s']:.3f} "
            f"| {row['after']['cpu_s']:.3f} | {row['after_over_before']:.3f} | {row['same_search']} |"
        )
    return "\n".join(lines)


TASK_PLANNER_STARTS = 40  # --task-planner: the states of a seeded random walk searched from


def _task_planner_tasks(veil500: bool) -> list[tuple[str, object]]:
    """The kitchen problems of domains/, and with ``veil500`` the first (room, goal) search of each
    objective of VEIL-500 (the goals ``hybrid veil500 goals`` gives; skipped with a note when the
    corpus is not there)."""
    from hybrid.model import load_task

    tasks = [
        (
            f"kitchen/{name}",
            load_task(ROOT / "domains/kitchen/domain.pddl", ROOT / f"domains/kitchen/problems/{name}.pddl"),
        )
        for name in KITCHEN
    ]
    if not veil500:
        return tasks
    from bench.bench_veil500_planning import import_rooms
    from bench.common import veil500_folder
    from hybrid.objectives import with_goal

    corpus = veil500_folder(None)
    if not (corpus / "data.xml").is_file():
        print(f"note: no VEIL-500 corpus at {corpus}; kitchen problems only", file=sys.stderr)
        return tasks
    _, replay, searches = import_rooms(corpus, Path(tempfile.mkdtemp(prefix="hybrid-bench-veil500-")))
    first: dict[str, tuple[str, tuple[int, int]]] = {}
    for (room, goal), objective in sorted(searches.items()):
        first.setdefault(objective, (room, goal))
    for objective, (room, goal) in sorted(first.items()):
        tasks.append((f"veil500/{room}/{objective}", with_goal(replay.tasks[room], *goal)))
    return tasks


def measure_task_planner(steps: int, seed: int, veil500: bool = False) -> dict:
    """The compiled A* from every state of a seeded random walk on each task of
    :func:`_task_planner_tasks`, as a labelling pass runs it: ``run_astar`` per start (its set-up
    built each call) and one :class:`hybrid.planning.compiled.TaskPlanner` per task (built once, its
    construction and first call counted), start by start in turn; CPU seconds, and whether every
    pair gave the same search."""
    import random

    from hybrid.planning.compiled import TaskPlanner, run_astar, warm_up
    from hybrid.sim import simulator_of

    warm_up()
    limits = Limits(nodes=20_000, seconds=None)
    rows = {}
    for name, task in _task_planner_tasks(veil500):
        sim, rng = simulator_of(task), random.Random(seed)
        starts = [task.initial_state]
        while len(starts) <= steps and (applicable := list(sim.applicable(starts[-1]))):
            starts.append(sim.successor(starts[-1], rng.choice(applicable)))
        _, kept_s, planner = timed(lambda task=task: TaskPlanner(task))
        fresh_s, same, expanded, first_s = 0.0, True, 0, None
        for start in starts:
            _, seconds, fresh = timed(lambda task=task, start=start: run_astar(task, limits, start=start))
            fresh_s += seconds
            _, seconds, kept = timed(
                lambda start=start, planner=planner: planner.plan(start=start, limits=limits)
            )
            kept_s += seconds
            first_s = kept_s if first_s is None else first_s
            same &= (fresh.status, fresh.plan, fresh.expanded, fresh.generated) == (
                kept.status,
                kept.plan,
                kept.expanded,
                kept.generated,
            )
            expanded += fresh.expanded or 0
        rows[name] = {
            "starts": len(starts),
            "operators": len(task.operators),
            "expanded": expanded,
            "run_astar_cpu_s": round(fresh_s, 4),
            "task_planner_cpu_s": round(kept_s, 4),
            "task_planner_first_call_cpu_s": round(first_s or 0.0, 4),
            "ratio": round(fresh_s / kept_s, 2) if kept_s else None,
            "same_searches": same,
        }
        print(f"== {name}: {rows[name]}", file=sys.stderr, flush=True)
    return {
        "benchmark": "planning_task_planner",
        **provenance(),
        "command": f"python -m bench.bench_planning --task-planner --steps {steps} --seed {seed}"
        + (" --veil500" if veil500 else ""),
        "node_limit": limits.nodes,
        "results": rows,
    }


def task_planner_markdown(report: dict) -> str:
    lines = [
        run_line(report)
        + f"`{report['command']}`; raw figures in `bench/results/planning_task_planner.json`. The compiled "
        "A* with LM-cut from every state of a seeded random walk (the initial state first), "
        f"{report['node_limit']:,} expansions at most a search: CPU seconds of all the searches of a "
        "task with `run_astar` (its set-up each call) and with one `TaskPlanner` (its construction and "
        "first call, which builds the goal's set-up, included; that first call apart).",
        "",
        "| task | operators | starts | expansions, all | run_astar | TaskPlanner | its first call "
        "| run_astar ÷ TaskPlanner | same searches |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in report["results"].items():
        lines.append(
            f"| {name} | {row['operators']:,} | {row['starts']} | {row['expanded']:,} | "
            f"{row['run_astar_cpu_s']:.3f} | {row['task_planner_cpu_s']:.3f} | "
            f"{row['task_planner_first_call_cpu_s']:.3f} | {row['ratio']:.1f}x | "
            f"{'yes' if row['same_searches'] else 'NO'} |"
        )
    return "\n".join(lines)


HARDEST_SCAN_NODES = 3000  # --veil500-hardest: a VEIL-500 search not settled within these is profiled
HARDEST_NODE_LIMITS = (300, 1000, 3000, 10000)
HARDEST_PYTHON_NODES = 1000  # the Python A* with orbit search, slower per state: this far
HARDEST_SECONDS = 60.0  # the full searches (compiled A*, h+, each Fast Downward configuration): CPU s
# Fast Downward's optimal configurations tried on each: its A* with LM-cut, the landmark cost
# partitioning of its seq-opt-bjolp alias, merge-and-shrink (SCC-DFP, bisimulation, 50,000 states),
# additive Cartesian abstractions (CEGAR), hmax and blind
HARDEST_DOWNWARD = {
    "lmcut": "astar(lmcut())",
    "bjolp": "let(lmc, landmark_cost_partitioning(lm_reasonable_orders_hps(lm_merged([lm_rhw(),"
    "lm_hm(m=1)]))),astar(lmc,lazy_evaluator=lmc))",
    "merge-and-shrink": "astar(merge_and_shrink(shrink_strategy=shrink_bisimulation(greedy=false),"
    "merge_strategy=merge_sccs(order_of_sccs=topological,merge_selector=score_based_filtering("
    "scoring_functions=[goal_relevance(),dfp(),total_order()])),label_reduction=exact("
    "before_shrinking=true,before_merging=false),max_states=50000,threshold_before_merge=1))",
    "cegar": "astar(cegar())",
    "hmax": "astar(hmax())",
    "blind": "astar(blind())",
}


def _problem_with_goal(problem: Path, task, goal: tuple[int, int], out: Path) -> Path:
    """``problem`` (a VEIL-500 room as the importer writes it, with an empty goal) with the goal
    ``(must hold, must not hold)`` written in, for Fast Downward to read."""
    from hybrid.model.task import set_bits

    text = problem.read_text()
    if text.count("(:goal (and))") != 1:
        raise SystemExit(f"bench_planning: {problem} has no empty '(:goal (and))' to fill in")
    atoms = [str(task.atoms[a]) for a in set_bits(goal[0])]
    atoms += [f"(not {task.atoms[a]})" for a in set_bits(goal[1])]
    out.write_text(text.replace("(:goal (and))", f"(:goal (and {' '.join(atoms)}))"))
    return out


def _veil500_hardest_searches() -> tuple[Path, dict, list]:
    """VEIL-500 imported into a fresh folder, its distinct (room, goal) searches, and the
    (room, objective, goal, task) of each that the compiled A* with LM-cut does not settle within
    :data:`HARDEST_SCAN_NODES` expansions."""
    from bench.bench_veil500_planning import import_rooms
    from bench.common import veil500_folder
    from hybrid.objectives import with_goal
    from hybrid.planning.compiled import TaskPlanner, warm_up

    corpus = veil500_folder(None)
    if not (corpus / "data.xml").is_file():
        raise SystemExit(f"bench_planning --veil500-hardest: no VEIL-500 corpus at {corpus}")
    warm_up()
    folder = Path(tempfile.mkdtemp(prefix="hybrid-bench-veil500-"))
    _, replay, searches = import_rooms(corpus, folder)
    hardest = []
    for (room, goal), objective in sorted(searches.items()):
        task = with_goal(replay.tasks[room], *goal)
        result = TaskPlanner(task).plan(limits=Limits(nodes=HARDEST_SCAN_NODES, seconds=None))
        if result.status is Status.LIMIT:
            hardest.append((room, objective, goal, task))
    return folder, searches, hardest


def _full_search(planner) -> dict:
    """One compiled A* to its end at :data:`HARDEST_SECONDS` of CPU."""
    _, seconds, result = timed(
        lambda: planner.plan(limits=Limits(nodes=None, seconds=HARDEST_SECONDS, cpu_time=True))
    )
    return {
        "status": result.status.value,
        "cost": result.cost,
        "lower_bound": result.stats.get("lower_bound", result.cost),
        "expanded": result.expanded,
        "evaluations": result.stats.get("evaluations"),
        "cpu_s": round(seconds, 3),
    }


def add_heuristic_to_veil500_hardest(path: Path, heuristic: str) -> dict:
    """The report at ``path`` with each of its searches run again by the compiled A* with
    ``heuristic`` to its end (:func:`_full_search`), in ``row["compiled_by_heuristic"]``; the same
    searches found again (a SystemExit where they are not the report's)."""
    from hybrid.planning.compiled import TaskPlanner

    report = json.loads(path.read_text())
    _, _, hardest = _veil500_hardest_searches()
    if [(room, objective) for room, objective, _, _ in hardest] != [
        (row["room"], row["objective"]) for row in report["results"]
    ]:
        raise SystemExit(f"bench_planning --add-heuristic: the hardest searches are not those of {path}")
    for row, (_, _, _, task) in zip(report["results"], hardest, strict=True):
        row.setdefault("compiled_by_heuristic", {})[heuristic] = _full_search(
            TaskPlanner(task, heuristic=heuristic)
        )
        print(
            f"== {row['room']} {row['objective']} {heuristic}: {row['compiled_by_heuristic']}",
            file=sys.stderr,
        )
    report.setdefault("added", {})[heuristic] = {
        **provenance(),
        "command": f"python -m bench.bench_planning --veil500-hardest --add-heuristic {heuristic}",
    }
    return report


def measure_veil500_hardest() -> dict:
    """Where the expansions go on VEIL-500's hardest searches: every distinct (room, goal) search
    planned by the compiled A* within :data:`HARDEST_SCAN_NODES` expansions, and each one it does not
    settle profiled: LM-cut and hmax of the initial state against the cost gbfs finds (an upper bound
    on the optimum), the lower bound the compiled A* has proved after each of
    :data:`HARDEST_NODE_LIMITS` expansions (its f-layer) with its LM-cut evaluations and CPU, and the
    same for the Python A* with orbit search (symmetry on, dominance off) after
    :data:`HARDEST_PYTHON_NODES`, beside the largest class of interchangeable objects. Then, at
    :data:`HARDEST_SECONDS` of CPU each: the compiled A* to its end, h+ of the initial state (the
    optimal delete-relaxed cost, :func:`hybrid.planning.hplus.hplus`), and Fast Downward on the
    same files with the goal written in, in each configuration of :data:`HARDEST_DOWNWARD`."""
    from hybrid.planning.compiled import TaskPlanner
    from hybrid.planning.heuristics import RelaxedTask
    from hybrid.planning.hplus import hplus
    from hybrid.planning.planner import project
    from hybrid.planning.satisficing import gbfs
    from hybrid.planning.symmetry import Symmetries

    folder, searches, hardest = _veil500_hardest_searches()
    full = Limits(nodes=None, seconds=HARDEST_SECONDS, cpu_time=True)
    rows = []
    for room, objective, goal, task in hardest:
        projection = project(task)
        projected = projection.task
        relaxed = RelaxedTask(projected)
        planner = TaskPlanner(task)
        ladder = []
        for nodes in HARDEST_NODE_LIMITS:
            _, seconds, result = timed(
                lambda nodes=nodes, planner=planner: planner.plan(limits=Limits(nodes=nodes, seconds=None))
            )
            ladder.append(
                {
                    "expansions": nodes,
                    "status": result.status.value,
                    "lower_bound": result.stats.get("lower_bound", result.cost),
                    "evaluations": result.stats.get("evaluations"),
                    "generated": result.generated,
                    "cpu_s": round(seconds, 3),
                }
            )
        _, orbit_s, orbit = timed(
            lambda task=task: astar(task, Limits(nodes=HARDEST_PYTHON_NODES, seconds=None), dominance=False)
        )
        satisficing = gbfs(task, Limits(nodes=None, seconds=10.0, cpu_time=True))
        classes = Symmetries(projected).classes
        compiled_full = _full_search(planner)
        _, hplus_s, relaxed_optimum = timed(lambda projected=projected: hplus(projected, limits=full))
        problem = _problem_with_goal(
            folder / "import" / "problems" / f"{room}.pddl", task, goal, folder / f"{room}-{len(rows)}.pddl"
        )
        downward_rows = {
            name: _fast_downward(folder / "import" / "domain.pddl", problem, HARDEST_SECONDS, search)
            for name, search in HARDEST_DOWNWARD.items()
        }
        rows.append(
            {
                "room": room,
                "objective": objective,
                "goal_atoms": goal[0].bit_count() + goal[1].bit_count(),
                "relevant_atoms": projection.relevant_atoms.bit_count(),
                "relevant_operators": len(projected.operators),
                "lmcut_initial": relaxed.lmcut(projected.initial_state),
                "hmax_initial": relaxed.hmax_value(projected.initial_state),
                "gbfs_cost": satisficing.cost,
                "compiled": ladder,
                "orbit_search": {
                    "expansions": HARDEST_PYTHON_NODES,
                    "status": orbit.status.value,
                    "lower_bound": orbit.stats.get("lower_bound", orbit.cost),
                    "evaluations": orbit.stats.get("evaluations"),
                    "generated": orbit.generated,
                    "cpu_s": round(orbit_s, 3),
                },
                "largest_class": max((len(c) for c in classes), default=0),
                "compiled_full": compiled_full,
                "hplus_initial": {
                    "status": relaxed_optimum.status.value,
                    "value": relaxed_optimum.cost
                    if relaxed_optimum.status is Status.SOLVED
                    else relaxed_optimum.stats.get("lower_bound"),
                    "expanded": relaxed_optimum.expanded,
                    "cpu_s": round(hplus_s, 3),
                },
                "downward": downward_rows,
            }
        )
        print(f"== {room} {objective}: {rows[-1]}", file=sys.stderr, flush=True)
    return {
        "benchmark": "planning_veil500_hardest",
        **provenance(),
        "command": "python -m bench.bench_planning --veil500-hardest",
        "searches": len(searches),
        "scan_nodes": HARDEST_SCAN_NODES,
        "full_search_cpu_s": HARDEST_SECONDS,
        "downward_searches": HARDEST_DOWNWARD,
        "results": rows,
    }


def veil500_hardest_markdown(report: dict) -> str:
    lines = [
        run_line(report)
        + f"`{report['command']}`; raw figures in `bench/results/planning_veil500_hardest.json`. Of "
        f"VEIL-500's {report['searches']} searches, those the compiled A* with LM-cut does not settle "
        f"within {report['scan_nodes']:,} expansions: LM-cut and hmax of the initial state (relevance "
        "projection) and the cost gbfs finds; the lower bound the compiled A* has proved after N "
        "expansions (its f-layer), with its LM-cut evaluations and CPU seconds; the Python A* with orbit "
        "search (dominance off) after as many, and the largest class of interchangeable objects.",
        "",
        "| room | objective | goal atoms | relevant operators | LM-cut / hmax at the start | gbfs cost "
        + "".join(f"| compiled, {n:,} expansions: bound (evaluations, CPU s) " for n in HARDEST_NODE_LIMITS)
        + f"| orbit search, {HARDEST_PYTHON_NODES:,} expansions | largest class |",
        "|---|---|---|---|---|---|" + "---|" * len(HARDEST_NODE_LIMITS) + "---|---|",
    ]
    for row in report["results"]:

        def cell(entry: dict) -> str:
            bound = entry["lower_bound"] if entry["status"] != "solved" else f"solved {entry['lower_bound']}"
            return f"{bound} ({entry['evaluations']:,}, {entry['cpu_s']:.2f})"

        lines.append(
            f"| {row['room']} | {row['objective']} | {row['goal_atoms']} | {row['relevant_operators']:,} | "
            f"{row['lmcut_initial']:g} / {row['hmax_initial']:g} | {row['gbfs_cost']} | "
            + " | ".join(cell(entry) for entry in row["compiled"])
            + f" | {cell(row['orbit_search'])} | {row['largest_class']} |"
        )
    if not all("downward" in row for row in report["results"]):
        return "\n".join(lines)
    limit = report["full_search_cpu_s"]
    names = list(report["downward_searches"])
    added = list(report.get("added", {}))  # heuristics run on these searches since (--add-heuristic)
    lines += [
        "",
        f"The same searches to their end at {limit:g} s of CPU each, one process: hybrid's compiled A* with "
        "LM-cut (cost or the bound it proved; expansions; CPU seconds); h+ of the initial state, the "
        "optimal delete-relaxed cost (`hybrid.planning.hplus`, the compiled A* on the delete-free task); "
        "Fast Downward on the same files with the goal written in (expansions, CPU seconds of its whole "
        "run; *refused* where the configuration does not support the task, with its reason)."
        + "".join(
            f" The compiled A* with {name}: `{entry['command']}` ({entry['date']})."
            for name, entry in report.get("added", {}).items()
        ),
        "",
        "| room | objective | hybrid compiled A* | "
        + "".join(f"hybrid compiled A*, {name} | " for name in added)
        + "h+ at the start | "
        + " | ".join(f"FD {name}" for name in names)
        + " |",
        "|---|---|---|---|" + "---|" * (len(names) + len(added)),
    ]

    def searched(entry: dict) -> str:
        if entry["status"] == "solved":
            return f"cost {entry['cost']}, {entry['expanded']:,} exp., {entry['cpu_s']:.2f} s"
        return f"stopped at bound {entry['lower_bound']}, {entry['expanded']:,} exp., {entry['cpu_s']:.2f} s"

    def downward_cell(entry: dict) -> str:
        if entry["status"] == "unsupported":
            reason = next((part for part in entry["message"].split(" | ") if "support" in part), "")
            return f"refused ({reason.strip().rstrip('!.')})" if reason else "refused"
        expanded = f"{entry['expanded']:,} exp., " if entry.get("expanded") is not None else ""
        if entry["status"] == "solved":
            return f"cost {entry['cost']}, {expanded}{entry['run_cpu_s']:.1f} s"
        return f"{entry['status']}: {expanded}{entry['run_cpu_s']:.1f} s"

    for row in report["results"]:
        h = row["hplus_initial"]
        hplus_cell = (
            f"{h['value']} ({h['expanded']:,} exp., {h['cpu_s']:.1f} s)"
            if h["status"] == "solved"
            else f"at least {h['value']} (stopped, {h['cpu_s']:.1f} s)"
        )
        lines.append(
            f"| {row['room']} | {row['objective']} | {searched(row['compiled_full'])} | "
            + "".join(f"{searched(row['compiled_by_heuristic'][name])} | " for name in added)
            + f"{hplus_cell} | "
            + " | ".join(downward_cell(row["downward"][name]) for name in names)
            + " |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "bench/results/planning.json")
    parser.add_argument("--no-docs", action="store_true")
    parser.add_argument("--search", action="store_true", help="only the A* comparison (see the docstring)")
    parser.add_argument("--rounds", type=int, default=3, help="--search: interleaved rounds")
    parser.add_argument(
        "--switch-off", action="store_true", help="only the stubborn sets' switch-off rule (SWITCH_OFF_CASES)"
    )
    parser.add_argument(
        "--before",
        type=Path,
        metavar="DIR",
        help="only the compiled A* on SEARCH_CASES under a checkout of earlier code in DIR and under this "
        "code, a fresh process each in turn (--rounds); prints its table, writes no docs",
    )
    parser.add_argument(
        "--task-planner",
        action="store_true",
        help="only run_astar per start against one TaskPlanner per task (kitchen problems, a random walk's states)",
    )
    parser.add_argument("--steps", type=int, default=TASK_PLANNER_STARTS, help="--task-planner: walk steps")
    parser.add_argument("--seed", type=int, default=0, help="--task-planner: the walk's seed")
    parser.add_argument(
        "--veil500", action="store_true", help="--task-planner: also one VEIL-500 search per objective"
    )
    parser.add_argument(
        "--veil500-hardest",
        action="store_true",
        help="only the VEIL-500 searches the compiled A* does not settle quickly, profiled (see the docstring)",
    )
    parser.add_argument(
        "--add-heuristic",
        metavar="NAME",
        help="--veil500-hardest: run the compiled A* with this heuristic on the searches of the committed "
        "report and add its column (the rest of the report kept)",
    )
    args = parser.parse_args(argv)
    if args.veil500_hardest:
        path = args.out.with_name("planning_veil500_hardest.json")
        if args.add_heuristic:
            report = add_heuristic_to_veil500_hardest(path, args.add_heuristic)
        else:
            report = measure_veil500_hardest()
        publish(
            report,
            path,
            veil500_hardest_markdown(report),
            None if args.no_docs else ("planning-veil500-hardest", ROOT / "docs/planning.md"),
        )
        return 0
    if args.task_planner:
        report = measure_task_planner(args.steps, args.seed, args.veil500)
        publish(
            report,
            args.out.with_name("planning_task_planner.json"),
            task_planner_markdown(report),
            None if args.no_docs else ("planning-task-planner", ROOT / "docs/planning.md"),
        )
        return 0
    if args.before is not None:
        report = measure_before_after(args.before, args.rounds, limit=120.0)
        publish(report, args.out.with_name("planning_before_after.json"), before_after_markdown(report))
        return 0
    if args.switch_off:
        report = measure_switch_off(limit=60.0)
        publish(
            report,
            args.out.with_name("planning_switch_off.json"),
            switch_off_markdown(report),
            None if args.no_docs else ("planning-switch-off", ROOT / "docs/planning.md"),
        )
        return 0
    if args.search:
        report = measure_search(args.rounds, limit=120.0)
        publish(
            report,
            args.out.with_name("planning_search.json"),
            search_markdown(report),
            None if args.no_docs else ("planning-search", BENCHMARKS_PAGE),
        )
        return 0
    repeats = 1 if args.quick else 3
    limits = Limits(nodes=None, seconds=120)
    rows = {}
    all_cases = cases()
    if args.quick:
        all_cases = all_cases[:3] + [c for c in all_cases if "gripper-prob01" in c[0]]
    for name, domain, problem, known in all_cases:
        print(f"== {name}", file=sys.stderr, flush=True)
        rows[name] = measure(domain, problem, known, repeats, limits)
    kitchen = [r for n, r in rows.items() if n.startswith("kitchen/")]
    strips = [r for n, r in rows.items() if r["strips"] and "bfs_vs_pyperplan_bfs" in r]
    checks = {
        "kitchen_astar_under_50ms": all(
            r["astar"]["ms"] <= TARGETS["kitchen_ms"] and r["astar"]["optimal"] for r in kitchen
        ),
        "kitchen_best_under_50ms": all(r["hybrid_best_ms"] <= TARGETS["kitchen_ms"] for r in kitchen),
        "bfs_5x_pyperplan_bfs_on_strips": all(
            r["bfs_vs_pyperplan_bfs"] >= TARGETS["vs_pyperplan"] for r in strips
        ),
        "astar_5x_pyperplan_astar_on_strips": all(
            r.get("astar_vs_pyperplan_astar", 0) >= TARGETS["vs_pyperplan"] for r in strips
        ),
        "best_faster_than_fast_downward_everywhere": all(
            r.get("best_vs_fast_downward", 0) > 1 for r in rows.values()
        ),
        "all_lengths_agree": all(r["lengths_agree"] for r in rows.values()),
    }
    report = {
        "benchmark": "planning",
        **provenance(),
        "quick": args.quick,
        "targets": TARGETS,
        "checks": checks,
        "results": rows,
    }
    publish(
        report,
        args.out,
        markdown(report),
        None if args.no_docs or args.quick else ("planning", BENCHMARKS_PAGE),
    )
    return 0


def publish(report: dict, out: Path, table: str, docs: tuple[str, Path] | None = None) -> None:
    """Every mode's last step: ``report`` as JSON at ``out``, its ``table`` printed and, where
    ``docs`` names a (section, page), written between that section's markers."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(table)
    if docs is not None:
        write_docs(table, *docs)


def markdown(report) -> str:
    def ms(entry):
        if entry["status"] != "solved":
            return entry["status"]
        return f"{entry['ms']:.1f}"

    def ratio(value):
        return f"{value:.1f}x" if value else "–"

    lines = [
        f"Run {report['date']}, Python {report['python']}, {report['machine']}; "
        "`python -m bench.bench_planning`; raw figures in `bench/results/planning.json`. Milliseconds per "
        "planner call on a parsed model (median of 3); hybrid's grounding is extra and shown apart.",
        "",
        "| task | optimum | hybrid bfs | hybrid A* | hybrid ground | pyperplan bfs | pyperplan A*(LM-cut) | Fast "
        "Downward | pyperplan bfs ÷ hybrid bfs | pyperplan A* ÷ hybrid A* | FD ÷ hybrid best |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in report["results"].items():
        optimum = r["bfs"]["length"] if r["bfs"]["status"] == "solved" else "?"
        lines.append(
            f"| {name} | {optimum} | {ms(r['bfs'])} | {ms(r['astar'])} | {r['ground_ms']:.1f} | "
            f"{ms(r['pyperplan'])} | {ms(r['pyperplan-astar'])} | {ms(r['fd'])} | "
            f"{ratio(r.get('bfs_vs_pyperplan_bfs'))} | {ratio(r.get('astar_vs_pyperplan_astar'))} | "
            f"{ratio(r.get('best_vs_fast_downward'))} |"
        )
    lines += [
        "",
        "Checks: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in report["checks"].items()) + ".",
        "pyperplan runs through unified-planning, which cannot compile conditional effects away on these "
        "domains (its compilers fail), so it is marked unsupported there.",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
