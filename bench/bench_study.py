"""The study runner's benchmark: the paper's study in its --quick preset, killed with SIGKILL part
way and resumed, timed; then its report.

One `hybrid study paper --quick` process (128 runs: 64 configurations x 1 trial x 2 tasks, cap
3,000 iterations, stop at the first optimal test episode) is killed with SIGKILL once a third of
its runs are stored; the same command run again must finish the rest, keep every stored result
untouched and run none twice. Written: bench/results/study.json (the times, agent-iterations/s,
the check's outcome, the machine's load), the "study" section of docs/benchmarks.md, and, with
--report, the report (`hybrid report ... --out docs/study/quick`).

    nice -n 10 .venv/bin/python -m bench.bench_study --report     # the batched executor (default)
    nice -n 10 .venv/bin/python -m bench.bench_study --executor local   # one run per worker
    nice -n 10 .venv/bin/python -m bench.bench_study --compare    # local vs batched on 16 runs
    .venv/bin/python -m bench.bench_study --summary                 # rewrite the docs section only
    .venv/bin/python -m bench.bench_study --full studies/paper.sqlite   # the whole study's cost, from its store
    .venv/bin/python -m bench.bench_study --estimate --before DIR   # the same from measured batches, beside DIR's code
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

from bench.common import ROOT, subprocess_lines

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


def account_of_full_study(path: Path, workers: int = 2) -> dict:
    """What a store of the whole paper study says of its cost: the agent-iterations of each task,
    each batch's rate (one worker process, so one core: a batch is the rows one worker started
    together), and the time the missing runs need at the rates of the batches of their task and
    network (each missing run costing the mean of its stored neighbours)."""
    import statistics

    from hybrid.study.spec import paper_study

    spec = paper_study()
    with sqlite3.connect(path, timeout=30) as connection:
        rows = [
            {
                "key": k,
                "task": t,
                "net": json.loads(f)["net"],
                "iterations": i,
                "seconds": sec,
                "worker": w,
                "end": e,
            }
            for k, t, f, i, sec, w, e in connection.execute(
                "SELECT key, task, factors, iterations, seconds, worker, finished FROM results"
            )
        ]
    batches: dict[tuple, list[dict]] = {}
    for row in rows:  # rows of one worker whose batch started within 5 s of each other
        start = row["end"] - row["seconds"]
        key = (row["worker"], row["task"], row["net"], round(start / 5))
        batches.setdefault(key, []).append(row)
    rates: dict[tuple, list[float]] = {}
    measured = []
    for (_, task, net, _), members in batches.items():
        wall = max(r["seconds"] for r in members)
        if len(members) >= 10 and wall > 60:  # a whole batch, not the tail of a killed one
            rate = sum(r["iterations"] for r in members) / wall
            rates.setdefault((task, net), []).append(rate)
            measured.append({"task": task, "net": net, "runs": len(members), "wall_s": wall, "rate": rate})
    done = {r["key"] for r in rows}
    by_group: dict[tuple, list[int]] = {}
    for row in rows:
        by_group.setdefault((row["task"], row["net"]), []).append(row["iterations"])

    def rate_of(task: str, net: str) -> float:
        """The median rate of the batches of this task and network; else the slowest network's of
        this task (a deeper network is slower still); else of all."""
        if (task, net) in rates:
            return statistics.median(rates[(task, net)])
        same_task = [statistics.median(v) for (t, _), v in rates.items() if t == task]
        return min(same_task) if same_task else statistics.median([r for v in rates.values() for r in v])

    missing_s = 0.0
    missing_iterations = 0.0
    missing = [run for run in spec.runs() if run.key not in done]
    unmeasured = sorted(
        {f"{run.task} {run.config['net']}" for run in missing if (run.task, run.config["net"]) not in rates}
    )
    for run in missing:
        cost = statistics.mean(by_group.get((run.task, run.config["net"])) or [spec.iterations])
        missing_iterations += cost
        missing_s += cost / rate_of(run.task, run.config["net"])
    stored_s = sum(r["iterations"] / rate_of(r["task"], r["net"]) for r in rows)
    tasks = {}
    for task in spec.tasks:
        mine = [r for r in rows if r["task"] == task]
        tasks[task] = {
            "runs": len(mine),
            "expected": sum(run.task == task for run in spec.runs()),
            "agent_iterations": sum(r["iterations"] for r in mine),
            "at_cap": sum(r["iterations"] >= spec.iterations for r in mine),
        }
    return {
        "store": path.name,
        "runs": len(rows),
        "expected_runs": len(spec.runs()),
        "tasks": tasks,
        "agent_iterations": sum(r["iterations"] for r in rows),
        "batch_rates": {
            f"{task}|{net}": {"batches": len(v), "median": statistics.median(v), "min": min(v), "max": max(v)}
            for (task, net), v in sorted(rates.items())
        },
        "batches_measured": len(measured),
        "workers": workers,
        "missing_runs": len(missing),
        "estimated_from_other_networks": unmeasured,
        "missing_agent_iterations": missing_iterations,
        "missing_hours": missing_s / workers / 3600,
        "whole_study_hours": (stored_s + missing_s) / workers / 3600,
    }


# study batches in a fresh process of either code, one after another: for each (task, network,
# agents) given, the first ``agents`` runs of that task and network in the paper study's order
# (their factors mixed as the study batches them), stop rules off so that the batch keeps all of
# them; a line of JSON each with its CPU seconds and agent-iterations
STUDY_BATCHES = """
import dataclasses, json, sys, time, torch
from hybrid.domains import resolve
from hybrid.learn.batched import BatchedTrainer
from hybrid.learn.config import TrainConfig
from hybrid.model import load_task
from hybrid.study.spec import paper_study
torch.set_num_threads(1)
iterations, wanted = int(sys.argv[1]), sys.argv[2:]
fields = {f.name for f in dataclasses.fields(TrainConfig)}
tasks = {}
for task_name, net, agents in zip(wanted[::3], wanted[1::3], map(int, wanted[2::3])):
    runs = [r for r in paper_study().runs() if r.task == task_name and r.config["net"] == net][:agents]
    configs = [
        TrainConfig(**{**{k: v for k, v in r.config.items() if k in fields}, "iterations": iterations, "stop": "none"})
        for r in runs
    ]
    if task_name not in tasks:
        tasks[task_name] = load_task(*resolve(*task_name.split("/")))
        # warm-up, untimed: numba's compiled heap code loads on its first call (once a process)
        warm = [dataclasses.replace(c, iterations=60, memory="per") for c in configs[:2]]
        BatchedTrainer(tasks[task_name], warm).run()
    trainer = BatchedTrainer(tasks[task_name], configs)
    start = time.process_time()
    results = trainer.run()
    cpu = time.process_time() - start
    done = sum(r.iterations for r in results)
    print(json.dumps({"key": task_name + "|" + net, "agents": agents, "cpu": cpu, "agent_iterations": done}), flush=True)
