"""The general policy's commands: ``hybrid train DOMAIN --problems ... --policy relational --out RUNDIR``
and ``hybrid check RUNDIR --problems ...`` (docs/general.md).

The learner's parsers (:mod:`hybrid.cli.learn`) take these arguments through :func:`add_train_arguments`
and :func:`add_check_arguments` and hand the call here when ``--problems`` or ``--policy`` is given.
Heavy imports (torch) happen inside the commands.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import fields
from pathlib import Path

from hybrid.cli.progress import progress_display
from hybrid.errors import POLICY_CHECK_FAILED, UsageError

POLICIES = ("factored", "relational")
RECIPE_NAMES = ("bellman",)  # hybrid.general.train.RECIPES' names (that module imports torch)


def add_train_arguments(p) -> None:
    """``hybrid train``'s arguments for a general policy."""
    p.add_argument(
        "--problems",
        nargs="+",
        metavar="P.pddl|DIR",
        help="with --policy relational: train one policy on these problems (files, or folders of them)",
    )
    p.add_argument(
        "--policy",
        choices=POLICIES,
        help="factored: the paper's DQN on one problem (the default); relational: one general policy "
        "for the domain, trained on --problems (docs/general.md)",
    )
    p.add_argument(
        "--ensemble",
        type=int,
        metavar="K",
        help="with --policy relational: train K policies, seeds --seed to --seed + K - 1, each into "
        "OUT/member-I, and act on the mean of their values (default 1: one policy)",
    )
    p.add_argument("--steps", type=int, help="with --policy relational: gradient steps (default 3,000)")
    p.add_argument("--layers", type=int, help="with --policy relational: message-passing rounds (default 12)")
    p.add_argument(
        "--budget",
        type=float,
        help="with --policy relational: stop after this many CPU seconds (default: none)",
    )
    p.add_argument(
        "--batch-size",
        type=int,
        dest="batch_size",
        help="labelled states per step with --policy relational (default 32), transitions per update with DQN",
    )
    p.add_argument(
        "--curriculum",
        action="store_true",
        default=None,
        help="with --policy relational: the smallest problems first, then each next size",
    )
    p.add_argument(
        "--readout",
        metavar="mlp|additive",
        help="with --policy relational: how V is read from the summed object embeddings: an MLP "
        "(default) or additive (linear, one share per object)",
    )
    p.add_argument(
        "--q-weight",
        type=float,
        dest="q_weight",
        help="with --policy relational: the weight of the Q loss beside V's (default 1; 0: the V loss alone)",
    )
    p.add_argument(
        "--edge-weight",
        type=float,
        dest="edge_weight",
        help="with --policy relational: the weight of the loss on V(state) - V(successor) (default 0: off)",
    )
    p.add_argument(
        "--recipe",
        choices=RECIPE_NAMES,
        help="with --policy relational: a named set of training options (hybrid.general.train.RECIPES); "
        "bellman: the Bellman term's recipe (16 rounds, the additive readout, the V loss alone, "
        "nullary_to_objects=false, bellman_weight=1), which needs --unlabelled-sizes or --unlabelled; "
        "a flag or --option beside it overrides its value",
    )
    p.add_argument(
        "--unlabelled",
        nargs="+",
        metavar="P.pddl|DIR",
        help="with --policy relational and --option bellman_weight=W: problems whose states the "
        "Bellman-consistency term reads, never labelled (files, or folders of them)",
    )
    p.add_argument(
        "--unlabelled-sizes",
        type=_sizes,
        metavar="N,N,...",
        help="with --policy relational: generate --unlabelled-count problems of each size with the "
        "domain's generator (hybrid generate's domains; seeded by --seed, kept in --out's unlabelled/) "
        "for the Bellman term; bellman_weight is then 1 unless --option gives it",
    )
    p.add_argument(
        "--unlabelled-count",
        type=int,
        metavar="K",
        help="with --unlabelled-sizes: problems of each size (default 6)",
    )
    p.add_argument(
        "--validate",
        nargs="+",
        metavar="P.pddl|DIR",
        help="with --policy relational: problems on which the greedy policy is run every "
        "validation_every steps (--option; default 500) from validation_start of the steps (default "
        "0.5) and after the last; the snapshot that solves the most, then in the fewest steps, is "
        "kept. Never labelled or trained on: take other problems than the test's",
    )
    p.add_argument(
        "--option",
        action="append",
        default=[],
        dest="general_options",
        metavar="NAME=VALUE",
        help="with --policy relational: any field of the training options (GeneralOptions, "
        "docs/general.md), e.g. --option loss=l1 --option train_rounds=random; repeatable",
    )


