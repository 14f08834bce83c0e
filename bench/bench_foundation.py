"""Benchmark the foundation: simulator, environment, batch and load times, against
unified-planning's SequentialSimulator and PDDLGym, side by side in one process.

    .venv/bin/python -m bench.bench_foundation            # full run, ~2 minutes
    .venv/bin/python -m bench.bench_foundation --quick    # a smoke run

Writes bench/results/foundation.json and the table between the "foundation" markers in
docs/benchmarks.md. Rates are medians over repeats; ratios compare systems measured in the same run.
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
from pathlib import Path

import numpy as np

from bench.common import ROOT, rate, write_docs
from hybrid.env import FlatActionWrapper, HybridEnv
from hybrid.model import load_task_with_report
from hybrid.model.encode import pack_states
from hybrid.model.parse import parse_files
from hybrid.sim import simulator_of

IPC = ROOT.parent / "shared" / "data" / "ipc"
TARGETS = {
    "sim_steps_per_s": 250_000,
    "sim_vs_unified_planning": 300,
    "env_steps_per_s": 50_000,
    "batch_successors_per_s": 3_000_000,
    "cached_load_ms": 10,
}


def bench_simulator(task, seconds):
    sim = simulator_of(task)
    rr = random.Random(0).random

    def run(budget):
        state, n, start = task.initial_state, 0, time.perf_counter()
        deadline = start + budget
        while True:
            for _ in range(2000):
                mask = sim.applicable_mask(state)
                k = int(rr() * mask.bit_count())
                for _ in range(k):
                    mask &= mask - 1
                state = sim.successor(state, (mask & -mask).bit_length() - 1)
                if task.goal_reached(state):
                    state = task.initial_state
            n += 2000
            now = time.perf_counter()
            if now >= deadline:
                return n, now - start

    return run


def bench_env(task, factored: bool):
    env = HybridEnv(task)
    stepper = env if factored else FlatActionWrapper(env)
    codes = [env.groups.encode(i) for i in range(len(task.operators))]
    rr = random.Random(0).random

    def run(budget):
        _, info = stepper.reset(seed=0)
        n, start = 0, time.perf_counter()
        deadline = start + budget
        while True:
            for _ in range(500):
                choices = np.flatnonzero(info["operator_mask"])
                op = int(choices[int(rr() * len(choices))])
                _, _, terminated, truncated, info = stepper.step(codes[op] if factored else op)
                if terminated or truncated:
                    _, info = stepper.reset()
            n += 500
            now = time.perf_counter()
            if now >= deadline:
                return n, now - start

    return run


def bench_batch(task, batch: int):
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
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < budget:
            sim.successor_batch(packed, ops)
            n += len(rows)
        return n, time.perf_counter() - start

    def masks(budget):
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < budget:
            sim.applicable_batch(packed)
            n += len(rows)
        return n, time.perf_counter() - start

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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short measurements (a smoke run)")
    parser.add_argument("--out", type=Path, default=ROOT / "bench/results/foundation.json")
    parser.add_argument("--no-docs", action="store_true", help="do not rewrite docs/benchmarks.md")
    args = parser.parse_args(argv)
    seconds, repeats = (0.2, 1) if args.quick else (1.0, 3)
    results = {}
    for name, (domain, problem) in cases(args.quick).items():
        print(f"== {name}", file=sys.stderr)
        task, _ = load_task_with_report(domain, problem, use_cache=False)
        parsed = parse_files(domain, problem)
        row = {"atoms": len(task.atoms), "operators": len(task.operators)}
        row["sim_steps_per_s"] = rate(bench_simulator(task, seconds), seconds, repeats)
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
        write_docs(table)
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