"""


SMALL_BATCH = 10  # the second batch size measured, for a batch's cost as its rows empty
REFILLED_JOB = 4  # the refilled schedule's jobs: this many batches' worth of runs, trained a batch at a time


def batch_seconds(runs: list, lengths: dict[str, int], slots: int, cost, refill: bool) -> float:
    """CPU seconds of one job of ``runs`` (Runs, in the job's order; ``lengths``: each run's
    agent-iterations in the study) trained ``slots`` at a time, an iteration with k agents costing
    ``cost(k)`` seconds. Without ``refill`` a row left empty stays empty (the code before); with it,
    a leaving run's row goes to a waiting run as the engine's :func:`~hybrid.learn.batched.next_waiting`
    chooses it, and once no row is left the next ``slots`` runs start."""
    from hybrid.learn.batched import next_waiting
    from hybrid.learn.config import TrainConfig

    configs = [TrainConfig.from_dict(run.config) for run in runs]
    waiting = list(range(len(runs)))
    now, seconds = 0, 0.0
    rows: list[tuple[int, int]] = []  # (run, the iteration it leaves at)
    while rows or waiting:
        if not rows:
            rows = [(k, now + lengths[runs[k].key]) for k in waiting[:slots]]
            waiting = waiting[slots:]
        leaves = min(end for _, end in rows)
        seconds += (leaves - now) * cost(len(rows))
        now = leaves
        kept = []
        for k, end in rows:
            if end > now:
                kept.append((k, end))
                continue
            joining = next_waiting(configs, waiting, configs[k]) if refill else None
            if joining is not None:
                waiting.remove(joining)
                kept.append((joining, now + lengths[runs[joining].key]))
        rows = kept
    return seconds


def estimate_full_study(
    before: Path | None, agents: int = 40, iterations: int = 300, workers: int = 2
) -> dict:
    """The whole paper study's cost on this code (and on the code in ``before``, alternately, a
    fresh process each) from measured batch rates: batches of ``agents`` and of
    :data:`SMALL_BATCH` agents of each task and network (:data:`STUDY_BATCHES`), agent-iterations per
    CPU second, make a cost per iteration of a batch of k agents, a + b k; the committed study's
    runs (studies/paper-full, each run's agent-iterations) are then trained as each code
    schedules them: this code's jobs (the executor's, rows refilled by waiting runs) and the
    code before's (batches of ``agents`` whose rows empty as runs leave), over the workers."""
    import gzip

    from hybrid.study.executors import batches
    from hybrid.study.spec import paper_study

    lengths: dict[str, int] = {}
    for part in sorted((ROOT / "studies" / "paper-full").glob("*.jsonl.gz")):
        with gzip.open(part, "rt") as rows:
            for line in rows:
                row = json.loads(line)
                if "task" in row:
                    lengths[row["key"]] = row["iterations"]
    runs = [run for run in paper_study().runs() if run.key in lengths]
    groups = sorted({(run.task, run.config["net"]) for run in runs})
    codes = {"after": ROOT, **({"before": before} if before is not None else {})}
    # the rates measured so far (a killed estimate resumes from them; the file goes at the end)
    partial = ROOT / "bench" / "results" / "study_estimate_partial.json"
    rates: dict[str, dict[str, dict[int, float]]] = {which: {} for which in codes}
    if partial.is_file():
        for which, by in json.loads(partial.read_text()).items():
            if which in rates:
                rates[which] = {key: {int(size): v for size, v in r.items()} for key, r in by.items()}
    for task in sorted({task for task, _ in groups}):  # one process a task for each code, alternately
        for which, folder in codes.items():
            asked = [
                value
                for t, net in groups
                if t == task
                for size in (agents, SMALL_BATCH)
                if size not in rates[which].get(f"{task}|{net}", {})
                for value in (task, net, size)
            ]
            if not asked:
                continue
            for line in subprocess_lines(folder, STUDY_BATCHES, iterations, *asked):
                rate = line["agent_iterations"] / line["cpu"]
                rates[which].setdefault(line["key"], {})[line["agents"]] = rate
            partial.write_text(json.dumps(rates))
            print(
                task,
                which,
                {k: {n: round(v) for n, v in r.items()} for k, r in rates[which].items()},
                flush=True,
            )

    def cost_of(which: str, key: str):
        """Seconds of one iteration of a batch of k agents, a + b k, through the two measured sizes."""
        big, small = agents / rates[which][key][agents], SMALL_BATCH / rates[which][key][SMALL_BATCH]
        per_agent = (big - small) / (agents - SMALL_BATCH)
        fixed = small - SMALL_BATCH * per_agent
        return lambda k: fixed + per_agent * k

    schedules = {  # refilled: jobs of 4 batches' worth (the whole group of 160 in the paper study)
        "refilled": batches(runs, agents, REFILLED_JOB * agents),
        "emptying": batches(runs, agents),
    }
    hours: dict[str, dict[str, float]] = {}
    for which in codes:
        for schedule, jobs in schedules.items():
            if which == "before" and schedule == "refilled":
                continue  # the code before has no refill
            seconds = [
                batch_seconds(
                    job,
                    lengths,
                    agents,
                    cost_of(which, f"{job[0].task}|{job[0].config['net']}"),
                    schedule == "refilled",
                )
                for job in jobs
            ]
            free = [0.0] * workers  # the pool: each job to the worker free first
            for job_seconds in seconds:
                free[free.index(min(free))] += job_seconds
            hours[f"{which}, {schedule}"] = {
                "cpu_hours_over_workers": round(sum(seconds) / workers / 3600, 2),
                "last_worker_hours": round(max(free) / 3600, 2),
                "jobs": len(jobs),
            }
    partial.unlink(missing_ok=True)
    return {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "agents": agents,
        "small_batch": SMALL_BATCH,
        "iterations": iterations,
        "workers": workers,
        "runs": len(runs),
        "load_average": round(os.getloadavg()[0], 1),
        "agent_iterations": {
            f"{t}|{n}": sum(lengths[r.key] for r in runs if (r.task, r.config["net"]) == (t, n))
            for t, n in groups
        },
        "batch_rates_per_cpu_s": {
            w: {k: {str(size): round(v, 1) for size, v in by.items()} for k, by in r.items()}
            for w, r in rates.items()
        },
        "whole_study_hours": hours,
    }


