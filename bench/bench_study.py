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
    .venv/bin/python -m bench.bench_study --breakdown   # where those hours go: network, task, memory, the maths
    .venv/bin/python -m bench.bench_study --floor       # the least hours its maths alone could take here
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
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
        # warm-up, untimed: numba's compiled code loads on its first call (once a process; the
        # generators' draws from 8 agents on)
        warm = [dataclasses.replace(c, iterations=60, memory="per") for c in configs[:8]]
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


def batch_segments(runs: list, lengths: dict[str, int], slots: int, refill: bool) -> list[tuple[int, int]]:
    """How one job of ``runs`` (Runs, in the job's order; ``lengths``: each run's agent-iterations
    in the study) is trained ``slots`` at a time: (k, iterations) pieces, the batch holding k agents
    for that many iterations. Without ``refill`` a row left empty stays empty (the code before, and
    the executor's jobs of one batch); with it, a leaving run's row goes to a waiting run as the
    engine's :func:`~hybrid.learn.batched.next_waiting` chooses it, and once no row is left the next
    ``slots`` runs start."""
    from hybrid.learn.batched import next_waiting
    from hybrid.learn.config import TrainConfig

    configs = [TrainConfig.from_dict(run.config) for run in runs]
    waiting = list(range(len(runs)))
    now = 0
    segments: list[tuple[int, int]] = []
    rows: list[tuple[int, int]] = []  # (run, the iteration it leaves at)
    while rows or waiting:
        if not rows:
            rows = [(k, now + lengths[runs[k].key]) for k in waiting[:slots]]
            waiting = waiting[slots:]
        leaves = min(end for _, end in rows)
        if leaves > now:
            segments.append((len(rows), leaves - now))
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
    return segments


def batch_seconds(runs: list, lengths: dict[str, int], slots: int, cost, refill: bool) -> float:
    """CPU seconds of one job (see :func:`batch_segments`), an iteration with k agents costing
    ``cost(k)`` seconds."""
    return sum(iterations * cost(k) for k, iterations in batch_segments(runs, lengths, slots, refill))


def study_lengths(field: str = "iterations") -> dict[str, int]:
    """Each run of the committed study (studies/paper-full's parts) by key: its ``field``."""
    import gzip

    lengths: dict[str, int] = {}
    for part in sorted((ROOT / "studies" / "paper-full").glob("*.jsonl.gz")):
        with gzip.open(part, "rt") as rows:
            for line in rows:
                row = json.loads(line)
                if "task" in row:
                    lengths[row["key"]] = row[field]
    return lengths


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
    from hybrid.study.executors import batches
    from hybrid.study.spec import paper_study

    lengths = study_lengths()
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


