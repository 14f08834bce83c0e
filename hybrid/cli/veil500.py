"""The VEIL-500 commands: ``hybrid veil500 import CORPUS OUTDIR``, ``hybrid veil500 replay OUTDIR``
and ``hybrid veil500 goals OUTDIR``.

:func:`add_commands` adds them to the ``hybrid`` parser (hybrid/cli.py calls it); each prints text
or, with ``--json``, one JSON object. A wrong or partial corpus folder, or a folder that is not an
import, exits with code 3 (input file) and a hint, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys

from hybrid.text import count


def cmd_import(args) -> int:
    from hybrid.veil500.importer import import_corpus

    imported = import_corpus(args.corpus, args.outdir)
    summary = imported.summary()
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(
        f"imported {summary['rooms']} rooms and {count(summary['samples'], 'annotated sequence')} "
        f"({summary['actions']:,} actions) into {summary['folder']}"
    )
    print(
        f"  {summary['translated']:,} actions in our names, {summary['waits']} waits left out (they change nothing), "
        f"{summary['untranslated']} without an action of ours"
    )
    print(
        "  problems/<room>.pddl, plans/<NNN>.plan, index.json; derived from the corpus: do not redistribute"
    )
    return 0


def cmd_replay(args) -> int:
    from hybrid.veil500.sequence_replay import replay_import

    report = replay_import(args.outdir, implied_moves=args.implied_moves, progress=sys.stderr.isatty())
    data = report.to_dict()
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    mode = " (with implied moves)" if args.implied_moves else ""
    print(
        f"{data['clean']} of {data['sequences']} annotated sequences replay cleanly{mode} "
        f"({100 * (data['clean_fraction'] or 0):.1f} %)"
    )
    if args.implied_moves:
        print(
            f"  {count(data['moves_added'], 'move_to step')} added where a step needed only to be near a thing"
        )
    if data["causes"]:
        print("failures by cause (first failing step of each sequence):")
        for cause in data["causes"]:
            shown = ", ".join(str(i) for i in cause["samples"][:8]) + (
                " ..." if len(cause["samples"]) > 8 else ""
            )
            print(f"  {cause['sequences']:4d}  {cause['cause']}   [points {shown}]")
    if args.verbose:
        for failure in data["failures"]:
            print(
                f"point {failure['sample']} ({failure['room']}) step {failure['step']} {failure['corpus']!r}: "
                f"{' '.join(failure['missing'])}"
            )
    return 0


def cmd_goals(args) -> int:
    from hybrid.veil500.goals import goals_report

    report = goals_report(
        args.outdir,
        time_limit=args.time_limit,
        objectives=set(args.objective) if args.objective else None,
        rooms=set(args.room) if args.room else None,
        progress=sys.stderr.isatty(),
    )
    data = report.to_dict()
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    print(
        f"{data['sequences_with_goal']} sequences with a goal; {data['solved']} solved optimally within "
        f"{data['time_limit_seconds']:g} s ({data['searches']} distinct searches); "
        f"{data['optimal_human']} human sequences are optimal"
    )
    for reason, n in data["skipped"].items():
        print(f"  left out: {n} {reason}")
    print(
        f"{'objective':30s} {'room':13s} {'seq':>3s} {'human lengths':18s} {'optimal':14s} {'opt. human':>10s} {'redundant':>9s}"
    )
    for row in data["table"]:
        human = _span(row["human_lengths"])
        optimal = _span(row["optimal_lengths"]) + (
            "" if row["solved"] == row["sequences"] else f" ({row['solved']} solved)"
        )
        redundant = "-" if row["redundant_steps_median"] is None else f"{row['redundant_steps_median']:g}"
        print(
            f"{row['objective']:30s} {row['room']:13s} {row['sequences']:3d} {human:18s} {optimal:14s} "
            f"{row['optimal_human']:10d} {redundant:>9s}"
        )
    return 0


def _span(values: list[int]) -> str:
    if not values:
        return "-"
    return str(values[0]) if values[0] == values[-1] else f"{values[0]}-{values[-1]}"


def add_commands(add, task_arguments) -> None:
    """Add ``veil500 import|replay|goals`` through the parser's ``add(name, func, help)`` (:mod:`hybrid.cli`)."""
    p = add("veil500", _no_subcommand, "the VEIL-500 corpus at full scale: import, replay, goals")
    sub = p.add_subparsers(dest="veil500_command", metavar="{import,replay,goals}")

    def subcommand(name: str, func, help_text: str) -> argparse.ArgumentParser:
        q = sub.add_parser(name, help=help_text, description=help_text)
        q.add_argument("--json", action="store_true", help="print one JSON object instead of text")
        q.set_defaults(func=func)
        return q

    q = subcommand("import", cmd_import, "the 20 rooms as PDDL problems and the annotated sequences as plans")
    q.add_argument("corpus", help="the VEIL-500 folder (data.xml, Objects.xml, Environments/)")
    q.add_argument("outdir", help="the folder to write (derived from the corpus: never commit it)")

    q = subcommand(
        "replay", cmd_replay, "run every annotated sequence in hybrid's simulator; failures by cause"
    )
    q.add_argument("outdir", help="a folder written by `hybrid veil500 import`")
    q.add_argument(
        "--implied-moves",
        action="store_true",
        help="add the move_to steps a step needs when all it lacks is being near a thing",
    )
    q.add_argument(
        "--verbose", action="store_true", help="every failure with its step and unmet precondition"
    )

    q = subcommand(
        "goals", cmd_goals, "goals from the annotated sequences; the optimal length beside the human ones"
    )
    q.add_argument("outdir", help="a folder written by `hybrid veil500 import`")
    q.add_argument("--time-limit", type=float, default=10.0, help="seconds per search (default 10)")
    q.add_argument("--objective", action="append", help="only this corpus objective (repeatable)")
    q.add_argument("--room", action="append", help="only this room, e.g. kitchen3 (repeatable)")


def _no_subcommand(args) -> int:
    from hybrid.errors import UsageError

    raise UsageError("veil500 needs a subcommand", hint="hybrid veil500 import|replay|goals --help")
