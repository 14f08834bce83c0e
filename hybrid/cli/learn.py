"""The learner's commands: ``hybrid train``, ``hybrid check RUNDIR`` and ``hybrid act RUNDIR``.

:func:`add_commands` adds them to the ``hybrid`` parser (:mod:`hybrid.cli` calls it); each command
prints text or, with ``--json``, one JSON object.
"""

from __future__ import annotations

import json
import sys
from dataclasses import fields, replace
from pathlib import Path

from hybrid.cli.general import (
    add_check_arguments,
    add_train_arguments,
    is_room_agent,
    refuse_general_run,
    room_check_command,
)
from hybrid.cli.progress import progress_display
from hybrid.errors import INTERRUPTED, PLAN_NOT_VALID, POLICY_CHECK_FAILED, UsageError
from hybrid.learn.config import DEFAULT_PRESET, PRESETS, TrainConfig
from hybrid.text import abridge, count


def _check_sample_argument(p, default: str) -> None:
    p.add_argument(
        "--check-sample",
        type=int,
        dest="check_sample",
        help="on a task too large to enumerate, the policy check plans from this many sampled "
        f"states (default {default})",
    )


def _default_text(name: str, fmt: str = "") -> str:
    """'default V' for a TrainConfig field under the default preset, with the paper preset's value
    where it differs."""
    ours, paper = getattr(TrainConfig.preset(), name), getattr(TrainConfig(), name)
    text = f"default {ours:{fmt}}"
    return text if ours == paper else f"{text}; --preset paper: {paper:{fmt}}"


def _config_arguments(p) -> None:
    defaults = TrainConfig()
    p.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default=DEFAULT_PRESET,
        help="the options the flags below change: hybrid (the default: hybrid's best options, DQfD's "
        "demonstrations, starts anywhere, choices among the applicable operators, stop when the policy "
        "check finds the policy optimal from "
        f"{defaults.policy_target * 100:.0f}%% of the states, cap {TrainConfig.preset().iterations:,}) or paper "
        "(the paper's best configuration exactly: stop at the first optimal test episode, cap "
        f"{defaults.iterations:,}); docs/learning.md, Defaults",
    )
    flags = {
        "reward",
        "estimate",
        "source",
        "net",
        "memory",
        "observation",
        "groups",
        "mask",
        "stop",
        "starts",
        "heads",
    }
    for f in fields(TrainConfig):
        if f.name in flags:
            p.add_argument(
                f"--{f.name}",
                choices=f.metadata["choices"],
                default=None,
                help=_default_text(f.name),
            )
    p.add_argument("--double", action="store_true", default=None, help="Double DQN")
    p.add_argument("--width", type=int, help=f"hidden units per layer (default {defaults.width})")
    p.add_argument("--seed", type=int, help="default 0")
    p.add_argument("--iterations", type=int, help=f"iteration cap ({_default_text('iterations', ',')})")
    p.add_argument("--epsilon", type=float, help=f"default {defaults.epsilon}")
    p.add_argument(
        "--demonstrations",
        type=int,
        help="put this many of the planner's optimal plans into the replay memory first "
        f"({_default_text('demonstrations')})",
    )
    p.add_argument(
        "--demo-batch",
        type=int,
        dest="demo_batch",
        help="keep the demonstrations apart too and add this many of them to every update "
        f"({_default_text('demo_batch')})",
    )
    p.add_argument(
        "--margin",
        type=float,
        help="weight of DQfD's large-margin loss on those demonstrated transitions, 0: off "
        f"({_default_text('margin')})",
    )
    p.add_argument(
        "--epsilon-start",
        type=float,
        dest="epsilon_start",
        help="decay epsilon linearly from this value over --epsilon-decay iterations (default: constant)",
    )
    p.add_argument(
        "--epsilon-decay",
        type=int,
        dest="epsilon_decay",
        help=f"iterations of that decay (default {defaults.epsilon_decay:,})",
    )
    p.add_argument(
        "--learning-rate", type=float, dest="learning_rate", help=f"default {defaults.learning_rate}"
    )


