"""Fast Downward on the PDDL files as written: its own translator and search, for cross-checks.

The pyperplan and Fast Downward baselines (``baselines/classical.py``) go through unified-planning's
problem object, with the task's goal and plan length as the metric. To check hybrid's optimal
*costs* against Fast Downward, and to read the IPC files as Fast Downward reads them, this runs
the Fast Downward driver that up-fast-downward installs on the files themselves, as a separate
process, and reads its plan file (``; cost = N (general cost)``) and log (expansions, times).

A* with LM-cut is the default search; Fast Downward's LM-cut refuses conditional effects and
axioms (exit code 34, "unsupported"), and then A* with hmax runs, and after that A* with the blind
heuristic, as the baselines do. Its translator and its search each run under their own CPU-time
limit and the memory limit (see :func:`run`); an exit code is read by :func:`status_of`, and the
translator's CPU time from its last line. Nothing of Fast Downward is imported: it is a program
this calls.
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
# the translator's last line: "Done! [1.234s CPU, 5.678s wall-clock]"
_TRANSLATOR_DONE = re.compile(r"Done! \[([0-9.]+)s CPU, ([0-9.]+)s wall-clock\]")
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
    translate_seconds: float | None = None  # CPU seconds of its translator (None: it did not finish)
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
            "translate_seconds": self.translate_seconds,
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
    translate_seconds: float | None = None,
) -> DownwardResult:
    """Fast Downward's optimal search on the files: the first of ``searches`` that supports the
    task (A* with LM-cut, then hmax, then blind). Each of its two parts has its own limits, as the
    driver sets them (an ``RLIMIT_CPU`` and an ``RLIMIT_AS`` on each child): the translator
    ``translate_seconds`` of CPU time (default: ``search_seconds``; its ``--translate-time-limit``),
    the search ``search_seconds`` (``--search-time-limit``), and each ``memory``
    (``--overall-memory-limit``). A run is stopped after ``wall_seconds`` of wall time (default:
    twice the two CPU limits and a minute: a niced run on a loaded machine gets part of a core),
    as out of time."""
    path = driver()
    if path is None:
        return DownwardResult("error", searches[0], message="up-fast-downward is not installed")
    translate_seconds = search_seconds if translate_seconds is None else translate_seconds
    if wall_seconds is None:
        wall_seconds = 2 * (translate_seconds + search_seconds) + 60
    tried: list[str] = []
    result = DownwardResult("error", searches[0])
    for search in searches:
        tried.append(search)
        result = _run_once(
            path,
            Path(domain),
            Path(problem),
            search,
            (translate_seconds, search_seconds),
            memory,
            wall_seconds,
        )
        if result.status != "unsupported":
            break
    result.searches_tried = tried
    return result


def status_of(exit_code: int) -> tuple[str, str]:
    """What a Fast Downward exit code says, as (status, message): a limit of its translator (20 out
    of memory, 21 out of time: it stopped before its search began) or of its search (22, 23; 24
    both) is a "limit", as a planner stopped at the survey's limit, not an "error"; 10 and 11 are
    "unsolvable", 34 "unsupported" (the search refuses the task: the next search is tried), 0
    "solved" (where the plan file is there). Any other code is an "error"."""
    if exit_code == 0:
        return "solved", ""
    if exit_code == _UNSUPPORTED:
        return "unsupported", ""
    if exit_code in _UNSOLVABLE:
        return "unsolvable", ""
    if exit_code in _OUT_OF_TIME or exit_code in _OUT_OF_MEMORY:
        message = "out of time" if exit_code in _OUT_OF_TIME else "out of memory"
        return "limit", f"translator {message}" if exit_code in _TRANSLATOR_LIMITS else message
    return "error", ""


def _run_once(
    path: Path,
    domain: Path,
    problem: Path,
    search: str,
    seconds: tuple[float, float],
    memory: str,
    wall: float,
) -> DownwardResult:
    translate_seconds, search_seconds = seconds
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
            "--translate-time-limit",
            f"{max(1, round(translate_seconds))}s",
            "--search-time-limit",
            f"{max(1, round(search_seconds))}s",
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
                stdout, stderr = driven.communicate()
                translated = _TRANSLATOR_DONE.findall(stdout + stderr)
                return DownwardResult(
                    "limit",
                    search,
                    translate_seconds=float(translated[-1][0]) if translated else None,
                    wall_seconds=time.perf_counter() - began,
                    message=f"stopped after {wall:g} s of wall time"
                    + ("" if translated else ", in its translator"),
                )
        wall = time.perf_counter() - began
        log = stdout + stderr
        code = driven.returncode

        def number(pattern: re.Pattern, convert):
            found = pattern.findall(log)
            return convert(found[-1]) if found else None

        translated = _TRANSLATOR_DONE.findall(log)
        status, message = status_of(code)
        result = DownwardResult(
            status,
            search,
            expanded=number(_EXPANDED, int),
            search_seconds=number(_SEARCH_TIME, float),
            total_seconds=number(_TOTAL_TIME, float),
            translate_seconds=float(translated[-1][0]) if translated else None,
            wall_seconds=wall,
            exit_code=code,
            message=message,
        )
        if status == "solved":
            if not os.path.isfile(plan_file):
                result.status, result.message = "error", "exit code 0 and no plan file | " + _last_lines(log)
                return result
            text = Path(plan_file).read_text()
            result.plan = [line.strip() for line in text.splitlines() if line.strip().startswith("(")]
            cost = _COST.search(text)
            result.cost = int(cost.group(1)) if cost else len(result.plan)
        elif status == "limit" and result.expanded is None:
            # its last f-layer's line: at least this many expansions
            result.expanded = number(_PROGRESS, int)
            if result.expanded is not None:
                result.message += f" (at least {result.expanded:,} expansions)"
        elif status in ("unsupported", "error"):
            result.message = _last_lines(log)
        return result


def _last_lines(log: str, lines: int = 3) -> str:
    return " | ".join(line.strip() for line in log.strip().splitlines()[-lines:])