# the study's own batches (its emptying jobs of 40: one task, network, target source and replay
# memory each, their estimates and rewards mixed) in a fresh process a task and network: each batch
# of the jobs asked at each size asked (a spread of its runs for a smaller size), stop rules off,
# the maths (the stacked forward products, the written-out backward pass with the loss's gradient
# in Q, the fused Adam call) clocked by the thread's CPU time around it, then a test episode's cost
# on eight of its agents (what EpisodeBook runs when one is due: the greedy episode and the values
# along the reference plan); a line of JSON each
STUDY_BATCH_SHARES = """
import dataclasses, json, sys, time, torch
from hybrid.domains import resolve
from hybrid.learn import batched
from hybrid.learn.config import TrainConfig
from hybrid.learn.episodes import greedy_episode, state_values
from hybrid.model import load_task
from hybrid.study.executors import batches
from hybrid.study.spec import paper_study
torch.set_num_threads(1)
iterations, task_name, net = int(sys.argv[1]), sys.argv[2], sys.argv[3]
sizes, jobs = [int(x) for x in sys.argv[4].split(",")], [int(x) for x in sys.argv[5].split(",")]
spent, depth = [0.0], [0]
def clocked(function):  # the outermost maths call only (the engine steps Adam inside the backward pass)
    def call(*args, **kwargs):
        depth[0] += 1
        start = time.thread_time()
        try:
            return function(*args, **kwargs)
        finally:
            depth[0] -= 1
            if not depth[0]:
                spent[0] += time.thread_time() - start
    return call
for name in ("stacked_forward", "stacked_backward", "adam_step"):
    setattr(batched, name, clocked(getattr(batched, name)))
torch.autograd.grad = clocked(torch.autograd.grad)
fields = {f.name for f in dataclasses.fields(TrainConfig)}
runs = [r for r in paper_study().runs() if r.task == task_name and r.config["net"] == net]
group = batches(runs, 40)
task = load_task(*resolve(*task_name.split("/")))
def configs_of(chosen, its):
    return [TrainConfig(**{**{k: v for k, v in r.config.items() if k in fields}, "iterations": its, "stop": "none"})
            for r in chosen]
# warm-up, untimed: numba's compiled code loads on its first call (once a process; the generators'
# draws from 8 agents on)
batched.BatchedTrainer(task, [dataclasses.replace(c, memory="per") for c in configs_of(group[0][:8], 60)]).run()
for j in jobs:
    job = group[j]
    for size in sizes:
        chosen = job if size >= len(job) else job[:: len(job) // size][:size]
        trainer = batched.BatchedTrainer(task, configs_of(chosen, iterations))
        spent[0] = 0.0
        start = time.process_time()
        results = trainer.run()
        cpu, maths = time.process_time() - start, spent[0]
        tested = trainer.agents_at_start[:8]
        start, steps = time.thread_time(), 0
        for a in tested:
            steps += greedy_episode(a.book.test_env, a.agent).length
            state_values(a.agent, a.book.test_env, a.book.reference_states)
        test_s = (time.thread_time() - start) / len(tested)
        c = trainer.configs[0]
        print(json.dumps({"key": "|".join((task_name, net, c.source, c.memory)), "job": j, "agents": len(chosen),
                          "iterations": iterations, "cpu": cpu, "maths": maths, "test_episode_s": test_s,
                          "test_episode_steps": steps / len(tested),
                          "agent_iterations": sum(r.iterations for r in results)}), flush=True)
"""