def _config_from(args, base: dict | None = None) -> TrainConfig:
    data = dict(base or {})
    for f in fields(TrainConfig):
        value = getattr(args, f.name, None)
        if value is not None:
            data[f.name] = value
    return TrainConfig.from_dict(data)


def stop_rule_text(config: TrainConfig) -> str:
    """The run's stop rule and cap in words, for the line ``hybrid train`` prints before it starts."""
    rule = {
        "first-optimal": "the first test episode whose plan is optimal",
        "first-success": "the first test episode that reaches the goal",
        "optimal-policy": f"the first optimal test episode after which the policy check finds the greedy "
        f"policy optimal from {config.policy_target:.0%} of the reachable states (a sample of "
        f"{config.check_sample:,} on a task of more than 20,000)",
        "none": "none, it runs to the cap",
    }[config.stop]
    return f"stop rule: {rule}; cap {config.iterations:,} iterations"


def _summary(task, result, verdict, policy, preset: str | None = None) -> dict:
    return {
        "task": task.name,
        "preset": preset,
        "success": result.success,
        "first_success_iteration": result.first_success_iteration,
        "first_optimal_iteration": result.first_optimal_iteration,
        "optimal": result.optimal,
        "optimal_length": result.optimal_length,
        "plan": result.plan,
        "verdict": verdict,
        "policy_check": policy,
        "iterations": result.iterations,
        "episodes": result.episodes,
        "seconds": round(result.seconds, 3),
        "stopped": result.stopped,
        "config": result.config,
        "run_dir": result.run_dir,
    }


def _judge(task, result, run_dir: Path | None, progress: bool = False):
    """The comparator's verdict on the learned plan and the policy check, written into the run."""
    from hybrid.compare import compare
    from hybrid.learn.check import check_policy
    from hybrid.plans import format_plan

    steps = result.last_episode.plan_steps(task)
    verdict = compare(task, steps)
    policy = check_policy(
        task,
        result.agent,
        max_steps=result.env.max_steps,
        sample=result.config["check_sample"],
        seed=result.config["seed"],  # the sample hybrid check RUNDIR takes
        progress=progress,
    )
    if run_dir is not None:
        applied = [step.operator for step in steps if step.operator is not None]
        (run_dir / "plan.txt").write_text(format_plan(task, applied), encoding="utf-8")
        (run_dir / "verdict.json").write_text(
            json.dumps(verdict.to_dict(), indent=2) + "\n", encoding="utf-8"
        )
        (run_dir / "check.json").write_text(json.dumps(policy.to_dict(), indent=2) + "\n", encoding="utf-8")
    return verdict, policy


def _verdict_words(verdict: dict) -> str:
    if verdict["optimal"]:
        return "optimal"
    if verdict["reaches_goal"]:
        return "reaches the goal, not optimal"
    return "valid, misses the goal" if verdict["valid"] else "invalid"


def policy_share_text(policy: dict | None) -> str:
    """The policy check in one phrase: 'optimal from 95.8% of 118 reachable states (96.6% reach the
    goal)'; every summary prints it beside the plan."""
    if not policy or not policy.get("states"):
        return "no policy check (no state to check from)"
    kind = "sampled" if policy["sampled"] else "reachable"
    excess = (
        f", {policy['mean_excess']:.2f} extra steps on average"
        if policy.get("mean_excess") is not None
        else ""
    )
    return (
        f"optimal from {policy['optimal']:.1%} of {policy['states']:,} {kind} states "
        f"({policy['reaches_goal']:.1%} reach the goal{excess})"
    )


def typed_name(task, args) -> str:
    """The task by the names the user typed (DOMAIN/PROBLEM as ``hybrid domains`` lists them), which
    may differ from the PDDL's own (pddlgym's problem files mostly carry one name, the domain's);
    the task's own name for an objective or a goal of one's own."""
    if not args.problem or args.objective or args.goal:
        return task.name
    from hybrid.domains import listed_name, resolve

    return listed_name(*resolve(args.domain, args.problem))


