"""General policies side by side: hybrid's relational policy, pymimir-rgnn's R-GNN, wlplan's WL heuristic
and the per-problem flat DQN, on generated problems larger than the training ones.

For each domain of the preset: training problems and test problems are generated
(:mod:`hybrid.general.generators`, seeds 1000 + size for training and 2000 + size for tests, so the
two never coincide); the three general learners are trained on the same training problems with the
same CPU budget (``time.process_time`` from the call, labelling included): hybrid's
(:func:`hybrid.general.train_general`), the R-GNN with our V* trainer and the WL features with a
linear model (:mod:`baselines.general`). Then on every test problem, in this one process:

* ``hybrid``: the greedy policy from the initial state, no search (:func:`hybrid.general.evaluate`);
* ``hybrid-gbfs``: greedy best-first search on the learned value (``gbfs-learned``);
* ``rgnn``: the R-GNN's greedy policy (the successor of least value);
* ``wl-gbfs``: greedy best-first search on the WL heuristic;
* ``flat-dqn``: hybrid's factored DQN (:func:`hybrid.learn.train`) trained on that one problem with
  a small iteration cap, on the first few problems of the smallest test size only;

and the reference length: hybrid's A* optimum within the limit (gripper's closed form where known),
else Fast Downward's satisficing plan. Every baseline plan is replayed on hybrid's task and counts
only if it reaches the goal. A system whose package or API is missing is reported "not available"
with the reason. Results go to bench/results/general-PRESET.json as each domain finishes (a rerun
skips the finished domains: ``--fresh`` starts over), and the table to docs/general.md's
"general-baselines" section.

    nice -n 10 .venv/bin/python -m bench.bench_general --preset quick
    .venv/bin/python -m bench.bench_general --preset full --domains blocksworld gripper
    .venv/bin/python -m bench.bench_general --preset quick --docs-only
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
import traceback
from pathlib import Path

from bench.common import RESULTS, ROOT, cpu_description, quiet_stdout, write_docs

DOCS = ROOT / "docs" / "general.md"
SECTION = "general-baselines"
SYSTEMS = ("hybrid", "hybrid-gbfs", "rgnn", "wl-gbfs", "flat-dqn")
TRAIN_SEED, TEST_SEED = 1000, 2000  # + the size: training and test problems never share a seed

# domain -> ([(size, count)] to train on, [(size, count)] to test on)
QUICK = {
    "blocksworld": ([(3, 4), (4, 3), (5, 3)], [(6, 10), (8, 10)]),
    "gripper": ([(2, 3), (3, 3), (4, 3)], [(8, 5), (12, 5)]),
    "ferry": ([(2, 3), (3, 3)], [(6, 5), (9, 5)]),
    "miconic": ([(2, 3), (3, 3)], [(6, 5), (9, 5)]),
    "visitall": ([(2, 2), (3, 3)], [(5, 5)]),
    "logistics": ([(1, 3), (2, 3)], [(4, 5), (6, 5)]),
    "childsnack": ([(1, 2), (2, 3)], [(4, 5), (6, 5)]),
}
FULL = {
    "blocksworld": ([(3, 4), (4, 4), (5, 4), (6, 4)], [(6, 20), (8, 20), (10, 20), (20, 20), (50, 20)]),
    "gripper": ([(2, 3), (3, 3), (4, 3), (5, 3), (6, 3)], [(20, 20), (50, 20), (100, 20)]),
    "ferry": ([(2, 4), (3, 4), (4, 4)], [(8, 20), (12, 20), (16, 20)]),
    "miconic": ([(2, 4), (3, 4), (4, 4)], [(8, 20), (12, 20), (16, 20)]),
    "visitall": ([(2, 3), (3, 4), (4, 4)], [(6, 20), (8, 20)]),
    "logistics": ([(1, 4), (2, 4), (3, 4)], [(6, 20), (9, 20), (12, 20)]),
    "childsnack": ([(1, 3), (2, 4), (3, 4)], [(6, 20), (9, 20), (12, 20)]),
}
# a minute's check that every system runs (its table is printed, not written to the docs)
SMOKE = {
    name: ([(3 if name != "logistics" else 1, 2)], [(4 if name != "visitall" else 3, 2)]) for name in QUICK
}
PRESETS = {
    "smoke": {
        "domains": SMOKE,
        "budget_s": {"default": 10.0},
        "optimal_limit_s": 5.0,
        "satisficing_limit_s": 5.0,
        "search_limit_s": 5.0,
        "dqn_iterations": 2_000,
        "dqn_problems": 1,
    },
    "quick": {
        "domains": QUICK,
        "budget_s": {"blocksworld": 120.0, "default": 30.0},
        "optimal_limit_s": 10.0,
        "satisficing_limit_s": 20.0,
        "search_limit_s": 20.0,
        "dqn_iterations": 10_000,
        "dqn_problems": 1,
    },
    "full": {
        "domains": FULL,
        "budget_s": {"default": 600.0},
        "optimal_limit_s": 30.0,
        "satisficing_limit_s": 60.0,
        "search_limit_s": 60.0,
        "dqn_iterations": 50_000,
        "dqn_problems": 3,
    },
}


def log(message: str) -> None:
    print(f"[bench_general {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


# -- the systems ------------------------------------------------------------------------------


def availability() -> dict[str, str | None]:
    """System -> None when it can run here, else why not."""
    from baselines.general import missing_packages

    reasons: dict[str, str | None] = dict.fromkeys(SYSTEMS)
    try:
        import hybrid.general as general

        if not hasattr(general, "gbfs_learned"):
            reasons["hybrid-gbfs"] = "hybrid.general has no gbfs_learned"
    except ImportError as error:
        reasons["hybrid"] = reasons["hybrid-gbfs"] = f"hybrid.general cannot be imported ({error})"
    missing = missing_packages()
    reasons["rgnn"] = missing.get("rgnn")
    reasons["wl-gbfs"] = missing.get("wl")
    return reasons


def _row(solved: bool, length: int | None, cpu_s: float, stopped: str | None = None, **extra) -> dict:
    return {
        "solved": solved,
        "length": length if solved else None,
        "cpu_s": round(cpu_s, 3),
        "stopped": stopped,
        **extra,
    }


def reference(task, known_optimum: int | None, domain: Path, path: Path, settings: dict) -> dict:
    """The optimal length (closed form, or hybrid's A* within the limit) or else the satisficing one."""
    from hybrid.general.evaluation import satisficing_length
    from hybrid.planning.planner import Limits, Status, astar

    if known_optimum is not None:
        return {"optimal_length": known_optimum, "source": "closed form", "plan": None}
    result = astar(task, Limits(nodes=None, seconds=settings["optimal_limit_s"]))
    if result.status is Status.SOLVED and result.optimal:
        return {"optimal_length": result.cost, "source": "astar", "plan": list(result.plan)}
    best = satisficing_length(domain, path, settings["satisficing_limit_s"])
    return {
        "optimal_length": None,
        "satisficing_length": best,
        "source": "fast-downward lazy greedy",
        "plan": None,
    }


def run_flat_dqn(task, plan: list[int] | None, optimum: int | None, iterations: int) -> dict:
    """hybrid's factored DQN trained on this one problem (its reference plan given, not replanned)."""
    from hybrid.learn import TrainConfig, train
    from hybrid.learn.reference import References

    began = time.process_time()
    references = References(task, (plan, optimum)) if plan is not None else None
    result = train(task, TrainConfig(iterations=iterations, seed=0), references=references)
    episode = result.last_episode
    solved = bool(episode is not None and episode.success)
    return _row(
        solved,
        episode.length if solved else None,
        time.process_time() - began,
        result.stopped,
        iterations=result.iterations,
    )


# -- one domain ---------------------------------------------------------------------------------


def run_domain(name: str, settings: dict, reasons: dict, work: Path) -> dict:
    from hybrid.general.generators import domain_file, generate_problems
    from hybrid.model import load_task

    train_sizes, test_sizes = settings["domains"][name]
    budget = settings["budget_s"].get(name, settings["budget_s"]["default"])
    domain = domain_file(name)
    train_paths = []
    for size, count in train_sizes:
        for problem in generate_problems(name, size, count, TRAIN_SEED + size):
            path = work / name / "train" / f"{problem.name}.pddl"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(problem.text)
            train_paths.append(path)
    tests = []
    for size, count in test_sizes:
        for problem in generate_problems(name, size, count, TEST_SEED + size):
            path = work / name / "test" / f"{problem.name}.pddl"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(problem.text)
            tests.append((size, path, problem.optimal_length))
    out = {"budget_s": budget, "train": [list(t) for t in train_sizes], "test": [list(t) for t in test_sizes]}
    out["training"], learners = train_learners(domain, train_paths, budget, reasons)
    rows = []
    for size, path, known in tests:
        task = load_task(domain, path)
        ref = reference(task, known, domain, path, settings)
        plan = ref.pop("plan")
        row = {"size": size, "problem": path.name, "objects": len(task.objects), **ref, "results": {}}
        for system in SYSTEMS:
            row["results"][system] = run_system(
                system, learners, task, domain, path, settings, out["training"]
            )
        first_of_smallest = [p for s, p, _ in tests if s == test_sizes[0][0]][: settings["dqn_problems"]]
        if path in first_of_smallest and reasons["flat-dqn"] is None:
            try:
                row["results"]["flat-dqn"] = run_flat_dqn(
                    task, plan, ref.get("optimal_length"), settings["dqn_iterations"]
                )
            except Exception as error:  # a failure of one system is a result, not the end of the run
                row["results"]["flat-dqn"] = {"error": f"{type(error).__name__}: {error}"}
        rows.append(row)
        done = {k: v.get("solved") for k, v in row["results"].items() if isinstance(v, dict)}
        log(
            f"{name} {path.name}: reference {ref.get('optimal_length') or ref.get('satisficing_length')}, solved {done}"
        )
    out["problems"] = rows
    return out


def train_learners(domain: Path, problems: list[Path], budget: float, reasons: dict) -> tuple[dict, dict]:
    """Each general learner trained on the same problems with the same budget; (reports, models)."""
    reports: dict = {}
    models: dict = {}
    if reasons["hybrid"] is None:
        from hybrid.general import train_general

        began = time.process_time()
        try:
            models["hybrid"] = train_general(domain, problems, seed=0, budget_s=budget)
            reports["hybrid"] = {**models["hybrid"].config.get("training", {}), "budget_cpu_s": budget}
            reports["hybrid"].pop("problems", None)
        except Exception as error:
            reports["hybrid"] = {"error": f"{type(error).__name__}: {error}"}
        log(f"hybrid trained in {time.process_time() - began:.0f} s CPU")
    if reasons["rgnn"] is None:
        from baselines.general import RgnnValuePolicy

        try:
            with quiet_stdout():
                models["rgnn"] = RgnnValuePolicy.train(domain, problems, seed=0, budget_s=budget)
            reports["rgnn"] = {**models["rgnn"].training, "budget_cpu_s": budget}
        except Exception as error:
            reports["rgnn"] = {"error": f"{type(error).__name__}: {error}"}
        log(f"rgnn trained: {reports['rgnn']}")
    if reasons["wl-gbfs"] is None:
        from baselines.general import WlLinearHeuristic

        try:
            with quiet_stdout():
                models["wl"] = WlLinearHeuristic.train(domain, problems, seed=0, budget_s=budget)
            reports["wl"] = {**models["wl"].training, "budget_cpu_s": budget}
        except Exception as error:
            reports["wl"] = {"error": f"{type(error).__name__}: {error}"}
        log(f"wl trained: {reports['wl']}")
    return reports, models


def run_system(
    system: str, learners: dict, task, domain: Path, path: Path, settings: dict, training: dict
) -> dict:
    """One system on one test problem; what it did, or why it did not run."""
    needs = {"hybrid": "hybrid", "hybrid-gbfs": "hybrid", "rgnn": "rgnn", "wl-gbfs": "wl", "flat-dqn": None}[
        system
    ]
    if needs is None:
        return {"not_run": "only on the first problems of the smallest test size"}
    if needs not in learners:
        return {"not_available": training.get(needs, {}).get("error", "not installed or not importable")}
    try:
        if system == "hybrid":
            from hybrid.general import evaluate

            began = time.process_time()
            row = evaluate(learners["hybrid"], domain, [path], optimal_limit_s=0, satisficing_limit_s=0)[
                "problems"
            ][0]
            return _row(row["solved"], row["length"], time.process_time() - began, row.get("stopped"))
        if system == "hybrid-gbfs":
            from hybrid.general import gbfs_learned
            from hybrid.planning.planner import Limits, Status, execute

            began = time.process_time()
            result = gbfs_learned(
                task, Limits(nodes=None, seconds=settings["search_limit_s"]), model=learners["hybrid"]
            )
            solved = result.status is Status.SOLVED and task.goal_reached(execute(task, result.plan)[-1])
            return _row(
                solved,
                result.length,
                time.process_time() - began,
                result.status.value,
                expanded=result.expanded,
            )
        from baselines.general import replay_on_task

        with quiet_stdout():
            if system == "rgnn":
                outcome = learners["rgnn"].rollout(path)
            else:
                outcome = learners["wl"].gbfs(path, seconds=settings["search_limit_s"])
        replayed = outcome.solved and replay_on_task(task, outcome.plan)
        stopped = (
            outcome.stopped if not outcome.solved or replayed else "plan does not replay on hybrid's task"
        )
        return _row(replayed, outcome.length, outcome.cpu_s, stopped, expanded=outcome.expanded)
    except Exception as error:
        traceback.print_exc()  # to standard error; the JSON keeps the message only (no paths of this machine)
        return {"error": f"{type(error).__name__}: {error}"}


# -- the table ------------------------------------------------------------------------------------


def _cell(rows: list[dict], system: str) -> str:
    results = [row["results"].get(system, {}) for row in rows]
    ran = [(row, r) for row, r in zip(rows, results, strict=True) if "solved" in r]
    if not ran:
        if any("error" in r for r in results):
            return "error (see the JSON)"
        return "not available" if any("not_available" in r for r in results) else "-"
    solved = [(row, r) for row, r in ran if r["solved"]]
    optimal = [r["length"] / row["optimal_length"] for row, r in solved if row.get("optimal_length")]
    satisficing = [
        r["length"] / row["satisficing_length"]
        for row, r in solved
        if not row.get("optimal_length") and row.get("satisficing_length")
    ]
    text = f"{len(solved)}/{len(ran)}"
    notes = [f"{sum(optimal) / len(optimal):.2f}x"] if optimal else []
    if satisficing:
        notes.append(f"{sum(satisficing) / len(satisficing):.2f}x sat.")
    expanded = [r["expanded"] for _, r in solved if r.get("expanded") is not None]
    if expanded:
        notes.append(f"{statistics.median(expanded):g} exp.")
    return text + (f" ({', '.join(notes)})" if notes else "")


def table(data: dict) -> str:
    preset = data["preset"]
    lines = [
        f"Measured {data['date']} on {data['machine']}, preset `{preset}`: "
        f"`nice -n 10 .venv/bin/python -m bench.bench_general --preset {preset}` "
        f"(raw figures in `bench/results/general-{preset}.json`).",
        "",
        "Each cell: problems solved / problems, and in brackets the mean plan length over the optimum "
        "(hybrid's A* or gripper's closed form) over the solved problems whose optimum is known, and "
        "`sat.`: over Fast Downward's satisficing plan (lazy greedy, h_FF) where A* did not finish in "
        f"{data['settings']['optimal_limit_s']:g} s. "
        "`hybrid` and `rgnn` are greedy policies from the initial state (no search; a cycle is a failure); "
        f"`hybrid-gbfs` and `wl-gbfs` are greedy best-first searches on the learned value "
        f"(limit {data['settings']['search_limit_s']:g} s each; `exp.`: the median expansions of the solved "
        "problems); `flat-dqn` is hybrid's factored DQN trained "
        f"on that one problem ({data['settings']['dqn_iterations']:,} iterations; first "
        f"{data['settings']['dqn_problems']} problems of the smallest test size only). Every plan was "
        "replayed on hybrid's task.",
        "",
        "| domain | trained on (size x count) | test size | problems | hybrid | hybrid-gbfs | rgnn | wl-gbfs | flat-dqn |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, result in data["domains"].items():
        if "problems" not in result:
            lines.append(f"| {name} | | | | {result.get('error', 'not run')} | | | | |")
            continue
        trained = ", ".join(f"{s}x{c}" for s, c in result["train"])
        for size, _ in result["test"]:
            rows = [row for row in result["problems"] if row["size"] == size]
            cells = " | ".join(_cell(rows, system) for system in SYSTEMS)
            lines.append(f"| {name} | {trained} | {size} | {len(rows)} | {cells} |")
    lines += [
        "",
        "Training (the same problems and CPU budget for each learner; CPU seconds used, labelled states, steps):",
        "",
    ]
    lines += ["| domain | budget s | hybrid | rgnn | wl |", "|---|---|---|---|---|"]
    for name, result in data["domains"].items():
        training = result.get("training", {})
        cells = []
        for learner in ("hybrid", "rgnn", "wl"):
            report = training.get(learner)
            if report is None:
                cells.append("not available")
            elif "error" in report:
                cells.append(f"failed: {report['error'][:80]}")
            else:
                states = report.get("labelled_states", report.get("states"))
                steps = report.get("steps")
                cells.append(
                    f"{report.get('cpu_s')} s, {states} states"
                    + (f", {steps} steps" if steps is not None else "")
                )
        lines.append(f"| {name} | {result.get('budget_s', '')} | " + " | ".join(cells) + " |")
    notes = []
    for name, result in data["domains"].items():
        for learner, report in result.get("training", {}).items():
            if "cpu_s" in report and report["cpu_s"] > 1.05 * result["budget_s"]:
                notes.append(f"{learner}'s training on {name} ran past the budget ({report['cpu_s']:g} s)")
        for row in result.get("problems", []):
            for system, outcome in row["results"].items():
                if "error" in outcome:
                    notes.append(f"{system} raised on {name} {row['problem']}: {outcome['error'][:100]}")
    if notes:
        lines += ["", "Notes: " + "; ".join(notes) + "."]
    unavailable = {k: v for k, v in data.get("unavailable", {}).items() if v}
    if unavailable:
        lines += ["", "Not available here: " + "; ".join(f"{k}: {v}" for k, v in unavailable.items()) + "."]
    return "\n".join(lines)


# -- main -------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", choices=sorted(PRESETS), default="quick")
    parser.add_argument("--domains", nargs="+", help="only these domains of the preset")
    parser.add_argument(
        "--fresh", action="store_true", help="start over instead of skipping finished domains"
    )
    parser.add_argument("--docs-only", action="store_true", help="rewrite the docs table from the JSON only")
    args = parser.parse_args(argv)
    settings = PRESETS[args.preset]
    path = RESULTS / f"general-{args.preset}.json"
    data = json.loads(path.read_text()) if path.is_file() and not args.fresh else {}
    if not args.docs_only:
        import torch

        torch.set_num_threads(1)  # the same one thread for every learner
        reasons = availability()
        data = {
            "preset": args.preset,
            "date": time.strftime("%Y-%m-%d"),
            "machine": cpu_description(),
            "settings": {k: v for k, v in settings.items() if k != "domains"},
            "unavailable": reasons,
            "domains": data.get("domains", {}),
        }
        names = args.domains or list(settings["domains"])
        unknown = sorted(set(names) - set(settings["domains"]))
        if unknown:
            parser.error(
                f"unknown domains {', '.join(unknown)}; the preset has {', '.join(settings['domains'])}"
            )
        with tempfile.TemporaryDirectory(prefix="bench-general-") as work:
            for name in names:
                if "problems" in data["domains"].get(name, {}):
                    log(f"{name}: done before, skipped (--fresh to redo)")
                    continue
                log(f"{name}: training and testing")
                try:
                    data["domains"][name] = run_domain(name, settings, reasons, Path(work))
                except Exception as error:
                    data["domains"][name] = {"error": f"{type(error).__name__}: {error}"}
                    traceback.print_exc()
                path.write_text(json.dumps(data, indent=1) + "\n")
    if not data:
        print(f"no results in {path}; run without --docs-only first", file=sys.stderr)
        return 1
    if args.preset != "smoke":
        write_docs(table(data), SECTION, DOCS, heading="Side by side: R-GNN, WL and the flat DQN")
    print(table(data))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
