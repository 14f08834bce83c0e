"""General policies side by side: hybrid's relational policy, pymimir-rgnn's R-GNN, wlplan's WL heuristic
and the per-problem flat DQN, on generated problems larger than the training ones.

For each domain of the preset: training problems and test problems are generated
(:mod:`hybrid.general.generators`, seeds 1000 + size for training and 2000 + size for tests, so the
two never coincide); the three general learners are trained, one after the other in one loop
(:data:`LEARNERS`), on the same training problems with the same labels (hybrid's labelling, which
:func:`baselines.general.label_problems` calls) and the same CPU budget (``time.process_time``
from the call, labelling included): hybrid's (:func:`hybrid.general.train_general`, its step cap
lifted so that the budget stops it), the R-GNN with our V* trainer and the WL features with a
linear model (:mod:`baselines.general`). Then on every test problem, in this one process:

* ``hybrid``: the greedy policy from the initial state, no search (:func:`hybrid.general.evaluate`);
* ``hybrid-gbfs``: greedy best-first search on the learned value (``gbfs-learned``);
* ``rgnn``: the R-GNN's greedy policy (the successor of least value);
* ``wl-gbfs``: greedy best-first search on the WL heuristic;
* ``flat-dqn``: hybrid's factored DQN (:func:`hybrid.learn.train`: the hybrid preset where A*
  gives the optimal plan its demonstrations need within the limit, or the paper's configuration,
  which needs none, for ``dqn_preset="paper"``) trained on that one problem with an iteration cap,
  on the first few problems of the smallest test size;

and the reference length: hybrid's A* optimum within the limit (gripper's closed form where known),
else Fast Downward's satisficing plan. The greedy rollouts take at most ``rollout_limit_s`` CPU
seconds a problem where the preset sets it, the searches ``search_limit_s``. Every baseline plan
is replayed on hybrid's task and counts only if it reaches the goal. A system whose package or API
is missing is reported "not available" with the reason. Results go to
bench/results/general-PRESET.json after every (problem, system) cell, and the trained learners to
a work folder (``--work``); a rerun skips the finished domains, and a domain left partway is run
again from its training, or with ``--resume`` continued: its learners loaded, its finished cells
kept (``--fresh`` starts over). A preset with ``first_pass`` runs the first that many problems of
every size of every domain before the rest. A domain of a preset is a :class:`DomainPlan`: its
training and test sizes and, for hybrid's learner, the sizes of the unlabelled problems its Bellman
term reads (drawn by the domain's generator in training; the ``target`` preset's). The table goes to docs/general.md: the
"general-baselines" section for ``quick``, "general-baselines-PRESET" for the others (``smoke``
only prints it).

    nice -n 10 .venv/bin/python -m bench.bench_general --preset quick
    nohup nice -n 10 .venv/bin/python -m bench.bench_general --preset medium &
    # a second process on other domains, its own results file, folded in afterwards:
    .venv/bin/python -m bench.bench_general --preset medium --domains visitall \
        --out bench/results/general-medium-2.json
    .venv/bin/python -m bench.bench_general --preset medium --docs-only \
        --merge bench/results/general-medium-2.json
    # the scale preset in three processes; a killed one continues with --resume
    nohup nice -n 10 .venv/bin/python -m bench.bench_general --preset scale --domains blocksworld ferry &
    nohup nice -n 10 .venv/bin/python -m bench.bench_general --preset scale --domains gripper miconic \
        --out bench/results/general-scale-2.json &
    .venv/bin/python -m bench.bench_general --preset scale --domains blocksworld ferry --resume
    .venv/bin/python -m bench.bench_general --preset full --domains blocksworld gripper
    # the issue's table in one run (about 90 minutes of wall clock beside one other process)
    nohup nice -n 10 .venv/bin/python -m bench.bench_general --preset table &
    # the issue's targets, hybrid with its recipe: a domain's unlabelled sizes (DomainPlan) for the
    # Bellman term, one run for the whole table
    nohup nice -n 10 .venv/bin/python -m bench.bench_general --preset target &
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
from typing import NamedTuple

from bench.common import RESULTS, ROOT, cpu_description, quiet_stdout, write_docs
from hybrid.general.train import RECIPES

DOCS = ROOT / "docs" / "general.md"
SECTION = "general-baselines"
SYSTEMS = ("hybrid", "hybrid-gbfs", "rgnn", "wl-gbfs", "flat-dqn")
TRAIN_SEED, TEST_SEED = 1000, 2000  # + the size: training and test problems never share a seed
HYBRID_STEP_CAP = 10_000_000  # hybrid trains until the CPU budget, as the R-GNN does


class DomainPlan(NamedTuple):
    """One domain of a preset (a plain 2-tuple of the first two fields reads as one too)."""

    train: list[tuple[int, int]]
    """(size, count) of the training problems, labelled by the planner"""
    test: list[tuple[int, int]]
    """(size, count) of the test problems"""
    unlabelled: tuple[int, ...] = ()
    """sizes of the unlabelled problems hybrid's Bellman term reads (``train_general``'s
    ``unlabelled_sizes``, drawn by the domain's generator; empty: no Bellman term)"""
    unlabelled_count: int = 6
    """problems of each unlabelled size"""