def full_table(full: dict, date: str) -> str:
    at_least = "at least " if full["estimated_from_other_networks"] else ""
    hours = (
        f"about **{full['whole_study_hours']:.1f} hours of the 2 cores** (the 90-minute target is missed by a "
        f"factor of {full['whole_study_hours'] / 1.5:.1f})"
    )
    lines = [
        f"The whole study's cost, from its store (`bench/bench_study.py --full STORE`, {date}): "
        f"{full['runs']:,} of {full['expected_runs']:,} runs stored, {full['agent_iterations'] / 1e6:.1f}M "
        "agent-iterations; the batched executor, 2 workers, `--batch 40`, this 2-core machine shared with other "
        "work at a higher priority.",
        "",
        "| task | runs stored | at the 150K cap | agent-iterations |",
        "|---|---|---|---|",
        *(
            f"| {task} | {t['runs']} of {t['expected']} | {t['at_cap']} | {t['agent_iterations'] / 1e6:.1f}M |"
            for task, t in full["tasks"].items()
        ),
        "",
        "A batch's rate: its agent-iterations over its wall clock, in one worker process (one core). "
        "The batches whose runs leave early shrink, and so slow down; those at the cap keep all 40.",
        "",
        "| task | network | batches | agent-iterations/s per core, median (min-max) |",
        "|---|---|---|---|",
        *(
            f"| {key.split('|')[0]} | {key.split('|')[1]} | {r['batches']} | {r['median']:,.0f} "
            f"({r['min']:,.0f}-{r['max']:,.0f}) |"
            for key, r in full["batch_rates"].items()
        ),
        "",
        f"At these rates the whole study took {hours}: each run's agent-iterations at the median rate of "
        "its task and network's batches, over the 2 workers."
        if not full["missing_runs"]
        else f"At these rates the whole study needs {at_least}{hours}; the {full['missing_runs']} runs still "
        f"missing need {at_least}about {full['missing_hours']:.1f} hours "
        f"({full['missing_agent_iterations'] / 1e6:.0f}M agent-iterations, each missing run costed at the mean of "
        "the stored runs of its task and network, at the rate of its task and network's batches"
        + (
            "; the networks with no batch stored yet ("
            + ", ".join(full["estimated_from_other_networks"])
            + ") at the rate of their task's slowest network so far, which a deeper network does not reach: "
            "a lower bound)."
            if full["estimated_from_other_networks"]
            else ")."
        ),
    ]
    return "\n".join(lines)


