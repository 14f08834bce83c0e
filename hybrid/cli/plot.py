"""``hybrid plot``: a run folder's curves, or a policy check's state graph, as a PNG or SVG file.

``hybrid plot RUNDIR`` draws what ``hybrid train --out`` logged (:func:`hybrid.plot.run_figure`);
``hybrid plot --check CHECK.json [DOMAIN [PROBLEM]]`` the state graph coloured by what the policy
does from each state (:func:`hybrid.plot.check_figure`), the task named by the check file unless
DOMAIN PROBLEM are given; ``--check RUNDIR`` checks a run's greedy policy first (as ``hybrid check
--policy RUNDIR`` does). The figure goes to ``--out`` (default: ``RUNDIR/curves.png``,
``RUNDIR/check.png``, or the check file's name with the format's suffix); ``--json`` says what
was written.
"""

from __future__ import annotations

import json
from pathlib import Path

from hybrid.errors import HybridError, InputFileError, UsageError


def _check_task(args, check: dict):
    from hybrid.objectives import task_named

    if args.target is not None:
        task, _ = task_named(args.target, args.problem, args.objective)
        return task
    name = check["task"]
    domain, _, problem = name.partition("/")
    try:
        task, _ = task_named(domain, problem or None)
    except HybridError:
        raise InputFileError(
            f"the check's task {name!r} is not a domain and problem under domains/",
            hint="name its files: hybrid plot --check CHECK.json DOMAIN PROBLEM",
        ) from None
    return task


def _check_run(args):
    """The policy check of the run folder ``--check RUNDIR``, as `hybrid check --policy RUNDIR
    DOMAIN PROBLEM` gives it (every reachable state, greedy), on the run's own task."""
    from hybrid.learn.dqn import load_run
    from hybrid.validate import check_policy, load_policy

    if args.target is not None or args.objective:
        raise UsageError(
            "--check RUNDIR checks the run on its own task: give no DOMAIN, PROBLEM or --objective",
            hint="hybrid plot --check RUNDIR",
        )
    task = load_run(args.check)[0]
    policy = load_policy(args.check, task, run_loader=lambda folder: load_run(folder)[0::2])
    return task, check_policy(task, policy).to_dict()


def cmd_plot(args) -> int:
    from hybrid import plot

    plot.output_path(Path("figure"), args.out, args.format)  # a bad --out or --format before any work
    if args.check is None:
        if args.target is None:
            raise UsageError(
                "hybrid plot takes RUNDIR, or --check CHECK.json", hint="see `hybrid plot --help`"
            )
        if args.problem or args.objective:
            raise UsageError(
                "a PROBLEM or --objective goes with --check only", hint="see `hybrid plot --help`"
            )
        curves = plot.read_run(args.target)
        path, fmt = plot.output_path(Path(args.target) / "curves", args.out, args.format)
        plot.save(plot.run_figure(curves), path, fmt)
        data = {"written": str(path), "format": fmt, "figure": "run", "run": curves.to_dict()}
        from hybrid.cli.learn import run_name

        summary = (
            f"{run_name(args.target, curves.task)}: {len(curves.train):,} training and "
            f"{len(curves.test):,} test episodes of {args.target}"
        )
    else:
        if args.objective and args.target is None:
            raise UsageError(
                "--objective needs its DOMAIN", hint="hybrid plot --check CHECK.json DOMAIN --objective NAME"
            )
        if Path(args.check).is_dir():  # a run folder: its greedy policy checked here, then drawn
            task, check = _check_run(args)
            default = Path(args.check) / "check"
        else:
            check = plot.read_check(args.check)
            task = _check_task(args, check)
            default = Path(args.check)
        graph = plot.check_graph(task, check)
        path, fmt = plot.output_path(default, args.out, args.format)
        plot.save(plot.check_figure(graph), path, fmt)
        data = {
            "written": str(path),
            "format": fmt,
            "figure": "check",
            "task": graph.task,
            "policy": graph.policy,
            "states": len(graph.nodes),
            "counts": graph.counts,
        }
        shown = ", ".join(f"{graph.counts[name]} {name}" for name in plot.OUTCOMES)
        summary = f"{graph.task}: {graph.policy}'s check over {len(graph.nodes):,} states ({shown})"
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(summary)
        print(f"wrote {path}")
    return 0


def add_commands(add, task_arguments) -> None:
    """Add plot through the parser's ``add(name, func, help)``."""
    p = add(
        "plot",
        cmd_plot,
        "draw a run's learning curve, test lengths and V against V*, or a policy check's state graph",
    )
    p.add_argument(
        "target",
        nargs="?",
        metavar="RUNDIR | DOMAIN",
        help="a run folder written by `hybrid train --out`; with --check, the task's domain (optional)",
    )
    p.add_argument("problem", nargs="?", metavar="PROBLEM", help="with --check: the task's problem")
    p.add_argument("--objective", help="with --check: an objective from the domain's objectives.toml")
    p.add_argument(
        "--check",
        metavar="CHECK.json",
        help="draw this policy check (`hybrid check --policy ... --json` > CHECK.json) as the state graph; "
        "a run folder: check its policy first",
    )
    p.add_argument("--out", help="the figure's file (default: RUNDIR/curves.png, or beside CHECK.json)")
    p.add_argument("--format", choices=("png", "svg"), help="default: --out's suffix, else png")