# domain -> ([(size, count)] to train on, [(size, count)] to test on[, unlabelled sizes, count])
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
# the targets cut to what fits a shared 2-core machine (load 10+) in an hour or two: gripper
# trained on at most 6 balls and tested on 20, 50 and 100; the others tested at 3x and 5x the largest
# training size (visitall: 25 and 49 cells against 9); 3 problems a size, 30 s of CPU per learner
MEDIUM = {
    "gripper": ([(2, 3), (3, 3), (4, 3), (5, 3), (6, 3)], [(20, 3), (50, 3), (100, 3)]),
    "ferry": ([(2, 4), (3, 4), (4, 4)], [(12, 3), (20, 3)]),
    "miconic": ([(2, 4), (3, 4), (4, 4)], [(12, 3), (20, 3)]),
    "logistics": ([(1, 4), (2, 4), (3, 4)], [(9, 3), (15, 3)]),
    "childsnack": ([(1, 3), (2, 4), (3, 4)], [(9, 3), (15, 3)]),
    "visitall": ([(2, 3), (3, 4)], [(5, 3), (7, 3)]),
}
# the question at a size this session affords (issue 25, "Done when"): every domain at 3x and
# 5x its largest training size (blocksworld trained on 3-6 blocks, gripper on 2-6 balls, tested at 18
# and 30 blocks, 20 and 30 balls; visitall 5x5 and 7x7 against 3x3), 5 problems a size and 20 for
# blocksworld and gripper, 30 s of CPU for each learner: the 120 s of the R-GNN figure did not
# fit this session's share of the 2 shared cores (about 0.06 of a core for each of three processes at
# a load average of 33). The first ``first_pass`` problems of every size of every domain run first,
# the rest after, so a stopped run has a row for every size
SCALE = {
    "blocksworld": ([(3, 3), (4, 3), (5, 3), (6, 3)], [(18, 20), (30, 20)]),
    "gripper": ([(2, 3), (3, 3), (4, 3), (5, 3), (6, 3)], [(20, 20), (30, 20)]),
    "ferry": ([(2, 4), (3, 4), (4, 4)], [(12, 5), (20, 5)]),
    "miconic": ([(2, 4), (3, 4), (4, 4)], [(12, 5), (20, 5)]),
    "visitall": ([(2, 3), (3, 4)], [(5, 5), (7, 5)]),
    "logistics": ([(1, 4), (2, 4), (3, 4)], [(9, 5), (15, 5)]),
    "childsnack": ([(1, 3), (2, 4), (3, 4)], [(9, 5), (15, 5)]),
}
# the targets (issue 25) with hybrid's recipe of docs/general.md: labels on the small problems,
# the Bellman term on unlabelled problems 2-5x the largest labelled size drawn by the generator (the
# sizes measured best: blocksworld 8, 10, 12, 6 each; gripper 10, 20, 30, 4 each; the others' not
# measured beyond the proxy runs of docs/general.md), blocksworld's 10 minutes of CPU, 120 s elsewhere
TARGET = {
    "blocksworld": DomainPlan([(3, 8), (4, 8), (5, 8), (6, 8)], [(10, 20), (20, 20), (50, 20)], (8, 10, 12)),
    "gripper": DomainPlan(
        [(2, 3), (3, 3), (4, 3), (5, 3), (6, 3)], [(20, 20), (50, 20), (100, 20)], (10, 20, 30), 4
    ),
    "ferry": DomainPlan([(2, 4), (3, 4), (4, 4)], [(12, 5), (20, 5)], (8, 12, 16), 4),
    "miconic": DomainPlan([(2, 4), (3, 4), (4, 4)], [(12, 5), (20, 5)], (8, 12, 16), 4),
    "visitall": DomainPlan([(2, 3), (3, 4)], [(5, 5), (7, 5)], (5, 6), 4),
    "logistics": DomainPlan([(1, 4), (2, 4), (3, 4)], [(9, 5), (15, 5)], (6, 9), 4),
    "childsnack": DomainPlan([(1, 3), (2, 4), (3, 4)], [(9, 5), (15, 5)], (6, 9), 4),
}
# the "Done when" table in one run that fits a shared 2-core machine in about 90 minutes of wall
# clock (a third of a core at nice 10, measured at a load average of 6): every domain at 3x and 5x its
# largest training size (gripper 20 and 30 balls against 6: its 50- and 100-ball target is measured
# apart, in docs/general.md's gripper section), 5 problems a size (the first 3 of every size of every
# domain first), each learner 60 s of CPU, hybrid with the recipe (the Bellman term on unlabelled
# problems 2-5x the largest labelled size, drawn by the generator)
TABLE = {
    "blocksworld": DomainPlan([(3, 3), (4, 3), (5, 3), (6, 3)], [(18, 5), (30, 5)], (8, 10, 12), 4),
    "gripper": DomainPlan([(2, 3), (3, 3), (4, 3), (5, 3), (6, 3)], [(20, 5), (30, 5)], (10, 20, 30), 4),
    "ferry": DomainPlan([(2, 4), (3, 4), (4, 4)], [(12, 5), (20, 5)], (8, 12, 16), 4),
    "miconic": DomainPlan([(2, 4), (3, 4), (4, 4)], [(12, 5), (20, 5)], (8, 12, 16), 4),
    "visitall": DomainPlan([(2, 3), (3, 4)], [(5, 5), (7, 5)], (5, 6), 4),
    "logistics": DomainPlan([(1, 4), (2, 4), (3, 4)], [(9, 5), (15, 5)], (6, 9), 4),
    "childsnack": DomainPlan([(1, 3), (2, 4), (3, 4)], [(9, 5), (15, 5)], (6, 9), 4),
}
# the recipe's options beside the unlabelled problems (docs/general.md, "The Bellman term"; `hybrid
# train --recipe bellman`)
RECIPE = RECIPES["bellman"]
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
        "dqn_demonstrations": 5,
        "dqn_problems": 1,
    },
    "quick": {
        "domains": QUICK,
        "budget_s": {"blocksworld": 120.0, "default": 30.0},
        "optimal_limit_s": 10.0,
        "satisficing_limit_s": 20.0,
        "search_limit_s": 20.0,
        "dqn_iterations": 10_000,
        "dqn_demonstrations": 20,
        "dqn_problems": 1,
    },
    "medium": {
        "domains": MEDIUM,
        "budget_s": {"default": 30.0},
        "optimal_limit_s": 3.0,
        "satisficing_limit_s": 5.0,
        "search_limit_s": 5.0,
        "dqn_iterations": 5_000,
        "dqn_demonstrations": 10,
        "dqn_problems": 1,
    },
    "scale": {
        "domains": SCALE,
        "budget_s": {"default": 30.0},
        "optimal_limit_s": 1.0,
        "satisficing_limit_s": 5.0,
        "search_limit_s": 5.0,
        "rollout_limit_s": 10.0,
        "first_pass": 5,
        # the option measured best so far at 3x (docs/general.md, "Where hybrid loses"): the V loss
        # alone (30 s of training: ferry 12 cars 3/3 against the defaults' 0/3, gripper 20 balls 3/3;
        # with the additive readout as well 3/3 and 2/3)
        "hybrid_options": {"q_weight": 0.0},
        # the paper's configuration, which needs no optimal plan: at 3x A* proves none within the limit
        "dqn_preset": "paper",
        "dqn_iterations": 5_000,
        "dqn_problems": 1,
    },
    "target": {
        "domains": TARGET,
        "budget_s": {"blocksworld": 600.0, "default": 120.0},
        "optimal_limit_s": 10.0,
        "satisficing_limit_s": 30.0,
        "search_limit_s": 30.0,
        "rollout_limit_s": 120.0,
        "first_pass": 5,
        "hybrid_options": RECIPE,
        "dqn_preset": "paper",
        "dqn_iterations": 5_000,
        "dqn_problems": 1,
    },
    "table": {
        "domains": TABLE,
        "budget_s": {"default": 60.0},
        "optimal_limit_s": 5.0,
        "satisficing_limit_s": 10.0,
        "search_limit_s": 10.0,
        "rollout_limit_s": 20.0,
        "first_pass": 3,
        "hybrid_options": RECIPE,
        "dqn_preset": "paper",
        "dqn_iterations": 5_000,
        "dqn_problems": 1,
    },
    "full": {
        "domains": FULL,
        "budget_s": {"default": 600.0},
        "optimal_limit_s": 30.0,
        "satisficing_limit_s": 60.0,
        "search_limit_s": 60.0,
        "dqn_iterations": 50_000,
        "dqn_demonstrations": 100,
        "dqn_problems": 3,
    },
}
# both searches' limits count CPU seconds (results files written before say nothing: wall for hybrid-gbfs)
for _settings in PRESETS.values():
    _settings["search_clock"] = "cpu"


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


