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
import json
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


def policy_shares(policy, goal, starts: int, seed: int) -> dict:
    """The policy check of the greedy room agent on one goal (hybrid.validate.check_policy)."""
    from hybrid.validate import check_policy

    task = goal.task
    result = check_policy(  # max_states=1: sampled start states even where the space is small
        task, lambda state: policy.choose(task, state), sample=starts, seed=seed, max_steps=200, max_states=1
    )
    return {
        "states": result.states,
        "sampled": result.sampled,
        "reaches_goal": result.reaches_goal,
        "optimal": result.cost_optimal,
    }


def trained(goals, folder: Path, args, random_states: bool, successors: int | None):
    """The room agent in ``folder``, trained now when it is not there yet."""
    from hybrid.general.rooms import RoomPolicy, train_room_agent

    if (folder / "done").is_file():
        return RoomPolicy.load(folder)
    policy = train_room_agent(
        goals,
        seed=args.seed,
        budget_s=args.budget,
        out=folder,
        progress=True,
        random_states=random_states,
        successors=successors,
        steps=args.steps,
        layers=args.layers,
        sample_limit_nodes=args.limit,
    )
    (folder / "done").write_text("\n", encoding="utf-8")
    return policy


def checked(policy, goals, rows_file: Path, starts: int, seed: int, shard: tuple[int, int]) -> list[dict]:
    """check_goals and the policy shares of each goal, appended to ``rows_file`` as they come;
    ``shard`` (i, n): only the goals whose index is i modulo n (several process runs at once)."""
    from hybrid.general.rooms import check_goals

    done = {}
    if rows_file.is_file():
        for line in rows_file.read_text(encoding="utf-8").splitlines():
            row = json.loads(line)
            done[row["goal"]] = row
    from tqdm import tqdm

    mine = [  # --shard 0/0: summarise the rows there are, check nothing new
        g for k, g in enumerate(goals) if shard[1] and k % shard[1] == shard[0] and g.name not in done
    ]
    for goal in tqdm(mine, desc="checking", unit="goal"):
        began = time.process_time()
        row = check_goals(policy, [goal])["goals"][0]
        row["policy_check"] = policy_shares(policy, goal, starts, seed) if starts else None
        row["check_cpu_s"] = round(time.process_time() - began, 2)
        done[goal.name] = row
        with rows_file.open("a", encoding="utf-8") as out:
            out.write(json.dumps(row) + "\n")
    return [done[g.name] for g in goals if g.name in done]


def summary(rows: list[dict]) -> dict:
    """Per objective: goals, solved and optimal from the initial state, the policy check's shares."""
    out: dict[str, dict] = {}
    for row in rows:
        entry = out.setdefault(row["objective"], {"goals": 0, "solved": 0, "optimal": 0, "checks": []})
        entry["goals"] += 1
        entry["solved"] += row["solved"]
        entry["optimal"] += row["optimal"]
        if row.get("policy_check"):
            entry["checks"].append(row["policy_check"])
    for entry in out.values():
        checks = entry.pop("checks")
        states = sum(c["states"] for c in checks)
        entry["solved_share"] = entry["solved"] / entry["goals"]
        entry["start_states"] = states
        entry["policy_reaches_goal"] = (
            sum(c["reaches_goal"] * c["states"] for c in checks) / states if states else None
        )
        entry["policy_optimal"] = sum(c["optimal"] * c["states"] for c in checks) / states if states else None
    return dict(sorted(out.items()))


def run_kitchen(args, work: Path) -> dict:
    from hybrid.general.rooms import objective_goals

    goals = objective_goals("kitchen")
    folder = work / f"kitchen-agent-{args.steps}-{args.layers}-{args.seed}"
    began = time.process_time()
    policy = trained(goals, folder, args, random_states=True, successors=None)
    rows = checked(policy, goals, folder / "rows.jsonl", args.starts, args.seed, args.shard)
    return {
        "training": policy.config["training"] | {"goals": len(goals)},
        "options": policy.config["options"],
        "objectives": summary(rows),
        "rows": rows,
        "cpu_s_this_run": round(time.process_time() - began, 1),
    }


