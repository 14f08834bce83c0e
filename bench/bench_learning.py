"""Learning results as distributions over seeds: hybrid's factored DQN beside SB3's agents.

Each job is one (task, agent configuration, seed) run with the iteration cap and the test
protocol of the paper (a greedy test episode every 5 episodes; success: a test episode reaches the
goal; first-optimal: the first test plan of optimal length). hybrid's runs end with the policy check
(the greedy policy from every reachable state against the exact distances). Results are appended
to bench/results/learning.jsonl as each run finishes, so the benchmark resumes where it stopped;
the summary (success rate, median and interquartile range of the iterations, policy-check shares)
goes to bench/results/learning.json and the "learning" section of docs/benchmarks.md.

    .venv/bin/python -m bench.bench_learning                   # the default job list, 2 workers
    .venv/bin/python -m bench.bench_learning --only default    # one group of jobs
    .venv/bin/python -m bench.bench_learning --summary         # rewrite the summary only
    .venv/bin/python -m bench.bench_learning --batched         # hybrid's seeds of a group as one batch
    .venv/bin/python -m bench.bench_learning --defaults        # the presets on the kitchen and dropped-in tasks
    .venv/bin/python -m bench.bench_learning --defaults --only hybrid-preset-like --tasks-first
    .venv/bin/python -m bench.bench_learning --defaults --only hybrid-preset-like --tasks gripper/prob03

``--defaults`` measures ``hybrid train``'s default (the ``hybrid`` preset, with its own stop rule
and cap) beside the paper's configuration (the ``paper`` preset at ``--cap``) on the paper-size
kitchen problems and on problems dropped in from pddlgym's PDDL files (a task named
``DOMAIN/PROBLEM``, read from pddlgym's package folder as bench/pddlgym_survey.py finds it). Each
run records its CPU seconds and, where it had demonstrations, the policy check on the start states
that no demonstration visited; the table goes to docs/learning.md's "Defaults" section. The
``hybrid-preset-like`` group runs the default on "problems like them": the pddlgym problems
LIKE_RULE picks (bench/results/learning_like.json keeps the choice), into docs/learning.md's
"learning-like" table.

With ``--batched``, the remaining seeds of each (group, task) whose options the batched learner
supports are trained as one batched computation (hybrid.learn.batched, bit-identical to train()
for each seed: tests/test_batched.py); their ``iterations_per_s`` is then the batch's
agent-iterations per second.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import platform
import time

from bench.common import ROOT, quartiles

RESULTS = ROOT / "bench" / "results" / "learning.jsonl"
SUMMARY = ROOT / "bench" / "results" / "learning.json"

PAPER_TASKS = ["boil-water-paper", "make-ramen-paper"]
# small problems of pddlgym's domains, dropped in as a new user would (DOMAIN/PROBLEM)
DROPPED_IN = ["gripper/prob01", "hanoi/problem1", "ferry/problem1"]
OUR_TASKS = ["boil-water", "make-ramen"]
# "and problems like them" (issue 26): chosen by LIKE_RULE from the survey and the state counts,
# before any of them was trained; like_problems() applies it, bench/results/learning_like.json keeps
# what it chose (each problem's reachable states and optimal length)
LIKE_TASKS = "like"  # GROUPS' tasks for the group: like_problems(), found when the group runs
LIKE_RULE = (
    "every pddlgym domain that bench/pddlgym_survey.py found hybrid loading and planning at Fast "
    "Downward's optimal length (its verdict 'same optimum'); of each, its first problem in natural "
    "order (the survey's), and of gripper, hanoi and ferry the other problems among their first "
    "three; kept where the problem has 20 to 20,000 reachable states (enough start states for a share "
    "to say something, few enough for the policy check to enumerate them all, so the share is exact); "
    "in the order of their reachable states, smallest first"
)
LIKE_DOMAINS_MORE = ("gripper", "hanoi", "ferry")
LIKE_STATES = (20, 20_000)
LIKE = ROOT / "bench" / "results" / "learning_like.json"
PAPER_BEST = {}  # the paper's default: IR, UER, local, DRL2, trainable (TrainConfig's defaults)
IR_G_PER_TARGET = {"estimate": "global", "memory": "per", "source": "target"}
CAP = 150_000
# hybrid's own options (docs/learning.md): potential-based reward, the mean estimate, 50 of the
# planner's plans in the replay memory before training
PBR_MEAN_DEMOS = {"reward": "pbr", "estimate": "mean", "demonstrations": 50}
# the paper's configuration with DQfD's kept demonstrations and large-margin loss (hybrid.learn.demos)
DQFD = {"demonstrations": 50, "demo_batch": 16, "margin": 1.0}

# group -> (agent, tasks, options, seeds)
GROUPS: dict[str, tuple[str, list[str], dict, int]] = {
    "default": ("hybrid", PAPER_TASKS, PAPER_BEST, 10),
    "otr": ("hybrid", PAPER_TASKS, {"reward": "otr"}, 10),
    "pbr": ("hybrid", PAPER_TASKS, {"reward": "pbr"}, 10),
    "ir-g-per-target": ("hybrid", PAPER_TASKS, IR_G_PER_TARGET, 10),
    "sb3-dqn": ("sb3-dqn", PAPER_TASKS, {}, 10),
    "sb3-maskable-ppo": ("sb3-maskable-ppo", PAPER_TASKS, {}, 10),
    "mask-applicable": ("hybrid", PAPER_TASKS, {"mask": "applicable"}, 10),
    "pbr-random-starts": ("hybrid", PAPER_TASKS, {"reward": "pbr", "starts": "random"}, 10),
    "default-tensor": ("hybrid", PAPER_TASKS, {**PAPER_BEST, "observation": "tensor"}, 10),
    "ir-g-per-target-tensor": ("hybrid", PAPER_TASKS, {**IR_G_PER_TARGET, "observation": "tensor"}, 10),
    "default-ours": ("hybrid", OUR_TASKS, PAPER_BEST, 10),
    "default-tensor-ours": ("hybrid", OUR_TASKS, {**PAPER_BEST, "observation": "tensor"}, 10),
    "ir-g-per-target-ours": ("hybrid", OUR_TASKS, IR_G_PER_TARGET, 10),
    "ir-g-per-target-tensor-ours": ("hybrid", OUR_TASKS, {**IR_G_PER_TARGET, "observation": "tensor"}, 10),
    "otr-ours": ("hybrid", OUR_TASKS, {"reward": "otr"}, 10),
    "sb3-dqn-ours": ("sb3-dqn", OUR_TASKS, {}, 10),
    "sb3-maskable-ppo-ours": ("sb3-maskable-ppo", OUR_TASKS, {}, 10),
    "demos": ("hybrid", PAPER_TASKS, {"demonstrations": 50}, 10),
    "pbr-demos": ("hybrid", PAPER_TASKS, {"reward": "pbr", "demonstrations": 50}, 10),
    "pbr-mean-demos": ("hybrid", PAPER_TASKS, PBR_MEAN_DEMOS, 10),
    "pbr-mean-demos-everywhere": (
        "hybrid",
        PAPER_TASKS,
        {**PBR_MEAN_DEMOS, "starts": "reachable", "stop": "optimal-policy"},
        5,
    ),
    "pbr-mean-demos-ours": ("hybrid", OUR_TASKS, PBR_MEAN_DEMOS, 10),
    "dqfd": ("hybrid", PAPER_TASKS, DQFD, 10),
    "dqfd-ours": ("hybrid", OUR_TASKS, DQFD, 10),
    "mean": ("hybrid", PAPER_TASKS[:1], {"estimate": "mean"}, 10),
    "pbr-mean": ("hybrid", PAPER_TASKS[:1], {"reward": "pbr", "estimate": "mean"}, 10),
    # --defaults: the presets (hybrid.learn.config.PRESETS); "preset" names one, trained at its own cap
    "hybrid-preset": ("hybrid", [*PAPER_TASKS, *DROPPED_IN], {"preset": "hybrid"}, 5),
    "paper-dropped-in": ("hybrid", DROPPED_IN, {}, 2),
    "hybrid-preset-like": ("hybrid", LIKE_TASKS, {"preset": "hybrid"}, 5),
}
DEFAULTS_GROUPS = ["hybrid-preset", "paper-dropped-in"]
# the paper preset's kitchen rows come from the "default" group (the same configuration, 10 seeds)
DEFAULTS_TABLE = {"hybrid-preset": "hybrid (the default)", "paper-dropped-in": "paper", "default": "paper"}


def jobs(groups: list[str], cap: int, seeds_first: bool = False) -> list[dict]:
    """Seed by seed across the groups, boiling water first: a stopped benchmark has every group
    with a few seeds rather than a few groups with all of them (``seeds_first``: every task with a
    few seeds, too)."""
    out = []
    n_tasks = max(len(group_tasks(g)) for g in groups)
    n_seeds = max(GROUPS[g][3] for g in groups)
    order = (
        [(t, s) for s in range(n_seeds) for t in range(n_tasks)]
        if seeds_first
        else [(t, s) for t in range(n_tasks) for s in range(n_seeds)]
    )
    for task_index, seed in order:
        for group in groups:
            agent, _, options, seeds = GROUPS[group]
            tasks = group_tasks(group)
            if seed < seeds and task_index < len(tasks):
                job = {"group": group, "agent": agent, "task": tasks[task_index], "options": options}
                out.append({**job, "seed": seed, "cap": _cap(options, cap)})
    return out


def group_tasks(group: str) -> list[str]:
    """A group's tasks (the like group's by :func:`like_problems`)."""
    tasks = GROUPS[group][1]
    return [entry["task"] for entry in like_problems()] if tasks == LIKE_TASKS else tasks


def like_problems() -> list[dict]:
    """The problems LIKE_RULE picks, as {task, states, optimal_length}: read from
    bench/results/learning_like.json when it holds this rule's choice, else chosen (a breadth-first
    count of each candidate's states, up to 20,000) and written there."""
    if LIKE.is_file():
        data = json.loads(LIKE.read_text())
        if data.get("rule") == LIKE_RULE:
            return data["problems"]
    from bench.pddlgym_survey import RESULTS as SURVEY
    from bench.pddlgym_survey import pddlgym_folder, problem_files
    from hybrid.errors import SearchLimitError
    from hybrid.planning.exact import explore

    folder = pddlgym_folder()
    if folder is None:
        raise SystemExit("the like group needs pddlgym (the bench extra: pip install --no-deps pddlgym)")
    used = set(DROPPED_IN)
    chosen, left_out = [], []
    for row in json.loads(SURVEY.read_text())["rows"]:
        if row["verdict"] != "same optimum":
            continue
        problems = problem_files(folder, row["domain"])
        names = [p.stem for p in problems[:3]] if row["domain"] in LIKE_DOMAINS_MORE else [row["problem"]]
        for name in names:
            task_name = f"{row['domain']}/{name}"
            if task_name in used:
                continue
            try:
                space = explore(load_bench_task(task_name), max_states=LIKE_STATES[1])
            except SearchLimitError:
                left_out.append({"task": task_name, "states": f"more than {LIKE_STATES[1]:,}"})
                continue
            states = len(space.states)
            if states < LIKE_STATES[0]:
                left_out.append({"task": task_name, "states": states})
                continue
            length = space.distances[space.states[0]]
            chosen.append({"task": task_name, "states": states, "optimal_length": length})
    chosen.sort(key=lambda entry: (entry["states"], entry["task"]))
    LIKE.write_text(
        json.dumps({"rule": LIKE_RULE, "problems": chosen, "left_out": left_out}, indent=2) + "\n"
    )
    return chosen