def run_flat_dqn(task, plan: list[int] | None, optimum: int | None, settings: dict) -> dict:
    """hybrid's factored DQN trained on this one problem with the preset's iteration cap.

    ``dqn_preset`` "hybrid" (the default): ``hybrid train``'s default, the hybrid preset (the
    planner's demonstrations, each an A* plan from another start, starts anywhere, the
    optimal-policy stop rule) with fewer demonstrations; it needs the optimal plan, so where A* did
    not give one within the limit it is not run. "paper": the paper's configuration, which needs no
    plan (no demonstrations; it stops at the cap)."""
    from hybrid.learn import TrainConfig, train
    from hybrid.learn.reference import References
    from hybrid.planning.planner import Limits, Status, astar

    began = time.process_time()
    preset = settings.get("dqn_preset", "hybrid")
    if preset == "paper":
        config = TrainConfig.preset("paper", iterations=settings["dqn_iterations"], seed=0)
        result = train(task, config, references=References(task, (plan, optimum)))
    else:
        if plan is None:
            result = astar(task, Limits(nodes=None, seconds=settings["optimal_limit_s"]))
            if result.status is not Status.SOLVED or not result.optimal:
                return {"not_run": f"A* gave no optimal plan within {settings['optimal_limit_s']:g} s"}
            plan, optimum = list(result.plan), result.cost
        config = TrainConfig.preset(
            "hybrid",
            iterations=settings["dqn_iterations"],
            demonstrations=settings["dqn_demonstrations"],
            seed=0,
        )
        result = train(task, config, references=References(task, (plan, optimum)))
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