def run_name(run_dir: str | Path, pddl_name: str) -> str:
    """A run folder's task by the names ``hybrid domains`` lists (from its config's files), its
    PDDL's own names beside them where they differ (:func:`with_pddl_name`)."""
    from hybrid.domains import listed_name
    from hybrid.learn.runs import read_json

    source = read_json(Path(run_dir) / "config.json", "its config").get("source") or {}
    if not source.get("domain") or not source.get("problem"):
        return pddl_name
    return with_pddl_name(listed_name(source["domain"], source["problem"]), pddl_name)


def with_pddl_name(name: str, pddl_name: str) -> str:
    """``name`` (as the user typed it), with the PDDL's own ``pddl_name`` beside it if it differs."""
    return name if name == pddl_name else f"{name} (in its PDDL: {pddl_name})"


def _print_story(task, data: dict, name: str | None = None) -> None:
    """The training summary; ``name``: the task as the user named it (default its own name)."""
    name = name or task.name
    config = data["config"]
    preset = f"{data['preset']} preset: " if data.get("preset") else ""
    demos = (
        f", {config['demonstrations']} demonstrations"
        + (
            f" ({config['demo_batch']} kept in every update, margin {config['margin']:g})"
            if config["demo_batch"]
            else ""
        )
        if config["demonstrations"]
        else ""
    )
    print(
        f"{with_pddl_name(name, task.name)}: {preset}{config['reward'].upper()} reward, {config['estimate']} estimate, "
        f"{config['memory'].upper()}, {config['net'].upper()}, {config['source']} network{demos}, "
        f"starts {config['starts']}, mask {config['mask']}, seed {config['seed']}"
    )
    first = data["first_success_iteration"]
    first_opt = data["first_optimal_iteration"]
    print(
        f"  trained {data['iterations']:,} iterations ({data['episodes']} episodes) in {data['seconds']:.1f} s; "
        f"stopped: {data['stopped']}"
    )
    print(
        f"  first test episode at the goal: {'iteration ' + format(first, ',') if first is not None else 'never'}; "
        f"first optimal: {'iteration ' + format(first_opt, ',') if first_opt is not None else 'never'}"
    )
    print(
        f"  learned plan from the initial state: {count(len(data['plan']), 'step')}, "
        f"{_verdict_words(data['verdict'])} (the optimum of {name} is {data['optimal_length']})"
    )
    print(f"  the policy: {policy_share_text(data['policy_check'])}")
    for item in abridge(list(enumerate(data["plan"], 1))):  # a long plan's ends; --json: all of it
        print(f"    {item[0]:3d} {item[1]}" if isinstance(item, tuple) else f"        {item}")
    if data["run_dir"]:
        print(
            f"  run folder: {data['run_dir']}  (hybrid check {data['run_dir']}; hybrid act {data['run_dir']})"
        )


DEMO_PROBLEM = "boil-water-paper"
DEMO_ITERATIONS = 20_000


def demo_learning(progress: bool, iterations: int = DEMO_ITERATIONS) -> tuple[dict, object]:
    """The main job's learning part: ``hybrid train``'s default (the hybrid preset, seed 0) on
    boiling water at the paper's size, with a cap of ``iterations``, judged and checked."""
    from hybrid.domains import resolve
    from hybrid.learn.dqn import train
    from hybrid.model import load_task

    task = load_task(*resolve("kitchen", DEMO_PROBLEM))
    result = train(task, TrainConfig.preset(DEFAULT_PRESET, iterations=iterations), progress=progress)
    verdict, policy = _judge(task, result, None, progress)
    return _summary(task, result, verdict.to_dict(), policy.to_dict(), DEFAULT_PRESET), task


def print_demo_learning(task, data: dict) -> None:
    _print_story(task, data)


def _task_flags(args) -> str:
    """--objective / --goal as the user gave them, for a command to repeat."""
    if args.objective:
        return f" --objective {args.objective}"
    if args.goal:
        return " --goal " + " ".join(f"'{atom}'" for atom in args.goal)
    return ""


REFERENCE_LIMIT_S = 300.0