def _cap(options: dict, cap: int) -> int:
    """A preset's group runs at the preset's own cap; the others at ``--cap``."""
    if "preset" in options:
        from hybrid.learn.config import TrainConfig

        return TrainConfig.preset(options["preset"]).iterations
    return cap


def train_config(job: dict):
    """The job's TrainConfig: its preset (or the paper's configuration) with its options, seed and cap."""
    from hybrid.learn import TrainConfig

    options = dict(job["options"])
    preset = options.pop("preset", "paper")
    return TrainConfig.preset(preset, **options, iterations=job["cap"], seed=job["seed"])


def load_bench_task(name: str):
    """A kitchen problem by name, or DOMAIN/PROBLEM from pddlgym's PDDL files (the bench extra)."""
    from hybrid.model import load_task

    if "/" not in name:
        from hybrid.domains import resolve

        return load_task(*resolve("kitchen", name))
    from bench.pddlgym_survey import pddlgym_folder

    folder = pddlgym_folder()
    if folder is None:
        raise SystemExit(f"{name}: pddlgym is not installed (the bench extra: pip install --no-deps pddlgym)")
    from bench.pddlgym_survey import problem_files

    domain, problem = name.split("/")
    files = [p for p in problem_files(folder, domain) if p.stem == problem]
    if not files:
        raise SystemExit(f"{name}: pddlgym ships no problem {problem} for {domain}")
    return load_task(folder / f"{domain}.pddl", files[0])