def _write_problems(name: str, sizes: list[tuple[int, int]], seed: int, folder: Path) -> list:
    """The generated problems of ``sizes`` written to ``folder``: (size, path, closed-form optimum)."""
    from hybrid.general.generators import generate_problems

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for size, count in sizes:
        for problem in generate_problems(name, size, count, seed + size):
            path = folder / f"{problem.name}.pddl"
            path.write_text(problem.text)
            written.append((size, path, problem.optimal_length))
    return written


def run_order(tests: list, first_pass: int | None) -> list:
    """The test problems in the order they run: the first ``first_pass`` of each size, then the rest."""
    if first_pass is None:
        return list(tests)
    rank: dict[int, int] = {}
    keyed = []
    for index, (size, path, known) in enumerate(tests):
        rank[size] = rank.get(size, 0) + 1
        keyed.append((rank[size] > first_pass, index, (size, path, known)))
    return [test for *_, test in sorted(keyed)]


def run_domain(
    name: str,
    settings: dict,
    reasons: dict,
    work: Path,
    save,
    previous: dict | None = None,
    per_size: int | None = None,
) -> dict:
    """Train the learners on ``name``'s training problems and run every system on its test problems.

    ``previous``: this domain's results so far (``--resume``): the learners are loaded from ``work``
    where they were saved, each finished (problem, system) cell is kept, and only the missing ones
    run. ``per_size``: run only the first that many problems of each size this time (the domain
    stays unfinished). ``save`` is called after every cell."""
    from hybrid.general.generators import domain_file
    from hybrid.model import load_task

    plan = DomainPlan(*settings["domains"][name])
    train_sizes, test_sizes = plan.train, plan.test
    budget = settings["budget_s"].get(name, settings["budget_s"]["default"])
    domain = domain_file(name)
    train_paths = [
        path for _, path, _ in _write_problems(name, train_sizes, TRAIN_SEED, work / name / "train")
    ]
    tests = _write_problems(name, test_sizes, TEST_SEED, work / name / "test")
    out = previous if previous and "problems" in previous else {}
    out.update(
        {"budget_s": budget, "train": [list(t) for t in train_sizes], "test": [list(t) for t in test_sizes]}
    )
    if plan.unlabelled:  # hybrid's Bellman term on generated problems of these sizes
        out["unlabelled"] = [list(plan.unlabelled), plan.unlabelled_count]
        unlabelled = {"unlabelled_sizes": list(plan.unlabelled), "unlabelled_count": plan.unlabelled_count}
        settings = {**settings, "hybrid_options": {**settings.get("hybrid_options", {}), **unlabelled}}
    out["finished"] = False
    rows = out.setdefault("problems", [])
    training, learners = train_learners(
        domain,
        train_paths,
        budget,
        reasons,
        settings,
        work / name / "models",
        out.get("training", {}),
        resume=previous is not None,
    )
    for learner, report in training.items():  # a learner trained again: its old cells are not its own
        if report is not out.get("training", {}).get(learner) and out.get("training", {}).get(learner):
            for row in rows:
                for system in LEARNER_SYSTEMS[learner]:
                    row["results"].pop(system, None)
    out["training"] = training
    save(out)
    by_name = {row["problem"]: row for row in rows}
    flat_dqn_problems = [p for s, p, _ in tests if s == test_sizes[0][0]][: settings["dqn_problems"]]
    taken: dict[int, int] = {}
    for size, path, known in run_order(tests, settings.get("first_pass")):
        taken[size] = taken.get(size, 0) + 1
        if per_size is not None and taken[size] > per_size:
            continue
        row = by_name.get(path.name)
        if row is not None and all(system in row["results"] for system in SYSTEMS):
            continue
        task = load_task(domain, path)
        if row is None:
            ref = reference(task, known, domain, path, settings)
            ref.pop("plan")  # a flat DQN that needs it plans again (kept out of the JSON)
            row = {"size": size, "problem": path.name, "objects": len(task.objects), **ref, "results": {}}
            rows.append(row)
            by_name[path.name] = row
            save(out)
        for system in SYSTEMS:
            if system in row["results"]:
                continue
            if system == "flat-dqn" and path in flat_dqn_problems and reasons["flat-dqn"] is None:
                try:
                    row["results"][system] = run_flat_dqn(task, None, row.get("optimal_length"), settings)
                except Exception as error:  # a failure of one system is a result, not the end of the run
                    traceback.print_exc()
                    row["results"][system] = {"error": f"{type(error).__name__}: {error}"}
            else:
                row["results"][system] = run_system(system, learners, task, domain, path, settings, training)
            save(out)  # every cell as it comes: a stopped run resumes from here
        done = {k: v.get("solved") for k, v in row["results"].items() if isinstance(v, dict)}
        log(
            f"{name} {path.name}: reference {row.get('optimal_length') or row.get('satisficing_length')}, solved {done}"
        )
    out["finished"] = per_size is None or all(per_size >= count for _, count in test_sizes)
    out["problems"] = sorted(rows, key=lambda row: (row["size"], row["problem"]))
    save(out)
    return out


