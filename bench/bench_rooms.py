"""Goal-conditioned room agents (issue 25, item 4): one relational agent for all objectives of a room.

Two parts, each one process run:

* ``kitchen``: one agent trained once on every objective of domains/kitchen (objectives.toml), then
  for each objective the greedy rollout from its initial state (no search) against A*'s optimum,
  and the policy check (hybrid.validate) from every state of an enumerable space or from a seeded
  sample of start states elsewhere: the shares that reach the goal and that do so optimally;
* ``veil500``: one agent trained on the (room, goal) pairs of VEIL-500's environments 1-8 (the goals
  a person's sequence reaches, hybrid.veil500.goals) and checked on environments 9 and 10, never
  trained on: per objective the share of its (room, goal) pairs solved greedily from the initial
  state (target: at least 80 % for each) and the policy check on sampled start states.

The import, the trained agents and the per-goal rows go to a work folder outside the repository
(``--work``, default the cache directory's ``bench-rooms``): VEIL-500 and what is made from it is
never committed. Aggregate figures go to bench/results/rooms.json and docs/general.md ("Rooms").
A part whose agent is in the work folder is not trained again; checked goals are not checked again.

    nice -n 10 python -m bench.bench_rooms --part kitchen
    nice -n 10 python -m bench.bench_rooms --part veil500 --train-goals 8 --starts 5
    python -m bench.bench_rooms --docs-only
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import sys
import time
from pathlib import Path

from bench.common import RESULTS, ROOT, veil500_folder, write_docs

RESULT_FILE = RESULTS / "rooms.json"
DOCS_PAGE = ROOT / "docs" / "general.md"
SECTION = "rooms"


def work_folder(given: str | None) -> Path:
    from hybrid.model.cache import cache_dir

    if given:
        return Path(given)
    folder = cache_dir()
    if folder is None:
        sys.exit("bench_rooms: caching is off; name a work folder with --work")
    return folder / "bench-rooms"


def training_options(args) -> dict:
    """The GeneralOptions fields the command line sets (``--option NAME=VALUE`` over the flags)."""
    from hybrid.cli.general import named_options
    from hybrid.general.train import GeneralOptions

    return {
        "steps": args.steps,
        "layers": args.layers,
        "sample_limit_nodes": args.limit,
        "q_weight": args.q_weight,
        "edge_weight": args.edge_weight,
        "readout": args.readout,
        "rank_weight": args.rank_weight,
        "loss": args.loss,
        "batch_size": args.batch_size,
    } | named_options(args.general_options, GeneralOptions)


def agent_folder(work: Path, part: str, goals: int, args) -> Path:
    """The agent's folder in the work folder: its part, goal count, successors, seed and a digest
    of its training options (another option, another agent)."""
    options = training_options(args) | ({} if args.random_states else {"random_states": False})
    if args.rollouts:  # DAgger: the agents whose rollouts are labelled, and how
        options |= {"rollouts": args.rollouts, "rollout_starts": args.rollout_starts}
        options |= {"rollout_successors": args.rollout_successors}
    if args.decision_weight != 1:
        options |= {"decision_weight": args.decision_weight}
    if args.hindsight:
        options |= {"hindsight": args.hindsight}
    if args.substitute:
        options |= {"substitute": True}
    if args.cover:
        options |= {"cover": args.cover}
    if args.extra_label_searches:
        options |= {"extra_label_searches": args.extra_label_searches}
    if args.relaxed_plan:
        options |= {"relaxed_plan": True}
    if args.data_seed != args.seed:  # the weights' seed varied on one labelling
        options |= {"data_seed": args.data_seed}
    digest = hashlib.sha256(json.dumps(options, sort_keys=True).encode()).hexdigest()[:10]
    return work / f"{part}-agent-{goals}-{args.successors}-{args.seed}-{digest}"


def successors_of(args) -> int | None:
    return None if args.successors == "all" else int(args.successors)


def rollout_successors_of(args) -> int | None:
    return None if args.rollout_successors == "all" else int(args.rollout_successors)


def rollout_agents(args, work: Path) -> list[tuple[str, object]]:
    """``--rollouts``' agents of the work folder, each named by its folder and the SHA-256 of its
    weights (the name keys their rollouts' labels)."""
    from hybrid.general.rooms import RoomPolicy

    agents = []
    for name in args.rollouts:
        folder = work / name
        if not (folder / "done").is_file():
            sys.exit(f"bench_rooms: no trained agent in {folder} (--rollouts)")
        digest = hashlib.sha256((folder / "weights.npz").read_bytes()).hexdigest()[:16]
        agents.append((f"{name}:{digest}", RoomPolicy.load(folder, frozen=True)))
    return agents


def rollout_known(goal, args, label_cache: Path) -> set[int]:
    """The states of the goal's plan neighbourhood whose successors are labelled (not again)."""
    from hybrid.general.rooms import neighbourhood_labels

    labels = neighbourhood_labels(goal, 0, args.data_seed, successors_of(args), args.limit, label_cache)
    return {s.state for s in labels if s.q_labels is not None}


def trained(
    goals,
    folder: Path,
    args,
    random_states: bool,
    label_cache: Path,
    domain: str | None = None,
    rollout_goals: set[str] | None = None,
):
    """The room agent in ``folder``, trained now when it is not there yet."""
    from hybrid.general.rooms import RoomPolicy, train_room_agent

    if not (folder / "done").is_file():
        train_room_agent(
            goals,
            seed=args.seed,
            label_seed=args.data_seed,
            budget_s=args.budget,
            out=folder,
            progress=True,
            random_states=random_states,
            successors=successors_of(args),
            label_cache=label_cache,
            domain=domain,
            rollouts=rollout_agents(args, folder.parent),
            rollout_starts=args.rollout_starts,
            rollout_successors=rollout_successors_of(args),
            rollout_goals=rollout_goals,
            decision_weight=args.decision_weight,
            relaxed_plan=args.relaxed_plan,
            **training_options(args),
        )
        (folder / "done").write_text("\n", encoding="utf-8")
    return RoomPolicy.load(folder, frozen=True)  # checked with numpy's forward pass


def label_only(goals, args, label_cache: Path) -> dict:
    """Label this shard's goals' plan neighbourhoods into ``label_cache`` (none trained, none checked);
    with ``--rollouts``, the rollouts of those agents on them (DAgger's labels)."""
    from tqdm import tqdm

    from hybrid.general.rooms import neighbourhood_labels, rollout_labels

    index, count = args.shard
    mine = [g for k, g in enumerate(goals) if count and k % count == index]
    agents = rollout_agents(args, label_cache.parent)
    began, states = time.process_time(), 0
    for goal in tqdm(mine, desc="labelling", unit="goal"):
        if not agents:
            states += len(
                neighbourhood_labels(goal, 0, args.data_seed, successors_of(args), args.limit, label_cache)
            )
        for name, policy in agents:
            found = rollout_labels(goal, 0, policy, name, args.data_seed, rollout_successors_of(args), args.limit,
                                   args.rollout_starts, rollout_known(goal, args, label_cache), label_cache)  # fmt: skip
            states += len(found)
    return {"goals": len(mine), "labelled_states": states, "cpu_s": round(time.process_time() - began, 1)}


def read_rows(rows_file: Path) -> dict[str, dict]:
    """The checked goals' rows so far (the last row of a goal checked twice)."""
    done = {}
    if rows_file.is_file():
        for line in rows_file.read_text(encoding="utf-8").splitlines():
            row = json.loads(line)
            done[row["goal"]] = row
    return done


def checked(
    policy, goals, rows_file: Path, starts: int, seed: int, shard: tuple[int, int], reverse: bool = False
) -> list[dict]:
    """check_room_agent on each goal, its row appended to ``rows_file`` as it comes; ``shard``
    (i, n): only the goals whose index is i modulo n (several process runs at once); ``reverse``:
    from the shard's last goal (a second process on the same shard meets the first halfway: a goal
    another process has written meanwhile is skipped)."""
    from tqdm import tqdm

    from hybrid.pipeline import check_room_agent

    done = read_rows(rows_file)
    mine = [  # --shard 0/0: summarise the rows there are, check nothing new
        g for k, g in enumerate(goals) if shard[1] and k % shard[1] == shard[0] and g.name not in done
    ]
    for goal in tqdm(mine[::-1] if reverse else mine, desc="checking", unit="goal"):
        if goal.name in read_rows(rows_file):
            continue
        began = time.process_time()
        row = check_room_agent(policy, [goal], starts, seed)["goals"][0]
        row["check_cpu_s"] = round(time.process_time() - began, 2)
        with rows_file.open("a", encoding="utf-8") as out:
            out.write(json.dumps(row) + "\n")
    done = read_rows(rows_file)
    return [done[g.name] for g in goals if g.name in done]


def run_kitchen(args, work: Path) -> dict:
    from hybrid.general.rooms import objective_goals, objective_summary

    goals = objective_goals("kitchen")
    folder = agent_folder(work, "kitchen", len(goals), args)
    began = time.process_time()
    if args.label_only:
        return {"labelling": label_only(goals, args, work / "kitchen-labels")}
    policy = trained(goals, folder, args, args.random_states, work / "kitchen-labels", domain="kitchen")
    rows = checked(policy, goals, folder / "rows.jsonl", args.starts, args.data_seed, args.shard)
    return {
        "training": policy.config["training"] | {"goals": len(goals)},
        "options": policy.config["options"],
        "objectives": objective_summary(rows),
        "rows": rows,
        "cpu_s_this_run": round(time.process_time() - began, 1),
    }


def first_per_objective(goals: list, count: int, seed: int) -> list:
    """Each objective's goals in an order drawn from the seed and the objective's name, its first
    ``count``, interleaved rank by rank (every objective's first, then every second, ...): a
    smaller ``count`` takes a prefix of a larger one's choice, and labelling in this order has
    every objective's first goals labelled early."""
    by_objective: dict[str, list] = {}
    for goal in sorted(goals, key=lambda g: g.name):
        by_objective.setdefault(goal.objective, []).append(goal)
    for objective, own in by_objective.items():
        random.Random(f"{seed}:{objective}").shuffle(own)
    ranks = max((len(own) for own in by_objective.values()), default=0)
    return [
        by_objective[objective][rank]
        for rank in range(min(count, ranks))
        for objective in sorted(by_objective)
        if rank < len(by_objective[objective])
    ]


def run_veil500(args, work: Path) -> dict:
    from hybrid.general.rooms import objective_summary
    from hybrid.veil500.importer import import_corpus
    from hybrid.veil500.room_goals import room_goals

    imported = work / "veil500-import"
    if not (imported / "index.json").is_file():
        import_corpus(veil500_folder(args.corpus), imported)
    train_goals = room_goals(imported, "train")
    train_goals = first_per_objective(train_goals, args.train_goals or len(train_goals), args.data_seed)
    if args.first_goals:  # a prefix of that order (the earlier agents' 202: all but its last 9)
        train_goals = train_goals[: args.first_goals]
    if args.labelled_only:  # the goals --label-only shards have labelled so far
        from hybrid.general.rooms import neighbourhood_key

        labels = work / "veil500-labels"
        train_goals = [
            g
            for g in train_goals
            if (
                labels / f"{neighbourhood_key(g, args.data_seed, successors_of(args), args.limit)}.json"
            ).is_file()
        ]
    if args.goals_of:  # exactly another agent's training goals (the same labels, one change at a time)
        config = work / args.goals_of / "config.json"
        if not config.is_file():
            sys.exit(f"bench_rooms: no trained agent in {config.parent} (--goals-of)")
        names = {g["name"] for g in json.loads(config.read_text())["training"]["goals"]}
        train_goals = [g for g in train_goals if g.name in names]
    if args.hindsight or args.substitute or args.cover:  # goals beyond the corpus's, in the training rooms
        from hybrid.general.rooms import covering_goals, hindsight_goals, neighbourhood_key, substituted_goals

        extra = hindsight_goals(train_goals, args.hindsight, args.data_seed) if args.hindsight else []
        extra += substituted_goals(train_goals, args.data_seed) if args.substitute else []
        extra += covering_goals(train_goals, args.data_seed, args.cover) if args.cover else []
        if args.extra_label_searches:  # each extra goal's labelling bounded (the corpus's goals' as before)
            from dataclasses import replace

            extra = [replace(g, label_searches=args.extra_label_searches) for g in extra]
        if args.labelled_only and not args.label_only:
            labels = work / "veil500-labels"
            key = lambda g: neighbourhood_key(g, args.data_seed, successors_of(args), args.limit)  # noqa: E731
            extra = [g for g in extra if (labels / f"{key(g)}.json").is_file()]
        train_goals = train_goals + extra
    rollout_goals = None
    if args.labelled_only and args.rollouts:  # and of those, the goals whose rollouts are labelled
        from hybrid.general.rooms import rollout_key

        labels, names = work / "veil500-labels", [name for name, _ in rollout_agents(args, work)]
        successors = rollout_successors_of(args)

        def labelled(goal, name: str) -> bool:
            known = rollout_known(goal, args, labels)
            key = rollout_key(goal, name, args.data_seed, successors, args.limit, args.rollout_starts, known)
            return (labels / f"rollouts-{key}.json").is_file()

        rollout_goals = {g.name for g in train_goals if all(labelled(g, name) for name in names)}
    test_goals = room_goals(imported, "test")
    folder = agent_folder(work, "veil500", len(train_goals), args)
    if args.agent:  # an agent trained before: its own training goals, not the labels there now
        folder = work / args.agent
        if not (folder / "done").is_file():
            sys.exit(f"bench_rooms: no trained agent in {folder}")
        names = {g["name"] for g in json.loads((folder / "config.json").read_text())["training"]["goals"]}
        train_goals = [g for g in room_goals(imported, "train") if g.name in names]
    began = time.process_time()
    if args.label_only:
        return {"labelling": label_only(train_goals, args, work / "veil500-labels")}
    policy = trained(train_goals, folder, args, random_states=False, label_cache=work / "veil500-labels",
                     rollout_goals=rollout_goals)  # fmt: skip
    rows = checked(
        policy, test_goals, folder / "rows.jsonl", args.starts, args.data_seed, args.shard, args.reverse
    )
    own = {}  # --check-train: the agent on its own training goals, from their initial states
    if args.check_train:
        trained_on = checked(policy, train_goals, folder / "rows-train.jsonl", 0, args.data_seed, (0, 1))
        own = {
            "training_goals_checked": len(trained_on),
            "training_objectives": objective_summary(trained_on),
        }
    return {
        "training": policy.config["training"] | {"goals": len(train_goals)},
        "options": policy.config["options"],
        "test_goals": len(test_goals),
        "test_goals_by_objective": {
            o: sum(1 for g in test_goals if g.objective == o)
            for o in sorted({g.objective for g in test_goals})
        },
        "checked_goals": len(rows),
        "objectives": objective_summary(rows),
        **own,
        # the per-goal rows (VEIL-500's rooms and goals) stay in the work folder's rows.jsonl
        "cpu_s_this_run": round(time.process_time() - began, 1),
    }


def first_bad_decision(policy, goal) -> dict:
    """The greedy rollout of ``policy`` from the goal's initial state judged step by step
    (:func:`hybrid.validate.check_policy`, ``optimal_only``: stopped at its first step off the
    optimal operators): where that step is, the operator chosen, the optimal ones, and the policy's
    values of the chosen and the optimal operators' successors (lower is better)."""
    from hybrid.planning.compiled import run_astar
    from hybrid.planning.planner import Limits
    from hybrid.sim import simulator_of
    from hybrid.validate import Distances, Starts, check_policy

    def search(task, start=None):  # the compiled core, within the check's expansions
        return run_astar(task, Limits(nodes=20_000, seconds=None), start=start)

    task = goal.task
    starts = Starts((task.initial_state,), True, 0, Distances(task, search=search))
    checked = check_policy(task, lambda state: policy.choose(task, state), starts=starts, optimal_only=True)
    row = {"goal": goal.name, "objective": goal.objective, "optimal": bool(checked.cost_optimal)}
    if not checked.failures or checked.failures[0].decision is None:
        return row
    failure = checked.failures[0]
    decision = failure.decision
    sim, names = simulator_of(task), {op.name: i for i, op in enumerate(task.operators)}
    state = task.initial_state
    for op in policy.rollout(task).plan[: decision.step - 1]:
        state = sim.successor(state, op)
    shown = [decision.chosen, *decision.optimal]
    values = policy.values(task, [sim.successor(state, names[name]) for name in shown])
    row |= {
        "step": decision.step,
        "optimal_cost": failure.optimal_cost,
        "chosen": decision.chosen,
        "optimal_operators": list(decision.optimal),
        "values": {name: round(float(v), 3) for name, v in zip(shown, values, strict=True)},
    }
    return row


def training_decisions(policy, goals, args, label_cache: Path) -> dict[str, dict]:
    """Per objective, on its goals' labelled plan states (those with their successors labelled):
    how often the agent's greedy choice (least cost + V) is one of the labels' optimal successors,
    and its mean |V - V*| over those successors (underfitting: the network against its own labels)."""
    import numpy as np

    from hybrid.general.rooms import neighbourhood_labels

    out: dict[str, dict] = {}
    for goal in goals:
        labels = neighbourhood_labels(goal, 0, args.data_seed, successors_of(args), args.limit, label_cache)
        costs = goal.task.operator_costs
        for state in labels:
            if not (state.q_labels and state.successors):
                continue
            step = np.asarray([float(costs[op]) for op in state.operators])
            values, labelled = policy.values(goal.task, list(state.successors)), np.asarray(state.q_labels)
            entry = out.setdefault(goal.objective, {"decisions": 0, "right": 0, "errors": []})
            entry["decisions"] += 1
            entry["right"] += bool(labelled[int(np.argmin(step + values))] <= labelled.min() + 1e-9)
            entry["errors"].append(float(np.abs(values - (labelled - step)).mean()))
    for entry in out.values():
        entry["mean_value_error"] = round(float(np.mean(entry.pop("errors"))), 3)
    return dict(sorted(out.items()))


def run_diagnose(args, work: Path) -> dict:
    """The first bad decision of ``--agent``'s greedy rollout on each test goal it fails (its
    check's rows) and on each training goal (``--diagnose-train``), rows to the agent's folder;
    per objective: the failing goals, how many of their first bad steps chose the same operator
    schema as the optimal step, and the mean step of the first bad decision."""
    from tqdm import tqdm

    from hybrid.general.rooms import RoomPolicy
    from hybrid.veil500.room_goals import room_goals

    if not args.agent:
        sys.exit("bench_rooms: --part diagnose needs --agent")
    folder, imported = work / args.agent, work / "veil500-import"
    policy = RoomPolicy.load(folder, frozen=True)
    failing = {name for name, row in read_rows(folder / "rows.jsonl").items() if not row["solved"]}
    names = {g["name"] for g in json.loads((folder / "config.json").read_text())["training"]["goals"]}
    goals = (
        []
        if args.decisions_only
        else [("test", g) for g in room_goals(imported, "test") if g.name in failing]
    )
    if args.diagnose_train:
        goals += [("train", g) for g in room_goals(imported, "train") if g.name in names]
    out_file = folder / "first-bad.jsonl"
    done = read_rows(out_file)
    for split, goal in tqdm(goals, desc="first bad decisions", unit="goal"):
        if goal.name in done:
            continue
        row = first_bad_decision(policy, goal) | {"split": split}
        with out_file.open("a", encoding="utf-8") as out:
            out.write(json.dumps(row) + "\n")
    summary: dict[str, dict] = {}
    for row in read_rows(out_file).values():
        entry = summary.setdefault(
            f"{row['split']} {row['objective']}", {"goals": 0, "bad": 0, "same_schema": 0, "steps": []}
        )
        entry["goals"] += 1
        if "chosen" in row:
            entry["bad"] += 1
            schema = row["chosen"].strip("()").split()[0]
            entry["same_schema"] += any(o.strip("()").split()[0] == schema for o in row["optimal_operators"])
            entry["steps"].append(row["step"])
    for entry in summary.values():
        steps = entry.pop("steps")
        entry["mean_step"] = round(sum(steps) / len(steps), 1) if steps else None
    report = {"agent": args.agent, "objectives": dict(sorted(summary.items()))}
    if args.diagnose_decisions:
        wanted = set(args.diagnose_decisions.split(","))
        trained_on = [g for g in room_goals(imported, "train") if g.name in names and g.objective in wanted]
        report["training_decisions"] = training_decisions(policy, trained_on, args, work / "veil500-labels")
    return report


ANSWERS = (  # (instruction, a room of the kitchen no objective of objectives.toml is set in)
    ("fill the kettle and boil the water", "boil-water-paper"),
    ("make me some ramen noodles", "make-ramen-paper"),
)
ANSWER_CHILD = """
import json, sys
from hybrid.cli import main
code = main(sys.argv[1:])
print(json.dumps({"exit": code, "torch": "torch" in sys.modules}), file=sys.stderr)
"""


def run_answer(args, work: Path) -> dict:
    """``hybrid run INSTRUCTION --general RUNDIR --room ROOM --json`` in fresh processes, the kitchen
    agent cached (trained by the kitchen part): each answer's wall and CPU seconds (the process's,
    interpreter start included), whether torch was imported, and what answered (the greedy policy
    or the planner's fallback). One call first, not counted, fills the classifier's cache."""
    import resource
    import subprocess

    from hybrid.general.rooms import objective_goals

    agent = agent_folder(work, "kitchen", len(objective_goals("kitchen")), args)
    if not (agent / "done").is_file():
        sys.exit(f"bench_rooms: no kitchen agent in {agent}; run --part kitchen with the same options first")
    rows = []
    for instruction, room in ANSWERS:
        command = [sys.executable, "-c", ANSWER_CHILD, "run", instruction, "--general", str(agent)]
        command += ["--room", room, "--json"]
        subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False)  # the caches
        for _ in range(args.repeats):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            began = time.perf_counter()
            done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False)
            wall = time.perf_counter() - began
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            child = json.loads(done.stderr.strip().splitlines()[-1])
            answer = json.loads(done.stdout)
            rows.append(
                {
                    "instruction": instruction,
                    "room": room,
                    "wall_s": round(wall, 3),
                    "cpu_s": round(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, 3),
                    "torch_imported": child["torch"],
                    "exit": child["exit"],
                    "source": answer.get("source"),
                    "plan_length": len(answer.get("plan") or []),
                    "fallback": answer.get("fallback"),
                }
            )
    return {"agent": agent.name, "rows": rows}