def demonstrated_states(task, config) -> set[int]:
    """Every state the run's demonstrations pass through (their start states included): the same
    plans the run put into its memory (hybrid.learn.demos, seeded by the run's seed)."""
    from hybrid.learn.demos import demonstration_plans
    from hybrid.sim import simulator_of

    sim, seen = simulator_of(task), set()
    for start, operators in demonstration_plans(task, config.demonstrations, config.seed):
        state = start
        seen.add(state)
        for operator in operators:
            state = sim.successor(state, operator)
            seen.add(state)
    return seen


def job_key(job: dict) -> str:
    key = f"{job['group']}|{job['task']}|{job['seed']}|{job['cap']}"
    if "preset" in job["options"]:  # a preset's options change over time: the key names the version
        key += f"|{preset_tag(job['options']['preset'])}"
    return key


def preset_tag(name: str) -> str:
    """A short digest of a preset's options (hybrid.learn.config.PRESETS), so that the runs of an
    earlier version of the preset are kept in the results but neither skipped as done nor summarised
    as the current one's."""
    from hybrid.learn.config import PRESETS

    return hashlib.sha1(json.dumps(PRESETS[name], sort_keys=True).encode()).hexdigest()[:8]


def is_current(row: dict) -> bool:
    """Whether a result row is one the current job list would write (a preset's runs: its current
    version's; rows of groups no longer listed count as they are)."""
    options = GROUPS[row["group"]][2] if row["group"] in GROUPS else {}
    return "preset" not in options or row["key"].endswith(f"|{preset_tag(options['preset'])}")


