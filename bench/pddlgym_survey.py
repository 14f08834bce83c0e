"""Survey: every domain shipped in the pddlgym package, dropped into a domains folder as a new user
would, loaded, planned optimally by hybrid and by Fast Downward.

    .venv/bin/python -m bench.pddlgym_survey [--time-limit 60] [--jobs 2] [--only NAME ...] [--no-docs]

``--only`` surveys the named domains again and merges their rows into the results file (the
other domains' rows stay as measured); the docs table is then written from the merged rows.

pddlgym (the `bench` extra) ships its PDDL in its package folder ``pddl/``: ``NAME.pddl`` beside a
folder ``NAME/`` of problems (or only ``NAME_test/``). Each domain becomes ``NAME/domain.pddl`` and
``NAME/problems/*.pddl`` in a temporary domains folder named by ``$HYBRID_DOMAINS``, and its first
problem (in natural order: problem2 before problem10) goes through the ``hybrid`` command, one
process per step as a user runs it:

1. ``hybrid inspect NAME PROBLEM --json``: cold load (fresh cache), atoms and operators, or the
   refusal (error kind and message);
2. ``hybrid plan NAME PROBLEM --json --time-limit T``: hybrid's A* (LM-cut);
3. Fast Downward: ``hybrid plan ... --planner fd`` when hybrid loads the files; otherwise Fast
   Downward straight on the files through unified-planning's reader, so a refusal of hybrid's is
   still compared with what Fast Downward makes of the files.

Writes bench/results/pddlgym.json and the table of docs/domains.md (between its markers).
``tests/test_pddlgym_domains.py`` (``-m slow``) runs the same steps and checks the verdicts.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from bench.common import ROOT

RESULTS = ROOT / "bench" / "results" / "pddlgym.json"
DOCS = ROOT / "docs" / "domains.md"
START, END = "<!-- pddlgym:start -->", "<!-- pddlgym:end -->"
LOAD_SECONDS = 600  # a load (parse + ground) that takes longer is stopped and reported as such

# The PDDL features hybrid does not model: a domain using one must be refused as unsupported.
UNSUPPORTED_MARKERS = {
    "probabilistic effects": re.compile(r"\(\s*probabilistic\b|:probabilistic-effects", re.I),
    "numeric fluents": re.compile(r"\(\s*:functions\b|\(\s*(increase|decrease)\b", re.I),
    "durative actions": re.compile(r"\(\s*:durative-action\b", re.I),
}

FD_ON_FILES = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
from unified_planning.io import PDDLReader
from unified_planning.model.metrics import MinimizeSequentialPlanLength
from unified_planning.shortcuts import OneshotPlanner, get_environment
get_environment().credits_stream = None
started = time.perf_counter()
try:
    problem = PDDLReader().parse_problem(sys.argv[1], sys.argv[2])
except Exception as exc:
    print(json.dumps({"status": "unreadable", "message": f"{type(exc).__name__}: {exc}"[:300]}))
    sys.exit(0)
problem.clear_quality_metrics()
problem.add_quality_metric(MinimizeSequentialPlanLength())
conditional = problem.kind.has_conditional_effects()
name = "fast-downward" if conditional else "fast-downward-opt"
params = {"fast_downward_search_config": "astar(hmax())"} if conditional else {}
try:
    with OneshotPlanner(name=name, params=params) as planner:
        result = planner.solve(problem, timeout=float(sys.argv[3]))
except Exception as exc:
    print(json.dumps({"status": "refused", "message": f"{type(exc).__name__}: {exc}"[:300]}))
    sys.exit(0)
status = result.status.name
out = {"status": status, "seconds": time.perf_counter() - started,
       "planner": "fd-astar(hmax)" if conditional else "fd-astar(lmcut)"}
if result.plan is not None:
    out["length"] = len(result.plan.actions)
    out["status"] = "solved"
elif status == "UNSOLVABLE_PROVEN":
    out["status"] = "unsolvable"
elif status == "TIMEOUT":
    out["status"] = "limit"
print(json.dumps(out))
"""


