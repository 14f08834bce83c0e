"""The study runner's benchmark: the paper's study in its --quick preset, killed with SIGKILL part
way and resumed, timed; then its report.

One `hybrid study paper --quick` process (128 runs: 64 configurations x 1 trial x 2 tasks, cap
3,000 iterations, stop at the first optimal test episode) is killed with SIGKILL once a third of
its runs are stored; the same command run again must finish the rest, keep every stored result
untouched and run none twice. Written: bench/results/study.json (the times, agent-iterations/s,
the check's outcome, the machine's load), the "study" section of docs/benchmarks.md, and, with
--report, the report (`hybrid report ... --out docs/study`).

    nice -n 10 .venv/bin/python bench/bench_study.py --report     # the batched executor (default)
    nice -n 10 .venv/bin/python bench/bench_study.py --executor local   # one run per worker
    nice -n 10 .venv/bin/python bench/bench_study.py --compare    # local vs batched on 16 runs
    .venv/bin/python bench/bench_study.py --summary                 # rewrite the docs section only
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
RESULTS = ROOT / "bench" / "results" / "study.json"
QUICK_TARGET_S = 600


def stored(path: Path) -> dict[str, float]:
    if not path.exists():
        return {}
    try:
        with sqlite3.connect(path, timeout=30) as connection:
            return dict(connection.execute("SELECT key, finished FROM results"))
    except sqlite3.OperationalError:
        return {}


def measure(store: Path, workers: int, kill_fraction: float, executor: str) -> dict:
    command = [sys.executable, "-m", "hybrid.cli", "study", "paper", "--quick", "--store", str(store)]
    command += ["--workers", str(workers), "--executor", executor]
    total = 128
    load_before = os.getloadavg()
    started = time.perf_counter()
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kill_at = max(1, int(total * kill_fraction))
    while len(stored(store)) < kill_at and process.poll() is None:
        time.sleep(0.5)
    process.send_signal(signal.SIGKILL)
    process.wait()
    killed_after = time.perf_counter() - started
    before = stored(store)
    resumed = time.perf_counter()
    finished = subprocess.run([*command, "--json"], cwd=ROOT, capture_output=True, text=True, check=True)
    resume_seconds = time.perf_counter() - resumed
    outcome = json.loads(finished.stdout)
    after = stored(store)
    with sqlite3.connect(store) as connection:
        iterations = connection.execute(
            "SELECT SUM(iterations), SUM(training_seconds) FROM results"
        ).fetchone()
        distinct = connection.execute("SELECT COUNT(DISTINCT key), COUNT(*) FROM results").fetchone()
    wall = killed_after + resume_seconds
    check = {
        "killed_after_s": round(killed_after, 1),
        "stored_when_killed": len(before),
        "resume_s": round(resume_seconds, 1),
        "resume_ran": outcome["ran"],
        "resume_found_done": outcome["already_done"],
        "duplicates": outcome["duplicates"] + (distinct[1] - distinct[0]),
        "kept_untouched": all(after.get(k) == v for k, v in before.items()),
        "complete": outcome["complete"] and len(after) == total,
    }
    check["passed"] = (
        check["kept_untouched"]
        and check["complete"]
        and check["duplicates"] == 0
        and check["resume_ran"] == total - len(before)
    )
    return {
        "study": "paper-quick",
        "runs": total,
        "workers": workers,
        "executor": executor,
        "wall_s": round(wall, 1),
        "target_s": QUICK_TARGET_S,
        "agent_iterations": int(iterations[0]),
        "agent_iterations_per_s": round(iterations[0] / wall, 1),
        "kill_and_resume": check,
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
    }


COMPARE_STUDY = """\
name = "executors"
tasks = ["kitchen/boil-water-paper"]
trials = 1
iterations = 3000

[factors]
reward = ["ir", "otr"]
estimate = ["global", "local"]
source = ["target", "trainable"]
memory = ["uer", "per"]

[config]
net = "drl2"
"""


def compare_executors(workers: int) -> dict:
    """The same 16 runs (one network shape) through the local pool and the batched executor, one
    after the other in this process's children, each into a new store; their rows must agree."""
    folder = Path(tempfile.mkdtemp(prefix="hybrid-study-compare-"))
    study = folder / "executors.toml"
    study.write_text(COMPARE_STUDY, encoding="utf-8")
    out = {"runs": 16, "workers": workers, "load_average_before": round(os.getloadavg()[0], 2)}
    outcomes = {}
    for executor, extra in (("local", []), ("batched", ["--batch", "8"])):
        store = folder / f"{executor}.sqlite"
        command = [sys.executable, "-m", "hybrid.cli", "study", str(study), "--store", str(store)]
        command += ["--workers", str(workers), "--executor", executor, *extra, "--json"]
        started = time.perf_counter()
        finished = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True)
        seconds = time.perf_counter() - started
        outcomes[executor] = json.loads(finished.stdout)
        with sqlite3.connect(store) as connection:
            rows = dict(connection.execute("SELECT key, curves FROM results"))
        out[executor] = {
            "wall_s": round(seconds, 1),
            "agent_iterations": outcomes[executor]["iterations"],
            "agent_iterations_per_s": round(outcomes[executor]["iterations"] / seconds, 1),
        }
        out[executor + "_rows"] = rows
    out["same_rows"] = out.pop("local_rows") == out.pop("batched_rows")
    out["batched_vs_local"] = round(out["local"]["wall_s"] / out["batched"]["wall_s"], 2)
    return out