def batchable(job: dict) -> bool:
    """Whether the batched learner trains this job (it refuses demonstrations, per-schema heads
    and the mean estimate; the optimal-policy stop rule checks policies one agent at a time)."""
    options = job["options"]
    return (
        job["agent"] == "hybrid"
        and not options.get("demonstrations")
        and options.get("heads", "shared") == "shared"
        and options.get("estimate") != "mean"
        and options.get("stop", "first-optimal") != "optimal-policy"
    )


def _record(job: dict, result, task, config, seconds: float, iterations_per_s: float) -> dict:
    from hybrid.learn.check import PolicyChecker, start_states

    found = start_states(task, sample=config.check_sample, seed=job["seed"])  # the run's own, found once
    checker = PolicyChecker(task, max_steps=config.max_episode_steps, found=found)
    policy = checker(result.agent)
    record = {
        "success": result.success,
        "first_success_iteration": result.first_success_iteration,
        "first_optimal_iteration": result.first_optimal_iteration,
        "iterations": result.iterations,
        "policy_reaches_goal": policy.reaches_goal,
        "policy_optimal": policy.optimal,
        "policy_states": policy.states,
        "iterations_per_s": iterations_per_s,
        "policy_sampled": policy.sampled,
        "stopped": result.stopped,
    }
    if config.demonstrations:  # the policy from the start states no demonstration visited
        visited = demonstrated_states(task, config)
        unseen = found.subset(lambda state: state not in visited)
        unvisited = PolicyChecker(task, max_steps=config.max_episode_steps, found=unseen)(result.agent)
        record.update(unvisited_optimal=unvisited.optimal, unvisited_states=unvisited.states)
    return _stamp(record, job, seconds)