def _train_hybrid(domain: Path, problems: list[Path], budget: float, settings: dict) -> tuple[object, dict]:
    from hybrid.general import train_general

    # the step cap out of the way: the CPU budget stops hybrid's training, as it stops the R-GNN's
    options = {"steps": HYBRID_STEP_CAP, **settings.get("hybrid_options", {})}
    model = train_general(domain, problems, seed=0, budget_s=budget, **options)
    return model, _hybrid_report(model)


def _hybrid_report(model) -> dict:
    report = dict(model.config.get("training", {}))
    report.pop("problems", None)
    return {**report, "options": model.config.get("options", {})}


def _train_rgnn(domain: Path, problems: list[Path], budget: float, settings: dict) -> tuple[object, dict]:
    from baselines.general import RgnnValuePolicy

    model = RgnnValuePolicy.train(domain, problems, seed=0, budget_s=budget)
    return model, dict(model.training)


def _train_wl(domain: Path, problems: list[Path], budget: float, settings: dict) -> tuple[object, dict]:
    from baselines.general import WlLinearHeuristic

    model = WlLinearHeuristic.train(domain, problems, seed=0, budget_s=budget)
    return model, dict(model.training)


def _load_model(learner: str, folder: Path, domain: Path):
    """A learner saved by :func:`train_learners` (``--resume``)."""
    if learner == "hybrid":
        from hybrid.general import GeneralPolicy

        return GeneralPolicy.load(folder)
    from baselines.general import RgnnValuePolicy, WlLinearHeuristic

    return (RgnnValuePolicy if learner == "rgnn" else WlLinearHeuristic).load(folder, domain)


