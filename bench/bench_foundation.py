"""Benchmark the foundation: simulator, environment, batch and load times, against
unified-planning's SequentialSimulator and PDDLGym, side by side in one process.

    .venv/bin/python -m bench.bench_foundation            # full run, ~2 minutes
    .venv/bin/python -m bench.bench_foundation --quick    # a smoke run
    .venv/bin/python -m bench.bench_foundation --costs    # the IPC optimal track's cost domains

Writes bench/results/foundation.json and the table between the "foundation" markers in
docs/benchmarks.md. Rates are medians over repeats; ratios compare systems measured in the same run.

``--costs`` (issue 24) measures grounding, loading, the simulator, the batch path and the
environment on the first problem of every domain of ../shared/data/ipc-opt in one process, in CPU
time (the machine is shared): the domains with action costs beside the unit-cost ones, each cost
case also against its unit-cost twin (the same lifted task grounded without the metric, so the
same atoms and operators, every cost 1). Writes bench/results/foundation-costs.json and the
"foundation-costs" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench.bench_ipc import IPC_OPT, read_cases
from bench.common import ROOT, cpu_description, rate, write_docs
from hybrid.env import FlatActionWrapper, HybridEnv
from hybrid.model import cache, load_task_with_report
from hybrid.model.encode import pack_states
from hybrid.model.ground import ground
from hybrid.model.parse import parse_files, parse_texts
from hybrid.sim import simulator_of

IPC = ROOT.parent / "shared" / "data" / "ipc"
TARGETS = {
    "sim_steps_per_s": 250_000,
    "sim_vs_unified_planning": 300,
    "env_steps_per_s": 50_000,
    "batch_successors_per_s": 3_000_000,
    "cached_load_ms": 10,
}


def bench_simulator(task, clock: Callable[[], float] = time.perf_counter):
    """One state at a time: a random applicable operator, back to the initial state at a goal or a
    dead end; ``run(budget)`` -> (steps, seconds of ``clock``)."""
    sim = simulator_of(task)
    rr = random.Random(0).random

    def run(budget):
        state, n, start = task.initial_state, 0, clock()
        deadline = start + budget
        while True:
            for _ in range(2000):
                mask = sim.applicable_mask(state)
                if not mask:  # a dead end
                    state = task.initial_state
                    continue
                k = int(rr() * mask.bit_count())
                for _ in range(k):
                    mask &= mask - 1
                state = sim.successor(state, (mask & -mask).bit_length() - 1)
                if task.goal_reached(state):
                    state = task.initial_state
            n += 2000
            now = clock()
            if now >= deadline:
                return n, now - start

    return run


def bench_env(
    task, factored: bool, cost_penalty: bool = False, clock: Callable[[], float] = time.perf_counter
):
    """``env.step`` with a random applicable operator (flat or factored actions; with
    ``cost_penalty`` the reward of minus the cost); ``run(budget)`` -> (steps, seconds of ``clock``)."""
    env = HybridEnv(task, cost_penalty=cost_penalty)
    stepper = env if factored else FlatActionWrapper(env)
    codes = [env.groups.encode(i) for i in range(len(task.operators))] if factored else []
    rr = random.Random(0).random

    def run(budget):
        _, info = stepper.reset(seed=0)
        n, start = 0, clock()
        deadline = start + budget
        while True:
            for _ in range(500):
                choices = np.flatnonzero(info["operator_mask"])
                if not len(choices):  # a dead end
                    _, info = stepper.reset()
                    continue
                op = int(choices[int(rr() * len(choices))])
                _, _, terminated, truncated, info = stepper.step(codes[op] if factored else op)
                if terminated or truncated:
                    _, info = stepper.reset()
            n += 500
            now = clock()
            if now >= deadline:
                return n, now - start

    return run


def bench_batch(task, batch: int, clock: Callable[[], float] = time.perf_counter):
    """Successors and applicability of ``batch`` random-walk states at once (numpy);
    ``successors(budget)`` and ``masks(budget)`` -> (states, seconds of ``clock``)."""
    sim = simulator_of(task)
    rng = random.Random(0)
    states = []
    while len(states) < batch:
        states.extend(sim.random_walk(rng, 200))
    states = states[:batch]
    packed = pack_states(states, sim.n_words)
    applicable = sim.applicable_batch(packed)
    rows = [i for i in range(batch) if applicable[i].any()]
    packed = packed[rows]
    ops = np.array([rng.choice(np.flatnonzero(applicable[i])) for i in rows], dtype=np.int64)

    def successors(budget):
        n, start = 0, clock()
        while clock() - start < budget:
            sim.successor_batch(packed, ops)
            n += len(rows)
        return n, clock() - start

    def masks(budget):
        n, start = 0, clock()
        while clock() - start < budget:
            sim.applicable_batch(packed)
            n += len(rows)
        return n, clock() - start

    return successors, masks


def bench_unified_planning(parsed):
    from unified_planning.shortcuts import SequentialSimulator

    problem = parsed.up_problem
    rng = random.Random(0)

    def run(budget):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with SequentialSimulator(problem) as simulator:
                state = simulator.get_initial_state()
                list(simulator.get_applicable_actions(state))  # grounding happens once, outside the clock
                n, start = 0, time.perf_counter()
                while time.perf_counter() - start < budget:
                    actions = list(simulator.get_applicable_actions(state))
                    action, params = actions[int(rng.random() * len(actions))]
                    state = simulator.apply(state, action, params)
                    n += 1
                    if simulator.is_goal(state):
                        state = simulator.get_initial_state()
                return n, time.perf_counter() - start

    return run


def bench_pddlgym(task, folder: Path):
    try:
        from pddlgym.core import PDDLEnv
    except Exception as exc:  # optional: pip install pddlgym
        return None, f"not installed ({type(exc).__name__})"
    from strips_export import export_strips

    domain, problem, _ = export_strips(task, folder)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = PDDLEnv(str(domain), str(problem.parent), operators_as_actions=True, dynamic_action_space=True)
    rng = random.Random(0)

    def run(budget):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obs, _ = env.reset()
            n, start = 0, time.perf_counter()
            while time.perf_counter() - start < budget:
                actions = sorted(env.action_space.all_ground_literals(obs), key=str)
                obs, _, done, *_ = env.step(actions[int(rng.random() * len(actions))])
                n += 1
                if done:
                    obs, _ = env.reset()
            return n, time.perf_counter() - start

    return run, "ground STRIPS compilation of the same task (bench/strips_export.py)"


def bench_loads(domain, problem, repeats: int):
    from unified_planning.io import PDDLReader

    from hybrid.model.parse import _reader_environment, parse_texts

    os.environ["HYBRID_CACHE_DIR"] = tempfile.mkdtemp(prefix="hybrid-bench-cache-")
    cold = []
    for _ in range(repeats):
        _, report = load_task_with_report(domain, problem, use_cache=False)
        cold.append(report.seconds)
    load_task_with_report(domain, problem)  # fills the cache
    cached = [load_task_with_report(domain, problem)[1].seconds["total"] for _ in range(max(10, repeats * 5))]
    checked = parse_texts(Path(domain).read_text(), Path(problem).read_text()).checked
    reader = []
    for _ in range(repeats):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            PDDLReader(environment=_reader_environment()).parse_problem_string(
                checked.domain_text, checked.problem_text
            )
        reader.append(time.perf_counter() - start)
    grounder = []
    grounder_note = "up_grounder"
    for _ in range(repeats):
        try:
            from unified_planning.engines import CompilationKind
            from unified_planning.shortcuts import Compiler

            up_problem = parse_texts(Path(domain).read_text(), Path(problem).read_text()).up_problem
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                with Compiler(name="up_grounder") as compiler:
                    compiler.compile(up_problem, CompilationKind.GROUNDING)
            grounder.append(time.perf_counter() - start)
        except Exception as exc:  # it crashes on some valid domains
            grounder_note = f"crashed: {type(exc).__name__}: {str(exc)[:80]}"
            break
    return {
        "unified_planning_grounder_ms": 1000 * statistics.median(grounder) if grounder else None,
        "unified_planning_grounder_note": grounder_note,
        "cold_total_ms": 1000 * statistics.median(s["total"] for s in cold),
        "cold_parse_ms": 1000 * statistics.median(s["parse"] for s in cold),
        "cold_ground_ms": 1000 * statistics.median(s["ground"] for s in cold),
        "cached_load_ms": 1000 * statistics.median(cached),
        "unified_planning_reader_ms": 1000 * statistics.median(reader),
    }


def cases(quick: bool):
    kitchen = (ROOT / "domains/kitchen/domain.pddl", ROOT / "domains/kitchen/problems/boil-water.pddl")
    out = {"kitchen/boil-water": kitchen}
    if IPC.is_dir():
        for case in ("blocks-6-2", "briefcase-pfile3"):
            out[f"ipc/{case}"] = (IPC / case / "domain.pddl", IPC / case / "problem.pddl")
    else:
        print(f"note: {IPC} not found; using project domains instead of IPC cases", file=sys.stderr)
        out["blocksworld/invert-4"] = (
            ROOT / "domains/blocksworld/domain.pddl",
            ROOT / "domains/blocksworld/problems/invert-4.pddl",
        )
        out["courier/round-trip"] = (
            ROOT / "domains/courier/domain.pddl",
            ROOT / "domains/courier/problems/round-trip.pddl",
        )
    return out


# -- the cost domains (--costs) ------------------------------------------------------------------

# the rates of the cost part, each in CPU time: (key, what it is, higher is better)
COST_MEASURES = (
    ("ground_operators_per_s", "grounding, operators per CPU second"),
    ("load_operators_per_s", "cold load (parse + ground), operators per CPU second"),
    ("cached_load_operators_per_s", "cached load, operators per CPU second"),
    ("sim_steps_per_s", "simulator steps per CPU second"),
    ("batch_successors_per_s", "batch successors per CPU second (1,024 states)"),
    ("env_steps_per_s", "env.step per CPU second (flat actions)"),
)
NEIGHBOUR_FACTOR = 2.0  # a cost case's unit-cost neighbours: operator counts within this factor
WITHIN = 0.8  # target: the cost cases' median ratio to their neighbours and to their twins at least this


def first_problems(folder: Path) -> dict[str, tuple[Path, Path]]:
    """The first case of each domain of ``folder``'s cases.tsv: name -> (domain, problem)."""
    out: dict[str, tuple[Path, Path]] = {}
    for case in read_cases(folder):
        out.setdefault(case["domain_name"], (folder / case["domain"], folder / case["problem"]))
    return out