def run_steps(args, work: Path) -> dict:
    """The greedy step of ``--agent`` on VEIL-500's test pairs, the code before against this code in
    one process, goal by goal (which runs first alternates): before, every successor's graph
    computed whole with numpy's BLAS on its default threads (``RoomPolicy.incremental = False``,
    ``FrozenNetwork.blas_threads = None``: the numbers :meth:`FrozenNetwork.values` gave before);
    now, :meth:`FrozenNetwork.values_near` on one BLAS thread. Each rollout from the goal's initial
    state, at most ``--step-cap`` steps; per goal the CPU seconds of each and whether the two
    plans are the same operators (the same decisions)."""
    from tqdm import tqdm

    from hybrid.general.rooms import RoomPolicy
    from hybrid.veil500.room_goals import room_goals

    if not args.agent:
        sys.exit("bench_rooms: --part steps needs --agent")
    folder, imported = work / args.agent, work / "veil500-import"
    index, count = args.shard
    goals = [g for k, g in enumerate(room_goals(imported, "test")) if count and k % count == index]
    rows = []
    for k, goal in enumerate(tqdm(goals, desc="greedy steps", unit="goal")):
        timed = {}
        for code in ("before", "this") if k % 2 == 0 else ("this", "before"):
            policy = RoomPolicy.load(folder, frozen=True)
            if code == "before":
                policy.incremental, policy.frozen.blas_threads = False, None
            began = time.process_time()
            rollout = policy.rollout(goal.task, cap=args.step_cap)
            timed[code] = (time.process_time() - began, rollout)
        (before_s, before), (this_s, this) = timed["before"], timed["this"]
        rows.append(
            {
                "objective": goal.objective,
                "steps": len(this.plan),
                "solved": this.solved,
                "same_plan": before.plan == this.plan and before.stopped == this.stopped,
                "before_cpu_s": round(before_s, 4),
                "this_cpu_s": round(this_s, 4),
            }
        )
    steps = sum(r["steps"] for r in rows)
    before_s, this_s = sum(r["before_cpu_s"] for r in rows), sum(r["this_cpu_s"] for r in rows)
    return {
        "kind": "steps",
        "agent": args.agent,
        "step_cap": args.step_cap,
        "goals": len(rows),
        "steps": steps,
        "same_plans": sum(r["same_plan"] for r in rows),
        "before_cpu_s": round(before_s, 3),
        "this_cpu_s": round(this_s, 3),
        "before_ms_per_step": round(1000 * before_s / max(steps, 1), 1),
        "this_ms_per_step": round(1000 * this_s / max(steps, 1), 1),
        "ratio": round(before_s / this_s, 2) if this_s else None,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        # the per-goal rows name VEIL-500's rooms and goals: they stay out of rooms.json
    }


