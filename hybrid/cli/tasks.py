"""The ``hybrid`` command line's model and planning commands.

Commands: ``inspect`` (the grounded model's size), ``plan`` (an optimal plan), ``compare`` (a plan
against the optimal one), ``replay`` (a plan state by state, with the paper's rewards), ``explore``
(the reachable state graph and exact values), ``demo`` (the main job on the built-in kitchen),
``domains`` (what is under domains/), ``exit-codes``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hybrid.errors import (
    EXIT_CODES,
    PLAN_NOT_VALID,
    HybridError,
    InputFileError,
    Location,
    SearchLimitError,
    UnsolvableError,
    UnsupportedFeatureError,
    UsageError,
)
from hybrid.text import count as _count

# hybrid.planning.heuristics.HEURISTICS' keys, not imported at start (a test keeps them equal)
HEURISTIC_NAMES = (
    "lmcut",
    "lmcut-plain",
    "hmax",
    "blind",
    "lmcut-facts",
    "max-lmcut-facts",
    "lmcut-facts-incremental",
)

# hybrid.registry.PLANNER_NAMES in its order, not imported while the parser is built (the registry
# imports the model and the planners, about 0.15 s a command; a test keeps them equal)
PLANNER_NAMES = (
    "bfs",
    "astar",
    "astar-python",
    "gbfs",
    "wastar",
    "anytime",
    "gbfs-learned",
    "pyperplan",
    "pyperplan-astar",
    "fd",
)

PAPER_PLAN = Path("plans") / "boil-water.paper.plan"
SIGPIPE_EXIT = 141  # 128 + SIGPIPE, what a shell reports for a Unix tool whose reader went away


def _load(domain: str, problem: str, use_cache: bool = True):
    from hybrid.domains import resolve
    from hybrid.model import load_task_with_report

    domain_path, problem_path = resolve(domain, problem)
    task, report = load_task_with_report(domain_path, problem_path, use_cache=use_cache)
    return task, report, domain_path, problem_path


def _inspect_data(task, report, domain_path, problem_path) -> dict:
    from hybrid.domains import listed_name
    from hybrid.model.encode import ActionGroups
    from hybrid.model.task import memory_footprint

    groups = ActionGroups.of(task)
    return {
        "name": listed_name(domain_path, problem_path),
        "domain": task.domain_name,
        "problem": task.problem_name,
        "domain_file": str(domain_path),
        "problem_file": str(problem_path),
        "atoms": len(task.atoms),
        "operators": len(task.operators),
        "objects": len(task.objects),
        "schemas": len(task.schemas),
        "groups": list(groups.sizes),
        "group_names": list(groups.names),
        "requirements": list(task.requirements),
        "features": list(task.features),
        "static_predicates": list(task.static_predicates),
        "conditional_effects": sum(len(op.conditional) for op in task.operators),
        "axioms": len(task.axioms),  # ground rules of derived predicates
        "derived_atoms": task.derived_atoms.bit_count(),  # the atoms they compute
        "memory_bytes": memory_footprint(task),
        "initial_state": task.describe(task.initial_state),
        "goal": [_clause_text(task, pos, neg) for pos, neg in task.goal],
        "cached": report.cached,
        "cache_path": report.cache_path,
        "cache_off": report.cache_off,
        "seconds": {k: round(v, 6) for k, v in report.seconds.items()},
    }


def _clause_text(task, pos: int, neg: int) -> str:
    parts = task.describe(pos) + [f"(not {a})" for a in task.describe(neg)]
    return parts[0] if len(parts) == 1 else "(and " + " ".join(parts) + ")" if parts else "(and)"


def _print_inspect(data: dict) -> None:
    ms = data["seconds"]
    pddl_name = f"{data['domain']}/{data['problem']}"
    print(
        data["name"]
        + (
            f"  (in its PDDL: domain {data['domain']}, problem {data['problem']})"
            if pddl_name != data["name"]
            else ""
        )
    )
    print(f"  files        {data['domain_file']}  {data['problem_file']}")
    print(f"  requirements {' '.join(data['requirements']) or '(none declared)'}")
    print(f"  features     {', '.join(data['features'])}")
    print(f"  objects      {data['objects']}    schemas {data['schemas']}")
    print(
        f"  atoms        {data['atoms']} fluent (static predicates folded away: "
        f"{', '.join(data['static_predicates']) or 'none'})"
    )
    print(f"  operators    {data['operators']} ground, {data['conditional_effects']} conditional effects")
    if data["axioms"]:
        print(f"  axioms       {data['axioms']} ground, deriving {data['derived_atoms']} of the atoms")
    size = data["memory_bytes"]
    print(
        f"  memory       {size / 2**20:.1f} MiB"
        if size >= 2**20
        else f"  memory       {size / 2**10:.0f} KiB",
        "(the grounded task)",
    )
    print(
        "  groups       "
        + " | ".join(f"{n} {s}" for n, s in zip(data["group_names"], data["groups"], strict=True))
    )
    print(
        f"  goal         {' or '.join(data['goal']) if data['goal'] else '(unreachable: statically false)'}"
    )
    if data["cached"]:
        print(f"  loaded from cache in {ms.get('total', 0) * 1000:.1f} ms")
    else:
        cache = (
            "next load comes from the cache"
            if data["cache_path"]
            else "cache off"
            if data["cache_off"]
            else "the cache could not be written"
        )
        print(
            f"  parse {ms.get('parse', 0) * 1000:.1f} ms, ground {ms.get('ground', 0) * 1000:.1f} ms ({cache})"
        )


def cmd_inspect(args) -> int:
    task, report, dpath, ppath = _load(args.domain, args.problem, use_cache=not args.no_cache)
    data = _inspect_data(task, report, dpath, ppath)
    if args.atoms:
        data["atom_list"] = list(task.atom_names)
        derived = task.derived_atoms
        data["derived_atom_list"] = [name for i, name in enumerate(task.atom_names) if derived >> i & 1]
    if args.operators:
        data["operator_list"] = [op.name for op in task.operators]
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    _print_inspect(data)
    if args.atoms:
        print("  atom list:")
        for i, name in enumerate(task.atom_names):
            print(f"    {i:4d} {name}")
    if args.operators:
        print("  operator list:")
        for i, op in enumerate(task.operators):
            print(f"    {i:4d} {op.name}")
    return 0


def _print_replay(replay, reward: str) -> None:
    print(f"replay with {reward} rewards (reward shown before the -0.01 step penalty):")
    print(f"  S0  {{{', '.join(replay.initial_state)}}}")
    for step in replay.steps:
        if not step.applicable:
            print(f"  step {step.index}: {step.action} is NOT applicable here; replay stops")
            break
        change = " ".join([f"+{a}" for a in step.added] + [f"-{a}" for a in step.removed]) or "(no change)"
        print(f"  {step.action:<30s} r={step.reward_before_penalty:<4g} {change}")
        print(f"  S{step.index}  {{{', '.join(step.state)}}}")
    print(
        f"  valid: {'yes' if replay.valid else 'no'}   reaches the goal: {'yes' if replay.reaches_goal else 'no'}"
    )


def cmd_replay(args) -> int:
    from hybrid.plan_replay import replay_plan
    from hybrid.plans import read_plan

    task, _, _, _ = _load(args.domain, args.problem)
    steps = read_plan(args.plan, task)
    replay = replay_plan(task, steps, reward=args.reward)
    if args.json:
        print(json.dumps({"plan": str(args.plan), "reward": args.reward, **replay.to_dict()}, indent=2))
    else:
        _print_replay(replay, args.reward)
    return 0 if replay.valid else PLAN_NOT_VALID


def cmd_demo(args) -> int:
    """The main job: the kitchen's boil-water task, its model, the paper's sequence replayed, an
    optimal plan, and the paper's sequence judged against it."""
    if args.iterations < 1:  # before the model, the plan and the replay are printed
        raise UsageError(f"--iterations must be at least 1, got {args.iterations}")
    from hybrid.compare import compare, render
    from hybrid.domains import find_domain
    from hybrid.plan_replay import replay_plan
    from hybrid.planning.planner import astar
    from hybrid.plans import read_plan

    task, report, dpath, ppath = _load("kitchen", "boil-water")
    data = _inspect_data(task, report, dpath, ppath)
    plan_path = find_domain("kitchen").folder / PAPER_PLAN
    steps = read_plan(plan_path, task)
    replay = replay_plan(task, steps, reward="intermediate")
    result = astar(task)
    verdict = compare(task, steps, list(result.plan), result.length, result.planner)
    from hybrid.cli.learn import DEMO_PROBLEM, demo_learning, print_demo_learning

    if args.json:
        learned, _ = demo_learning(progress=False, iterations=args.iterations)
        print(
            json.dumps(
                {
                    "model": data,
                    "plan": str(plan_path),
                    "replay": replay.to_dict(),
                    "optimal_plan": result.to_dict(task),
                    "comparison": verdict.to_dict(),
                    "learning": learned,
                },
                indent=2,
            )
        )
        return 0 if replay.valid and replay.reaches_goal else PLAN_NOT_VALID
    print("hybrid: the kitchen domain, boiling water (Zamani et al. 2018, Table 1)\n")
    _print_inspect(data)
    print()
    _print_replay(replay, "intermediate")
    print(
        f"\noptimal plan of {data['name']}: {_count(len(result.plan), 'step')} "
        f"({result.planner}, {result.expanded} expanded, {result.seconds * 1000:.1f} ms):"
    )
    for name in result.plan_names(task):
        print(f"  {name}")
    print("\nthe paper's sequence against it:")
    print("  " + render(verdict).replace("\n", "\n  "))
    from hybrid.learn.config import TrainConfig

    ours = TrainConfig.preset()
    print(
        f"\nlearning: `hybrid train kitchen {DEMO_PROBLEM}`'s default, hybrid's best options (up to "
        f"{ours.demonstrations} of the planner's plans as demonstrations, {ours.demo_batch} in every update, "
        "DQfD's margin loss, training episodes started anywhere, choices among the applicable operators; "
        "it stops once the greedy policy is "
        f"optimal from {ours.policy_target:.0%} of the states), on "
        f"kitchen/{DEMO_PROBLEM}: boiling water with the paper's objects only, a problem of its own with "
        "its own optimum (not kitchen/boil-water's above):",
        flush=True,
    )
    from hybrid.cli.progress import progress_display

    progress, drawn_on = progress_display(False)  # a bar on a terminal, a line every few seconds into a pipe
    with drawn_on:
        learned, learned_task = demo_learning(progress=progress, iterations=args.iterations)
    print_demo_learning(learned_task, learned)
    print(
        f"  (the paper's own configuration, `hybrid train kitchen {DEMO_PROBLEM} --preset paper`, finds the "
        "optimal plan in 3 of 10 seeds within 50,000 iterations, its policy optimal from 22% of the states "
        "(median): IR's early rewards make a longer order nearly as good; docs/learning.md, Defaults)"
    )
    from hybrid.cli.intent import print_story
    from hybrid.pipeline import agent_config, run_pipeline

    instruction = "please boil some water"
    print(
        f'\nfrom an instruction: hybrid run "{instruction}" (an agent with the same defaults, on the '
        f"objective's problem kitchen/boil-water, whose optimum is {_count(len(result.plan), 'step')})"
    )
    with drawn_on:
        story = run_pipeline(
            instruction,
            config=agent_config(iterations=args.iterations // 2),
            progress=progress,
            notify=lambda message: print(f"hybrid: {message}", file=sys.stderr),
        )
    print_story(story, instruction)
    return 0 if replay.valid and replay.reaches_goal else PLAN_NOT_VALID


def _task_for(args):
    """The task named by DOMAIN [PROBLEM] [--objective NAME]."""
    from hybrid.objectives import task_named

    return task_named(
        args.domain, args.problem, getattr(args, "objective", None), getattr(args, "goal", None)
    )


def cmd_plan(args) -> int:
    from hybrid.planning.planner import Limits, Status
    from hybrid.registry import plan

    if args.heuristic and args.planner not in ("astar", "astar-python", "wastar"):
        raise UsageError(
            f"--heuristic applies to --planner astar, astar-python or wastar, not {args.planner}"
        )
    if args.heuristic == "ff" and args.planner != "wastar":
        raise UsageError(
            "--heuristic ff (not admissible) is for --planner wastar",
            hint=f"{args.planner} takes lmcut, lmcut-plain, hmax or blind",
        )
    if args.weight is not None and args.planner != "wastar":
        raise UsageError(f"--weight applies to --planner wastar, not {args.planner}")
    if args.weight is not None and args.weight < 1:
        raise UsageError(f"--weight must be at least 1, got {args.weight}")
    if args.node_limit is not None and args.node_limit < 1:
        raise UsageError(f"--node-limit must be at least 1, got {args.node_limit}")
    if args.time_limit is not None and args.time_limit <= 0:
        raise UsageError(f"--time-limit must be positive, got {args.time_limit}")
    task, objective = _task_for(args)
    options = {"heuristic": args.heuristic} if args.heuristic else {}
    if args.weight is not None:
        options["weight"] = args.weight
    if (args.model is not None) != (args.planner == "gbfs-learned"):
        raise UsageError(
            "--planner gbfs-learned and --model RUNDIR (a general policy's run folder) go together"
        )
    if args.model is not None:
        options["model"] = args.model
    result = plan(task, args.planner, Limits(nodes=args.node_limit, seconds=args.time_limit), **options)
    data = result.to_dict(task)
    data["domain"], data["problem"] = task.domain_name, task.problem_name
    if objective is not None:
        data["objective"] = objective.name
    if result.status is Status.SOLVED and args.out:
        from hybrid.plans import format_plan

        try:
            Path(args.out).write_text(format_plan(task, list(result.plan)))
        except OSError as exc:
            raise InputFileError(
                f"cannot write the plan: {exc.strerror}",
                location=Location(str(args.out)),
                hint="check that the folder exists and is writable",
            ) from None
    if args.json:
        print(json.dumps(data, indent=2))
    elif result.status is Status.SOLVED:
        for name in data["plan"]:
            print(name)
        expanded = f"{result.expanded} expanded, " if result.expanded is not None else ""
        cost = "" if task.unit_costs else f"cost {data['cost']}, "
        print(
            f"; {_count(result.length, 'step')}, {cost}{'optimal' if result.optimal else 'not proven optimal'}, "
            f"{result.planner}, {expanded}{result.seconds * 1000:.1f} ms"
        )
    if result.status is Status.SOLVED:
        return 0
    error = {
        Status.UNSOLVABLE: UnsolvableError,
        Status.UNSOLVABLE_UNPROVEN: SearchLimitError,  # stopped without a plan and without a proof
        Status.LIMIT: SearchLimitError,
        Status.UNSUPPORTED: UnsupportedFeatureError,
    }.get(result.status, HybridError)
    message = f"{result.planner}: {result.status.value}: {result.message}"
    print(f"hybrid: {message}", file=sys.stderr)
    return error.exit_code


def cmd_compare(args) -> int:
    from hybrid.compare import check_reference, compare, render
    from hybrid.planning.planner import astar
    from hybrid.plans import read_plan

    task, _ = _task_for(args)
    steps = read_plan(args.plan, task)
    reference = optimal_length = None
    source = ""
    if args.reference:
        reference = read_plan(args.reference, task)
        source = str(args.reference)
        check_reference(task, reference, source)  # before the search: a bad reference is an error
        optimal_length = astar(task).length
    comparison = compare(task, steps, reference, optimal_length, source)
    if args.json:
        print(json.dumps(comparison.to_dict(), indent=2))
    else:
        print(render(comparison))
    if comparison.solvable is False:
        return UnsolvableError.exit_code
    return 0 if comparison.valid and comparison.reaches_goal else PLAN_NOT_VALID


def cmd_explore(args) -> int:
    from hybrid.planning.exact import explore, optimal_values

    if not 0 <= args.gamma < 1:
        raise UsageError(f"--gamma must be in [0, 1), got {args.gamma}", hint="the paper uses 0.9")
    if args.max_states < 1:
        raise UsageError(f"--max-states must be at least 1, got {args.max_states}")
    task, _ = _task_for(args)
    space = explore(task, max_states=args.max_states)
    distance = space.distances[task.initial_state]
    data = {
        "domain": task.domain_name,
        "problem": task.problem_name,
        "states": len(space.states),
        "transitions": len(space.edges),
        "goal_states": len(space.goal_states),
        "initial_distance": distance,
    }
    for reward in ("intermediate", "terminal"):
        values = optimal_values(space, reward=reward, gamma=args.gamma)
        data[f"initial_value_{reward}"] = round(values.state_values[task.initial_state], 6)
    if args.graphml:
        space.write_graphml(args.graphml)
        data["graphml"] = str(args.graphml)
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(
            f"{task.name}: {_count(data['states'], 'reachable state')}, "
            f"{_count(data['transitions'], 'transition')}, {_count(data['goal_states'], 'goal state')}"
        )
        print(
            "  distance from the initial state to the goal: "
            + (
                str(distance)
                if distance is not None
                else "unreachable (no reachable state satisfies the goal)"
            )
        )
        print(
            f"  optimal return from the initial state (gamma {args.gamma}): intermediate rewards "
            f"{data['initial_value_intermediate']:.4f}, terminal only {data['initial_value_terminal']:.4f}"
        )
        if args.graphml:
            print(f"  graph written to {args.graphml}")
    return 0


def _problem_size(domain_file: Path, problem_file: Path) -> dict:
    """A problem's grounded size, or why it does not load (the error's kind and first line)."""
    from hybrid.model import load_task

    try:
        task = load_task(domain_file, problem_file)
    except HybridError as error:
        return {"supported": False, "error": error.kind, "reason": str(error).splitlines()[0]}
    return {"supported": True, "atoms": len(task.atoms), "operators": len(task.operators)}


REFUSAL_WORDS = {
    "pddl-syntax": "syntax error",
    "pddl-semantic": "semantic error",
    "unsupported": "unsupported",
    "input-file": "unreadable",
}


def cmd_domains(args) -> int:
    """The domains, their problems and objectives; ``--sizes`` also grounds every problem (with a
    progress bar on standard error), which can take long on big domains."""
    from hybrid.domains import available_domains
    from hybrid.objectives import load_objectives

    rows = []
    for name, entry in available_domains().items():
        try:
            objectives, objectives_error = list(load_objectives(entry)), None
        except HybridError as error:
            objectives, objectives_error = [], str(error).splitlines()[0]
        rows.append(
            {
                "domain": name,
                "folder": str(entry.folder),
                "problems": [{"problem": problem} for problem in entry.problems()],
                "objectives": objectives,
                "objectives_error": objectives_error,
                "_files": (entry.domain_file, entry.problems()),
            }
        )
    if args.sizes:
        from tqdm import tqdm

        total = sum(len(row["problems"]) for row in rows)
        with tqdm(total=total, desc="grounding", unit="problem", file=sys.stderr, disable=None) as bar:
            for row in rows:
                domain_file, files = row["_files"]
                for problem in row["problems"]:
                    bar.set_postfix_str(f"{row['domain']}/{problem['problem']}", refresh=False)
                    problem.update(_problem_size(domain_file, files[problem["problem"]]))
                    bar.update()
    for row in rows:
        del row["_files"]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for row in rows:
        print(f"{row['domain']}  ({row['folder']})")
        if not args.sizes:
            print(f"  problems: {', '.join(p['problem'] for p in row['problems']) or '(none)'}")
        for p in row["problems"] if args.sizes else ():
            if p["supported"]:
                print(
                    f"  {p['problem']:<18s} {_count(p['atoms'], 'atom'):>11s} {_count(p['operators'], 'operator'):>16s}"
                )
            else:
                print(f"  {p['problem']:<18s} {REFUSAL_WORDS.get(p['error'], p['error'])}: {p['reason']}")
        if row["objectives"]:
            print(f"  objectives: {', '.join(row['objectives'])}")
        if row["objectives_error"]:
            print(f"  objectives: error: {row['objectives_error']}")
    if not args.sizes and not args.json:
        print("(`hybrid domains --sizes` also grounds every problem and shows its size)")
    return 0


def cmd_exit_codes(args) -> int:
    if args.json:
        print(json.dumps({str(k): v for k, v in EXIT_CODES.items()}, indent=2))
    else:
        for code, meaning in EXIT_CODES.items():
            print(f"{code:3d}  {meaning}")
    return 0


def add_commands(add, task_arguments) -> None:
    """Add the model and planning commands and the demo through the parser's ``add(name, func, help)``."""
    p = add("inspect", cmd_inspect, "show the grounded model of a domain and problem")
    p.add_argument("domain", help="a domain.pddl path, or a domain name under domains/ (e.g. kitchen)")
    p.add_argument("problem", help="a problem .pddl path, or a problem name of that domain (e.g. boil-water)")
    p.add_argument("--no-cache", action="store_true", help="parse and ground even if a cached model exists")
    p.add_argument("--atoms", action="store_true", help="also list every atom")
    p.add_argument("--operators", action="store_true", help="also list every ground operator")

    p = add("replay", cmd_replay, "replay a plan file state by state, with the paper's rewards")
    p.add_argument("domain")
    p.add_argument("problem")
    p.add_argument("plan", help="a plan in IPC format, one (action arg ...) per line")
    p.add_argument("--reward", choices=["intermediate", "terminal"], default="intermediate")

    planners = list(PLANNER_NAMES)

    p = add(
        "plan",
        cmd_plan,
        "find a plan (optimal by default); prints it in IPC format, one (action arg ...) per line",
    )
    task_arguments(p)
    p.add_argument(
        "--planner",
        choices=planners,
        default="astar",
        help="default: astar (hybrid's A*, optimal); bfs (optimal); gbfs, wastar, anytime (satisficing: "
        "a plan where an optimal one is out of reach; anytime improves it until the time limit); "
        "pyperplan, fd (baselines)",
    )
    p.add_argument(
        "--heuristic",
        choices=(*HEURISTIC_NAMES, "ff"),
        help="for --planner astar or astar-python (default lmcut; lmcut-plain: LM-cut from scratch in "
        "every state, for comparisons; lmcut-facts: fact landmarks, then LM-cut on the costs left; "
        "max-lmcut-facts: the larger of lmcut and lmcut-facts; lmcut-facts-incremental: lmcut-facts with "
        "each state's landmarks kept for its children, as lmcut keeps its cuts) or wastar (default ff, "
        "the FF heuristic)",
    )
    p.add_argument("--weight", type=float, help="for --planner wastar: f = g + W h (default 3)")
    p.add_argument(
        "--model",
        metavar="RUNDIR",
        help="for --planner gbfs-learned: the general policy guiding it (docs/general.md)",
    )
    p.add_argument("--out", help="also write the plan to this file")
    p.add_argument("--time-limit", type=float, default=300.0, help="seconds (default 300)")
    p.add_argument("--node-limit", type=int, default=2_000_000, help="expanded nodes (default 2,000,000)")

    p = add("compare", cmd_compare, "compare a plan with an optimal (or given) reference plan")
    p.add_argument("domain")
    p.add_argument("problem", nargs="?")
    p.add_argument("plan", help="the plan to judge, IPC format")
    p.add_argument("--reference", help="a reference plan file (default: hybrid's optimal plan)")
    p.add_argument("--objective", help="an objective from the domain's objectives.toml")

    p = add("explore", cmd_explore, "enumerate the reachable states: distances, exact values, GraphML")
    task_arguments(p)
    p.add_argument("--graphml", help="write the state graph to this GraphML file")
    p.add_argument("--gamma", type=float, default=0.9)
    p.add_argument("--max-states", type=int, default=200_000)

    p = add(
        "demo",
        cmd_demo,
        "the main job: the kitchen's boil-water model, the paper's Table 1 sequence, a trained agent",
    )
    p.add_argument(
        "--iterations", type=int, default=20_000, help="training cap of the learning part (default 20,000)"
    )
    p = add("domains", cmd_domains, "list the domains, their problems and objectives")
    p.add_argument(
        "--sizes",
        action="store_true",
        help="also ground every problem: atoms and operators, or why it is refused (can take long)",
    )
    add("exit-codes", cmd_exit_codes, "list the exit codes and what they mean")