def planned_references(task, seconds: float, name: str, quiet: bool):
    """The task's reference for ``hybrid train``: hybrid's A* within ``seconds``, announced on
    stderr (unless ``quiet``), so that a task beyond the planner is refused at once with what to do
    instead of training for minutes towards nothing (the demonstrations, the stop rule and the
    verdict all read the optimal plan). Raises UnsolvableError or SearchLimitError."""
    from hybrid.errors import SearchLimitError, UnsolvableError
    from hybrid.learn.reference import References
    from hybrid.planning.planner import Limits, Status
    from hybrid.registry import plan

    if seconds <= 0:
        raise UsageError(f"--reference-limit must be a positive number of seconds, not {seconds:g}")
    if not quiet:
        print(
            f"planning the reference: hybrid's A* (LM-cut), at most {seconds:g} s ...",
            file=sys.stderr,
            flush=True,
        )
    result = plan(task, "astar", Limits(seconds=seconds))
    if result.status is Status.UNSOLVABLE:
        raise UnsolvableError(
            f"{name}: the planner proved that no plan reaches the goal, so there is nothing to train towards",
            hint="check the goal: `hybrid plan` on the same task says the same; --goal replaces it",
        )
    if result.plan is None:
        searched = f" ({result.expanded:,} states expanded)" if result.expanded is not None else ""
        raise SearchLimitError(
            f"{name}: hybrid's A* found no optimal plan within {seconds:g} s{searched}; "
            "hybrid train judges every run against that plan (stop rule, demonstrations, verdict), "
            "so nothing was trained",
            hint="raise --reference-limit SECONDS, train on a smaller problem, or learn one policy for the "
            "domain from small problems (hybrid generate; hybrid train DOMAIN --problems DIR --policy relational)",
        )
    if not quiet:
        print(
            f"reference: an optimal plan of {count(len(result.plan), 'step')} ({result.seconds:.1f} s)",
            file=sys.stderr,
            flush=True,
        )
    return References(task, (list(result.plan), len(result.plan)))


def cmd_train(args) -> int:
    from hybrid.objectives import task_named

    if args.problems or args.policy == "relational":  # one general policy for a domain
        from hybrid.cli.general import train_command

        return train_command(args)
    given = [
        flag
        for flag, value in (
            ("--unlabelled", args.unlabelled),
            ("--unlabelled-sizes", args.unlabelled_sizes),
            ("--validate", args.validate),
            ("--recipe", args.recipe),
            ("--ensemble", args.ensemble),
            ("--option", args.general_options),
        )
        if value
    ]
    if given:
        raise UsageError(
            f"{' and '.join(given)} set a general policy's training; this run trains a DQN on one problem",
            hint="add --policy relational (and --problems P.pddl ... or DIR) to train a general policy",
        )
    base, preset = dict(PRESETS[args.preset]), args.preset
    if args.resume:
        if not args.out:
            raise UsageError("--resume needs --out, the run folder to continue")
        from hybrid.learn.runs import read_json

        saved = read_json(Path(args.out) / "config.json", "its config")
        base, preset = saved["config"], None  # the run's own options, whichever preset they came from
    config = _config_from(args, base)  # the options are checked before torch is imported (seconds)
    task, _ = task_named(args.domain, args.problem, args.objective, args.goal)
    progress, drawn_on = progress_display(args.json)
    if not args.json:
        where = f"the {preset} preset" if preset else f"the run in {args.out}"
        print(
            f"hybrid train: {with_pddl_name(typed_name(task, args), task.name)}, {where}; {stop_rule_text(config)}",
            file=sys.stderr,
            flush=True,
        )
    from hybrid.learn.dqn import train

    references = None  # a resumed run's engine has its own, in the checkpoint
    if not args.resume:
        name = with_pddl_name(typed_name(task, args), task.name)
        references = planned_references(task, args.reference_limit, name, quiet=args.json)
    with drawn_on:
        result = train(
            task, config, out=args.out, resume=args.resume, progress=progress, references=references
        )
    if result.stopped == "interrupted":
        where = f" --out {args.out} --resume" if args.out else " --out DIR (to keep a run that can go on)"
        print(
            f"hybrid: interrupted at iteration {result.iterations:,}; what was logged is kept. "
            f"Continue with: hybrid train {args.domain} {args.problem or ''}{_task_flags(args)}{where}",
            file=sys.stderr,
        )
        return INTERRUPTED
    with drawn_on:
        verdict, policy = _judge(task, result, Path(args.out) if args.out else None, progress)
    data = _summary(task, result, verdict.to_dict(), policy.to_dict(), preset)
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        _print_story(task, data, typed_name(task, args))
    return 0 if result.success else PLAN_NOT_VALID