@dataclass
class Row:
    """One pddlgym domain: its first problem loaded, planned by hybrid and by Fast Downward."""

    domain: str
    problem: str | None
    problems: int
    expected_refusal: str | None  # the unsupported feature the files use, if any
    load: dict = field(default_factory=dict)  # ok, seconds, atoms, operators | error, message
    hybrid: dict = field(default_factory=dict)  # status, length, seconds, message
    fast_downward: dict = field(default_factory=dict)  # status, length, seconds, planner, via

    @property
    def malformed(self) -> bool:
        """hybrid finds a syntax error and unified-planning's reader cannot read the files either."""
        return self.load.get("error") == "pddl-syntax" and self.fast_downward.get("status") == "unreadable"

    @property
    def agrees(self) -> bool | None:
        """Both solved with the same optimal length (None: not both solved)."""
        if self.hybrid.get("status") == "solved" and self.fast_downward.get("status") == "solved":
            return self.hybrid.get("length") == self.fast_downward.get("length")
        return None


def pddlgym_folder() -> Path | None:
    """pddlgym's ``pddl/`` folder, found without importing pddlgym (its import loads gym)."""
    spec = importlib.util.find_spec("pddlgym")
    if spec is None or not spec.submodule_search_locations:
        return None
    folder = Path(next(iter(spec.submodule_search_locations))) / "pddl"
    return folder if folder.is_dir() else None


def _natural(path: Path) -> tuple:
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.stem))


def problem_files(source: Path, name: str) -> list[Path]:
    """The problems pddlgym ships for domain ``name`` (its folder ``NAME/``, or only
    ``NAME_test/``), in natural order; [] when it ships none."""
    folder = next(
        (f for f in (source / name, source / f"{name}_test") if f.is_dir() and any(f.glob("*.pddl"))),
        None,
    )
    return sorted(folder.glob("*.pddl"), key=_natural) if folder is not None else []


def drop_in(source: Path, target: Path, only: list[str] | None = None) -> dict[str, Path]:
    """Copy every pddlgym domain into ``target`` as ``NAME/domain.pddl`` + ``NAME/problems/``;
    returns name -> folder."""
    folders = {}
    for domain_file in sorted(source.glob("*.pddl")):
        name = domain_file.stem
        if only and name not in only:
            continue
        folder = target / name
        (folder / "problems").mkdir(parents=True)
        shutil.copy(domain_file, folder / "domain.pddl")
        for problem in problem_files(source, name):
            shutil.copy(problem, folder / "problems" / problem.name)
        folders[name] = folder
    return folders


def expected_refusal(domain_text: str) -> str | None:
    text = re.sub(r";[^\n]*", "", domain_text)  # features named in comments do not count
    return next((feature for feature, marker in UNSUPPORTED_MARKERS.items() if marker.search(text)), None)


def _hybrid(args: list[str], env: dict, timeout: float) -> tuple[int | None, dict]:
    """Run ``hybrid ARGS --json``; (exit code, its JSON), or (None, {}) when it ran past ``timeout``."""
    try:
        done = subprocess.run(
            [sys.executable, "-m", "hybrid.cli", *args, "--json"],
            capture_output=True,
            text=True,
            env=env,
            timeout=timeout,
            cwd=ROOT,
        )
    except subprocess.TimeoutExpired:
        return None, {}
    try:
        return done.returncode, json.loads(done.stdout)
    except json.JSONDecodeError:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        return done.returncode, {"error": "crash", "message": tail[:300]}