def _stamp(record: dict, job: dict, seconds: float) -> dict:
    if "preset" in job["options"]:
        from hybrid.learn.config import PRESETS

        record["preset_options"] = PRESETS[job["options"]["preset"]]
    record.update(
        key=job_key(job),
        group=job["group"],
        task=job["task"],
        seed=job["seed"],
        cap=job["cap"],
        seconds=round(seconds, 2),
        cpu_seconds=round(time.process_time() - job.get("cpu_started", 0.0), 2),
    )
    return record


def run_bundle(bundle: list[dict]) -> list[dict]:
    """One (group, task, cap)'s seeds trained as one batch."""
    import torch

    torch.set_num_threads(1)
    from hybrid.learn.batched import train_batched

    cpu_started = time.process_time()
    task = load_bench_task(bundle[0]["task"])
    configs = [train_config(j) for j in bundle]
    started = time.perf_counter()
    results = train_batched(task, configs)
    seconds = time.perf_counter() - started
    rate = sum(r.iterations for r in results) / max(results[0].training_seconds, 1e-9)
    records = []
    for job, config, result in zip(bundle, configs, results, strict=True):
        record = _record({**job, "cpu_started": cpu_started}, result, task, config, seconds, rate)
        record["batch"] = len(bundle)
        records.append(record)
    return records