def docs_table(data: dict) -> str:
    q = data["quick"]
    check = q["kill_and_resume"]
    verdict = "within" if q["wall_s"] <= q["target_s"] else "over"
    return "\n".join(
        [
            f"Command: `nice -n 10 .venv/bin/python bench/bench_study.py --report` ({data['date']}, {data['machine']}). "
            f"`hybrid study paper --quick --workers {q['workers']} --executor {q['executor']}`: the paper's 64 "
            "configurations x 1 trial x 2 tasks (boil-water-paper, make-ramen-paper), cap 3,000 iterations, stop at "
            "the first optimal test episode; "
            + (
                "the batched learner, each worker process training the 16 runs of one task and network shape as "
                "one computation"
                if q["executor"] == "batched"
                else "the single-agent learner, one run per worker process"
            )
            + ". The study process is killed with SIGKILL once "
            f"a third of the runs are stored and the same command is run again. Load average on the 2 cores before "
            f"the run: {q['load_average_before'][0]:.1f} (other work shared the machine).",
            "",
            "| measure | value |",
            "|---|---|",
            f"| quick preset, wall clock (both parts) | {q['wall_s']:.0f} s ({verdict} the {q['target_s']} s target) |",
            f"| agent-iterations, all 128 runs | {q['agent_iterations']:,} |",
            f"| agent-iterations/s, the whole study | {q['agent_iterations_per_s']:,.0f} |",
            f"| killed (SIGKILL) after | {check['killed_after_s']:.0f} s, {check['stored_when_killed']} results stored |",
            f"| resumed run: found done / ran / duplicates | {check['resume_found_done']} / {check['resume_ran']} / "
            f"{check['duplicates']} in {check['resume_s']:.0f} s |",
            f"| stored results kept untouched; study complete | {check['kept_untouched']}; {check['complete']} |",
            f"| kill-and-resume check | {'passed' if check['passed'] else 'FAILED'} |",
            *(
                [
                    "",
                    f"Executors side by side ({data['compare']['runs']} runs of boil-water-paper, one network shape, "
                    f"cap 3,000, {data['compare']['workers']} workers, load average "
                    f"{data['compare']['load_average_before']:.1f}; `--compare`, "
                    f"{data['compare'].get('date', data['date'])}):",
                    "",
                    "| executor | wall clock | agent-iterations/s |",
                    "|---|---|---|",
                    f"| local (one run per worker) | {data['compare']['local']['wall_s']:.0f} s | "
                    f"{data['compare']['local']['agent_iterations_per_s']:,.0f} |",
                    f"| batched (--batch 8: two groups) | {data['compare']['batched']['wall_s']:.0f} s | "
                    f"{data['compare']['batched']['agent_iterations_per_s']:,.0f} |",
                    "",
                    f"Batched / local: {data['compare']['batched_vs_local']:.2f}x faster; the two stores' curves "
                    f"{'are identical' if data['compare']['same_rows'] else 'DIFFER'} run by run.",
                ]
                if "compare" in data
                else []
            ),
            "",
            "The full study (1,280 runs, cap 150K, stop at the first optimal test episode) is not timed here: "
            "it needs up to 192M agent-iterations: at worst about "
            f"{192e6 / max(q['agent_iterations_per_s'], 1) / 3600:.0f} hours at the whole-study rate above on this "
            "shared machine (less as runs stop early; boil-water-paper runs mostly do, make-ramen-paper runs mostly "
            "do not).",
        ]
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", choices=["local", "batched"], default="batched")
    parser.add_argument("--kill-fraction", type=float, default=1 / 3)
    parser.add_argument("--store", help="the study's store (default: a new temporary folder)")
    parser.add_argument("--report", action="store_true", help="then write the report into docs/study")
    parser.add_argument("--summary", action="store_true", help="only rewrite the docs section")
    parser.add_argument(
        "--compare", action="store_true", help="only time the local and batched executors on 16 runs"
    )
    args = parser.parse_args()
    if args.summary:
        data = json.loads(RESULTS.read_text())
    elif args.compare:
        data = json.loads(RESULTS.read_text())
        data["compare"] = compare_executors(args.workers)
        data["compare"]["date"] = time.strftime("%Y-%m-%d")
        RESULTS.write_text(json.dumps(data, indent=2) + "\n")
        print(json.dumps(data["compare"], indent=2), flush=True)
    else:
        store = (
            Path(args.store)
            if args.store
            else Path(tempfile.mkdtemp(prefix="hybrid-study-")) / "paper-quick.sqlite"
        )
        if store.exists():
            raise SystemExit(f"{store} exists: the benchmark needs a new store")
        print(f"store: {store}", flush=True)
        data = {
            "benchmark": "study",
            "date": time.strftime("%Y-%m-%d"),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
            "quick": measure(store, args.workers, args.kill_fraction, args.executor),
        }
        if RESULTS.exists() and "compare" in (previous := json.loads(RESULTS.read_text())):
            data["compare"] = previous["compare"]  # a measurement of its own (--compare), with its date
        RESULTS.write_text(json.dumps(data, indent=2) + "\n")
        print(json.dumps(data, indent=2), flush=True)
        if args.report:
            subprocess.run(
                [sys.executable, "-m", "hybrid.cli", "report", str(store), "--out", "docs/study"],
                cwd=ROOT,
                check=True,
            )
    from bench_foundation import write_docs

    write_docs(docs_table(data), "study")
    return 0 if data["quick"]["kill_and_resume"]["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