def survey_domain(name: str, folder: Path, time_limit: float, env: dict) -> Row:
    """Load, plan and compare one dropped-in domain (see the module docstring)."""
    problems = sorted(folder.glob("problems/*.pddl"), key=_natural)
    row = Row(name, problems[0].stem if problems else None, len(problems), None)
    row.expected_refusal = expected_refusal((folder / "domain.pddl").read_text(errors="replace"))
    if not problems:
        row.load = {"ok": False, "error": "no-problem", "message": "pddlgym ships no problem for it"}
        return row
    problem = problems[0].stem
    began = time.perf_counter()
    code, data = _hybrid(["inspect", name, problem], env, LOAD_SECONDS)
    wall = time.perf_counter() - began
    if code is None:
        row.load = {"ok": False, "error": "load-time", "message": f"no load within {LOAD_SECONDS} s"}
    elif code == 0:
        row.load = {
            "ok": True,
            "seconds": data["seconds"].get("total"),
            "process_seconds": round(wall, 3),
            "atoms": data["atoms"],
            "operators": data["operators"],
            **({"bytes": data["memory_bytes"]} if "memory_bytes" in data else {}),
        }
    else:
        row.load = {"ok": False, "error": data.get("error"), "message": data.get("message"), "exit": code}
    wall_limit = time_limit + LOAD_SECONDS
    if row.load["ok"]:
        limits = ["--time-limit", str(time_limit), "--node-limit", str(10**9)]
        code, data = _hybrid(["plan", name, problem, *limits], env, wall_limit)
        row.hybrid = _plan_outcome(code, data)
        code, data = _hybrid(
            ["plan", name, problem, "--planner", "fd", "--time-limit", str(time_limit)], env, wall_limit
        )
        row.fast_downward = {**_plan_outcome(code, data), "via": "hybrid plan --planner fd"}
    else:
        row.fast_downward = _fd_on_files(folder / "domain.pddl", problems[0], time_limit, env)
    return row


def _plan_outcome(code: int | None, data: dict) -> dict:
    if code is None:
        return {"status": "limit", "message": "the process ran past its wall-clock limit"}
    if "status" not in data:
        return {"status": "error", "message": data.get("message"), "error": data.get("error"), "exit": code}
    return {
        "status": data["status"],
        "length": data.get("length"),
        "seconds": data.get("seconds"),
        "planner": data.get("planner"),
        "message": data.get("message", ""),
    }


def _fd_on_files(domain: Path, problem: Path, time_limit: float, env: dict) -> dict:
    try:
        done = subprocess.run(
            [sys.executable, "-c", FD_ON_FILES, str(domain), str(problem), str(time_limit)],
            capture_output=True,
            text=True,
            env=env,
            timeout=time_limit + 120,
            cwd=tempfile.gettempdir(),
        )
        data = json.loads(done.stdout.strip().splitlines()[-1])
    except (subprocess.TimeoutExpired, json.JSONDecodeError, IndexError):
        data = {"status": "error", "message": "Fast Downward on the files gave no answer"}
    return {**data, "via": "unified-planning's reader on the files"}


def _scrubbed(row: Row, work: Path) -> Row:
    """The row without this machine's paths in its messages (domains/NAME/... stays)."""
    prefixes = sorted({str(work) + os.sep, str(work.resolve()) + os.sep, sys.prefix + os.sep}, key=len)

    def scrub(value):
        if isinstance(value, str):
            for prefix in reversed(prefixes):
                value = value.replace(prefix, "")
            return value
        if isinstance(value, dict):
            return {k: scrub(v) for k, v in value.items()}
        return value

    for part in ("load", "hybrid", "fast_downward"):
        setattr(row, part, scrub(getattr(row, part)))
    return row


def environment(domains: Path, cache: Path) -> dict:
    env = dict(os.environ)
    env["HYBRID_DOMAINS"] = str(domains)
    env["HYBRID_CACHE_DIR"] = str(cache)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def _cell_load(row: Row) -> tuple[str, str, str]:
    if not row.load.get("ok"):
        return "", "", ""
    return f"{row.load['atoms']:,}", f"{row.load['operators']:,}", f"{row.load['seconds']:.2f}"


def _cell_plan(outcome: dict) -> str:
    status = outcome.get("status")
    if status == "solved":
        return f"{outcome['length']} ({outcome['seconds']:.2f} s)"
    if status in ("limit", "unsolvable"):
        return status
    message = " ".join(str(outcome.get("message") or "").split())
    return f"{status}: {message[:90]}".replace("|", "\\|")