def docs_table(data: dict) -> str:
    q = data["quick"]
    check = q["kill_and_resume"]
    verdict = "within" if q["wall_s"] <= q["target_s"] else "over"
    return "\n".join(
        [
            f"Command: `nice -n 10 .venv/bin/python -m bench.bench_study{' --report' if data.get('report') else ''}` "
            f"({data['date']}, {data['machine']}). "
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
            *(
                [full_table(data["full"], data["full"]["date"])]
                if "full" in data
                else [
                    "The full study (1,280 runs, cap 150K) is not timed here; `--full STORE` accounts for one from "
                    "its store."
                ]
            ),
            *([("\n" + estimate_table(data["estimate"]))] if "estimate" in data else []),
        ]
    )


def estimate_table(estimate: dict) -> str:
    """The docs lines of an estimate of the whole study from measured batches (--estimate)."""
    if "small_batch" not in estimate:  # measured before the estimate took two batch sizes
        return _estimate_table_one_size(estimate)
    codes = list(estimate["batch_rates_per_cpu_s"])
    big, small = str(estimate["agents"]), str(estimate["small_batch"])
    lines = [
        f"The whole study estimated from measured batches (`nice -n 10 .venv/bin/python -m bench.bench_study "
        f"--estimate --before DIR --iterations {estimate['iterations']}`, {estimate['date']}, DIR a checkout of commit 5d6c799, the engine before "
        f"issue 23): batches of {big} and of {small} agents of each task and network, the study's first runs of "
        f"it (their factors mixed as the study batches them), {estimate['iterations']} iterations with the stop "
        "rules off, a fresh process of either code alternately; agent-iterations per CPU second, which make a "
        "cost per iteration of a batch of k agents, a + b k. The committed study's "
        f"{estimate['runs']:,} runs, each with its own agent-iterations, are then scheduled as each code "
        "trains them: the code before in batches of 40 whose rows empty as runs leave; this code so too "
        "(emptying), and in jobs of 4 batches' worth of runs where a leaving run's row is taken by a waiting run "
        "(refilled), each job's worker the first free one, "
        f"over {estimate['workers']} cores (load average {estimate['load_average']}).",
        "",
        "| task | network | agent-iterations | "
        + " | ".join(f"{c} K={big} | {c} K={small}" for c in codes)
        + " |",
        "|---|---|---|" + "---|---|" * len(codes),
    ]
    for key, count in estimate["agent_iterations"].items():
        task, net = key.split("|")
        rates = " | ".join(
            f"{estimate['batch_rates_per_cpu_s'][c][key][big]:,.0f} | {estimate['batch_rates_per_cpu_s'][c][key][small]:,.0f}"
            for c in codes
        )
        lines.append(f"| {task} | {net} | {count / 1e6:.1f}M | {rates} |")
    lines += [
        "",
        "| code, schedule | jobs | CPU hours / 2 cores | the busier worker's hours |",
        "|---|---|---|---|",
    ]
    for name, h in estimate["whole_study_hours"].items():
        lines.append(
            f"| {name} | {h['jobs']} | {h['cpu_hours_over_workers']:.1f} | {h['last_worker_hours']:.1f} |"
        )
    hours = estimate["whole_study_hours"]
    if "before, emptying" in hours and "after, refilled" in hours:
        a, b = (
            hours["after, refilled"]["cpu_hours_over_workers"],
            hours["before, emptying"]["cpu_hours_over_workers"],
        )
        lines += [
            "",
            f"The whole study: {a:.1f} hours of the 2 cores on this code against {b:.1f} before ({b / a:.2f}x; "
            "issue 23's target: at most 5). The measured batches are short: a run at the cap fills a memory of "
            "100,000 transitions and its heap, which these do not.",
        ]
    return "\n".join(lines)


