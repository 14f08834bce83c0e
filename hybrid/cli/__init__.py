"""The ``hybrid`` command line, on the top floor: nothing below imports it.

One module per command family, each with an ``add_commands(add, task_arguments)`` that registers
its commands: :mod:`~hybrid.cli.tasks` (inspect, plan, compare, replay, explore, domains, demo,
exit-codes), :mod:`~hybrid.cli.learn` (train, check, act), :mod:`~hybrid.cli.intent` (intent, run),
:mod:`~hybrid.cli.study` (study, report, export, merge), :mod:`~hybrid.cli.veil500`,
:mod:`~hybrid.cli.view` (view: the web page). Every command
takes ``--json``. Bad input prints one clear message and exits with the code of its error class
(``hybrid exit-codes``); no traceback. A family's heavy imports happen inside its commands, so
``hybrid --help`` and argument errors stay fast.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from hybrid.errors import INTERRUPTED, HybridError, UsageError

SIGPIPE_EXIT = 141  # 128 + SIGPIPE, what a shell reports for a Unix tool whose reader went away
# the command families' modules, in --help's order
FAMILIES = (
    "hybrid.cli.tasks",
    "hybrid.cli.learn",
    "hybrid.cli.intent",
    "hybrid.cli.study",
    "hybrid.cli.veil500",
    "hybrid.cli.plot",
    "hybrid.cli.generate",
    "hybrid.cli.view",
)


class _Parser(argparse.ArgumentParser):
    """argparse that raises UsageError, so --json callers get a JSON error too."""

    def error(self, message: str):
        raise UsageError(f"{self.prog}: {message}", hint=f"see `{self.prog} --help`")


def task_arguments(p: argparse.ArgumentParser) -> None:
    """DOMAIN [PROBLEM] [--objective NAME] [--goal ATOM ...]: what names a task."""
    p.add_argument("domain", help="a domain.pddl path or a domain name under domains/")
    p.add_argument("problem", nargs="?", help="a problem path or name (optional with --objective)")
    p.add_argument("--objective", help="an objective from the domain's objectives.toml")
    p.add_argument(
        "--goal",
        nargs="+",
        metavar="ATOM",
        help="replace the problem's goal with these atoms: '(state kettle water)' '(not (on a b))'",
    )


def build_parser() -> argparse.ArgumentParser:
    from importlib import import_module

    from hybrid import __version__

    parser = _Parser(
        prog="hybrid",
        description="A neuro-symbolic planner: PDDL -> one grounded model -> planners, a gymnasium "
        "environment, a comparator.",
        epilog="Exit codes: `hybrid exit-codes`. Domains are folders under domains/ (see `hybrid domains`).",
    )
    parser.add_argument("--version", action="version", version=f"hybrid {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def add(name: str, func, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
        p.set_defaults(func=func)
        return p

    for family in FAMILIES:
        import_module(family).add_commands(add, task_arguments)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; the exit code (``hybrid exit-codes``). Output cut short by its reader
    (``hybrid ... | head``) ends quietly with 141, as a Unix tool killed by SIGPIPE does."""
    try:
        code = _run(sys.argv[1:] if argv is None else argv)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        # Python's documented recipe: point stdout at /dev/null so the flush at exit is silent.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return SIGPIPE_EXIT


def _run(argv: list[str]) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as error:
        if "--json" in argv:
            print(json.dumps(error.to_dict(), indent=2))
        print(f"hybrid: {error}", file=sys.stderr)
        return error.exit_code
    try:
        return args.func(args)
    except HybridError as error:
        if getattr(args, "json", False):
            print(json.dumps(error.to_dict(), indent=2))
        print(f"hybrid: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print("hybrid: interrupted", file=sys.stderr)
        return INTERRUPTED