# learner -> (the system whose availability it needs, its trainer)
LEARNERS = {
    "hybrid": ("hybrid", _train_hybrid),
    "rgnn": ("rgnn", _train_rgnn),
    "wl": ("wl-gbfs", _train_wl),
}
REPORT = "report.json"  # beside each saved learner: its training report
# learner -> the systems that use its model
LEARNER_SYSTEMS = {"hybrid": ("hybrid", "hybrid-gbfs"), "rgnn": ("rgnn",), "wl": ("wl-gbfs",)}


def train_learners(
    domain: Path,
    problems: list[Path],
    budget: float,
    reasons: dict,
    settings: dict,
    models_dir: Path | None = None,
    trained: dict | None = None,
    resume: bool = False,
) -> tuple[dict, dict]:
    """Each general learner trained on the same problems with the same budget; (reports, models).
    With ``models_dir`` each model is saved there with its report, and one saved before whose
    report is in ``trained`` is loaded instead of trained again (its report object kept); with
    ``resume`` also one whose report only its folder holds (the run stopped before writing it),
    when trained with the same budget."""
    reports: dict = {}
    models: dict = {}
    for learner, (system, trainer) in LEARNERS.items():
        if reasons[system] is not None:
            continue
        folder = None if models_dir is None else models_dir / learner
        report = (trained or {}).get(learner)
        if report is None and resume and folder is not None and (folder / REPORT).is_file():
            saved = json.loads((folder / REPORT).read_text())  # trained, then stopped before the JSON
            report = saved if saved.get("budget_cpu_s") == budget else None
        if folder is not None and report is not None and "error" not in report and folder.is_dir():
            try:
                with quiet_stdout():  # wlplan prints its feature generator as it loads it
                    models[learner] = _load_model(learner, folder, domain)
                reports[learner] = report
                log(f"{learner} loaded from the work folder")
                continue
            except Exception:  # a folder left half-written: train again
                traceback.print_exc()
        try:
            with quiet_stdout():
                models[learner], report = trainer(domain, problems, budget, settings)
            if "sampled" in report:  # problem names, not this machine's paths
                report["sampled"] = [Path(p).name for p in report["sampled"]]
            reports[learner] = {**report, "budget_cpu_s": budget}
            if folder is not None:
                models[learner].save(folder)
                (folder / REPORT).write_text(json.dumps(reports[learner]) + "\n")
        except Exception as error:  # a learner that fails is a result, not the end of the run
            traceback.print_exc()
            reports[learner] = {"error": f"{type(error).__name__}: {error}"}
        log(f"{learner} trained: {reports[learner]}")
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
    rollout_limit = settings.get("rollout_limit_s")
    try:
        if system == "hybrid":
            from hybrid.general import evaluate

            began = time.process_time()
            row = evaluate(
                learners["hybrid"],
                domain,
                [path],
                optimal_limit_s=0,
                satisficing_limit_s=0,
                rollout_limit_s=rollout_limit,
            )["problems"][0]
            return _row(row["solved"], row["length"], time.process_time() - began, row.get("stopped"))
        if system == "hybrid-gbfs":
            from hybrid.general import gbfs_learned
            from hybrid.planning.planner import Limits, Status, execute

            began = time.process_time()
            result = gbfs_learned(
                task,
                Limits(nodes=None, seconds=settings["search_limit_s"], cpu_time=True),
                model=learners["hybrid"],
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
                outcome = learners["rgnn"].rollout(path, seconds=rollout_limit)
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
        if any("not_available" in r for r in results):
            return "not available"
        reasons = {r["not_run"] for r in results if r.get("not_run", "").startswith("A*")}
        return f"not run ({reasons.pop()})" if reasons else "-"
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


def _flat_dqn_words(settings: dict) -> str:
    if settings.get("dqn_preset") == "paper":
        return (
            f"(the paper's configuration, which needs no optimal plan, capped at "
            f"{settings['dqn_iterations']:,} iterations; on the first {settings['dqn_problems']} "
            "problems of the smallest test size: `-` elsewhere)."
        )
    if "dqn_demonstrations" not in settings:  # the runs before the hybrid preset: TrainConfig's defaults
        return (
            f"(the paper's configuration, {settings['dqn_iterations']:,} iterations; first "
            f"{settings['dqn_problems']} problems of the smallest test size only)."
        )
    return (
        f"(`hybrid train`'s default, the hybrid preset, capped at {settings['dqn_iterations']:,} "
        f"iterations with {settings['dqn_demonstrations']} demonstrations; on the first "
        f"{settings['dqn_problems']} problems of the smallest test size, where A* gives the optimal plan "
        f"within {settings['optimal_limit_s']:g} s: `-` elsewhere)."
    )


def _options_words(settings: dict) -> str:
    options = settings.get("hybrid_options")
    if not options:
        return ""
    given = ", ".join(f"`{k}={v!r}`" for k, v in options.items())
    return f" hybrid's learner was trained with {given} (`GeneralOptions`; the rest its defaults)."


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
        "`hybrid` and `rgnn` are greedy policies from the initial state (no search; a cycle is a failure"
        + (
            f"; each stopped after {data['settings']['rollout_limit_s']:g} s of CPU, a failure"
            if data["settings"].get("rollout_limit_s")
            else ""
        )
        + "); "
        f"`hybrid-gbfs` and `wl-gbfs` are greedy best-first searches on the learned value "
        f"(limit {data['settings']['search_limit_s']:g} s each: "
        + (
            "CPU seconds for both"
            if data["settings"].get("search_clock") == "cpu"
            else "wall-clock seconds for `hybrid-gbfs`, whose search counted wall time then, so on a "
            "loaded machine it got less CPU than `wl-gbfs`, whose limit is CPU seconds"
        )
        + "; `exp.`: the median expansions of the solved problems); `flat-dqn` is hybrid's factored DQN trained on that one problem "
        + _flat_dqn_words(data["settings"])
        + " Every plan was replayed on hybrid's task. Gripper's optimum is its closed form "
        "(`hybrid.general.generators.gripper_optimal_length`: each moved ball is picked and dropped "
        "once, and the robot crosses at least 2 ceil(a/2) - 1 or 2 ceil(b/2) times, a and b the balls "
        "to carry each way, alternating from its room)." + _options_words(data["settings"]),
        "",
        "| domain | trained on (size x count) | test size | problems | hybrid | hybrid-gbfs | rgnn | wl-gbfs | flat-dqn |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, result in data["domains"].items():
        if "problems" not in result:
            lines.append(f"| {name} | | | | {result.get('error', 'not run')} | | | | |")
            continue
        trained = ", ".join(f"{s}x{c}" for s, c in result["train"])
        if result.get("unlabelled"):
            sizes, count = result["unlabelled"]
            trained += f"; unlabelled {', '.join(map(str, sizes))} x{count}"
        if not result.get("finished", True):
            trained += " (run stopped partway)"
        for size, _ in result["test"]:
            rows = [row for row in result["problems"] if row["size"] == size]
            if not rows:
                continue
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
    clock = "CPU-time" if data["settings"].get("search_clock") == "cpu" else "wall-clock"
    for name, result in data["domains"].items():
        for learner, report in result.get("training", {}).items():
            if "cpu_s" in report and report["cpu_s"] > 1.05 * result["budget_s"]:
                notes.append(f"{learner}'s training on {name} ran past the budget ({report['cpu_s']:g} s)")
        for row in result.get("problems", []):
            for system, outcome in row["results"].items():
                if "error" in outcome:
                    notes.append(f"{system} raised on {name} {row['problem']}: {outcome['error'][:100]}")
        for system in ("hybrid", "rgnn"):
            capped = [
                row
                for row in result.get("problems", [])
                if row["results"].get(system, {}).get("stopped") == "limit"
            ]
            if capped:
                notes.append(
                    f"{system}'s greedy rollout reached its CPU limit on {len(capped)} {name} problem"
                    f"{'s' if len(capped) > 1 else ''}"
                )
        stopped = [
            row["results"]["hybrid-gbfs"]["cpu_s"]
            for row in result.get("problems", [])
            if row["results"].get("hybrid-gbfs", {}).get("stopped") == "limit"
        ]
        if stopped:
            notes.append(
                f"hybrid-gbfs reached its {clock} limit on {len(stopped)} {name} problem"
                f"{'s' if len(stopped) > 1 else ''} after at most {max(stopped):.2g} s of CPU"
            )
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
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue a domain left partway: its learners loaded from the work folder, its finished "
        "cells kept (without it such a domain is run again from its training)",
    )
    parser.add_argument(
        "--work",
        type=Path,
        help="where the problems and the trained learners are kept for --resume (default: a folder "
        "named after the results file in the system's temporary directory)",
    )
    parser.add_argument("--docs-only", action="store_true", help="rewrite the docs table from the JSON only")
    parser.add_argument(
        "--out",
        type=Path,
        help="the results file (default bench/results/general-PRESET.json): a second process on other "
        "domains writes its own, then --merge folds it in",
    )
    parser.add_argument(
        "--merge",
        type=Path,
        nargs="+",
        default=[],
        help="results files of the same preset whose finished domains (and those the results file "
        "lacks, even partway) are folded into the results file",
    )
    args = parser.parse_args(argv)
    if args.fresh and args.resume:
        parser.error("--fresh starts over and --resume continues: give one")
    settings = PRESETS[args.preset]
    path = args.out or RESULTS / f"general-{args.preset}.json"
    data = json.loads(path.read_text()) if path.is_file() and not args.fresh else {}
    for other in args.merge:
        if not other.is_file():
            parser.error(f"no results file {other} to merge")
        merged = json.loads(other.read_text())
        if merged.get("preset") != args.preset:
            parser.error(f"{other} holds preset {merged.get('preset')!r}, not {args.preset!r}")
        known = data.get("domains", {})
        finished = {  # a domain left partway there only where the results file has none
            k: v
            for k, v in merged["domains"].items()
            if "problems" in v and (v.get("finished", True) or k not in known)
        }
        data = {**merged, **data, "domains": {**data.get("domains", {}), **finished}}
        log(f"merged {', '.join(finished) or 'nothing'} from {other.name}")
    if args.merge:  # the merged results are the results file's from now on
        path.write_text(json.dumps(data, indent=1) + "\n")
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
        work = args.work or Path(tempfile.gettempdir()) / f"bench-general-{path.stem}"
        log(f"work folder {work}")

        def save(domain_result: dict | None = None) -> None:
            if domain_result is not None:
                data["domains"][name] = domain_result
            path.write_text(json.dumps(data, indent=1) + "\n")

        # the first problems of every size of every domain, then the rest (presets with first_pass)
        passes = [settings["first_pass"], None] if settings.get("first_pass") else [None]
        started: set[str] = set()
        for per_size in passes:
            for name in names:
                done = data["domains"].get(name, {})
                if "problems" in done and done.get("finished", True):
                    if name not in started:
                        log(f"{name}: done before, skipped (--fresh to redo)")
                    continue
                resume = args.resume or name in started
                log(f"{name}: {'resuming' if resume and 'problems' in done else 'training and testing'}")
                started.add(name)
                try:
                    data["domains"][name] = run_domain(
                        name, settings, reasons, work, save, done if resume else None, per_size
                    )
                except Exception as error:
                    data["domains"][name] = {"error": f"{type(error).__name__}: {error}"}
                    traceback.print_exc()
                save()
    if not data:
        print(f"no results in {path}; run without --docs-only first", file=sys.stderr)
        return 1
    if args.preset == "quick":
        write_docs(table(data), SECTION, DOCS, heading="Side by side: R-GNN, WL and the flat DQN")
    elif args.preset != "smoke":
        heading = f"Side by side at 3-5x the training size (preset {args.preset})"
        write_docs(table(data), f"{SECTION}-{args.preset}", DOCS, heading=heading)
    print(table(data))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