def _estimate_table_one_size(estimate: dict) -> str:
    """An estimate of the format before the two batch sizes (one K=40 batch a task and network): its docs lines."""
    codes = list(estimate["batch_rates_per_cpu_s"])
    lines = [
        f"The whole study estimated from measured batches (`python -m bench.bench_study --estimate --before DIR`, "
        f"{estimate['date']}, DIR a checkout of commit 5d6c799, the engine before issue 23): one batch of each task "
        f"and network, the study's first {estimate['agents']} runs of it (their factors mixed as the study batches "
        f"them), {estimate['iterations']} iterations with the stop rules off, a fresh process of either code "
        "alternately; agent-iterations per CPU second; each task and network's agent-iterations in the committed "
        f"study at that rate, over {estimate['workers']} cores (load average {estimate['load_average']}).",
        "",
        "| task | network | agent-iterations | " + " | ".join(f"{c} (it/CPU s)" for c in codes) + " |",
        "|---|---|---|" + "---|" * len(codes),
    ]
    for key, count in estimate["agent_iterations"].items():
        task, net = key.split("|")
        rates = " | ".join(f"{estimate['batch_rates_per_cpu_s'][c][key]:,.0f}" for c in codes)
        lines.append(f"| {task} | {net} | {count / 1e6:.1f}M | {rates} |")
    hours = ", ".join(f"{c} {h:.1f} hours" for c, h in estimate["whole_study_hours"].items())
    lines += [
        "",
        f"The whole study at these rates: {hours} of the 2 cores (issue 23's target: at most 5). The batches "
        "are short: a run at the cap fills a memory of 100,000 transitions and its heap, which these do not.",
    ]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", choices=["local", "batched"], default="batched")
    parser.add_argument("--kill-fraction", type=float, default=1 / 3)
    parser.add_argument("--store", help="the study's store (default: a new temporary folder)")
    parser.add_argument("--report", action="store_true", help="then write the report into docs/study/quick")
    parser.add_argument("--summary", action="store_true", help="only rewrite the docs section")
    parser.add_argument(
        "--compare", action="store_true", help="only time the local and batched executors on 16 runs"
    )
    parser.add_argument("--full", metavar="STORE", help="only account for the whole study from its store")
    parser.add_argument(
        "--estimate",
        action="store_true",
        help="only estimate the whole study's cost from one measured batch of each task and network",
    )
    parser.add_argument(
        "--before", type=Path, help="--estimate: a checkout of earlier code to estimate beside"
    )
    parser.add_argument(
        "--iterations",
        type=int,
        default=300,
        help="--estimate: iterations of each measured batch (default 300)",
    )
    args = parser.parse_args()
    if args.estimate:
        data = json.loads(RESULTS.read_text())
        data["estimate"] = estimate_full_study(
            args.before.resolve() if args.before else None, iterations=args.iterations
        )
        RESULTS.write_text(json.dumps(data, indent=2) + "\n")
        print(json.dumps(data["estimate"], indent=2), flush=True)
        return 0
    if args.summary:
        data = json.loads(RESULTS.read_text())
    elif args.full:
        data = json.loads(RESULTS.read_text())
        data["full"] = account_of_full_study(Path(args.full), args.workers)
        data["full"]["date"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        RESULTS.write_text(json.dumps(data, indent=2) + "\n")
        print(json.dumps(data["full"], indent=2), flush=True)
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
        from bench.common import cpu_description

        print(f"store: {store}", flush=True)
        data = {
            "benchmark": "study",
            "date": time.strftime("%Y-%m-%d"),
            "machine": f"{cpu_description()}, Python {platform.python_version()}",
            "quick": measure(store, args.workers, args.kill_fraction, args.executor),
            "report": bool(args.report),  # whether docs/study/quick was written from this run's store
        }
        if RESULTS.exists() and "compare" in (previous := json.loads(RESULTS.read_text())):
            data["compare"] = previous["compare"]  # a measurement of its own (--compare), with its date
        if RESULTS.exists() and "full" in (previous := json.loads(RESULTS.read_text())):
            data["full"] = previous["full"]  # so is the whole study's account (--full)
        if RESULTS.exists() and "estimate" in (previous := json.loads(RESULTS.read_text())):
            data["estimate"] = previous["estimate"]  # and its estimate from measured batches (--estimate)
        RESULTS.write_text(json.dumps(data, indent=2) + "\n")
        print(json.dumps(data, indent=2), flush=True)
        if args.report:
            subprocess.run(
                [sys.executable, "-m", "hybrid.cli", "report", str(store), "--out", "docs/study/quick"],
                cwd=ROOT,
                check=True,
            )
    from bench.common import write_docs

    write_docs(docs_table(data), "study")
    return 0 if data["quick"]["kill_and_resume"]["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