def _sizes(text: str) -> list[int]:
    """--unlabelled-sizes' value: whole numbers separated by commas."""
    try:
        sizes = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not sizes separated by commas: {text!r} (e.g. 8,10,12)") from None
    if not sizes:
        raise argparse.ArgumentTypeError("give at least one size, e.g. 8,10,12")
    return sizes


def add_check_arguments(p) -> None:
    """``hybrid check``'s arguments for a general policy."""
    p.add_argument(
        "--problems",
        nargs="+",
        metavar="P.pddl|DIR",
        help="check a general policy (RUNDIR of --policy relational) greedily on these problems",
    )
    p.add_argument("--plans", metavar="OUTDIR", help="with --problems: write each solved problem's plan here")
    p.add_argument(
        "--optimal-limit",
        type=float,
        default=10.0,
        dest="optimal_limit",
        help="with --problems: seconds of hybrid's A* for each optimal length (default 10; 0: none)",
    )
    p.add_argument(
        "--satisficing-limit",
        type=float,
        default=30.0,
        dest="satisficing_limit",
        help="with --problems: seconds of Fast Downward's satisficing search where the optimum is "
        "not known (default 30; 0: none)",
    )

    p.add_argument(
        "--policy-check",
        type=int,
        default=0,
        dest="policy_check",
        metavar="N",
        help="with --problems: also run the greedy policy from N sampled states of each problem whose "
        "state space can be enumerated (the share reaching the goal, and optimally; default 0: off)",
    )