def run_veil500(args, work: Path) -> dict:
    from hybrid.veil500.importer import import_corpus
    from hybrid.veil500.room_goals import room_goals

    imported = work / "veil500-import"
    if not (imported / "index.json").is_file():
        import_corpus(veil500_folder(args.corpus), imported)
    train_goals = room_goals(imported, "train")
    if args.train_goals:
        by_objective: dict[str, list] = {}
        for goal in train_goals:
            by_objective.setdefault(goal.objective, []).append(goal)
        chooser = random.Random(args.seed)
        train_goals = [
            g
            for objective in sorted(by_objective)
            for g in sorted(
                chooser.sample(by_objective[objective], min(args.train_goals, len(by_objective[objective]))),
                key=lambda g: g.name,
            )
        ]
    test_goals = room_goals(imported, "test")
    name = f"veil500-agent-{len(train_goals)}-{args.steps}-{args.layers}-{args.successors}-{args.seed}"
    folder = work / name
    began = time.process_time()
    policy = trained(train_goals, folder, args, random_states=False, successors=args.successors)
    rows = checked(policy, test_goals, folder / "rows.jsonl", args.starts, args.seed, args.shard)
    return {
        "training": policy.config["training"] | {"goals": len(train_goals)},
        "options": policy.config["options"],
        "test_goals": len(test_goals),
        "test_goals_by_objective": {
            o: sum(1 for g in test_goals if g.objective == o)
            for o in sorted({g.objective for g in test_goals})
        },
        "checked_goals": len(rows),
        "objectives": summary(rows),
        "rows": rows,
        "cpu_s_this_run": round(time.process_time() - began, 1),
    }


def public_command(command: str) -> str:
    """The command as the docs show it: without ``--work FOLDER`` (a path of this machine)."""
    words = command.split()
    kept = [w for i, w in enumerate(words) if w != "--work" and (i == 0 or words[i - 1] != "--work")]
    return " ".join(w for w in kept if not w.startswith("--work="))


def percent(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f} %"


def docs_table(results: dict) -> str:
    lines = []
    for part, title in (("kitchen", "domains/kitchen, every objective"), ("veil500", "VEIL-500 9-10")):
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
        lines.append("")
    return "\n".join(lines).rstrip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", choices=["kitchen", "veil500", "all"], default="all")
    parser.add_argument("--steps", type=int, default=3000, help="training steps (default 3000)")
    parser.add_argument("--layers", type=int, default=6, help="message-passing rounds (default 6)")
    parser.add_argument("--budget", type=float, help="CPU seconds for training (default: no cap)")
    parser.add_argument(
        "--limit", type=int, default=5_000, help="A*'s expansions for one label (default 5000)"
    )
    parser.add_argument(
        "--successors", type=int, default=3, help="VEIL-500: successors labelled per plan state"
    )
    parser.add_argument(
        "--train-goals", type=int, default=0, help="VEIL-500: at most this many goals per objective"
    )
    parser.add_argument("--starts", type=int, default=100, help="policy check: sampled start states per goal")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--shard",
        default="0/1",
        help="I/N: check only every N-th goal from the I-th (default 0/1: all; 0/0: none, summarise the rows)",
    )
    parser.add_argument("--work", help="work folder (default: the cache directory's bench-rooms)")
    parser.add_argument(
        "--corpus", help="VEIL-500 folder (default: $HYBRID_VEIL500, else ../shared/data/veil500)"
    )
    parser.add_argument("--docs-only", action="store_true", help="write docs/general.md from rooms.json")
    args = parser.parse_args(argv)
    index, count = (int(part) for part in args.shard.split("/"))
    args.shard = (index, count)
    results = json.loads(RESULT_FILE.read_text()) if RESULT_FILE.is_file() else {}
    if not args.docs_only:
        work = work_folder(args.work)
        work.mkdir(parents=True, exist_ok=True)
        command = public_command(
            "python -m bench.bench_rooms " + " ".join(argv if argv is not None else sys.argv[1:])
        )
        for part, run in (("kitchen", run_kitchen), ("veil500", run_veil500)):
            if args.part in (part, "all"):
                data = run(args, work)
                # read again: another part may have been written meanwhile by another process run
                results = json.loads(RESULT_FILE.read_text()) if RESULT_FILE.is_file() else {}
                results[part] = {"command": command.strip(), "date": time.strftime("%Y-%m-%d"), **data}
                RESULT_FILE.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    else:  # figures from runs before the command was cleaned: clean it
        for data in results.values():
            data["command"] = public_command(data["command"])
        RESULT_FILE.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    write_docs(docs_table(results), SECTION, DOCS_PAGE, heading="Rooms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