def breakdown_of_study(iterations: int = 400, workers: int = 2, sizes: tuple[int, int] = (40, 10)) -> dict:
    """Where the whole paper study's CPU hours go on this code: each of the study's own batches
    (its 32 jobs of 40, :func:`~hybrid.study.executors.batches`, each one task, network, target
    source and replay memory) measured at ``sizes`` agents (:data:`STUDY_BATCH_SHARES`, a fresh
    process a task and network), the maths clocked apart; a cost per iteration of a batch of k
    agents, a + b k, for the whole step and for the maths; each job's runs, with their
    agent-iterations in the committed study, trained as the executor trains them (rows emptying as
    runs leave: :func:`batch_segments`), plus each run's test episodes (its episodes in the
    committed study over test_every) at the measured cost of one. The hours by task and network,
    by replay memory and by target source, and each family's share outside the maths at the batch
    sizes it really runs."""
    from hybrid.learn.config import TrainConfig
    from hybrid.study.executors import batches
    from hybrid.study.spec import paper_study

    lengths, episodes = study_lengths(), study_lengths("episodes")
    runs = [run for run in paper_study().runs() if run.key in lengths]
    jobs = batches(runs, max(sizes))
    partial = ROOT / "bench" / "results" / "study_breakdown_partial.json"
    measured: dict[str, dict[str, dict]] = json.loads(partial.read_text()) if partial.is_file() else {}
    groups: dict[tuple[str, str], list[int]] = {}
    for job in jobs:
        groups.setdefault((job[0].task, job[0].config["net"]), [])
    for task, net in groups:
        members = [run for run in runs if run.task == task and run.config["net"] == net]
        numbers = [
            str(j)
            for j, job in enumerate(batches(members, max(sizes)))
            if any(str(size) not in measured.get(_job_key(job), {}) for size in sizes)
        ]
        if not numbers:
            continue
        arguments = (iterations, task, net, ",".join(map(str, sizes)), ",".join(numbers))
        for line in subprocess_lines(ROOT, STUDY_BATCH_SHARES, *arguments):
            measured.setdefault(line["key"], {})[str(line["agents"])] = line
        partial.write_text(json.dumps(measured))
        print(
            task,
            net,
            {
                k: {n: round(v["agent_iterations"] / v["cpu"]) for n, v in r.items()}
                for k, r in measured.items()
                if k.startswith(f"{task}|{net}|")
            },
            flush=True,
        )

    def linear(key: str, field: str):
        """Seconds of ``field`` per iteration of a batch of k agents, a + b k, through the two sizes."""
        big, small = (measured[key][str(size)] for size in sizes)
        at_big, at_small = big[field] / big["iterations"], small[field] / small["iterations"]
        per_agent = (at_big - at_small) / (sizes[0] - sizes[1])
        return lambda k: at_small + per_agent * (k - sizes[1])

    families: dict[str, dict] = {}
    for job in jobs:
        key = _job_key(job)
        total, maths = linear(key, "cpu"), linear(key, "maths")
        segments = batch_segments(job, lengths, max(sizes), refill=False)
        config = TrainConfig.from_dict(job[0].config)
        tests = sum(episodes[run.key] // config.test_every for run in job)
        test_s = tests * statistics.mean(measured[key][str(size)]["test_episode_s"] for size in sizes)
        row = families.setdefault(
            key,
            {
                "agent_iterations": 0,
                "step_s": 0.0,
                "maths_s": 0.0,
                "test_s": 0.0,
                "tests": 0,
                "full_iterations": 0,
                "iterations": 0,
            },
        )
        row["agent_iterations"] += sum(lengths[run.key] for run in job)
        row["step_s"] += sum(n * total(k) for k, n in segments)
        row["maths_s"] += sum(n * maths(k) for k, n in segments)
        row["test_s"] += test_s
        row["tests"] += tests
        row["iterations"] += sum(n for _, n in segments)
        row["full_iterations"] += sum(n for k, n in segments if k == max(sizes))
        row["fixed_s"] = row.get("fixed_s", 0.0) + sum(n * total(0) for _, n in segments)
    whole = sum(r["step_s"] + r["test_s"] for r in families.values())
    # the executor's other choice: refilled jobs of up to 4 batches' worth, each worker taking the next
    # job (as the pool does), and the longest jobs first (the pool does not know them beforehand)
    schedules = {}
    for per_job in (1, 4):
        seconds = [
            sum(
                n * linear(_job_key(job), "cpu")(k)
                for k, n in batch_segments(job, lengths, max(sizes), refill=per_job > 1)
            )
            for job in (batches(runs, max(sizes), per_job * max(sizes)) if per_job > 1 else jobs)
        ]
        for order, listed in (("as listed", seconds), ("longest first", sorted(seconds, reverse=True))):
            free = [0.0] * workers
            for job_seconds in listed:
                free[free.index(min(free))] += job_seconds
            schedules[f"jobs of {per_job * max(sizes)}, {order}"] = {
                "jobs": len(seconds),
                "cpu_hours_over_workers": round(sum(seconds) / workers / 3600, 2),
                "busier_worker_hours": round(max(free) / 3600, 2),
            }

    def summed(part: Callable[[str], str]) -> dict[str, dict]:
        out: dict[str, dict] = {}
        for key, r in families.items():
            o = out.setdefault(
                part(key),
                {
                    "agent_iterations": 0,
                    "step_s": 0.0,
                    "maths_s": 0.0,
                    "test_s": 0.0,
                    "iterations": 0,
                    "full_iterations": 0,
                },
            )
            for name in o:
                o[name] += r[name]
        return {
            name: {
                "agent_iterations": o["agent_iterations"],
                "hours": round((o["step_s"] + o["test_s"]) / workers / 3600, 3),
                "share_of_study": round((o["step_s"] + o["test_s"]) / whole, 3),
                "outside_maths_share": round(1 - o["maths_s"] / (o["step_s"] + o["test_s"]), 3),
                "test_episodes_share": round(o["test_s"] / (o["step_s"] + o["test_s"]), 3),
                "iterations_at_full_batch": round(o["full_iterations"] / o["iterations"], 3),
                "agent_iterations_per_cpu_s": round(o["agent_iterations"] / (o["step_s"] + o["test_s"]), 1),
            }
            for name, o in sorted(out.items(), key=lambda item: -(item[1]["step_s"] + item[1]["test_s"]))
        }

    at_full = {
        key: {
            "rate": round(
                measured[key][str(max(sizes))]["agent_iterations"] / measured[key][str(max(sizes))]["cpu"], 1
            ),
            "outside_maths_share": round(
                1 - measured[key][str(max(sizes))]["maths"] / measured[key][str(max(sizes))]["cpu"], 3
            ),
        }
        for key in families
    }
    partial.unlink(missing_ok=True)
    return {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "iterations": iterations,
        "sizes": list(sizes),
        "workers": workers,
        "runs": len(runs),
        "jobs": len(jobs),
        "load_average": round(os.getloadavg()[0], 1),
        "whole_study_hours": round(whole / workers / 3600, 2),
        "by_task_and_network": summed(lambda key: "|".join(key.split("|")[:2])),
        "by_memory": summed(lambda key: key.split("|")[3]),
        "by_source": summed(lambda key: key.split("|")[2]),
        "by_task_network_memory": summed(lambda key: "|".join(key.split("|")[i] for i in (0, 1, 3))),
        "batches_at_full_size": at_full,
        "fixed_cost_hours": round(sum(r["fixed_s"] for r in families.values()) / workers / 3600, 2),
        "schedules": schedules,
        "measured": measured,
    }


def _job_key(job: list) -> str:
    """A study job's kind: task, network, target source, replay memory (what its runs share)."""
    config = job[0].config
    return "|".join((job[0].task, config["net"], config["source"], config["memory"]))


def breakdown_table(breakdown: dict) -> str:
    """The docs lines of where the study's hours go (--breakdown)."""
    sizes = breakdown["sizes"]
    lines = [
        f"Where the study's hours go (`nice -n 10 .venv/bin/python -m bench.bench_study --breakdown --iterations "
        f"{breakdown['iterations']}`, {breakdown['date']}, load average {breakdown['load_average']}): each of the "
        f"study's own {breakdown['jobs']} batches (one task, network, target source and replay memory each, "
        f"estimates and rewards mixed) measured at {sizes[0]} and {sizes[1]} agents for {breakdown['iterations']} "
        "iterations (stop rules off), the maths (stacked forward products, the written-out backward pass with "
        "the loss's gradient in Q, the fused Adam call) clocked apart by thread CPU time; a cost a + b k per "
        "iteration of a batch of k agents for the step and for its maths; the committed study's runs trained as "
        "the executor trains them (batches of 40 whose rows empty as runs leave) plus their test episodes (each "
        "run's episodes in the store over test_every, at the cost of one measured on the batch's agents). "
        f"Whole study: {breakdown['whole_study_hours']:.1f} hours of the 2 cores.",
        "",
        "| task | network | agent-iterations | hours / 2 cores | share of the study | iterations at 40 agents "
        "| outside the maths, as run | of it test episodes | outside the maths at 40 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    full = breakdown["batches_at_full_size"]
    for name, r in breakdown["by_task_and_network"].items():
        task, net = name.split("|")
        at_40 = [v["outside_maths_share"] for key, v in full.items() if key.startswith(name + "|")]
        lines.append(
            f"| {task} | {net} | {r['agent_iterations'] / 1e6:.1f}M | {r['hours']:.2f} | {r['share_of_study']:.0%} | "
            f"{r['iterations_at_full_batch']:.0%} | {r['outside_maths_share']:.0%} | {r['test_episodes_share']:.1%} "
            f"| {min(at_40):.0%}-{max(at_40):.0%} |"
        )
    lines += [
        "",
        "| replay memory / target source | hours / 2 cores | share | outside the maths, as run |",
        "|---|---|---|---|",
    ]
    for part in ("by_memory", "by_source"):
        for name, r in breakdown[part].items():
            lines.append(
                f"| {name} | {r['hours']:.2f} | {r['share_of_study']:.0%} | {r['outside_maths_share']:.0%} |"
            )
    if "schedules" in breakdown:
        lines += [
            "",
            "| the executor's jobs (the same batch costs) | jobs | CPU hours / 2 cores | the busier worker's hours |",
            "|---|---|---|---|",
            *(
                f"| {name} | {h['jobs']} | {h['cpu_hours_over_workers']:.2f} | {h['busier_worker_hours']:.2f} |"
                for name, h in breakdown["schedules"].items()
            ),
        ]
    families = breakdown["by_task_and_network"]
    outside = sum(r["hours"] * r["outside_maths_share"] for r in families.values())
    (top, first), (second, then) = list(families.items())[:2]
    lines += [
        "",
        f"Most of the hours: {top.replace('|', ' ')} ({first['share_of_study']:.0%}) and {second.replace('|', ' ')} "
        f"({then['share_of_study']:.0%}), their batches at 40 agents for {first['iterations_at_full_batch']:.0%} and "
        f"{then['iterations_at_full_batch']:.0%} of their iterations, {first['outside_maths_share']:.0%} and "
        f"{then['outside_maths_share']:.0%} of their time outside the maths. Outside the maths in all: "
        f"{outside:.1f} of the {breakdown['whole_study_hours']:.1f} hours, so that removing every cost but the maths "
        f"would leave {breakdown['whole_study_hours'] - outside:.1f} hours"
        + (
            f" (of the outside, the fixed cost of an iteration, whatever its agents, the a of a + b k: "
            f"{breakdown['fixed_cost_hours']:.1f} hours)"
            if "fixed_cost_hours" in breakdown
            else ""
        )
        + ": the study's time is mostly its "
        "products, and where work pays is the maths of the deep networks at full batches; the shallow networks' "
        "overhead (DRL1: half its time) holds few hours. Replay memory and target source split the hours about "
        "evenly.",
    ]
    return "\n".join(lines)


def arithmetic_floor(agents: int = 40, rounds: int = 15, calls: int = 10, workers: int = 2) -> dict:
    """The least CPU hours the whole paper study could take on this machine with nothing but its
    maths: for each task, network and target source of the study, the engine's own products at
    ``agents`` agents (:func:`family_floor`); each run of the committed study then costs its
    agent-iterations at its family's floor per agent-iteration, over ``workers``."""
    import torch

    from hybrid.domains import resolve
    from hybrid.model import load_task
    from hybrid.study.spec import paper_study

    torch.set_num_threads(1)
    lengths = study_lengths()
    runs = [run for run in paper_study().runs() if run.key in lengths]
    by_family: dict[tuple[str, str, str], int] = {}
    for run in runs:
        family = (run.task, run.config["net"], run.config["source"])
        by_family[family] = by_family.get(family, 0) + lengths[run.key]
    measured: dict[str, dict] = {}
    for task_name in sorted({task for task, _, _ in by_family}):
        task = load_task(*resolve(*task_name.split("/")))
        for net in sorted({n for t, n, _ in by_family if t == task_name}):
            for source, figures in family_floor(task, net, agents, rounds, calls).items():
                key = "|".join((task_name, net, source))
                measured[key] = figures
                print(key, figures, flush=True)
    floor_s = sum(n / measured["|".join(f)]["floor_agent_iterations_per_cpu_s"] for f, n in by_family.items())
    products_s = sum(
        n / measured["|".join(f)]["products_only_agent_iterations_per_cpu_s"] for f, n in by_family.items()
    )
    flop = sum(n * measured["|".join(f)]["flop_per_agent_iteration"] for f, n in by_family.items())
    square_gflops = max(m["gflops"]["square product"] for m in measured.values())
    return {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "agents": agents,
        "rounds": rounds,
        "load_average": round(os.getloadavg()[0], 1),
        "workers": workers,
        "agent_iterations": sum(by_family.values()),
        "flop": flop,
        "floor_hours": round(floor_s / workers / 3600, 2),
        "products_only_hours": round(products_s / workers / 3600, 2),
        "at_square_product_rate_hours": round(flop / (square_gflops * 1e9) / workers / 3600, 2),
        "square_product_gflops": square_gflops,
        "families": measured,
    }


def family_floor(task, net: str, agents: int, rounds: int, calls: int) -> dict[str, dict]:
    """One network's maths alone at ``agents`` agents, on the stacks of a real batch (its shapes, its
    Adam blocks), for either target source (by source): :func:`~hybrid.learn.nets.stacked_forward`
    for the acting row and the update's s and s' rows (two products of 32 rows with a target network,
    one of 64 without), :func:`~hybrid.learn.batched.stacked_backward` over 32 rows,
    :func:`~hybrid.learn.batched.adam_step` over every parameter, and a 1,024 x 1,024 product beside
    them; each the least thread CPU time of ``rounds`` interleaved rounds of ``calls`` calls. The FLOP
    are counted from the shapes."""
    import dataclasses

    import torch

    from hybrid.learn.batched import BatchedTrainer, adam_step, stacked_backward
    from hybrid.learn.config import TrainConfig
    from hybrid.learn.nets import denormals_flushed, stacked_forward

    generator = torch.Generator().manual_seed(0)
    config = TrainConfig(net=net, source="target", iterations=10, stop="none")
    trainer = BatchedTrainer(task, [dataclasses.replace(config, seed=s) for s in range(agents)])
    live = [p.value() for p in trainer.params]
    targets = [t.clone() for t in live]
    inputs, outputs, rows = live[0].shape[1], live[-1].shape[1], config.batch_size

    def states(count: int) -> torch.Tensor:
        return (torch.rand(agents, count, inputs, generator=generator) < 0.3).float()

    acting, s, s_next, both = states(1), states(rows), states(rows), states(2 * rows)
    kept: list[torch.Tensor] = []
    stacked_forward(live, s, kept)
    gradient = torch.randn(agents, rows, outputs, generator=generator)
    gradients = stacked_backward(live, kept, gradient)
    blocks, steps = trainer._adam_blocks(None)
    square = torch.rand(1024, 1024, generator=generator)

    def with_target() -> None:  # s through the live networks, s' through the targets
        stacked_forward(live, s, [])
        stacked_forward(targets, s_next)

    parts = {
        "acting forward": lambda: stacked_forward(live, acting),
        "update forward, target": with_target,
        "update forward, trainable": lambda: stacked_forward(live, both, []),  # s and s', one product
        "backward": lambda: stacked_backward(live, kept, gradient),
        "Adam": lambda: adam_step(trainer.params, gradients, config.learning_rate, blocks, steps),
        "square product": lambda: torch.mm(square, square),
    }
    best = dict.fromkeys(parts, float("inf"))
    with torch.no_grad(), denormals_flushed():
        for _ in range(rounds):
            for name, part in parts.items():
                start = time.thread_time()
                for _ in range(calls):
                    part()
                best[name] = min(best[name], (time.thread_time() - start) / calls)
    shapes = [tuple(p.shape[1:]) for p in live[::2]]  # (in, out) a layer
    per_row = sum(i * o for i, o in shapes)
    multiply_adds = {
        "acting forward": per_row,
        "update forward": 2 * rows * per_row,
        "backward": rows * per_row + rows * (per_row - shapes[0][0] * shapes[0][1]),
    }
    out = {}
    for source in ("target", "trainable"):
        spent = {
            "acting forward": best["acting forward"],
            "update forward": best[f"update forward, {source}"],
            "backward": best["backward"],
            "Adam": best["Adam"],
        }
        products_s = sum(spent[k] for k in multiply_adds) / agents
        out[source] = {
            "layers": shapes,
            "ms": {
                **{k: round(1000 * v, 3) for k, v in spent.items()},
                "square product": round(1000 * best["square product"], 3),
            },
            "gflops": {
                **{k: round(2 * agents * m / spent[k] / 1e9, 1) for k, m in multiply_adds.items()},
                "square product": round(2 * 1024**3 / best["square product"] / 1e9, 1),
            },
            "flop_per_agent_iteration": 2 * sum(multiply_adds.values()),
            "floor_agent_iterations_per_cpu_s": round(agents / sum(spent.values()), 1),
            "products_only_agent_iterations_per_cpu_s": round(1 / products_s, 1),
        }
    return out


def _before_after() -> dict | None:
    """bench_batched --before's figures (K = 40 on make-ramen-paper with PER), when there are any."""
    path = ROOT / "bench" / "results" / "batched_before_after.json"
    return json.loads(path.read_text()) if path.is_file() else None


def floor_table(floor: dict, before_after: dict | None) -> str:
    """The docs lines of the arithmetic floor (--floor), beside the estimate and the K = 40 rates."""
    families = floor["families"]
    lines = [
        f"The arithmetic floor (`nice -n 10 .venv/bin/python -m bench.bench_study --floor`, {floor['date']}, load "
        f"average {floor['load_average']}): the engine's own products at {floor['agents']} agents, on a real "
        "batch's stacks, each timed alone, denormals flushed as in a run (least thread CPU time of "
        f"{floor['rounds']} interleaved rounds): the acting row, the update's s and s' rows (two products of 32 "
        "rows with a target network, one of 64 without), the backward pass over 32 rows, the fused Adam step. "
        f"The study's {floor['agent_iterations'] / 1e6:.1f}M agent-iterations ({floor['flop']:.2e} FLOP) at "
        f"these costs take **{floor['floor_hours']:.1f} hours of the 2 cores** with zero overhead "
        f"({floor['products_only_hours']:.1f} for the products without Adam; "
        f"{floor['at_square_product_rate_hours']:.1f} at a 1,024 x 1,024 product's "
        f"{floor['square_product_gflops']:.0f} GFLOP/s, which these shapes do not reach).",
        "",
        "| task | network | source | FLOP / agent-it | update forward GFLOP/s | backward GFLOP/s | Adam ms (40 agents) "
        "| floor (agent-it / CPU s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, m in families.items():
        task, net, source = key.split("|")
        lines.append(
            f"| {task} | {net} | {source} | {m['flop_per_agent_iteration'] / 1e6:.1f}M | "
            f"{m['gflops']['update forward']:.0f} | {m['gflops']['backward']:.0f} | "
            f"{m['ms']['Adam']:.2f} | {m['floor_agent_iterations_per_cpu_s']:,.0f} |"
        )
    if before_after is not None:
        ramen = "kitchen/make-ramen-paper"
        lines += [
            "",
            "| K = 40, make-ramen, PER | before (it/CPU s) | 2x target | floor, target / trainable | floor / before |",
            "|---|---|---|---|---|",
        ]
        for net, rate in before_after["agent_iterations_per_cpu_s"].items():
            floors = [
                families[f"{ramen}|{net}|{source}"]["floor_agent_iterations_per_cpu_s"]
                for source in ("target", "trainable")
            ]
            lines.append(
                f"| {net.upper()} | {rate['before']:,.0f} | {2 * rate['before']:,.0f} | {floors[0]:,.0f} / {floors[1]:,.0f} | "
                f"{min(floors) / rate['before']:.2f}-{max(floors) / rate['before']:.2f}x |"
            )
    return "\n".join(lines)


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
            *([("\n" + breakdown_table(data["breakdown"]))] if "breakdown" in data else []),
            *([("\n" + floor_table(data["floor"], _before_after()))] if "floor" in data else []),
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
        "--floor",
        action="store_true",
        help="only the whole study's arithmetic floor: its maths alone at this CPU's rates for its own shapes",
    )
    parser.add_argument(
        "--breakdown",
        action="store_true",
        help="only measure where the whole study's hours go: by network, task and replay memory, "
        "the share outside the maths (its own batches measured, default 400 iterations)",
    )
    parser.add_argument(
        "--before", type=Path, help="--estimate: a checkout of earlier code to estimate beside"
    )
    parser.add_argument(
        "--iterations",
        type=int,
        help="--estimate, --breakdown: iterations of each measured batch (default 300; 400)",
    )
    args = parser.parse_args()
    if args.floor:
        data = json.loads(RESULTS.read_text())
        data["floor"] = arithmetic_floor(workers=args.workers)
        RESULTS.write_text(json.dumps(data, indent=2) + "\n")
        from bench.common import write_docs

        write_docs(docs_table(data), "study")
        return 0
    if args.breakdown:
        data = json.loads(RESULTS.read_text())
        data["breakdown"] = breakdown_of_study(args.iterations or 400, args.workers)
        RESULTS.write_text(json.dumps(data, indent=2) + "\n")
        print(
            json.dumps({k: v for k, v in data["breakdown"].items() if k != "measured"}, indent=2), flush=True
        )
        from bench.common import write_docs

        write_docs(docs_table(data), "study")
        return 0
    if args.estimate:
        data = json.loads(RESULTS.read_text())
        data["estimate"] = estimate_full_study(
            args.before.resolve() if args.before else None, iterations=args.iterations or 300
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
        if RESULTS.exists() and "breakdown" in (previous := json.loads(RESULTS.read_text())):
            data["breakdown"] = previous["breakdown"]  # and where its hours go (--breakdown)
        if RESULTS.exists() and "floor" in (previous := json.loads(RESULTS.read_text())):
            data["floor"] = previous["floor"]  # and its arithmetic floor (--floor)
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