VEIL_ANSWERS = (  # (instruction, a test room of VEIL-500: environments 9 and 10, never trained on)
    ("boil some water in the kettle", "kitchen9"),
    ("boil some water in the kettle", "kitchen10"),
    ("make me an affogato with ice cream and coffee", "kitchen9"),
    ("make me an affogato with ice cream and coffee", "kitchen10"),
    ("set up the room for game night with the xbox", "livingroom9"),
    ("set up the living room to watch a movie", "livingroom9"),
    ("clean up the living room", "livingroom10"),
    ("get the room ready for a party with drinks and snacks", "livingroom10"),
)


def run_veil500_answer(args, work: Path) -> dict:
    """``hybrid run INSTRUCTION --domain tellmedave --classifier VEIL --general AGENT --room ROOM
    --json`` in fresh processes on VEIL-500's test rooms, ``--agent`` cached (a folder of the work
    folder) and a classifier trained on VEIL-500 (``hybrid intent train --corpus``, kept in the work
    folder): each answer's CPU and wall seconds (the process's, interpreter start included), what
    answered, and the plan. With ``--before DIR`` (a checkout of the code before) each call runs
    there too, alternating with this code's, and the two plans are compared. With ``--bytecode``
    both keep compiled bytecode in the work folder (``PYTHONPYCACHEPREFIX``; without it a process
    here compiles every module it imports, as this machine sets ``PYTHONDONTWRITEBYTECODE``)."""
    import resource
    import subprocess

    if not args.agent:
        sys.exit("bench_rooms: --part veil500-answer needs --agent")
    agent, imported = work / args.agent, work / "veil500-import"
    if not (agent / "done").is_file():
        sys.exit(f"bench_rooms: no trained agent in {agent}")
    classifier = work / "veil500-classifier.pt"
    if not classifier.is_file():
        subprocess.run([sys.executable, "-m", "hybrid.cli", "intent", "train", "--corpus",
                        str(veil500_folder(args.corpus)), "--out", str(classifier)], cwd=ROOT, check=True)  # fmt: skip
    codes = {"this": ROOT} | ({"before": Path(args.before)} if args.before else {})
    env = dict(os.environ)
    if args.bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(work / "pycache")

    def call(code: str, instruction: str, room: str) -> dict:
        command = [sys.executable, "-c", ANSWER_CHILD, "run", instruction, "--domain", "tellmedave"]
        command += ["--classifier", str(classifier), "--general", str(agent)]
        command += ["--room", str(imported / "problems" / f"{room}.pddl"), "--json"]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        began = time.perf_counter()
        done = subprocess.run(command, cwd=codes[code], capture_output=True, text=True, check=False, env=env)
        wall = time.perf_counter() - began
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        answer = json.loads(done.stdout) if done.stdout.strip() else {}
        return {
            "code": code,
            "instruction": instruction,
            "room": room,
            "objective": answer.get("objective"),
            "wall_s": round(wall, 3),
            "cpu_s": round(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, 3),
            "exit": json.loads(done.stderr.strip().splitlines()[-1])["exit"] if done.stderr.strip() else None,
            "source": answer.get("source"),
            "plan_length": len(answer.get("plan") or []),
            "learned_plan": answer.get("learned_plan"),
            "optimal_length": answer.get("optimal_length"),
            "fallback": answer.get("fallback"),
        }

    rows = []
    for instruction, room in VEIL_ANSWERS:
        call("this", instruction, room)  # the caches (the tasks, the classifier's numpy copy, bytecode) first
        for repeat in range(args.repeats):
            order = list(codes) if repeat % 2 == 0 else list(codes)[::-1]
            rows += [call(code, instruction, room) for code in order]
    for row in rows:  # the same plan from both codes (the same decisions)
        others = [r for r in rows if r["code"] != row["code"] and r["room"] == row["room"]
                  and r["instruction"] == row["instruction"]]  # fmt: skip
        row["same_plan_as_before"] = (
            all(r["learned_plan"] == row["learned_plan"] for r in others) if others else None
        )
    for row in rows:
        row.pop("learned_plan")
    return {"kind": "veil500-answer", "agent": args.agent, "bytecode": args.bytecode, "load_average": [round(x, 2) for x in os.getloadavg()],
            "rows": rows}  # fmt: skip