def least_cpu(run: Callable[[], object], repeats: int) -> tuple[float, object]:
    """The least CPU seconds of ``repeats`` calls of ``run``, and what the last returned."""
    best, out = float("inf"), None
    for _ in range(repeats):
        start = time.process_time()
        out = run()
        best = min(best, time.process_time() - start)
    return best, out


def cost_case_rates(domain: Path, problem: Path, seconds: float, repeats: int) -> dict:
    """One case's rates in CPU time (COST_MEASURES), and with action costs its twin's, the same
    lifted task grounded without the metric (``twin_`` keys): atoms and operators the same."""
    domain_text, problem_text = domain.read_text(), problem.read_text()
    parse_s, parsed = least_cpu(lambda: parse_texts(domain_text, problem_text, str(domain), str(problem)), 1)
    ground_s, task = least_cpu(lambda: ground(parsed.lifted), 1)
    repeats = repeats if ground_s < 2.0 else 1  # a large task: its one grounding is the figure
    if repeats > 1:
        parse_s = min(parse_s, least_cpu(lambda: parse_texts(domain_text, problem_text), repeats - 1)[0])
        ground_s = min(ground_s, least_cpu(lambda: ground(parsed.lifted), repeats - 1)[0])
    operators = len(task.operators)
    row = {
        "atoms": len(task.atoms),
        "operators": operators,
        "unit_costs": task.unit_costs,
        "cost_range": [int(task.operator_costs.min()), int(task.operator_costs.max())] if operators else None,
        "function_values": len(parsed.lifted.function_values),
        "parse_cpu_ms": 1000 * parse_s,
        "ground_cpu_ms": 1000 * ground_s,
        "repeats": repeats,
    }
    key = cache.cache_key(domain_text, problem_text)
    cache.store(key, task)
    cached_s, _ = least_cpu(lambda: cache.load_cached(key), 5 * repeats)
    row["cached_load_cpu_ms"] = 1000 * cached_s
    sides = [("", task, not task.unit_costs)]
    if not task.unit_costs:
        twin_lifted = replace(parsed.lifted, metric=False)
        twin_s, twin = least_cpu(lambda: ground(twin_lifted), repeats)
        assert len(twin.operators) == operators and len(twin.atoms) == len(task.atoms) and twin.unit_costs
        twin_key = key + "-unit-cost-twin"
        cache.store(twin_key, twin)
        row["twin_ground_cpu_ms"] = 1000 * twin_s
        row["twin_cached_load_cpu_ms"] = 1000 * least_cpu(lambda: cache.load_cached(twin_key), 5 * repeats)[0]
        sides.append(("twin_", twin, False))
    for prefix, _, _ in sides:
        ground_ms = row[f"{prefix}ground_cpu_ms"]
        row[f"{prefix}ground_operators_per_s"] = operators / max(ground_ms / 1000, 1e-9)
        row[f"{prefix}load_operators_per_s"] = operators / max((row["parse_cpu_ms"] + ground_ms) / 1000, 1e-9)
        cached_ms = row[f"{prefix}cached_load_cpu_ms"]
        row[f"{prefix}cached_load_operators_per_s"] = operators / max(cached_ms / 1000, 1e-9)
    # the simulator, batch and environment: the cost case and its twin interleaved, round by round
    runs: dict[str, list[Callable]] = {}
    for prefix, side_task, cost_penalty in sides:
        successors, _ = bench_batch(side_task, 1024, clock=time.process_time)
        runs[f"{prefix}sim_steps_per_s"] = [bench_simulator(side_task, clock=time.process_time)]
        runs[f"{prefix}batch_successors_per_s"] = [successors]
        runs[f"{prefix}env_steps_per_s"] = [
            bench_env(side_task, factored=False, cost_penalty=cost_penalty, clock=time.process_time)
        ]
    samples: dict[str, list[float]] = {name: [] for name in runs}
    for round_number in range(repeats):  # the two sides in turn, the first one alternating
        names = list(runs) if round_number % 2 == 0 else list(reversed(runs))
        for name in names:
            count, elapsed = runs[name][0](seconds)
            samples[name].append(count / elapsed)
    row.update({name: statistics.median(values) for name, values in samples.items()})
    return row