def run_job(job: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    job = {**job, "cpu_started": time.process_time()}  # the run's CPU seconds, its check included
    task = load_bench_task(job["task"])
    started = time.perf_counter()
    if job["agent"] == "hybrid":
        from hybrid.learn import train

        config = train_config(job)
        result = train(task, config)
        rate = result.iterations / max(result.training_seconds, 1e-9)
        return _record(job, result, task, config, time.perf_counter() - started, rate)
    else:
        from baselines.rl import RL_BASELINES
        from hybrid.learn.dqn import reference_plan

        _, optimal_length = reference_plan(task)
        run = RL_BASELINES[job["agent"]](
            task, iterations=job["cap"], seed=job["seed"], optimal_length=optimal_length
        )
        record = {
            "success": run.success,
            "first_success_iteration": run.first_success_iteration,
            "first_optimal_iteration": run.first_optimal_iteration,
            "iterations": run.iterations,
        }
    return _stamp(record, job, time.perf_counter() - started)


def run_item(item: dict | list[dict]) -> list[dict]:
    return run_bundle(item) if isinstance(item, list) else [run_job(item)]


def done_keys() -> set[str]:
    if not RESULTS.exists():
        return set()
    return {json.loads(line)["key"] for line in RESULTS.read_text().splitlines() if line.strip()}


def summarise() -> dict:
    rows = (
        [json.loads(line) for line in RESULTS.read_text().splitlines() if line.strip()]
        if RESULTS.exists()
        else []
    )
    latest = {row["key"]: row for row in rows}  # a job run again (--again): its newest row
    summary: dict[str, dict] = {}
    for row in filter(is_current, latest.values()):
        summary.setdefault(f"{row['group']}|{row['task']}|{row['cap']}", []).append(row)
    out = {}
    for key, runs in sorted(summary.items()):
        group, task, cap = key.split("|")
        entry = {
            "group": group,
            "task": task,
            "cap": int(cap),
            "runs": len(runs),
            "success_rate": sum(r["success"] for r in runs) / len(runs),
            "optimal_rate": sum(r["first_optimal_iteration"] is not None for r in runs) / len(runs),
            "first_success": quartiles([r["first_success_iteration"] for r in runs if r["success"]]),
            "first_optimal": quartiles(
                [r["first_optimal_iteration"] for r in runs if r["first_optimal_iteration"] is not None]
            ),
        }
        if "policy_optimal" in runs[0]:
            entry["policy_optimal"] = quartiles([r["policy_optimal"] for r in runs])
            entry["policy_reaches_goal"] = quartiles([r["policy_reaches_goal"] for r in runs])
            entry["policy_optimal_min"] = min(r["policy_optimal"] for r in runs)
            entry["policy_states"] = runs[0]["policy_states"]
            entry["policy_sampled"] = runs[0].get("policy_sampled", False)
        if all("unvisited_optimal" in r for r in runs):
            left = [r for r in runs if r["unvisited_states"]]  # demonstrations may pass through every state
            entry["unvisited_states"] = quartiles([r["unvisited_states"] for r in runs])
            if left:
                entry["unvisited_optimal"] = quartiles([r["unvisited_optimal"] for r in left])
                entry["unvisited_optimal_min"] = min(r["unvisited_optimal"] for r in left)
        if all("cpu_seconds" in r and "batch" not in r for r in runs):
            entry["cpu_seconds"] = quartiles([r["cpu_seconds"] for r in runs])
            entry["cpu_seconds_max"] = max(r["cpu_seconds"] for r in runs)
        entry["iterations"] = quartiles([r["iterations"] for r in runs])
        out[key] = entry
    data = {
        "benchmark": "learning",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, Python {platform.python_version()}",
        "results": out,
    }
    from bench.common import keep_measured_date

    data = keep_measured_date(data, SUMMARY)
    SUMMARY.write_text(json.dumps(data, indent=2) + "\n")
    return data


def _iqr(q: dict, scale: float = 1000.0, unit: str = "K") -> str:
    if q["median"] is None:
        return "—"
    return f"{q['median'] / scale:.1f}{unit} [{q['q1'] / scale:.1f}–{q['q3'] / scale:.1f}]"


def docs_table(data: dict) -> str:
    cap_values = sorted({e["cap"] for e in data["results"].values()})
    caps = ", ".join(f"{c:,}" for c in cap_values) or "?"
    cap_flag = str(cap_values[0]) if len(cap_values) == 1 else "N"
    lines = [
        f"Command: `.venv/bin/python -m bench.bench_learning --cap {cap_flag}` (figures of {data['date']}; "
        "the hybrid-preset and paper-dropped-in rows with `--defaults`, whose table is in docs/learning.md). "
        "Each row: runs over seeds 0..n-1, each stopped by its own stop rule (the paper's: its first optimal "
        "test episode; hybrid-preset and pbr-mean-demos-everywhere: the optimal-policy rule) or at the cap "
        f"of {caps} iterations. The groups named default are the paper's configuration (`--preset paper`), "
        "which was `hybrid train`'s default before the hybrid preset; hybrid-preset is the default now. "
        "Success: some greedy test episode reached the goal; optimal: one did in the planner's optimal "
        "length (the paper's success); iterations as median [interquartile range]; the policy check's share "
        "of the start states (every reachable one, or a seeded sample of 1,000 beyond 20,000) solved "
        "optimally by the greedy policy (median [IQR] over runs). The default on the pddlgym problems like "
        "the dropped-in ones (hybrid-preset-like) is in docs/learning.md's own table.",
        "",
        "| agent | task | runs | success | optimal | first success | first optimal | policy: optimal share |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for entry in data["results"].values():
        if entry["group"] == "hybrid-preset-like":  # 36 rows: docs/learning.md's own table
            continue
        policy = entry.get("policy_optimal")
        policy_text = (
            f"{policy['median']:.0%} [{policy['q1']:.0%}–{policy['q3']:.0%}]"
            if policy and policy["median"] is not None
            else "—"
        )
        lines.append(
            f"| {entry['group']} | {entry['task']} | {entry['runs']} | {entry['success_rate']:.0%} | "
            f"{entry['optimal_rate']:.0%} | {_iqr(entry['first_success'])} | {_iqr(entry['first_optimal'])} | "
            f"{policy_text} |"
        )
    return "\n".join(lines)


def _share(q: dict | None) -> str:
    if not q or q["median"] is None:
        return "—"
    return f"{q['median']:.0%} [{q['q1']:.0%}–{q['q3']:.0%}]"


def defaults_table(data: dict) -> str:
    """docs/learning.md's "Defaults" table: the hybrid preset beside the paper's configuration."""
    from hybrid.learn.config import TrainConfig

    ours = TrainConfig.preset("hybrid")
    rows = [
        e
        for e in data["results"].values()
        if e["group"] in DEFAULTS_TABLE and (e["group"] != "default" or e["task"] in PAPER_TASKS)
    ]
    order = [*PAPER_TASKS, *DROPPED_IN]
    rows.sort(
        key=lambda e: (order.index(e["task"]) if e["task"] in order else 99, e["group"] != "hybrid-preset")
    )
    paper_caps = sorted({e["cap"] for e in rows if e["group"] != "hybrid-preset"})
    lines = [
        f"Command: `nice -n 10 .venv/bin/python -m bench.bench_learning --defaults` (figures of {data['date']}, "
        "2 shared cores). hybrid's default: the `hybrid` preset, its own stop rule (the policy check optimal "
        f"from {ours.policy_target:.0%}) and cap ({ours.iterations:,}); the paper's configuration "
        "(`--preset paper`) stops at its first optimal test episode, at a cap of "
        f"{', '.join(f'{c:,}' for c in paper_caps) or '?'} "
        "here (the kitchen rows are the grid's 'paper's best' runs). Policy: the share of start states from "
        "which the greedy policy reaches the goal in the optimal number of steps (every reachable state, "
        "or a seeded sample of 1,000 where there are more than 20,000), median [IQR] and the worst run; "
        "unvisited: the same on the start states that no demonstration passed through; CPU: one run's "
        "process CPU seconds (training and checks), median and the largest.",
        "",
        "| task | configuration | runs | optimal plan | policy: optimal share | worst run | "
        "unvisited states: optimal share | iterations, median | CPU s, median (max) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in rows:
        states = e.get("policy_states")
        task = (
            f"{e['task']} ({states:,} {'sampled' if e.get('policy_sampled') else 'reachable'})"
            if states
            else e["task"]
        )
        unvisited = (
            f"{_share(e['unvisited_optimal'])}, worst {e['unvisited_optimal_min']:.0%} "
            f"(of {e['unvisited_states']['median']:,.0f} states)"
            if "unvisited_optimal" in e
            else "none left: the demonstrations pass through every state"
            if "unvisited_states" in e
            else "—"
        )
        cpu = e.get("cpu_seconds")
        cpu_text = f"{cpu['median']:.0f} ({e['cpu_seconds_max']:.0f})" if cpu else "—"
        worst = f"{e['policy_optimal_min']:.0%}" if "policy_optimal_min" in e else "—"
        lines.append(
            f"| {task} | {DEFAULTS_TABLE[e['group']]} | {e['runs']} | {e['optimal_rate']:.0%} | "
            f"{_share(e.get('policy_optimal'))} | {worst} | {unvisited} | {_iqr(e['iterations'])} | {cpu_text} |"
        )
    return "\n".join(lines)


def like_table(data: dict) -> str:
    """docs/learning.md's "Problems like them" table: the default on every problem LIKE_RULE
    picks, a row for each, those not run yet included."""
    runs = {e["task"]: e for e in data["results"].values() if e["group"] == "hybrid-preset-like"}
    rows = (
        [json.loads(line) for line in RESULTS.read_text().splitlines() if line.strip()]
        if RESULTS.exists()
        else []
    )
    stopped: dict[str, list[str]] = {}
    for row in filter(is_current, {row["key"]: row for row in rows}.values()):  # a job's newest row
        if row["group"] == "hybrid-preset-like":
            stopped.setdefault(row["task"], []).append(row.get("stopped") or "?")
    problems = like_problems()
    measured = [e for e in runs.values() if e.get("policy_optimal")]
    met = [
        e
        for e in measured
        if e["runs"] >= 5 and e["policy_optimal_min"] >= 0.9 and e["cpu_seconds_max"] <= 600
    ]
    lines = [
        "Command: `nice -n 10 .venv/bin/python -m bench.bench_learning --defaults --only hybrid-preset-like "
        f"--tasks-first` (figures of {data['date']}, 2 shared cores; the choice is in "
        "bench/results/learning_like.json). The problems: " + LIKE_RULE + ". Each run is `hybrid train`'s "
        "default (the hybrid preset, its stop rule and cap), seeds 0-4. Policy: the share of the reachable "
        "start states from which the greedy policy reaches the goal in the optimal number of steps, median "
        "[IQR] and the worst run; stopped: how many runs the optimal-policy rule stopped (the others went "
        "to the cap); CPU: one run's process CPU seconds (training and checks), median and the largest. "
        f"So far {len(met)} of {len(problems)} problems have 5 runs each at least 90 % optimal within "
        f"600 s of CPU; {len(problems) - len(runs)} not run yet.",
        "",
        "| problem | reachable states | optimal length | runs | policy: optimal share | worst run | "
        "unvisited states: optimal share | stopped by the rule | iterations, median | CPU s, median (max) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for problem in problems:
        e = runs.get(problem["task"])
        head = f"| {problem['task']} | {problem['states']:,} | {problem['optimal_length']} |"
        if e is None:
            lines.append(f"{head} 0 | not run yet | | | | | |")
            continue
        unvisited = (
            f"{_share(e['unvisited_optimal'])} (of {e['unvisited_states']['median']:,.0f})"
            if "unvisited_optimal" in e
            else "none left"
            if "unvisited_states" in e
            else "—"
        )
        rule = stopped.get(problem["task"], [])
        cpu = e.get("cpu_seconds")
        lines.append(
            f"{head} {e['runs']} | {_share(e.get('policy_optimal'))} | {e.get('policy_optimal_min', 0):.0%} | "
            f"{unvisited} | {sum(r == 'optimal-policy' for r in rule)} of {len(rule)} | "
            f"{e['iterations']['median']:,.0f} | "
            + (f"{cpu['median']:.0f} ({e['cpu_seconds_max']:.0f}) |" if cpu else "— |")
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=list(GROUPS), help="job groups to run (default: all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cap", type=int, default=CAP)
    parser.add_argument("--summary", action="store_true", help="only rewrite the summary and the docs")
    parser.add_argument(
        "--batched", action="store_true", help="train each group's remaining hybrid seeds as one batch"
    )
    parser.add_argument(
        "--defaults",
        action="store_true",
        help="the presets' groups (hybrid's default beside the paper's configuration, cap 50,000 unless "
        "--cap), and docs/learning.md's Defaults table",
    )
    parser.add_argument(
        "--tasks-first",
        action="store_true",
        help="every seed of a task before the next task (a stopped benchmark has whole rows)",
    )
    parser.add_argument(
        "--tasks",
        help="only these tasks of the groups (comma-separated, e.g. gripper/prob03): the cheaper rows "
        "first when there is little time",
    )
    parser.add_argument(
        "--again",
        help="with --tasks: run these seeds again though they are done (comma-separated, e.g. 0), on the "
        "code as it is now; the summary takes a job's newest row, learning.jsonl keeps both",
    )
    args = parser.parse_args()
    if args.again and not args.tasks:
        parser.error("--again: name the tasks to run again with --tasks")
    if args.defaults:
        args.only = args.only or DEFAULTS_GROUPS
        args.cap = args.cap if args.cap != CAP else 50_000  # the paper preset's rows, as the grid's
    if not args.summary:
        every = jobs(args.only or list(GROUPS), args.cap, args.defaults and not args.tasks_first)
        chosen = args.tasks.split(",") if args.tasks else None
        unknown = sorted(set(chosen or ()) - {j["task"] for j in every})
        if unknown:
            parser.error(f"--tasks: {', '.join(unknown)} is in none of the groups' tasks")
        again = {int(seed) for seed in args.again.split(",")} if args.again else set()
        done = done_keys()
        todo = [
            j
            for j in every
            if (job_key(j) not in done or j["seed"] in again) and (chosen is None or j["task"] in chosen)
        ]
        print(f"{len(todo)} runs to do", flush=True)
        items: list = []
        bundles: dict[tuple, list[dict]] = {}
        for job in todo:
            if args.batched and batchable(job):
                key = (job["group"], job["task"], job["cap"])
                if key not in bundles:
                    bundles[key] = []
                    items.append(bundles[key])
                bundles[key].append(job)
            else:
                items.append(job)
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        with multiprocessing.get_context("spawn").Pool(args.workers) as pool, open(RESULTS, "a") as out:
            for records in pool.imap_unordered(run_item, items):
                for record in records:
                    out.write(json.dumps(record) + "\n")
                    out.flush()
                    print(json.dumps(record), flush=True)
    data = summarise()
    from bench.common import write_docs

    write_docs(docs_table(data), "learning")
    write_docs(defaults_table(data), "learning-defaults", path=ROOT / "docs" / "learning.md")
    if LIKE.is_file():
        write_docs(like_table(data), "learning-like", path=ROOT / "docs" / "learning.md")


if __name__ == "__main__":
    main()