def _refusal(row: Row) -> str:
    message = " ".join(str(row.load.get("message") or "").split())[:140].replace("|", "\\|")
    return f"refused ({row.load.get('error')}): {message}"


def table(rows: list[Row]) -> str:
    lines = [
        "| domain | first problem | atoms | operators | load s | hybrid A* (length, time) | Fast Downward | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        atoms, operators, load = _cell_load(row)
        hybrid = _cell_plan(row.hybrid) if row.load.get("ok") else _refusal(row)
        verdict = _verdict(row)
        lines.append(
            f"| {row.domain} | {row.problem or ''} | {atoms} | {operators} | {load} | {hybrid} | "
            f"{_cell_plan(row.fast_downward) if row.fast_downward else ''} | {verdict} |"
        )
    return "\n".join(lines)


def _verdict(row: Row) -> str:
    if not row.load.get("ok"):
        if row.load.get("error") == "no-problem":
            return "no problem shipped"
        if row.expected_refusal and row.load.get("error") == "unsupported":
            return f"right: {row.expected_refusal} are not modelled"
        if row.malformed:
            return "right: a malformed file (unified-planning's reader refuses it too)"
        return "to fix: deterministic PDDL that should load"
    if row.expected_refusal:
        return f"loads, though it uses {row.expected_refusal}"
    if row.agrees is True:
        return "same optimum"
    if row.agrees is False:
        return "DIFFERENT optimum"
    if row.hybrid.get("status") == "unsolvable" and row.fast_downward.get("status") == "unsolvable":
        return "both: unsolvable"
    if row.fast_downward.get("status") == "solved":
        return f"hybrid: {row.hybrid.get('status')}, Fast Downward solves it"
    return f"hybrid: {row.hybrid.get('status')}, Fast Downward: {row.fast_downward.get('status')}"


def write_docs(
    rows: list[Row], time_limit: float, seconds: float, jobs: int, updated: list[str] = ()
) -> None:
    counts = {
        "domains": len(rows),
        "load": sum(bool(r.load.get("ok")) for r in rows),
        "solved": sum(r.hybrid.get("status") == "solved" for r in rows),
        "agree": sum(r.agrees is True for r in rows),
        "differ": sum(r.agrees is False for r in rows),
        "right_refusals": sum(_verdict(r).startswith("right") for r in rows),
        "to_fix": sum(_verdict(r).startswith("to fix") for r in rows),
    }
    summary = (
        f"Run {time.strftime('%Y-%m-%d')}, Python {platform.python_version()}, {platform.machine()}, "
        f"{os.cpu_count()} cores shared with other work; `python -m bench.pddlgym_survey --time-limit "
        f"{time_limit:g} --jobs {jobs}` "
        f"({seconds / 60:.0f} min); raw figures in `bench/results/pddlgym.json`"
        + (f"; surveyed again since with `--only`: {', '.join(updated)}" if updated else "")
        + ".\n\n"
        f"{counts['domains']} domains: {counts['load']} load, {counts['solved']} solved by hybrid within "
        f"{time_limit:g} s, {counts['agree']} with Fast Downward's optimal length, {counts['differ']} with "
        f"another; {counts['right_refusals']} refused rightly (a feature hybrid does not model, or a "
        f"malformed file), {counts['to_fix']} refused that should load."
    )
    block = f"{START}\n{summary}\n\n{table(rows)}\n{END}"
    text = DOCS.read_text() if DOCS.is_file() else ""
    if START in text and END in text:
        text = text[: text.index(START)] + block + text[text.index(END) + len(END) :]
    else:
        text = (text or HEADER) + "\n" + block + "\n"
    DOCS.write_text(text)


HEADER = """# pddlgym's domains in hybrid

Every domain shipped in the pddlgym package (its `pddl/` folder), dropped into a domains folder
(`$HYBRID_DOMAINS`) as a new user would, with its first problem loaded by `hybrid inspect` (cold,
no cache), planned by `hybrid plan` (A* with LM-cut) and by Fast Downward (A* with LM-cut, or with
hmax where there are conditional effects; through `hybrid plan --planner fd` when hybrid loads the
files, else straight on the files through unified-planning's reader). Times are seconds on this
machine, shared with other work: read them as orders of magnitude.

The table is generated: `python -m bench.pddlgym_survey` rewrites it (and
`bench/results/pddlgym.json`). `tests/test_pddlgym_domains.py` (`pytest -m slow`) checks the same
verdicts: every domain either plans, with Fast Downward's optimal length where both answer, or is
refused with the right error class: unsupported (exit 6) for the features hybrid does not model
(probabilistic effects, derived predicates, numeric fluents, durative actions), a syntax error
(exit 4) for a malformed file, one that unified-planning's reader refuses too.

Many pddlgym domains name their actions as predicates too (`(pickup ?x)` in a precondition, with
every such literal listed in `:init`, and a `(:actions ...)` section): that is how pddlgym builds its
action space. hybrid reads them as ordinary PDDL.
"""


def write_results(rows: list[Row], time_limit: float, seconds: float, partial: bool = False) -> dict:
    """Write bench/results/pddlgym.json and return what it holds. ``partial`` (a run with
    ``--only``): its rows replace those of the same domains in the file, in their places (a new
    domain's at the end), and the rest stay as measured, with the full run's time limit, seconds
    and Python; the domains surveyed again since are listed under "updated"."""
    record: dict = {
        "time_limit": time_limit,
        "python": platform.python_version(),
        "seconds": round(seconds, 1),
    }
    if partial and RESULTS.is_file():
        before = json.loads(RESULTS.read_text())
        fresh = {row.domain: row for row in rows}
        surveyed = set(fresh)
        old = [fresh.pop(r["domain"], None) or _row(r) for r in before.get("rows", [])]
        rows = [*old, *fresh.values()]
        record = {
            **{k: before[k] for k in ("time_limit", "python", "seconds") if k in before},
            "updated": sorted({*before.get("updated", []), *surveyed}),
        }
    record["rows"] = [{**asdict(r), "agrees": r.agrees, "verdict": _verdict(r)} for r in rows]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(record, indent=2) + "\n")
    return record