def cost_summary(results: dict[str, dict]) -> dict:
    """Each measure of COST_MEASURES over the cost cases: their median against the unit-cost
    cases' (all of them, and per cost case its unit-cost neighbours by operator count), and the
    cost cases' ratio to their twins."""
    cost = {name: r for name, r in results.items() if "error" not in r and not r["unit_costs"]}
    unit = {name: r for name, r in results.items() if "error" not in r and r["unit_costs"]}
    summary: dict[str, dict] = {}
    for measure, _ in COST_MEASURES:
        neighbour_ratios, twin_ratios = {}, {}
        for name, r in cost.items():
            near = [
                u[measure]
                for u in unit.values()
                if r["operators"] / NEIGHBOUR_FACTOR <= u["operators"] <= r["operators"] * NEIGHBOUR_FACTOR
            ]
            if near:
                neighbour_ratios[name] = r[measure] / statistics.median(near)
            twin_ratios[name] = r[measure] / r[f"twin_{measure}"]
        summary[measure] = {
            "cost_median": statistics.median(r[measure] for r in cost.values()),
            "unit_median": statistics.median(r[measure] for r in unit.values()),
            "unit_range": [min(r[measure] for r in unit.values()), max(r[measure] for r in unit.values())],
            "neighbour_ratios": neighbour_ratios,
            "neighbour_ratio_median": statistics.median(neighbour_ratios.values())
            if neighbour_ratios
            else None,
            "twin_ratio_median": statistics.median(twin_ratios.values()),
            "twin_ratio_range": [min(twin_ratios.values()), max(twin_ratios.values())],
        }
        summary[measure]["met"] = (
            summary[measure]["twin_ratio_median"] >= WITHIN
            and (summary[measure]["neighbour_ratio_median"] or 0) >= WITHIN
        )
    return summary