def _at_least_one(args, *names: str) -> None:
    """Refuse a count below 1 before any heavy import (torch takes seconds to load)."""
    for name in names:
        value = getattr(args, name, None)
        if value is not None and value < 1:
            flag = "--" + name.replace("_", "-")
            raise UsageError(f"{flag} must be at least 1, got {value}")


def cmd_check(args) -> int:
    _at_least_one(args, "check_sample", "rollouts", "max_steps")
    from hybrid.compare import compare
    from hybrid.learn.check import check_policy
    from hybrid.learn.dqn import greedy_episode, load_run

    if args.problems:  # hybrid check RUNDIR --problems ...: a general policy on many problems
        from hybrid.cli.general import check_command

        return check_command(args)
    if is_room_agent(args.run):  # hybrid check RUNDIR of a room agent: its domain's objectives
        return room_check_command(args)
    refuse_general_run(args.run, "check")
    if args.policy is not None:  # hybrid check --policy FILE DOMAIN PROBLEM: hybrid.validate
        from hybrid.validate import check_command

        return check_command(args, run_loader=lambda folder: load_run(folder)[0::2])  # (task, agent)
    if args.run is None or args.problem or args.objective or args.rollouts:
        raise UsageError(
            "hybrid check takes RUNDIR, or --policy FILE DOMAIN PROBLEM", hint="see `hybrid check --help`"
        )
    task, config, agent, env = load_run(args.run)
    if args.check_sample is not None:
        config = replace(config, check_sample=args.check_sample)  # checked as TrainConfig checks it
    episode = greedy_episode(env, agent)
    verdict = compare(task, episode.plan_steps(task))
    policy = check_policy(
        task,
        agent,
        max_steps=config.max_episode_steps,
        seed=config.seed,
        sample=config.check_sample,
        progress=not args.json and sys.stderr.isatty(),
    )
    data = {
        "task": task.name,
        "plan": episode.actions,
        "verdict": verdict.to_dict(),
        "policy_check": policy.to_dict(),
    }
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        from hybrid.compare import render

        print(f"{run_name(args.run, task.name)}: the learned policy from {args.run}")
        print(render(verdict))
        print(
            f"policy check over {policy.states:,} {'sampled' if policy.sampled else 'reachable'} states: "
            f"{policy.reaches_goal:.1%} reach the goal, {policy.optimal:.1%} optimally"
            + (f", {policy.mean_excess:.2f} extra steps on average" if policy.mean_excess is not None else "")
        )
    if not verdict.reaches_goal:
        return PLAN_NOT_VALID
    passed = policy.optimal == 1.0 if args.require == "optimal" else policy.reaches_goal == 1.0
    return 0 if passed else POLICY_CHECK_FAILED


