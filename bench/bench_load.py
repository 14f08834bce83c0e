"""Benchmark loading: PDDL files to a grounded task, hybrid against pymimir and pyperplan.

    .venv/bin/python -m bench.bench_load [--quick] [--repeats N]

For each case (the kitchen problems and every IPC case in ../shared/data/ipc) it times, in this one
process and with no cache:

* hybrid: ``load_task(domain, problem, use_cache=False)`` (read, check and build the lifted model,
  ground), with the parse and ground stages apart;
* hybrid's former path, unified-planning's PDDLReader on the checked text, then the same grounder;
* pymimir (C++ with Python bindings): ``Domain`` + ``Problem(mode="grounded")``, which parses and
  grounds (its C++ chatter on stdout is silenced);
* pyperplan: its parser and grounder (STRIPS with typing only; other domains are marked refused).

Times are medians over the repeats; the first hybrid load of the kitchen in this process is kept
too. Then it times fresh ``hybrid inspect kitchen boil-water`` processes, with the cache off and
with a warm cache, beside a bare ``python -c pass``. Writes bench/results/load.json and the "load"
section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from bench.common import ROOT, median_ms, provenance, quiet_stdout, write_docs

IPC = ROOT.parent / "shared" / "data" / "ipc"
KITCHEN = ["boil-water", "make-ramen", "make-affogato", "clean-kitchen", "make-breakfast"]
TARGETS = {"boil_water_ms": 20.0, "vs_pymimir": 5.0, "inspect_process_s": 0.5}
HYBRID = [sys.executable, "-m", "hybrid.cli"]


def cases() -> list[tuple[str, Path, Path]]:
    out = [
        (
            f"kitchen/{name}",
            ROOT / "domains/kitchen/domain.pddl",
            ROOT / f"domains/kitchen/problems/{name}.pddl",
        )
        for name in KITCHEN
    ]
    table = IPC / "cases.tsv"
    if table.is_file():
        with open(table, encoding="utf-8") as handle:
            for row in csv.DictReader(handle, delimiter="\t"):
                out.append((f"ipc/{row['id']}", IPC / row["domain"], IPC / row["problem"]))
    else:
        print(f"note: {IPC} not found; kitchen problems only", file=sys.stderr)
    return out


def _message(exc: BaseException, limit: int) -> str:
    """An exception's text on one line, with this machine's folders left out."""
    text = " ".join(str(exc).split()).replace(str(ROOT.parent) + "/", "../")
    return text[:limit]


def time_hybrid(domain: Path, problem: Path, repeats: int) -> dict:
    from hybrid.model import load_task_with_report

    reports = []

    def run():
        reports.append(load_task_with_report(domain, problem, use_cache=False))

    total = median_ms(run, repeats)
    task = reports[-1][0]
    return {
        "ms": round(total, 3),
        "parse_ms": round(1000 * statistics.median(r.seconds["parse"] for _, r in reports), 3),
        "ground_ms": round(1000 * statistics.median(r.seconds["ground"] for _, r in reports), 3),
        "atoms": len(task.atoms),
        "operators": len(task.operators),
    }


def time_unified_planning_reader(domain: Path, problem: Path, repeats: int) -> dict:
    from hybrid.model.ground import ground
    from hybrid.model.parse import parse_files

    parse = median_ms(lambda: parse_files(domain, problem, reader="unified-planning"), repeats)
    lifted = parse_files(domain, problem, reader="unified-planning").lifted
    return {"ms": round(parse + median_ms(lambda: ground(lifted), repeats), 3), "parse_ms": round(parse, 3)}


def time_pymimir(domain: Path, problem: Path, repeats: int) -> dict:
    try:
        import pymimir
    except ImportError:
        return {"status": "not installed"}

    def run():
        pymimir.Problem(pymimir.Domain(domain), problem, mode="grounded")

    try:
        with quiet_stdout():
            ms = median_ms(run, repeats)
    except Exception as exc:  # pymimir refuses some valid files
        return {"status": "refused", "message": _message(exc, 200)}
    return {"status": "loaded", "ms": round(ms, 3)}


def time_pyperplan(domain: Path, problem: Path, repeats: int) -> dict:
    try:
        from pyperplan.grounding import ground as pyperplan_ground
        from pyperplan.pddl.parser import Parser
    except ImportError:
        return {"status": "not installed"}

    def run():
        parser = Parser(str(domain), str(problem))
        parsed_domain = parser.parse_domain()
        pyperplan_ground(parser.parse_problem(parsed_domain))

    try:
        with quiet_stdout():
            ms = median_ms(run, repeats)
    except BaseException as exc:  # pyperplan knows STRIPS with typing only; it may sys.exit
        if isinstance(exc, KeyboardInterrupt):
            raise
        return {"status": "refused", "message": f"{type(exc).__name__}: {_message(exc, 160)}"}
    return {"status": "loaded", "ms": round(ms, 3)}


def time_processes(repeats: int) -> dict:
    """Fresh processes: `python -c pass` and `hybrid inspect kitchen boil-water`, with hybrid's task
    cache off and warm, each with Python's bytecode cache (in a temporary folder, warmed first, as
    on a normal install) and without one (PYTHONDONTWRITEBYTECODE=1: every module compiled from
    source at each start, as in this project's sandbox)."""

    def run(command, env) -> float:
        start = time.perf_counter()
        subprocess.run(command, cwd=ROOT, env=env, check=True, capture_output=True)
        return time.perf_counter() - start

    base = {
        k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")
    }
    bytecode = {
        "bytecode": {"PYTHONPYCACHEPREFIX": tempfile.mkdtemp(prefix="hybrid-bench-pyc-")},
        "no_bytecode": {"PYTHONDONTWRITEBYTECODE": "1"},
    }
    task_cache = {"cache_off": "off", "cache_warm": tempfile.mkdtemp(prefix="hybrid-bench-load-")}
    inspect = [*HYBRID, "inspect", "kitchen", "boil-water"]
    result = {}
    for mode, extra in bytecode.items():
        env = {**base, **extra}
        result[f"python_startup_{mode}_s"] = round(
            statistics.median(run([sys.executable, "-c", "pass"], env) for _ in range(repeats)), 3
        )
        for cache, folder in task_cache.items():
            env = {**base, **extra, "HYBRID_CACHE_DIR": folder}
            run(inspect, env)  # fills the bytecode and task caches
            result[f"inspect_{cache}_{mode}_s"] = round(
                statistics.median(run(inspect, env) for _ in range(repeats)), 3
            )
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="kitchen boil-water and three IPC cases")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-docs", action="store_true", help="do not rewrite docs/benchmarks.md")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    os.environ.setdefault("HYBRID_CACHE_DIR", "off")

    from hybrid.model import load_task_with_report

    chosen = cases()
    if args.quick:
        chosen = chosen[:1] + [c for c in chosen if c[0].startswith("ipc/")][:3]
    first_domain, first_problem = chosen[0][1], chosen[0][2]
    start = time.perf_counter()
    load_task_with_report(first_domain, first_problem, use_cache=False)
    first_load_ms = 1000 * (time.perf_counter() - start)

    results = {}
    for name, domain, problem in chosen:
        entry = {
            "hybrid": time_hybrid(domain, problem, args.repeats),
            "unified_planning_reader": time_unified_planning_reader(
                domain, problem, max(1, args.repeats // 2)
            ),
            "pymimir": time_pymimir(domain, problem, args.repeats),
            "pyperplan": time_pyperplan(domain, problem, args.repeats),
        }
        ours = entry["hybrid"]["ms"]
        for peer in ("pymimir", "pyperplan"):
            if entry[peer].get("status") == "loaded":
                entry[f"hybrid_over_{peer}"] = round(ours / entry[peer]["ms"], 2)
        entry["unified_planning_reader_over_hybrid"] = round(entry["unified_planning_reader"]["ms"] / ours, 1)
        results[name] = entry
        print(
            f"{name:32s} hybrid {ours:7.2f} ms  pymimir {entry['pymimir'].get('ms', '-')!s:>8}  "
            f"pyperplan {entry['pyperplan'].get('ms', '-')!s:>8}  up-reader {entry['unified_planning_reader']['ms']:8.1f}",
            flush=True,
        )
    processes = time_processes(args.repeats)
    print(json.dumps(processes))

    ratios = [
        r["hybrid_over_pymimir"]
        for n, r in results.items()
        if n.startswith("ipc/") and "hybrid_over_pymimir" in r
    ]
    checks = {
        "boil_water_under_20ms": results.get("kitchen/boil-water", {}).get("hybrid", {}).get("ms", 1e9)
        <= TARGETS["boil_water_ms"],
        "ipc_within_5x_pymimir": bool(ratios) and max(ratios) <= TARGETS["vs_pymimir"],
        "inspect_process_under_half_a_second": processes["inspect_cache_off_bytecode_s"]
        <= TARGETS["inspect_process_s"],
    }
    report = {
        **provenance(),
        "load_average_1min": round(os.getloadavg()[0], 1),
        "repeats": args.repeats,
        "first_load_in_process_ms": round(first_load_ms, 3),
        "targets": TARGETS,
        "results": results,
        "processes": processes,
        "checks": checks,
    }
    out = ROOT / "bench" / "results" / "load.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out.relative_to(ROOT)}; checks: {checks}")
    if not args.no_docs and not args.quick:
        write_docs(markdown(report))
    return 0