def run_costs(args) -> int:
    """--costs: every ipc-opt domain's first problem, cost domains beside unit-cost ones."""
    if not IPC_OPT.is_dir():
        print(
            f"skipped: {IPC_OPT} not found (the IPC optimal track is test data, not shipped)", file=sys.stderr
        )
        return 0
    seconds, repeats = (0.1, 1) if args.quick else (0.3, 3)
    os.environ["HYBRID_CACHE_DIR"] = tempfile.mkdtemp(prefix="hybrid-bench-cache-")
    cases_now = first_problems(IPC_OPT)
    if args.only:
        cases_now = {name: files for name, files in cases_now.items() if name in args.only.split(",")}
    out = args.out if args.out != DEFAULT_OUT else ROOT / "bench/results/foundation-costs.json"
    results: dict[str, dict] = {}
    for number, (name, (domain, problem)) in enumerate(cases_now.items(), 1):
        started = time.process_time()
        try:
            results[name] = {"problem": problem.name, **cost_case_rates(domain, problem, seconds, repeats)}
        except Exception as exc:  # a case this part cannot measure is a row saying why
            results[name] = {"problem": problem.name, "error": f"{type(exc).__name__}: {str(exc)[:200]}"}
        row = results[name]
        what = "error" if "error" in row else ("unit" if row["unit_costs"] else "cost")
        print(
            f"[{number}/{len(cases_now)}] {name}: {what}, {row.get('operators', '-')} operators, "
            f"{time.process_time() - started:.1f} s of CPU",
            file=sys.stderr,
        )
    report = {
        "benchmark": "foundation-costs",
        "date": time.strftime("%Y-%m-%d"),
        "quick": args.quick,
        "python": platform.python_version(),
        "machine": cpu_description(),
        "command": "python -m bench.bench_foundation --costs" + (" --quick" if args.quick else ""),
        "clock": "cpu (time.process_time)",
        "seconds_per_sample": seconds,
        "repeats": repeats,
        "neighbour_factor": NEIGHBOUR_FACTOR,
        "within": WITHIN,
        "summary": cost_summary(results),
        "results": results,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    table = cost_markdown(report)
    print(table)
    if not args.no_docs and not args.quick and not args.only:
        write_docs(table, "foundation-costs")
    return 0


def cost_markdown(report: dict) -> str:
    """The foundation-costs section: the summary per measure, then every cost case with its twin."""

    def k(x: float) -> str:
        return f"{x / 1000:,.0f}K" if x >= 10_000 else f"{x:,.0f}"

    results = report["results"]
    cost = {n: r for n, r in results.items() if "error" not in r and not r["unit_costs"]}
    unit = [n for n, r in results.items() if "error" not in r and r["unit_costs"]]
    errors = {n: r["error"] for n, r in results.items() if "error" in r}
    lines = [
        f"Run {report['date']} on {report['machine']}, Python {report['python']}; "
        f"`{report['command']}`; raw figures in `bench/results/foundation-costs.json`. The first problem "
        f"of each of the IPC optimal track's domains, in one process, every figure in CPU time "
        f"(best of {report['repeats']} for grounding and loads, the median of {report['repeats']} samples of "
        f"{report['seconds_per_sample']} s for the rates): {len(cost)} with action costs, {len(unit)} "
        f"unit-cost. A cost case's twin is the same lifted task grounded without the metric (the same "
        f"atoms and operators, every cost 1); its neighbours are the unit-cost cases with "
        f"{report['neighbour_factor']:g}x as many operators at most either way.",
        "",
        "| measure | cost cases, median | unit-cost cases, median [range] | cost ÷ unit-cost neighbours, "
        "median (cases) | cost ÷ twin, median [range] | within |",
        "|---|---|---|---|---|---|",
    ]
    for measure, label in COST_MEASURES:
        m = report["summary"][measure]
        near = m["neighbour_ratio_median"]
        lines.append(
            f"| {label} | {k(m['cost_median'])} | {k(m['unit_median'])} [{k(m['unit_range'][0])}-"
            f"{k(m['unit_range'][1])}] | "
            + (f"{near:.2f}x ({len(m['neighbour_ratios'])})" if near is not None else "–")
            + f" | {m['twin_ratio_median']:.2f}x [{m['twin_ratio_range'][0]:.2f}-{m['twin_ratio_range'][1]:.2f}]"
            f" | {'yes' if m['met'] else 'NO'} |"
        )
    lines += [
        "",
        f"Target (issue 24): on the cost domains, each rate's median at least {report['within']:g}x the "
        "unit-cost neighbours' and the twins'. "
        + (
            "Met for every measure."
            if all(m["met"] for m in report["summary"].values())
            else "Not met for: "
            + "; ".join(label for measure, label in COST_MEASURES if not report["summary"][measure]["met"])
            + "."
        ),
        "",
        "| cost case | atoms | ops | costs | ground ms (twin) | cold load ms | cached load ms (twin) "
        "| sim steps/s (twin) | batch succ./s (twin) | env.step/s (twin) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in cost.items():
        low, high = r["cost_range"]
        lines.append(
            f"| {name}/{Path(r['problem']).stem} | {r['atoms']} | {r['operators']} | {low}-{high} | "
            f"{r['ground_cpu_ms']:.1f} ({r['twin_ground_cpu_ms']:.1f}) | "
            f"{r['parse_cpu_ms'] + r['ground_cpu_ms']:.1f} | "
            f"{r['cached_load_cpu_ms']:.2f} ({r['twin_cached_load_cpu_ms']:.2f}) | "
            f"{k(r['sim_steps_per_s'])} ({k(r['twin_sim_steps_per_s'])}) | "
            f"{k(r['batch_successors_per_s'])} ({k(r['twin_batch_successors_per_s'])}) | "
            f"{k(r['env_steps_per_s'])} ({k(r['twin_env_steps_per_s'])}) |"
        )
    if errors:
        lines += ["", "Not measured: " + "; ".join(f"{n} ({e})" for n, e in errors.items()) + "."]
    return "\n".join(lines)


DEFAULT_OUT = ROOT / "bench/results/foundation.json"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short measurements (a smoke run)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--no-docs", action="store_true", help="do not rewrite docs/benchmarks.md")
    parser.add_argument(
        "--costs", action="store_true", help="the IPC optimal track's cost domains beside its unit-cost ones"
    )
    parser.add_argument("--only", help="--costs: these domains only (comma-separated; no docs written)")
    parser.add_argument(
        "--docs-only",
        action="store_true",
        help="--costs: rewrite the docs section from the results, run nothing",
    )
    args = parser.parse_args(argv)
    if args.costs and args.docs_only:
        out = args.out if args.out != DEFAULT_OUT else ROOT / "bench/results/foundation-costs.json"
        write_docs(cost_markdown(json.loads(out.read_text())), "foundation-costs")
        return 0
    if args.costs:
        return run_costs(args)
    seconds, repeats = (0.2, 1) if args.quick else (1.0, 3)
    results = {}
    for name, (domain, problem) in cases(args.quick).items():
        print(f"== {name}", file=sys.stderr)
        task, _ = load_task_with_report(domain, problem, use_cache=False)
        parsed = parse_files(domain, problem)
        row = {"atoms": len(task.atoms), "operators": len(task.operators)}
        row["sim_steps_per_s"] = rate(bench_simulator(task), seconds, repeats)
        row["env_flat_steps_per_s"] = rate(bench_env(task, factored=False), seconds, repeats)
        row["env_factored_steps_per_s"] = rate(bench_env(task, factored=True), seconds, repeats)
        successors, masks = bench_batch(task, 1024)
        row["batch_successors_per_s"] = rate(successors, seconds, repeats)
        row["batch_applicable_states_per_s"] = rate(masks, seconds, repeats)
        row["unified_planning_steps_per_s"] = rate(bench_unified_planning(parsed), seconds * 2, repeats)
        run, note = bench_pddlgym(task, Path(tempfile.mkdtemp(prefix="hybrid-pddlgym-")))
        row["pddlgym_note"] = note
        row["pddlgym_steps_per_s"] = rate(run, seconds * 2, repeats) if run else None
        row["sim_vs_unified_planning"] = row["sim_steps_per_s"] / row["unified_planning_steps_per_s"]
        row["env_vs_unified_planning"] = row["env_flat_steps_per_s"] / row["unified_planning_steps_per_s"]
        if row["pddlgym_steps_per_s"]:
            row["sim_vs_pddlgym"] = row["sim_steps_per_s"] / row["pddlgym_steps_per_s"]
            row["env_vs_pddlgym"] = row["env_flat_steps_per_s"] / row["pddlgym_steps_per_s"]
        row.update(bench_loads(domain, problem, repeats))
        row["cold_load_vs_unified_planning_reader"] = row["cold_total_ms"] / row["unified_planning_reader_ms"]
        results[name] = row
        print(json.dumps(row, indent=1), file=sys.stderr)
    boil = results["kitchen/boil-water"]
    checks = {
        "sim_steps_per_s": boil["sim_steps_per_s"] >= TARGETS["sim_steps_per_s"],
        "sim_vs_unified_planning": boil["sim_vs_unified_planning"] >= TARGETS["sim_vs_unified_planning"],
        "env_steps_per_s": min(boil["env_flat_steps_per_s"], boil["env_factored_steps_per_s"])
        >= TARGETS["env_steps_per_s"],
        "batch_successors_per_s": boil["batch_successors_per_s"] >= TARGETS["batch_successors_per_s"],
        "cached_load_ms": boil["cached_load_ms"] <= TARGETS["cached_load_ms"],
    }
    report = {
        "benchmark": "foundation",
        "date": time.strftime("%Y-%m-%d"),
        "quick": args.quick,
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "targets": TARGETS,
        "targets_met_on_boil_water": checks,
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    table = markdown(report)
    print(table)
    if not args.no_docs and not args.quick:
        write_docs(table, "foundation")
    return 0


def markdown(report) -> str:
    def k(x):
        return f"{x / 1000:,.0f}K" if x >= 1000 else f"{x:,.0f}"

    lines = [
        f"Run {report['date']}, Python {report['python']}, {report['machine']}; "
        "`python -m bench.bench_foundation`; raw figures in `bench/results/foundation.json`.",
        "",
        "| task | atoms | ops | simulator steps/s | env.step/s flat / factored | batch succ./s (1,024) "
        "| unified-planning steps/s | PDDLGym steps/s | sim ÷ UP | sim ÷ PDDLGym |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in report["results"].items():
        pddlgym = k(r["pddlgym_steps_per_s"]) if r["pddlgym_steps_per_s"] else "n/a"
        vs_pg = f"{r['sim_vs_pddlgym']:,.0f}x" if r.get("sim_vs_pddlgym") else "n/a"
        lines.append(
            f"| {name} | {r['atoms']} | {r['operators']} | {k(r['sim_steps_per_s'])} | "
            f"{k(r['env_flat_steps_per_s'])} / {k(r['env_factored_steps_per_s'])} | "
            f"{k(r['batch_successors_per_s'])} | {r['unified_planning_steps_per_s']:,.0f} | {pddlgym} | "
            f"{r['sim_vs_unified_planning']:,.0f}x | {vs_pg} |"
        )
    lines += [
        "",
        "| task | cold load (parse + ground) ms | of which ground ms | cached load ms "
        "| unified-planning reader alone ms | unified-planning grounder ms |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in report["results"].items():
        up_ground = r["unified_planning_grounder_ms"]
        up_ground = f"{up_ground:.1f}" if up_ground is not None else r["unified_planning_grounder_note"]
        lines.append(
            f"| {name} | {r['cold_total_ms']:.1f} | {r['cold_ground_ms']:.1f} | {r['cached_load_ms']:.2f} | "
            f"{r['unified_planning_reader_ms']:.1f} | {up_ground} |"
        )
    met = report["targets_met_on_boil_water"]
    lines += [
        "",
        "Targets on boil-water: "
        + ", ".join(f"{key} {'met' if ok else 'MISSED'}" for key, ok in met.items())
        + ".",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