def cmd_act(args) -> int:
    refuse_general_run(args.run, "act")
    _at_least_one(args, "steps")

    from hybrid.env import INVALID_ACTIONS
    from hybrid.learn.dqn import load_run

    task, config, agent, env = load_run(args.run)
    observation, info = env.reset()
    rows = []
    for step in range(1, (args.steps or config.max_episode_steps) + 1):
        encoded = agent.encoder(observation)
        q = agent.q_one(encoded)
        action = agent.act(encoded, info["operator_mask"], None, 0.0)
        # each Q beside the group it belongs to and the value chosen there (one operator's, for a
        # network with a Q per ground operator)
        by_group = [
            {"group": group, "value": value, "q": round(q_value, 4)}
            for group, value, q_value in agent.chooser.chosen_values(q, action)
        ]
        chosen_q = [row["q"] for row in by_group]
        state = task.describe(env.state)
        observation, reward, terminated, truncated, info = env.step(action)
        rows.append(
            {
                "step": step,
                "state": state,
                "action": env.groups.describe(action),
                "q": chosen_q,
                "q_by_group": by_group,
                "reward": round(reward, 4),
                "invalid": INVALID_ACTIONS[info["invalid_action"]] if info["invalid_action"] else None,
            }
        )
        if terminated or truncated or info["invalid_action"]:
            break
    success = bool(rows) and info["is_success"]
    if args.json:
        print(json.dumps({"task": task.name, "steps": rows, "success": success}, indent=2))
    else:
        for row in abridge(rows):  # a long episode: its first and last steps (--json: every step)
            if isinstance(row, str):
                print(f"    {row.replace('more', 'more steps')}")
                continue
            flag = f"  [{row['invalid']}: the greedy policy is stuck here]" if row["invalid"] else ""
            q = "  ".join(f"{g['group']}={g['value']} {g['q']:.4f}" for g in row["q_by_group"])
            print(f"{row['step']:3d} {' '.join(row['state'])}")
            print(f"    -> {row['action']}  {q}  reward {row['reward']:+.2f}{flag}")
        print("reached the goal" if success else "did not reach the goal")
    return 0 if success else PLAN_NOT_VALID


def add_commands(add, task_arguments) -> None:
    """Add train, check and act through the parser's ``add(name, func, help)``."""
    p = add(
        "train",
        cmd_train,
        "train the paper's factored DQN on a task (hybrid's best options; --preset paper: the paper's); "
        "judge its plan and policy",
    )
    task_arguments(p)
    _config_arguments(p)
    p.add_argument("--out", help="the run folder (config, metrics, checkpoint, plan, verdict)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument(
        "--reference-limit",
        type=float,
        default=REFERENCE_LIMIT_S,
        metavar="SECONDS",
        help="the optimal plan every run is judged against (its stop rule, demonstrations and verdict) is "
        f"planned first, by hybrid's A* within this many seconds (default {REFERENCE_LIMIT_S:g}, as `hybrid plan`'s); "
        "a task beyond it is refused with exit code 11 before any training",
    )
    _check_sample_argument(p, f"{TrainConfig.preset().check_sample:,}")
    add_train_arguments(p)  # --problems, --policy relational: a general policy (hybrid.cli.general)

    p = add(
        "check", cmd_check, "the policy check of a trained run: every reachable state against the optimum"
    )
    p.add_argument(
        "run", nargs="?", metavar="RUNDIR | DOMAIN", help="a run folder written by `hybrid train --out`"
    )
    p.add_argument(
        "problem", nargs="?", metavar="PROBLEM", help="with --policy: the problem (or --objective)"
    )
    p.add_argument(
        "--policy",
        metavar="FILE",
        help="check this policy on DOMAIN PROBLEM instead (see docs/validate.md): "
        "an SB3 .zip, a TorchScript file, a plan file or a run folder",
    )
    p.add_argument("--objective", help="with --policy: an objective from the domain's objectives.toml")
    p.add_argument(
        "--rollouts", type=int, help="with --policy: roll a stochastic policy out N times per state"
    )
    p.add_argument(
        "--seed", type=int, default=0, help="with --policy: the seed of the rollouts and the sample"
    )
    p.add_argument(
        "--max-steps", type=int, default=500, dest="max_steps", help="with --policy: steps per rollout"
    )
    _check_sample_argument(p, "the run's; with --policy 1,000")
    p.add_argument(
        "--require",
        choices=("goal", "optimal"),
        default="goal",
        help="what the exit code asks of every checked state: the policy reaches the goal (default), or "
        "does so optimally; 12 when the plan from the initial state misses the goal, 15 when the check fails",
    )
    add_check_arguments(p)  # --problems, --plans: a general policy on many problems (hybrid.cli.general)

    p = add("act", cmd_act, "replay a trained run's greedy policy state by state, with its Q values")
    p.add_argument("run", help="a run folder written by `hybrid train --out`")
    p.add_argument("--steps", type=int, help="at most this many steps (default: the episode cap)")
