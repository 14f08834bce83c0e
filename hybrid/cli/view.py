"""``hybrid view``: the local web page for a class (docs/view.md), served until Ctrl-C.

It prints the page's address (with ``--json`` one JSON line: url, port, the runs and reports
found) as soon as the server listens, then serves; Ctrl-C (or SIGTERM) ends it quietly with exit code 0. The
port is a free one unless ``--port`` names one; the address is always 127.0.0.1.
"""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

from hybrid.errors import UsageError
from hybrid.text import count

DEFAULT_RUNS = ("runs",)
DEFAULT_REPORTS = ("reports", "docs/study")


def cmd_view(args) -> int:
    if args.check_sample < 1:
        raise UsageError(f"--check-sample must be at least 1, got {args.check_sample}")
    if args.port is not None and not 0 <= args.port <= 65535:
        raise UsageError(
            f"--port must be between 0 and 65535, got {args.port}", hint="leave it out for a free port"
        )
    from hybrid.view.data import Catalog
    from hybrid.view.server import ViewServer

    runs = tuple(Path(p) for p in (args.runs or DEFAULT_RUNS))
    from hybrid.domains import PACKAGE_DOMAINS

    # by default also this checkout's committed reports, wherever the command runs
    reports = tuple(
        Path(p) for p in (args.reports or (*DEFAULT_REPORTS, PACKAGE_DOMAINS.parent / "docs/study"))
    )
    missing = [str(p) for p in (*(args.runs or ()), *(args.reports or ())) if not Path(p).is_dir()]
    if missing:
        raise UsageError(f"no such folder: {', '.join(missing)}", hint="give folders that exist")
    catalog = Catalog(runs, reports, sample=args.check_sample)
    server = ViewServer(catalog, port=args.port or 0, log=args.log)
    signal.signal(signal.SIGTERM, _stop)  # `kill` ends it as quietly as Ctrl-C
    if args.json:
        line = json.dumps(
            {
                "url": server.url,
                "port": server.port,
                "runs": list(catalog.runs),
                "policies": list(catalog.policies),
                "reports": list(catalog.reports),
            }
        )
    else:
        line = (
            f"hybrid view: {server.url}  ({count(len(catalog.runs), 'run')}, "
            f"{count(len(catalog.policies), 'policy file')}, "
            f"{count(len(catalog.reports), 'report')}; Ctrl-C to stop)"
        )
    try:
        print(line, flush=True)
        server.serve_forever()
    except KeyboardInterrupt:
        if sys.stderr.isatty():
            print(file=sys.stderr)  # end the ^C line
    return 0


def _stop(signum, frame) -> None:
    raise KeyboardInterrupt


def add_commands(add, task_arguments) -> None:
    """Add view through the parser's ``add(name, func, help)``."""
    p = add(
        "view",
        cmd_view,
        "a local web page for a class: step through a policy, its Q values, the policy check",
    )
    p.add_argument("--port", type=int, help="the port on 127.0.0.1 (default: a free one, printed)")
    p.add_argument(
        "--runs",
        action="append",
        metavar="DIR",
        help="a folder of run folders (`hybrid train --out`) and policy files (an SB3 .zip, a TorchScript "
        "module), or one run folder; repeatable (default: ./runs)",
    )
    p.add_argument(
        "--reports",
        action="append",
        metavar="DIR",
        help="a folder of study report folders (`hybrid report --out`), or one; repeatable "
        "(default: ./reports, ./docs/study and this checkout's docs/study)",
    )
    p.add_argument(
        "--check-sample",
        type=int,
        default=1_000,
        dest="check_sample",
        metavar="N",
        help="on a task too large to enumerate, the policy check's seeded sample of start states (default 1,000)",
    )
    p.add_argument("--log", action="store_true", help="print each request on stderr")
