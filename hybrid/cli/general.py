"""The general policy's commands: ``hybrid train DOMAIN --problems ... --policy relational --out RUNDIR``
and ``hybrid check RUNDIR --problems ...`` (docs/general.md).

The learner's parsers (:mod:`hybrid.cli.learn`) take these arguments through :func:`add_train_arguments`
and :func:`add_check_arguments` and hand the call here when ``--problems`` or ``--policy`` is given.
Heavy imports (torch) happen inside the commands.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hybrid.errors import POLICY_CHECK_FAILED, UsageError

POLICIES = ("factored", "relational")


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


def refuse_general_run(run: str | None, command: str) -> None:
    """A general policy's run folder given where a DQN run is expected: say what to do instead."""
    if run is None or not (Path(run) / "config.json").is_file():
        return
    try:
        kind = json.loads((Path(run) / "config.json").read_text(encoding="utf-8")).get("kind")
    except (OSError, ValueError, AttributeError):
        return
    if kind == "relational":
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
        )
        if value is not None
    }
    domain, problems = _domain_file(args.domain), problem_paths(args.problems)
    from hybrid.general.train import GeneralOptions, train_general

    GeneralOptions.from_options(options)  # refused before the problems are loaded
    out = Path(args.out) if args.out else None
    policy = train_general(
        domain,
        problems,
        seed=args.seed or 0,
        budget_s=args.budget,
        out=out,
        progress=not args.json and sys.stderr.isatty(),
        **options,
    )
    data = {"domain": str(domain), "run_dir": None if out is None else str(out), **policy.config}
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        training = data["training"]
        print(
            f"{policy.vocabulary.domain}: a relational policy trained on {len(problems)} problems "
            f"({min(training['objects'])}-{max(training['objects'])} objects), {training['labelled_states']:,} "
            f"labelled states, {training['steps']:,} steps in {training['cpu_s']:.1f} CPU s "
            f"(stopped: {training['stopped']}; loss {training['final_loss']})"
        )
        if out is not None:
            print(f"  run folder: {out}  (hybrid check {out} --problems DIR)")
    return 0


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
    result = evaluate(
        policy,
        Path(args.run) / DOMAIN,
        args.problems,
        plans_dir=Path(args.plans) if args.plans else None,
        optimal_limit_s=args.optimal_limit,
        satisficing_limit_s=args.satisficing_limit,
        policy_check_starts=args.policy_check,
        seed=args.seed,
        progress=not args.json and sys.stderr.isatty(),
    )
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for row in result["problems"]:
            reference = (
                f"optimum {row['optimal_length']}"
                if row["optimal_length"] is not None
                else f"best known {row['satisficing_length']}"
                if row["satisficing_length"] is not None
                else "optimum unknown"
            )
            outcome = f"solved in {row['length']}" if row["solved"] else f"failed ({row['stopped']})"
            check = row["policy_check"]
            shares = (
                f"; from {check['states']} sampled states {check['reaches_goal']:.0%} reach the goal, "
                f"{check['optimal']:.0%} optimally"
                if check
                else ""
            )
            print(f"{row['problem']}: {outcome}; {reference}{shares}")
        ratio, satisficing = result["mean_length_ratio"], result["mean_satisficing_ratio"]
        print(
            f"coverage {result['coverage']:.1%} of {len(result['problems'])}"
            + (f"; length {ratio:.3f}x the optimum on average" if ratio is not None else "")
            + (f"; {satisficing:.3f}x Fast Downward's satisficing plan" if satisficing is not None else "")
        )
    return 0 if result["coverage"] == 1.0 else POLICY_CHECK_FAILED