def markdown(report) -> str:
    def peer(entry) -> str:
        if entry.get("status") == "loaded":
            return f"{entry['ms']:.1f}"
        return entry.get("status", "?")

    def ratio(value) -> str:
        return f"{value:.1f}x" if value is not None else "–"

    p = report["processes"]
    lines = [
        f"Run {report['date']}, Python {report['python']}, {report['machine']} (load average "
        f"{report['load_average_1min']}: the machine is shared); "
        "`python -m bench.bench_load`; raw figures in `bench/results/load.json`. In-process loads with no "
        f'cache, milliseconds, median of {report["repeats"]}; pymimir parses and grounds (`mode="grounded"`), '
        "pyperplan parses and grounds with its own modules (STRIPS with typing only).",
        "",
        "| task | atoms | ops | hybrid | of which parse | of which ground | pymimir | pyperplan | hybrid ÷ pymimir "
        "| hybrid ÷ pyperplan | unified-planning reader + ground (former path; the first row includes importing it) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in report["results"].items():
        h = r["hybrid"]
        lines.append(
            f"| {name} | {h['atoms']} | {h['operators']} | {h['ms']:.1f} | {h['parse_ms']:.1f} | {h['ground_ms']:.1f} | "
            f"{peer(r['pymimir'])} | {peer(r['pyperplan'])} | {ratio(r.get('hybrid_over_pymimir'))} | "
            f"{ratio(r.get('hybrid_over_pyperplan'))} | {r['unified_planning_reader']['ms']:.1f} |"
        )
    lines += [
        "",
        "A fresh `hybrid inspect kitchen boil-water` process, seconds (median of "
        f"{report['repeats']}; a bare `python -c pass` beside it):",
        "",
        "| Python bytecode cache | task cache off | task cache warm | python -c pass |",
        "|---|---|---|---|",
        f"| yes (a normal install) | {p['inspect_cache_off_bytecode_s']:.2f} | {p['inspect_cache_warm_bytecode_s']:.2f} "
        f"| {p['python_startup_bytecode_s']:.2f} |",
        f"| no (PYTHONDONTWRITEBYTECODE=1) | {p['inspect_cache_off_no_bytecode_s']:.2f} | "
        f"{p['inspect_cache_warm_no_bytecode_s']:.2f} | {p['python_startup_no_bytecode_s']:.2f} |",
        "",
        f"The first load of boil-water in a process: {report['first_load_in_process_ms']:.1f} ms.",
        "",
        "Checks: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in report["checks"].items()) + ".",
    ]
    refusals: dict[str, list[str]] = {}
    for name, r in report["results"].items():
        if r["pymimir"].get("status") == "refused":
            reason = r["pymimir"]["message"].split(" In file")[0]
            refusals.setdefault(reason, []).append(name)
    if refusals:
        lines.append(
            "pymimir refuses "
            + "; ".join(f"{', '.join(names)} (`{reason}`)" for reason, names in refusals.items())
            + ": it wants every requirement declared."
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