def _row(data: dict) -> Row:
    """A row of bench/results/pddlgym.json back as a Row."""
    return Row(**{f.name: data[f.name] for f in fields(Row) if f.name in data})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per planner (default 60)")
    parser.add_argument("--only", nargs="*", help="survey only these domains")
    parser.add_argument("--no-docs", action="store_true", help="do not rewrite docs/domains.md")
    parser.add_argument("--jobs", type=int, default=1, help="domains surveyed at once (default 1)")
    args = parser.parse_args(argv)
    source = pddlgym_folder()
    if source is None:
        print("pddlgym is not installed: pip install -e '.[bench]'", file=sys.stderr)
        return 2
    began = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hybrid-pddlgym-") as work:
        domains = drop_in(source, Path(work) / "domains", args.only)
        env = environment(Path(work) / "domains", Path(work) / "cache")
        done = 0

        def run(item: tuple[str, Path]) -> Row:
            nonlocal done
            row = _scrubbed(survey_domain(item[0], item[1], args.time_limit, env), Path(work))
            done += 1
            print(f"[{done}/{len(domains)}] {item[0]}: {_verdict(row)}", file=sys.stderr, flush=True)
            return row

        # each domain runs in its own processes; --jobs of them at once (results keep domain order)
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            rows = list(pool.map(run, domains.items()))
    seconds = time.perf_counter() - began
    record = write_results(rows, args.time_limit, seconds, partial=bool(args.only))
    rows = [_row(r) for r in record["rows"]]
    if not args.no_docs:
        write_docs(rows, record["time_limit"], record["seconds"], args.jobs, record.get("updated", []))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
