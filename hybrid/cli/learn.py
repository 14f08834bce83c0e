"""The learner's commands: ``hybrid train``, ``hybrid check RUNDIR`` and ``hybrid act RUNDIR``.

:func:`add_commands` adds them to the ``hybrid`` parser (:mod:`hybrid.cli` calls it); each command
prints text or, with ``--json``, one JSON object.
"""

from __future__ import annotations

import json
import sys
from dataclasses import fields, replace
from pathlib import Path

from hybrid.cli.general import add_check_arguments, add_train_arguments
from hybrid.errors import INTERRUPTED, PLAN_NOT_VALID, POLICY_CHECK_FAILED, UsageError
from hybrid.learn.config import TrainConfig
from hybrid.text import abridge, count


def _check_sample_argument(p, default: str) -> None:
    p.add_argument(
        "--check-sample",
        type=int,
        dest="check_sample",
        help="on a task too large to enumerate, the policy check plans from this many sampled "
        f"states (default {default})",
    )


def _config_arguments(p) -> None:
    defaults = TrainConfig()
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
                help=f"default: {getattr(defaults, f.name)}",
            )
    p.add_argument("--double", action="store_true", default=None, help="Double DQN")
    p.add_argument("--width", type=int, help=f"hidden units per layer (default {defaults.width})")
    p.add_argument("--seed", type=int, help="default 0")
    p.add_argument("--iterations", type=int, help=f"iteration cap (default {defaults.iterations:,})")
    p.add_argument("--epsilon", type=float, help=f"default {defaults.epsilon}")
    p.add_argument(
        "--demonstrations",
        type=int,
        help="put this many of the planner's optimal plans into the replay memory first (default 0)",
    )
    p.add_argument(
        "--demo-batch",
        type=int,
        dest="demo_batch",
        help="keep the demonstrations apart too and add this many of them to every update (default 0)",
    )
    p.add_argument(
        "--margin",
        type=float,
        help="weight of DQfD's large-margin loss on those demonstrated transitions (default 0: off)",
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


def _summary(task, result, verdict, policy) -> dict:
    return {
        "task": task.name,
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


def _print_story(task, data: dict) -> None:
    print(
        f"{task.name}: {data['config']['reward'].upper()} reward, {data['config']['estimate']} estimate, "
        f"{data['config']['memory'].upper()}, {data['config']['net'].upper()}, {data['config']['source']} network, "
        f"seed {data['config']['seed']}"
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
    print(f"  learned plan ({count(len(data['plan']), 'step')}; the optimum is {data['optimal_length']}):")
    for item in abridge(list(enumerate(data["plan"], 1))):  # a long plan's ends; --json: all of it
        print(f"    {item[0]:3d} {item[1]}" if isinstance(item, tuple) else f"        {item}")
    verdict = data["verdict"]
    words = (
        "optimal"
        if verdict["optimal"]
        else "reaches the goal, not optimal"
        if verdict["reaches_goal"]
        else "valid, misses the goal"
        if verdict["valid"]
        else "invalid"
    )
    print(f"  comparator: {words}")
    policy = data["policy_check"]
    if policy["states"]:
        print(
            f"  policy check over {policy['states']:,} {'sampled' if policy['sampled'] else 'reachable'} states: "
            f"{policy['reaches_goal']:.1%} reach the goal, {policy['optimal']:.1%} optimally"
            + (
                f", {policy['mean_excess']:.2f} extra steps on average"
                if policy["mean_excess"] is not None
                else ""
            )
        )
    if data["run_dir"]:
        print(
            f"  run folder: {data['run_dir']}  (hybrid check {data['run_dir']}; hybrid act {data['run_dir']})"
        )


DEMO_PROBLEM = "boil-water-paper"
DEMO_ITERATIONS = 20_000


def demo_learning(progress: bool, iterations: int = DEMO_ITERATIONS) -> tuple[dict, object]:
    """The main job's learning part: the paper's best configuration trained on boiling water at the
    paper's size (seed 0) until its first greedy test episode reaches the goal, judged and checked."""
    from hybrid.domains import resolve
    from hybrid.learn.dqn import train
    from hybrid.model import load_task

    task = load_task(*resolve("kitchen", DEMO_PROBLEM))
    result = train(task, TrainConfig(iterations=iterations, stop="first-success"), progress=progress)
    verdict, policy = _judge(task, result, None)
    return _summary(task, result, verdict.to_dict(), policy.to_dict()), task


def print_demo_learning(task, data: dict) -> None:
    _print_story(task, data)


def _task_flags(args) -> str:
    """--objective / --goal as the user gave them, for a command to repeat."""
    if args.objective:
        return f" --objective {args.objective}"
    if args.goal:
        return " --goal " + " ".join(f"'{atom}'" for atom in args.goal)
    return ""


def cmd_train(args) -> int:
    from hybrid.objectives import task_named

    if args.problems or args.policy == "relational":  # one general policy for a domain
        from hybrid.cli.general import train_command

        return train_command(args)
    base = None
    if args.resume:
        if not args.out:
            raise UsageError("--resume needs --out, the run folder to continue")
        from hybrid.learn.runs import read_json

        saved = read_json(Path(args.out) / "config.json", "its config")
        base = saved["config"]
    config = _config_from(args, base)  # the options are checked before torch is imported (seconds)
    task, _ = task_named(args.domain, args.problem, args.objective, args.goal)
    from hybrid.learn.dqn import train

    result = train(
        task, config, out=args.out, resume=args.resume, progress=not args.json and sys.stderr.isatty()
    )
    if result.stopped == "interrupted":
        where = f" --out {args.out} --resume" if args.out else " --out DIR (to keep a run that can go on)"
        print(
            f"hybrid: interrupted at iteration {result.iterations:,}; what was logged is kept. "
            f"Continue with: hybrid train {args.domain} {args.problem or ''}{_task_flags(args)}{where}",
            file=sys.stderr,
        )
        return INTERRUPTED
    verdict, policy = _judge(
        task,
        result,
        Path(args.out) if args.out else None,
        not args.json and sys.stderr.isatty(),
    )
    data = _summary(task, result, verdict.to_dict(), policy.to_dict())
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        _print_story(task, data)
    return 0 if result.success else PLAN_NOT_VALID


def cmd_check(args) -> int:
    from hybrid.compare import compare
    from hybrid.learn.check import check_policy
    from hybrid.learn.dqn import greedy_episode, load_run

    if args.problems:  # hybrid check RUNDIR --problems ...: a general policy on many problems
        from hybrid.cli.general import check_command

        return check_command(args)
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

        print(f"{task.name}: the learned policy from {args.run}")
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
    import numpy as np

    from hybrid.env import INVALID_ACTIONS
    from hybrid.learn.dqn import load_run

    task, config, agent, env = load_run(args.run)
    observation, info = env.reset()
    rows = []
    for step in range(1, (args.steps or config.max_episode_steps) + 1):
        encoded = agent.encoder(observation)
        q = agent.q_one(encoded)
        action = agent.act(encoded, info["operator_mask"], None, 0.0)
        used = agent.chooser.used(action)
        chosen_q = [
            round(float(q[agent.chooser.slice_of(g, int(action[0]))][action[g]]), 4)
            for g in range(len(action))
            if used[g]
        ]
        names, vocabulary = env.groups.names, env.groups.vocabulary
        by_group = [  # each Q beside the group it belongs to and the value chosen there
            {
                "group": names[g],
                "value": vocabulary[g][action[g]] if 0 <= action[g] < len(vocabulary[g]) else None,
                "q": value,
            }
            for g, value in zip(np.flatnonzero(used), chosen_q, strict=True)
        ]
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
    p = add("train", cmd_train, "train the paper's factored DQN on a task; judge its plan and policy")
    task_arguments(p)
    _config_arguments(p)
    p.add_argument("--out", help="the run folder (config, metrics, checkpoint, plan, verdict)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    _check_sample_argument(p, f"{TrainConfig().check_sample:,}")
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