def public_command(command: str) -> str:
    """The command as the docs show it: without ``--work FOLDER``, and ``--before DIR`` and
    ``--corpus DIR`` with those words for their paths (paths of this machine)."""
    words = command.split()
    kept = [w for i, w in enumerate(words) if w != "--work" and (i == 0 or words[i - 1] != "--work")]
    kept = [w for w in kept if not w.startswith("--work=")]
    return " ".join("DIR" if i and kept[i - 1] in ("--before", "--corpus") else w for i, w in enumerate(kept))


def percent(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f} %"


def docs_table(results: dict) -> str:
    lines = []
    titles = {
        "kitchen": "domains/kitchen, every objective",
        "veil500": "VEIL-500 9-10",
        "veil500-starts": "VEIL-500 9-10, the policy check on sampled start states (the pairs checked)",
    }
    stored = [  # --store-as NAME; the greedy step's and the VEIL-500 answer's figures below
        key for key in results if key not in titles and key != "answer" and "training" in results[key]
    ]
    for part, title in [*titles.items(), *((key, results[key].get("title", key)) for key in stored)]:
        data = results.get(part)
        if not data:
            continue
        training = data["training"]
        lines += [
            f"**{title}** (`{data['command']}`, {data['date']}): trained on {training['goals']} goals, "
            f"{training['labelled_states']:,} labelled states, {training['steps']:,} steps "
            f"({training['stopped']}), {training['cpu_s']:.0f} s of CPU.",
            "",
            "| objective | goals checked | solved greedily from the initial state | optimal | start states "
            "| policy: reaches goal | policy: optimal |",
            "|---|---|---|---|---|---|---|",
        ]
        totals = data.get("test_goals_by_objective", {})
        for objective in sorted(set(data["objectives"]) | set(totals)):
            entry = data["objectives"].get(objective)
            of = f" of {totals[objective]}" if objective in totals else ""
            if entry is None:
                lines.append(f"| {objective} | 0{of} | – | – | – | – | – |")
                continue
            lines.append(
                f"| {objective} | {entry['goals']}{of} | {entry['solved']} ({percent(entry['solved_share'])}) "
                f"| {entry['optimal']} | {entry['start_states']} | {percent(entry['policy_reaches_goal'])} "
                f"| {percent(entry['policy_optimal'])} |"
            )
        own = data.get("training_objectives")
        if own:  # --check-train
            solved, optimal = (sum(e[key] for e in own.values()) for key in ("solved", "optimal"))
            each = ", ".join(f"{name} {e['solved']}/{e['goals']}" for name, e in own.items())
            lines += ["", f"On its own {data['training_goals_checked']} training pairs, greedy from the initial "
                      f"state: {solved} solved, {optimal} optimally ({each})."]  # fmt: skip
        lines.append("")
    answer = results.get("answer")
    if answer:
        lines += [
            f"**`hybrid run ... --general RUNDIR --room ROOM --json`, a fresh process each** (`{answer['command']}`, "
            f"{answer['date']}; the kitchen agent above, cached; CPU: the process's, interpreter start included):",
            "",
            "| instruction | room | wall s | CPU s | torch imported | answered by | plan steps |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in answer["rows"]:
            lines.append(
                f"| {row['instruction']} | {row['room']} | {row['wall_s']:.2f} | {row['cpu_s']:.2f} "
                f"| {'yes' if row['torch_imported'] else 'no'} | {row['source']} | {row['plan_length']} |"
            )
        lines.append("")
    for data in results.values():
        if data.get("kind") == "steps":
            lines += [steps_table(data), ""]
        elif data.get("kind") == "veil500-answer":
            lines += [veil500_answer_table(data), ""]
    return "\n".join(lines).rstrip()


def steps_table(data: dict) -> str:
    return (
        f"**The greedy step, the code before and this code in one process** (`{data['command']}`, {data['date']}, "
        f"load average {data['load_average'][0]:.1f}): {data['goals']} VEIL-500 test pairs, {data['steps']:,} steps "
        f"(each rollout at most {data['step_cap']}); CPU before {data['before_cpu_s']:.1f} s "
        f"({data['before_ms_per_step']:.1f} ms a step), this code {data['this_cpu_s']:.1f} s "
        f"({data['this_ms_per_step']:.1f} ms a step): {data['ratio']:.1f}x; the same plan on "
        f"{data['same_plans']} of {data['goals']} pairs."
    )


def veil500_answer_table(data: dict) -> str:
    lines = [
        f"**`hybrid run ... --domain tellmedave --classifier VEIL --general AGENT --room ROOM --json` on "
        f"VEIL-500's test rooms, a fresh process each** (`{data['command']}`, {data['date']}, load average "
        f"{data['load_average'][0]:.1f}{', bytecode kept' if data['bytecode'] else ', no bytecode cache'}; "
        "CPU: the process's, interpreter start included; each call's):",
        "",
        "| instruction | room | code | objective | CPU s | wall s | answered by | plan steps | optimal | same plan |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups: dict[tuple, list] = {}
    for row in data["rows"]:
        groups.setdefault((row["instruction"], row["room"], row["code"]), []).append(row)
    for (instruction, room, code), rows in groups.items():
        cpu, wall = (" / ".join(f"{r[key]:.2f}" for r in rows) for key in ("cpu_s", "wall_s"))
        row = rows[0]
        same = {True: "yes", False: "no", None: "–"}[row["same_plan_as_before"]]
        lines.append(
            f"| {instruction} | {room} | {code} | {row['objective']} | {cpu} | {wall} | {row['source']} "
            f"| {row['plan_length']} | {row['optimal_length']} | {same} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--part", choices=["kitchen", "veil500", "answer", "diagnose", "steps", "veil500-answer", "all"],
        default="all",
    )  # fmt: skip
    parser.add_argument(
        "--step-cap", type=int, default=60, help="steps: each rollout's step limit (default 60)"
    )
    parser.add_argument(
        "--before", metavar="DIR", help="veil500-answer: a checkout of the code before, run beside this one"
    )
    parser.add_argument(
        "--bytecode",
        action="store_true",
        help="veil500-answer: the processes keep compiled bytecode (in the work folder)",
    )
    parser.add_argument(
        "--diagnose-train",
        action="store_true",
        help="diagnose: the agent's training goals too (underfitting)",
    )
    parser.add_argument(
        "--diagnose-decisions",
        metavar="OBJECTIVES",
        help="diagnose: on these objectives' training goals (comma-separated), how often the greedy "
        "choice at a labelled plan state is optimal, and V's error there",
    )
    parser.add_argument(
        "--decisions-only",
        action="store_true",
        help="diagnose: only --diagnose-decisions' figures, no first bad decisions searched",
    )
    parser.add_argument("--repeats", type=int, default=3, help="answer: measured calls per instruction")
    parser.add_argument("--steps", type=int, default=3000, help="training steps (default 3000)")
    parser.add_argument("--layers", type=int, default=6, help="message-passing rounds (default 6)")
    parser.add_argument("--budget", type=float, help="CPU seconds for training (default: no cap)")
    parser.add_argument(
        "--limit", type=int, default=5_000, help="A*'s expansions for one label (default 5000)"
    )
    parser.add_argument(
        "--successors", default="all", help="successors labelled per plan state: all (default) or a number"
    )
    parser.add_argument("--q-weight", type=float, default=0.0, help="the Q loss's weight (default 0)")
    parser.add_argument("--edge-weight", type=float, default=0.0, help="the edge loss's weight (default 0)")
    parser.add_argument(
        "--rank-weight", type=float, default=1.0, help="the ranking loss's weight (default 1)"
    )
    parser.add_argument("--loss", choices=["mse", "l1"], default="mse", help="the error against the labels")
    parser.add_argument("--batch-size", type=int, default=32, help="labelled states per step (default 32)")
    parser.add_argument(
        "--option",
        action="append",
        default=[],
        dest="general_options",
        metavar="NAME=VALUE",
        help="any other training option (GeneralOptions), as `hybrid train --option` reads it; repeatable",
    )
    parser.add_argument("--readout", choices=["mlp", "additive"], default="additive")
    parser.add_argument(
        "--rollouts",
        action="append",
        default=[],
        metavar="AGENT",
        help="DAgger: also label the greedy rollouts of this agent (a folder of the work folder) on the "
        "training goals, from the first bad decision on; repeatable (one round each)",
    )
    parser.add_argument(
        "--rollout-starts",
        type=int,
        default=0,
        help="--rollouts: drawn start states per goal beside the initial state",
    )
    parser.add_argument(
        "--rollout-successors",
        default="6",
        help="--rollouts: successors labelled per visited state: a number or all",
    )
    parser.add_argument(
        "--decision-weight",
        type=int,
        default=1,
        help="how many times more often a state with its successors labelled is drawn into a batch "
        "(train_room_agent's decision_weight; default 1: uniformly)",
    )
    parser.add_argument(
        "--check-train",
        action="store_true",
        help="VEIL-500: also check the agent on its own training goals from their initial states "
        "(underfitting against transfer; rows in its folder's rows-train.jsonl)",
    )
    parser.add_argument(
        "--no-random-states",
        dest="random_states",
        action="store_false",
        help="kitchen: the plan neighbourhoods' labels alone (not the general recipe's random walks too)",
    )
    parser.add_argument("--reverse", action="store_true", help="check the shard's goals from its last")
    parser.add_argument(
        "--agent", help="VEIL-500: check the agent in this folder of the work folder (trained before)"
    )
    parser.add_argument(
        "--labelled-only",
        action="store_true",
        help="VEIL-500: train on those of the chosen goals whose labels the work folder holds",
    )
    parser.add_argument(
        "--hindsight",
        type=int,
        default=0,
        metavar="N",
        help="VEIL-500: N goals more per training room, drawn from walks there "
        "(hybrid.general.rooms.hindsight_goals), labelled and trained on beside the corpus's",
    )
    parser.add_argument(
        "--substitute",
        action="store_true",
        help="VEIL-500: one goal more per training goal, an atom's object swapped for another of the "
        "room (hybrid.general.rooms.substituted_goals), labelled and trained on beside the corpus's",
    )
    parser.add_argument(
        "--relaxed-plan",
        action="store_true",
        help="the graphs mark the objects of each goal's relaxed plan from the room's initial state "
        "(train_room_agent's relaxed_plan: the @relaxed-plan relation)",
    )
    parser.add_argument(
        "--cover",
        type=int,
        default=0,
        metavar="N",
        help="VEIL-500: N goals more per kind of goal atom the training goals never ask in their rooms "
        "(hybrid.general.rooms.covering_goals), labelled and trained on beside the corpus's",
    )
    parser.add_argument(
        "--extra-label-searches",
        type=int,
        default=0,
        metavar="N",
        help="VEIL-500: each goal of --hindsight, --substitute or --cover labelled with at most N A* "
        "searches (RoomGoal.label_searches; default 0: no bound)",
    )
    parser.add_argument(
        "--goals-of",
        metavar="AGENT",
        help="VEIL-500: train on those of the chosen goals that this agent (a folder of the work folder) "
        "trained on, e.g. with --labelled-only: the same labels when more goals are labelled since",
    )
    parser.add_argument(
        "--label-only",
        action="store_true",
        help="label this shard's goals' plan neighbourhoods into the work folder, train and check nothing",
    )
    parser.add_argument(
        "--train-goals", type=int, default=0, help="VEIL-500: at most this many goals per objective"
    )
    parser.add_argument(
        "--first-goals",
        type=int,
        default=0,
        metavar="N",
        help="VEIL-500: only the first N training goals of the interleaved order (first_per_objective)",
    )
    parser.add_argument("--starts", type=int, default=100, help="policy check: sampled start states per goal")
    parser.add_argument("--seed", type=int, default=0, help="the weights' and the batches' seed (default 0)")
    parser.add_argument(
        "--data-seed",
        type=int,
        help="the seed of the rest: the training goals' order, the labels' draws (their cache keys) and "
        "the policy check's start states (default: --seed); another --seed with --data-seed 0 trains "
        "another network on seed 0's labels",
    )
    parser.add_argument(
        "--shard",
        default="0/1",
        help="I/N: check only every N-th goal from the I-th (default 0/1: all; 0/0: none, summarise the rows)",
    )
    parser.add_argument("--work", help="work folder (default: the cache directory's bench-rooms)")
    parser.add_argument(
        "--corpus", help="VEIL-500 folder (default: $HYBRID_VEIL500, else ../shared/data/veil500)"
    )
    parser.add_argument(
        "--store-as",
        help="VEIL-500: keep this run's figures under this name in rooms.json (a table beside the part's "
        "own), e.g. veil500-starts: the policy check of an agent on a shard of the test pairs",
    )
    parser.add_argument("--title", help="--store-as: the table's title in docs/general.md")
    parser.add_argument("--docs-only", action="store_true", help="write docs/general.md from rooms.json")
    args = parser.parse_args(argv)
    args.data_seed = args.seed if args.data_seed is None else args.data_seed
    index, count = (int(part) for part in args.shard.split("/"))
    args.shard = (index, count)
    results = json.loads(RESULT_FILE.read_text()) if RESULT_FILE.is_file() else {}
    if not args.docs_only:
        work = work_folder(args.work)
        work.mkdir(parents=True, exist_ok=True)
        words = argv if argv is not None else sys.argv[1:]
        shown = [w for i, w in enumerate(words) if w != "--title" and (i == 0 or words[i - 1] != "--title")]
        command = public_command("python -m bench.bench_rooms " + " ".join(shown))  # the title: the heading
        if (
            args.part == "diagnose"
        ):  # VEIL-500's goals: its figures stay in the work folder, not in rooms.json
            print(json.dumps(run_diagnose(args, work), indent=1))
            return 0
        parts = (("kitchen", run_kitchen), ("veil500", run_veil500), ("answer", run_answer))
        parts += (("steps", run_steps), ("veil500-answer", run_veil500_answer))  # not in "all"
        for part, run in parts:
            if args.part == part or (args.part == "all" and part in ("kitchen", "veil500", "answer")):
                data = run(args, work)
                if args.label_only:
                    print(json.dumps({part: data}))
                    continue
                # read again: another part may have been written meanwhile by another process run
                results = json.loads(RESULT_FILE.read_text()) if RESULT_FILE.is_file() else {}
                key = args.store_as or part
                results[key] = {"command": command.strip(), "date": time.strftime("%Y-%m-%d"), **data}
                if args.title:
                    results[key]["title"] = args.title
                RESULT_FILE.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    else:  # figures from runs before the command was cleaned: clean it
        for data in results.values():
            data["command"] = public_command(data["command"])
        RESULT_FILE.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    if not args.label_only:  # a labelling run's figures from its start would undo what others wrote since
        write_docs(docs_table(results), SECTION, DOCS_PAGE, heading="Rooms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