def is_room_agent(run: str | None) -> bool:
    """Whether ``run`` is a room agent's run folder (hybrid.general.rooms: its config says so)."""
    if run is None or not (Path(run) / "config.json").is_file():
        return False
    try:
        return "room_agent" in json.loads((Path(run) / "config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, TypeError):
        return False


ROOM_CHECK_STARTS = 30
"""hybrid check RUNDIR on a room agent: sampled start states per objective (--check-sample)"""


def room_check_command(args) -> int:
    """``hybrid check RUNDIR`` on a room agent: every objective of the domain it was trained on,
    greedily from the objective's initial state against A*, and the policy check from
    ``--check-sample`` sampled start states of each (hybrid.pipeline.check_room_agent). Exit 12
    when a goal is missed from an initial state, 15 when the policy check fails (``--require``)."""
    if args.problem or args.policy or args.objective or args.rollouts or args.problems:
        raise UsageError(
            "hybrid check RUNDIR on a room agent takes no PROBLEM, --policy, --objective, --rollouts or "
            "--problems: it checks the agent on its domain's objectives"
        )
    from hybrid.errors import PLAN_NOT_VALID
    from hybrid.general.rooms import RoomPolicy, objective_goals
    from hybrid.pipeline import check_room_agent

    policy = RoomPolicy.load(args.run, frozen=True)
    domain = policy.config.get("training", {}).get("domain")
    if domain is None:
        raise UsageError(
            f"{args.run}: this room agent's config names no domain whose objectives it was trained on",
            hint="hybrid check RUNDIR takes the agents of `hybrid run --general` and bench.bench_rooms' kitchen part",
        )
    starts = ROOM_CHECK_STARTS if args.check_sample is None else args.check_sample
    if starts < 0:
        raise UsageError(f"--check-sample must not be negative, got {starts}")
    # --require optimal: each rollout stops at its first step off the optimal operators (cheaper);
    # --require goal needs every rollout to its end
    optimal_only = args.require == "optimal"
    result = check_room_agent(
        policy, objective_goals(domain), starts, seed=args.seed, optimal_only=optimal_only
    )
    result = {"run": str(args.run), "domain": domain, "start_states_per_goal": starts, **result}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for row in result["goals"]:
            print(f"{row['goal']}: {_summary_line(row)}")
        print(f"solved from the initial state: {result['coverage']:.0%} of {len(result['goals'])} objectives")
    if result["coverage"] < 1.0:
        return PLAN_NOT_VALID
    share = "optimal" if args.require == "optimal" else "reaches_goal"
    checks = [row["policy_check"] for row in result["goals"] if row["policy_check"]]
    return POLICY_CHECK_FAILED if any(check[share] < 1.0 for check in checks) else 0


def refuse_general_run(run: str | None, command: str) -> None:
    """A general policy's run folder given where a DQN run is expected: say what to do instead."""
    if run is None or not (Path(run) / "config.json").is_file():
        return
    try:
        kind = json.loads((Path(run) / "config.json").read_text(encoding="utf-8")).get("kind")
    except (OSError, ValueError, AttributeError):
        return
    from hybrid.general.policy import ENSEMBLE_KIND

    if kind in ("relational", ENSEMBLE_KIND):
        raise UsageError(
            f"{run} holds a general policy (--policy relational), which hybrid {command} RUNDIR does not take",
            hint=f"check it on problems: hybrid check {run} --problems P.pddl ... | DIR",
        )


def _domain_file(name: str) -> Path:
    path = Path(name)
    if path.is_file():
        return path
    from hybrid.domains import find_domain

    return find_domain(name).domain_file


def named_options(given: list[str], options_class) -> dict:
    """``--option NAME=VALUE`` pairs as the fields of ``options_class`` (a dataclass) they name, each
    value read as its field's default is typed (int, float, bool or text), so that a field added
    to the options is on the command line without an edit here."""
    defaults = {f.name: f.default for f in fields(options_class)}
    out: dict = {}
    for pair in given:
        name, equals, text = pair.partition("=")
        name = name.strip().replace("-", "_")
        if not equals or not name:
            raise UsageError(f"--option {pair!r} is not NAME=VALUE", hint="e.g. --option loss=l1")
        if name not in defaults:
            raise UsageError(
                f"--option {name}: no such training option", hint=f"known: {', '.join(sorted(defaults))}"
            )
        kind = type(defaults[name])
        try:
            if kind is bool:
                if text.lower() not in BOOLEANS:
                    raise ValueError(text)
                out[name] = BOOLEANS[text.lower()]
            else:
                out[name] = kind(text)
        except ValueError:
            raise UsageError(
                f"--option {name}={text}: {name} takes {KINDS.get(kind, kind.__name__)}",
                hint=f"its default is {defaults[name]!r}",
            ) from None
    return out


KINDS = {bool: "true or false", int: "an integer", float: "a number", str: "text"}
BOOLEANS = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}


def train_command(args) -> int:
    if args.policy != "relational":
        raise UsageError("--problems trains a general policy", hint="add --policy relational")
    if not args.problems:
        raise UsageError(
            "--policy relational trains on a set of problems", hint="give --problems P.pddl ... or DIR"
        )
    if args.problem or args.objective or args.goal or args.resume:
        raise UsageError(
            "--policy relational takes DOMAIN and --problems, not a PROBLEM, --objective, --goal or --resume"
        )
    from hybrid.general.graphs import problem_paths

    options = {
        key: value
        for key, value in (
            ("steps", args.steps),
            ("layers", args.layers),
            ("width", args.width),
            ("learning_rate", args.learning_rate),
            ("batch_size", args.batch_size),
            ("curriculum", args.curriculum),
            ("readout", args.readout),
            ("q_weight", args.q_weight),
            ("edge_weight", args.edge_weight),
        )
        if value is not None
    }
    from hybrid.general.train import RECIPES, GeneralOptions, train_general

    for name, value in named_options(args.general_options, GeneralOptions).items():
        if name in options:
            raise UsageError(f"{name} is given twice", hint=f"drop --option {name}=... or its own flag")
        options[name] = value
    if args.recipe is not None:  # the recipe's values where no flag or --option gives one
        options = {**RECIPES[args.recipe], **options}
    GeneralOptions.from_options(options)  # refused before the problems are loaded
    domain, problems = _domain_file(args.domain), problem_paths(args.problems)
    out = Path(args.out) if args.out else None
    size = 1 if args.ensemble is None else args.ensemble
    if size < 1:
        raise UsageError(f"--ensemble must be at least 1, got {size}")
    seeds = [(args.seed or 0) + i for i in range(size)]
    progress, drawn_on = progress_display(args.json)
    members = []
    for i, seed in enumerate(seeds):
        if size > 1 and not args.json:
            print(f"member {i + 1} of {size}: seed {seed}", file=sys.stderr, flush=True)
        with drawn_on:
            members.append(
                train_general(
                    domain,
                    problems,
                    seed=seed,
                    budget_s=args.budget,
                    out=None if out is None else out / f"member-{i}" if size > 1 else out,
                    progress=progress,
                    unlabelled=problem_paths(args.unlabelled) if args.unlabelled else None,
                    unlabelled_sizes=args.unlabelled_sizes,
                    **({} if args.unlabelled_count is None else {"unlabelled_count": args.unlabelled_count}),
                    validation=problem_paths(args.validate) if args.validate else None,
                    **options,
                )
            )
        _warn_if_diverged(members[-1].config["training"])
    if size > 1:
        from hybrid.general.policy import PolicyEnsemble

        ensemble = PolicyEnsemble(members, {"seeds": seeds})
        if out is not None:
            ensemble.save(out, members_saved=True)
        data = {
            "domain": str(domain),
            "run_dir": None if out is None else str(out),
            "ensemble": size,
            "seeds": seeds,
            "members": [
                {"run_dir": None if out is None else str(out / f"member-{i}"), **member.config}
                for i, member in enumerate(members)
            ],
        }
    else:
        data = {"domain": str(domain), "run_dir": None if out is None else str(out), **members[0].config}
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    for member in members:
        training = member.config["training"]
        print(
            f"{member.vocabulary.domain}: a relational policy (seed {member.config['seed']}) trained on "
            f"{len(problems)} problems ({min(training['objects'])}-{max(training['objects'])} objects), "
            f"{training['labelled_states']:,} labelled states, {training['steps']:,} steps in "
            f"{training['cpu_s']:.1f} CPU s (stopped: {training['stopped']}; loss {training['final_loss']})"
        )
        if training.get("validations"):
            kept = next(v for v in training["validations"] if v["step"] == training["kept_step"])
            print(
                f"  validated {len(training['validations'])} times on {training['validation_problems']} "
                f"problems ({training['validation_cpu_s']:.1f} CPU s): kept the weights of step "
                f"{kept['step']:,}, {kept['solved']} of {training['validation_problems']} solved"
            )
    if size > 1:
        print(f"  an ensemble of {size}: their mean value chooses each step")
    if options:
        print("  options: " + ", ".join(f"{k} {v}" for k, v in sorted(options.items())))
    if out is not None:
        print(f"  run folder: {out}  (hybrid check {out} --problems DIR)")
    return 0


def _warn_if_diverged(training: dict) -> None:
    if training.get("diverged"):
        print(
            f"hybrid: warning: training diverged (loss {_loss_text(training['final_loss'])} over the "
            f"last 50 steps against {_loss_text(training['first_loss'])} over the first 50): the "
            "policy's values are not to be trusted; try another --seed, or --option learning_rate=0.0003",
            file=sys.stderr,
        )


def check_command(args) -> int:
    if args.run is None:
        raise UsageError(
            "hybrid check --problems needs RUNDIR, the run folder of `hybrid train --policy relational`"
        )
    if args.problem or args.policy or args.objective or args.rollouts:
        raise UsageError(
            "hybrid check RUNDIR --problems takes no PROBLEM, --policy, --objective or --rollouts"
        )
    from hybrid.general.evaluation import evaluate
    from hybrid.general.policy import DOMAIN, GeneralPolicy

    policy = GeneralPolicy.load(args.run)
    progress, drawn_on = progress_display(args.json)
    with drawn_on:
        result = evaluate(
            policy,
            Path(args.run) / DOMAIN,
            args.problems,
            plans_dir=Path(args.plans) if args.plans else None,
            optimal_limit_s=args.optimal_limit,
            satisficing_limit_s=args.satisficing_limit,
            policy_check_starts=args.policy_check,
            seed=args.seed,
            progress=progress,
        )
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for row in result["problems"]:
            print(f"{row['problem']}: {_summary_line(row)}")
        ratio, satisficing = result["mean_length_ratio"], result["mean_satisficing_ratio"]
        print(
            f"coverage {result['coverage']:.1%} of {len(result['problems'])}"
            + (f"; length {ratio:.3f}x the optimum on average" if ratio is not None else "")
            + (f"; {satisficing:.3f}x Fast Downward's satisficing plan" if satisficing is not None else "")
        )
    return 0 if result["coverage"] == 1.0 else POLICY_CHECK_FAILED


def _summary_line(row: dict) -> str:
    """One checked problem or goal in words: the greedy run's outcome, the reference length (the
    proven optimum, else Fast Downward's best known plan) and the policy check's shares."""
    if row["optimal_length"] is not None:
        reference = f"optimum {row['optimal_length']}"
    elif row.get("satisficing_length") is not None:
        reference = f"best known {row['satisficing_length']}"
    else:
        reference = "optimum unknown"
    outcome = f"solved in {row['length']}" if row["solved"] else f"failed ({row['stopped']})"
    check = row["policy_check"]
    shares = (
        f"; from {check['states']} sampled states {check['reaches_goal']:.0%} reach the goal, "
        f"{check['optimal']:.0%} optimally"
        if check
        else ""
    )
    return f"{outcome}; {reference}{shares}"


def _loss_text(loss: float | None) -> str:
    return "not finite" if loss is None else f"{loss:.3g}"
