"""Fast Downward on the PDDL files as written: its own translator and search, for cross-checks.

The pyperplan and Fast Downward baselines (``baselines/classical.py``) go through unified-planning's
problem object, with the task's goal and plan length as the metric. To check hybrid's optimal
*costs* against Fast Downward, and to read the IPC files as Fast Downward reads them, this runs
the Fast Downward driver that up-fast-downward installs on the files themselves, as a separate
process, and reads its plan file (``; cost = N (general cost)``) and log (expansions, times).

A* with LM-cut is the default search; Fast Downward's LM-cut refuses conditional effects and
axioms (exit code 34, "unsupported"), and then A* with hmax runs, and after that A* with the blind
heuristic, as the baselines do. Nothing of Fast Downward is imported: it is a program this calls.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

SEARCHES = ("astar(lmcut())", "astar(hmax())", "astar(blind())")
_UNSUPPORTED = 34  # Fast Downward's exit code for a search that does not support the task
_OUT_OF_TIME = (21, 23, 24)  # its translator's (21) or its search's
_OUT_OF_MEMORY = (20, 22, 24)
_TRANSLATOR_LIMITS = (20, 21)
_UNSOLVABLE = (10, 11)
_EXPANDED = re.compile(r"Expanded (\d+) state\(s\)\.")
# a progress line of its search, printed when an f-layer begins ("f = 27, 5035 evaluated, 3020
# expanded") or a state with a new best heuristic value is found ("g=4, 210 evaluated, 12
# expanded"): the last one says how far a stopped search got, at least
_PROGRESS = re.compile(r"(?:f = |g=)\d+, \d+ evaluated, (\d+) expanded")
_SEARCH_TIME = re.compile(r"Search time: ([0-9.]+)s")
_TOTAL_TIME = re.compile(r"Total time: ([0-9.]+)s")
_COST = re.compile(r";\s*cost\s*=\s*(\d+)")


@dataclass
class DownwardResult:
    """What a Fast Downward run said. ``status``: solved, unsolvable, limit, unsupported or error;
    ``plan`` the actions as written in its plan file (lower-case, parenthesised)."""

    status: str
    search: str
    cost: int | None = None
    plan: list[str] | None = None
    expanded: int | None = None
    search_seconds: float | None = None
    total_seconds: float | None = None
    wall_seconds: float = 0.0
    exit_code: int | None = None
    message: str = ""
    searches_tried: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "status": self.status,
            "search": self.search,
            "cost": self.cost,
            "length": None if self.plan is None else len(self.plan),
            "expanded": self.expanded,
            "search_seconds": self.search_seconds,
            "total_seconds": self.total_seconds,
            "wall_seconds": round(self.wall_seconds, 3),
            "exit_code": self.exit_code,
            "message": self.message,
        }


def driver() -> Path | None:
    """The ``fast-downward.py`` driver of the installed up-fast-downward, or None without it."""
    try:
        import up_fast_downward
    except ImportError:
        return None
    path = Path(up_fast_downward.__file__).parent / "downward" / "fast-downward.py"
    return path if path.is_file() else None


def run(
    domain: str | Path,
    problem: str | Path,
    search_seconds: float = 60.0,
    memory: str = "2G",
    searches: tuple[str, ...] = SEARCHES,
    wall_seconds: float | None = None,
) -> DownwardResult:
    """Fast Downward's optimal search on the files: the first of ``searches`` that supports the
    task (A* with LM-cut, then hmax, then blind), ``search_seconds`` of CPU time for its search
    (the driver's ``--search-time-limit``, an ``RLIMIT_CPU``) and ``memory`` for each of its parts.
    A run is stopped after ``wall_seconds`` of wall time (default: three times the search's
    limit and a minute: the translator's time on top of the search's), as out of time."""
    path = driver()
    if path is None:
        return DownwardResult("error", searches[0], message="up-fast-downward is not installed")
    tried: list[str] = []
    result = DownwardResult("error", searches[0])
    for search in searches:
        tried.append(search)
        result = _run_once(
            path,
            Path(domain),
            Path(problem),
            search,
            search_seconds,
            memory,
            3 * search_seconds + 60 if wall_seconds is None else wall_seconds,
        )
        if result.status != "unsupported":
            break
    result.searches_tried = tried
    return result


def _run_once(
    path: Path, domain: Path, problem: Path, search: str, seconds: float, memory: str, wall: float
) -> DownwardResult:
    began = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hybrid-fd-") as folder:
        plan_file = os.path.join(folder, "plan")
        command = [
            sys.executable,
            str(path),
            "--sas-file",
            os.path.join(folder, "output.sas"),
            "--plan-file",
            plan_file,
            "--search-time-limit",
            f"{max(1, round(seconds))}s",
            "--overall-memory-limit",
            memory,
            str(domain.resolve()),
            str(problem.resolve()),
            "--search",
            search,
        ]
        # its own process group: the driver starts the translator and the search as children, and a
        # run stopped at the wall-time limit stops them all
        with subprocess.Popen(
            command,
            cwd=folder,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        ) as driven:
            try:
                stdout, stderr = driven.communicate(timeout=wall)
            except subprocess.TimeoutExpired:
                os.killpg(driven.pid, signal.SIGKILL)
                driven.communicate()
                return DownwardResult(
                    "limit",
                    search,
                    wall_seconds=time.perf_counter() - began,
                    message=f"stopped after {wall:g} s of wall time",
                )
        wall = time.perf_counter() - began
        log = stdout + stderr
        code = driven.returncode

        def number(pattern: re.Pattern, convert):
            found = pattern.findall(log)
            return convert(found[-1]) if found else None

        result = DownwardResult(
            "error",
            search,
            expanded=number(_EXPANDED, int),
            search_seconds=number(_SEARCH_TIME, float),
            total_seconds=number(_TOTAL_TIME, float),
            wall_seconds=wall,
            exit_code=code,
        )
        if code == 0 and os.path.isfile(plan_file):
            text = Path(plan_file).read_text()
            result.plan = [line.strip() for line in text.splitlines() if line.strip().startswith("(")]
            cost = _COST.search(text)
            result.cost = int(cost.group(1)) if cost else len(result.plan)
            result.status = "solved"
        elif code == _UNSUPPORTED:
            result.status = "unsupported"
            result.message = _last_lines(log)
        elif code in _UNSOLVABLE:
            result.status = "unsolvable"
        elif code in _OUT_OF_TIME or code in _OUT_OF_MEMORY:
            result.status = "limit"
            result.message = "out of time" if code in _OUT_OF_TIME else "out of memory"
            if code in _TRANSLATOR_LIMITS:  # it stopped before its search began
                result.message = f"translator {result.message}"
            if result.expanded is None:  # its last f-layer's line: at least this many expansions
                result.expanded = number(_PROGRESS, int)
                if result.expanded is not None:
                    result.message += f" (at least {result.expanded:,} expansions)"
        else:
            result.message = _last_lines(log)
        return result


def _last_lines(log: str, lines: int = 3) -> str:
    return " | ".join(line.strip() for line in log.strip().splitlines()[-lines:])
