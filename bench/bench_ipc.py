"""The IPC optimal-track survey: does hybrid load each case, and how does its A* (LM-cut) fare
beside Fast Downward's A* with LM-cut at the same limit?

    nice -n 10 .venv/bin/python -m bench.bench_ipc --load-only            # the load survey, all cases
    nice -n 10 .venv/bin/python -m bench.bench_ipc --first 1 --limit 10    # first problem of each domain
    nice -n 10 .venv/bin/python -m bench.bench_ipc --domains blocks,gripper --limit 60

Reads ../shared/data/ipc-opt/cases.tsv (88 domains x 5 problems; not redistributed). For every case
chosen it records whether hybrid loads it (atoms, operators, whether action costs are uniform,
warnings; the refusal's exception and feature when not), then, unless ``--load-only``, solves it
with hybrid's A* with LM-cut (``--limit`` seconds of CPU for the search, and as many for the load
before it, ``--load-limit``) and with Fast Downward's A* with LM-cut on the same files (its own
driver, ``--limit`` seconds of search and as many for its translator, 2 GB; A* with hmax where its LM-cut refuses conditional effects, blind
where it refuses axioms): solved, cost, length, expansions, seconds. Each of hybrid's plans is replayed on the task and
checked by unified-planning's validator where its reader takes the files; a case both solve agrees
when the costs are equal. Each case runs in a child process (a crash or a memory blow-up costs that
case only).

Writes bench/results/ipc.json (merged with what it holds: a run of some cases keeps the others'
rows, each row with the limit it ran under) and the tables between the "ipc" markers of
docs/ipc.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
import platform
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from bench.common import ROOT, write_docs
from hybrid.study.job import cpu_description

IPC_OPT = ROOT.parent / "shared" / "data" / "ipc-opt"
RESULTS = ROOT / "bench" / "results" / "ipc.json"
RESULTS_SATISFICING = ROOT / "bench" / "results" / "ipc-satisficing.json"
RESULTS_COMPILED = ROOT / "bench" / "results" / "ipc-compiled.json"  # --core compiled
# Fast Downward's lama-first, as its driver's alias spells it (the first iteration of LAMA 2011)
LAMA_FIRST = (
    "let(hlm, eval_modify_costs(landmark_sum(lm_factory=lm_reasonable_orders_hps(lm_rhw()),pref=false),"
    "cost_type=one),let(hff, eval_modify_costs(ff(),cost_type=one),"
    "lazy_greedy([hff,hlm],preferred=[hff,hlm],cost_type=one,reopen_closed=false)))"
)
DOCS = ROOT / "docs" / "ipc.md"
# a planner's run is stopped after WALL_FACTOR times its CPU limit of wall time (and 10 minutes for
# the load): generous, as a niced process on a loaded machine gets a small share of a core
WALL_FACTOR = 30
MEMORY = 2 * 2**30  # bytes of address space for hybrid's child, as Fast Downward's 2G for each of its parts


def read_cases(folder: Path) -> list[dict]:
    """Every case of cases.tsv: id (domain/problem stem), domain name, domain and problem paths."""
    rows = []
    with open(folder / "cases.tsv", encoding="utf-8") as handle:
        for row in csv.reader(handle, delimiter="\t"):
            if not row or row[0].startswith("#"):
                continue
            name, domain, problem = row[:3]
            rows.append(
                {
                    "id": f"{name}/{Path(problem).stem}",
                    "domain_name": name,
                    "domain": domain,
                    "problem": problem,
                }
            )
    return rows


def select(cases: list[dict], domains: str | None, first: int | None) -> list[dict]:
    """The cases of the named domains (all when None), the first ``first`` of each."""
    wanted = {d.strip() for d in domains.split(",")} if domains else None
    if wanted:
        unknown = wanted - {c["domain_name"] for c in cases}
        if unknown:
            raise SystemExit(f"bench_ipc: no such domain in cases.tsv: {', '.join(sorted(unknown))}")
    chosen, seen = [], {}
    for case in cases:
        if wanted and case["domain_name"] not in wanted:
            continue
        seen[case["domain_name"]] = seen.get(case["domain_name"], 0) + 1
        if first is None or seen[case["domain_name"]] <= first:
            chosen.append(case)
    return chosen


def _in_repository(command: str) -> str:
    """A recorded command with this checkout's own folder dropped from its paths (a run started
    with absolute paths reads as one started in the repository)."""
    return command.replace(f"{ROOT}/", "")


def by_problem(cases: list[dict], carried: dict[str, dict]) -> list[dict]:
    """``cases`` in the order a run stopped part way learns most from: first those ``carried`` (a
    run at a lower limit) settles for both planners (nothing to run), then those it does not hold,
    then those where one planner solved there, last those neither solved there (the dearest, and
    the least likely to change); within each, every domain's first problem, then every domain's
    second, and so on."""

    def rank(case: dict) -> int:
        row = carried.get(case["id"])
        if row is None:
            return 1
        solved = sum(row.get(side, {}).get("status") == "solved" for side in ("hybrid", "fast_downward"))
        return {2: 0, 1: 2, 0: 3}[solved]

    place: dict[str, int] = {}
    keyed = []
    for case in cases:
        place[case["domain_name"]] = place.get(case["domain_name"], 0) + 1
        keyed.append(((rank(case), place[case["domain_name"]]), case))
    return [case for _, case in sorted(keyed, key=lambda pair: pair[0])]  # stable: domains in order


def put_first(cases: list[dict], ids: list[str]) -> list[dict]:
    """``cases`` with those named by ``ids`` moved to the front, in the order named (the rest keep
    their order): a run stopped part way has covered the cases asked for first."""
    known = {case["id"]: case for case in cases}
    unknown = [case_id for case_id in ids if case_id not in known]
    if unknown:
        raise SystemExit(f"bench_ipc: --run-first names no chosen case: {', '.join(unknown)}")
    front = [known[case_id] for case_id in dict.fromkeys(ids)]
    return front + [case for case in cases if case["id"] not in set(ids)]


# ---------------------------------------------------------------------------------------------
# one case's row
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HybridSide:
    """hybrid's figures on one case (a row's ``hybrid``): its status, and for a plan its cost,
    length, expansions, the CPU seconds of its search and the checks on it."""

    status: str
    cost: int | None = None
    length: int | None = None
    expanded: int | None = None
    seconds: float | None = None
    clock: str | None = None  # "cpu": seconds of CPU time (the 10 s runs' rows have wall seconds)
    core: str | None = None  # "compiled" or "python"
    message: str | None = None
    replays: bool | None = None  # the plan replayed on the task reaches the goal
    up_valid: bool | None = None  # unified-planning's validator (None: its reader refused the files)
    # where up_valid is None: the plan replayed on Fast Downward's translation (hybrid.planning.sas;
    # None: not checked, or the translation could not check it, sas_note says why)
    sas_valid: bool | None = None
    sas_note: str | None = None
    from_limit_s: float | None = None  # kept from the run at this lower limit (not run again)
    commit: str | None = None  # the commit of hybrid the search ran on (rows written since it is recorded)


@dataclass(frozen=True)
class CaseRow:
    """One case of a survey, as every path builds it: loaded (its size) or refused (the error and
    where) or crashed (what stopped its process), then each planner's side once run. The results
    file holds :meth:`to_json`; a field without a value is left out there."""

    loads: bool | None = None  # None: the load did not finish (see ``crash``)
    atoms: int | None = None
    operators: int | None = None
    unit_costs: bool | None = None
    warnings: list[str] = field(default_factory=list)
    load_seconds: float | None = None  # wall seconds of the load (parse, ground)
    load_cpu_seconds: float | None = None  # its CPU seconds (rows written since the load's limit)
    load_limit_s: float | None = None  # the load's CPU limit it ran under (None: none, the wall guard)
    error: str | None = None  # a refusal: the HybridError's class, message and file position
    message: str | None = None
    where: str | None = None
    crash: str | None = None
    traceback: str | None = None
    hybrid: HybridSide | None = None
    fast_downward: dict | None = None  # DownwardResult.to_dict() and the searches tried
    limit_s: float | None = None  # the limit it ran at (None: the load survey only)
    costs_agree: bool | None = None  # optimal runs: both solved with the same cost
    cost_ratio: float | None = None  # satisficing runs: hybrid's cost over lama-first's

    def to_json(self) -> dict:
        data = {}
        for name, value in asdict(self).items():
            if name == "hybrid" and value is not None:
                value = {k: v for k, v in value.items() if v is not None}
            if value is not None and not (name == "warnings" and self.loads is not True and not value):
                data[name] = value
        return data

    @classmethod
    def from_json(cls, data: dict) -> CaseRow:
        known = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in known}
        if values.get("hybrid") is not None:
            side_fields = {f.name for f in fields(HybridSide)}
            values["hybrid"] = HybridSide(**{k: v for k, v in values["hybrid"].items() if k in side_fields})
        return cls(**values)

    def judged(self, satisficing: bool) -> CaseRow:
        """With the comparison of the two planners' costs where both solved."""
        mine, theirs = self.hybrid, self.fast_downward or {}
        if not (mine and mine.status == "solved" and theirs.get("status") == "solved"):
            return replace(self, costs_agree=None, cost_ratio=None)
        if satisficing:
            return replace(self, cost_ratio=mine.cost / theirs["cost"] if theirs["cost"] else None)
        return replace(self, costs_agree=mine.cost == theirs["cost"])


# ---------------------------------------------------------------------------------------------
# one case, in a child process
# ---------------------------------------------------------------------------------------------


def _load(domain: Path, problem: Path) -> tuple[object, CaseRow]:
    from hybrid.errors import HybridError
    from hybrid.model import load_task_with_report

    began, began_cpu = time.perf_counter(), time.process_time()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            task, report = load_task_with_report(domain, problem, use_cache=False)
    except HybridError as error:
        return None, CaseRow(
            loads=False,
            error=type(error).__name__,
            message=error.message,
            # the file relative to the cases' folder (no machine's paths in the results)
            where=_relative(str(error.location), domain.parent.parent) if error.location else None,
            load_seconds=round(time.perf_counter() - began, 3),
            load_cpu_seconds=round(time.process_time() - began_cpu, 3),
        )
    return task, CaseRow(
        loads=True,
        atoms=len(task.atoms),
        operators=len(task.operators),
        unit_costs=task.unit_costs,
        warnings=[w.message for w in report.warnings],
        load_seconds=round(time.perf_counter() - began, 3),
        load_cpu_seconds=round(time.process_time() - began_cpu, 3),
    )


def _limited_load(domain: Path, problem: Path, load_limit: float | None) -> tuple[object, CaseRow]:
    """:func:`_load` under ``load_limit`` seconds of this process's CPU time (None: no limit), as Fast
    Downward's translator runs under its ``--translate-time-limit``: a load stopped at the limit, or
    one that ends past it (the alarm rings ``ALARM_GRACE`` late), is no task and a row whose hybrid
    side says ``limit`` ("load out of time"), as the survey counts the translator's exit code 21."""
    from hybrid.planning.planner import cpu_limit

    began, began_cpu = time.perf_counter(), time.process_time()
    loaded = None
    with cpu_limit(load_limit):
        loaded = _load(domain, problem)
    if loaded is not None and (load_limit is None or loaded[1].load_cpu_seconds <= load_limit):
        task, row = loaded
        return task, replace(row, load_limit_s=load_limit)
    return None, CaseRow(
        load_seconds=round(time.perf_counter() - began, 3),
        load_cpu_seconds=round(time.process_time() - began_cpu, 3),
        load_limit_s=load_limit,
        hybrid=HybridSide("limit", message=f"load out of time ({load_limit:g} s of CPU to parse and ground)"),
    )


def _relative(where: str, folder: Path) -> str:
    """``where`` (path:line:column) with ``folder``'s prefix dropped."""
    prefix = str(folder.resolve()) + "/"
    return where[len(prefix) :] if where.startswith(prefix) else where


def _validate(domain: Path, problem: Path, task, plan) -> bool | None:
    """unified-planning's validator on the plan (None: its reader does not take the files)."""
    try:
        from unified_planning.plans import ActionInstance, SequentialPlan
        from unified_planning.shortcuts import PlanValidator

        from hybrid.model.parse import parse_files

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            parsed = parse_files(domain, problem)
            up = parsed.up_problem
            name = parsed.checked.reader_name
            steps = [
                ActionInstance(
                    up.action(name("action", task.operators[op].schema)),
                    [up.object(name("object", a)) for a in task.operators[op].args],
                )
                for op in plan
            ]
            with PlanValidator(name="sequential_plan_validator") as validator:
                return validator.validate(up, SequentialPlan(steps)).status.name == "VALID"
    except Exception:  # the reader or the validator does not take this problem
        return None


def _hybrid(
    domain: Path,
    problem: Path,
    limit: float,
    validate: bool,
    planner: str = "astar",
    core: str = "compiled",
    memory: int | None = None,
    load_limit: float | None = None,
) -> CaseRow:
    """Load and solve one case; ``load_limit`` seconds of this process's CPU time for the load (as
    Fast Downward's ``--translate-time-limit``; None: none), then ``limit`` for the search (as its
    ``--search-time-limit``), ``memory`` bytes of address space for the whole process (as its
    ``--overall-memory-limit``; None: unlimited)."""
    from hybrid.planning.compiled import run_astar
    from hybrid.planning.planner import Limits, Status, execute
    from hybrid.planning.satisficing import gbfs

    if memory is not None:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    task, row = _limited_load(domain, problem, load_limit)
    if task is None:
        return row
    limits = Limits(nodes=None, seconds=limit, cpu_time=True)
    try:
        if planner == "gbfs":
            result = gbfs(task, limits)
        else:  # the compiled core where it runs (numba installed), or the Python A*
            result = run_astar(task, limits, compiled=core == "compiled", heuristic="lmcut")
    except MemoryError:
        return replace(row, hybrid=HybridSide("limit", message=f"out of memory ({memory / 2**30:g} GB)"))
    side = HybridSide(
        result.status.value,
        cost=result.cost,
        length=result.length,
        expanded=result.expanded,
        seconds=round(result.seconds, 3),  # CPU seconds of the search
        clock="cpu",
        core=result.stats.get("core"),
        # why a search stopped (the compiled core's "out of memory after N expansions ..." too)
        message=None if result.status is Status.SOLVED else result.message or None,
    )
    if result.status is Status.SOLVED and result.seconds > limit:
        # the clock checks and the alarm come between steps: a plan found past the limit is not
        # counted, as Fast Downward's search is killed at its limit
        side = replace(
            side, status="limit", message=f"solved after the limit, at {result.seconds:.1f} s: not counted"
        )
    elif result.status is Status.SOLVED:
        states = execute(task, result.plan)
        side = replace(
            side,
            replays=task.goal_reached(states[-1]),
            up_valid=_validate(domain, problem, task, result.plan) if validate else None,
        )
        if validate and side.up_valid is None:
            side = replace(side, **_sas_check(domain, problem, task, result.plan, result.cost))
    return replace(row, hybrid=side)


def _sas_check(domain: Path, problem: Path, task, plan, cost: int | None) -> dict:
    """The plan replayed on Fast Downward's translation of the files (:mod:`hybrid.planning.sas`),
    where unified-planning's reader does not take them: ``sas_valid`` (valid, and at the cost hybrid
    claims) and ``sas_note`` (why not, or why unchecked)."""
    from hybrid.planning.sas import check_plan

    check = check_plan(domain, problem, [task.operators[op].name for op in plan])
    if check.valid and check.cost != cost:
        return {"sas_valid": False, "sas_note": f"cost {check.cost} there against hybrid's {cost}"}
    return {"sas_valid": check.valid, "sas_note": check.message or None}


def check_unvalidated(rows: dict[str, dict], folder: Path, limit: float) -> list[str]:
    """The rows' solved cases that unified-planning's validator could not check (``up_valid`` None)
    planned again by hybrid's A* (the same search; ``limit`` seconds of CPU, the plan only) and
    checked on Fast Downward's translation (:func:`_sas_check`), their ``sas_valid`` and
    ``sas_note`` set in place; the ids checked."""
    from hybrid.planning.compiled import run_astar, warm_up
    from hybrid.planning.planner import Limits, Status

    warm_up()
    cases = {case["id"]: case for case in read_cases(folder)}
    checked = []
    for case_id, row in sorted(rows.items()):
        side = row.get("hybrid", {})
        if side.get("status") != "solved" or side.get("up_valid") is not None or case_id not in cases:
            continue
        domain, problem = folder / cases[case_id]["domain"], folder / cases[case_id]["problem"]
        task, _ = _load(domain, problem)
        if task is None:
            continue
        result = run_astar(task, Limits(nodes=None, seconds=limit, cpu_time=True), heuristic="lmcut")
        if result.status is not Status.SOLVED or result.cost != side.get("cost"):
            side.update(sas_valid=None, sas_note=f"planned again: {result.status.value}, cost {result.cost}")
        else:
            side.update(_sas_check(domain, problem, task, result.plan, result.cost))
        checked.append(case_id)
        print(
            f"{case_id}: sas_valid {side['sas_valid']} {side.get('sas_note') or ''}",
            file=sys.stderr,
            flush=True,
        )
    return checked


def _child(
    connection,
    domain: str,
    problem: str,
    limit: float,
    validate: bool,
    planner: str,
    core: str,
    memory: int | None,
    load_limit: float | None,
) -> None:
    try:
        connection.send(
            _hybrid(Path(domain), Path(problem), limit, validate, planner, core, memory, load_limit)
        )
    except BaseException as error:  # report it; the survey goes on
        connection.send(
            CaseRow(crash=f"{type(error).__name__}: {error}", traceback=traceback.format_exc()[-2000:])
        )
    finally:
        connection.close()


def run_hybrid(
    domain: Path,
    problem: Path,
    limit: float,
    validate: bool,
    wall: float,
    planner: str = "astar",
    core: str = "compiled",
    memory: int | None = None,
    started: Callable[[], None] | None = None,
    load_limit: float | None = None,
) -> CaseRow:
    """:func:`_hybrid` in a forked child process, killed after ``wall`` seconds; ``started`` is
    called once the child is forked (Fast Downward's thread starts there, never before a fork)."""
    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(
        target=_child,
        args=(send, str(domain), str(problem), limit, validate, planner, core, memory, load_limit),
    )
    child.start()
    send.close()
    if started is not None:
        started()
    began = time.perf_counter()
    row = None
    if receive.poll(wall):
        try:
            row = receive.recv()
        except EOFError:
            row = None
    child.join(timeout=5)
    if child.is_alive():
        child.kill()
        child.join()
    if row is None:
        killed = time.perf_counter() - began >= wall
        row = CaseRow(
            crash=f"killed after {wall:.0f} s" if killed else f"child exited with code {child.exitcode}"
        )
    return row


def run_case(
    case: dict,
    folder: Path,
    limit: float,
    load_only: bool,
    fast_downward: bool,
    validate: bool,
    satisficing: bool = False,
    core: str = "compiled",
    carried: dict | None = None,
    load_survey: dict | None = None,
    again: bool = False,
    load_limit: float | None = None,
) -> CaseRow:
    """One case: loaded, and unless ``load_only`` solved by hybrid's A* (LM-cut) and Fast Downward's
    A* (LM-cut), or with ``satisficing`` by hybrid's gbfs and Fast Downward's lama-first, the two at
    the same time, each with ``limit`` seconds of CPU time for its search and 2 GB.

    ``carried``: the case's row from a run at a lower limit; a side that solved there is kept with
    its figures (a plan found within a lower limit is found within this one) and not run again.
    ``load_survey``: the case's row of the load survey; a case it could not load in its 600 s
    (``crash``) is not given to hybrid again. ``again``: ``carried`` is the case's own row at this
    limit and hybrid runs again (its search changed); Fast Downward's side is kept where it solved.
    ``load_limit``: CPU seconds for hybrid's load (None: none but the wall-clock guard), as Fast
    Downward's translator has ``limit`` of its own."""
    domain, problem = folder / case["domain"], folder / case["problem"]
    if load_only:
        return _load_in_child(domain, problem)
    carried = carried or {}
    earlier = carried.get("limit_s")
    lower = earlier is not None and (earlier <= limit if again else earlier < limit)
    keep_mine = lower and not again and carried.get("hybrid", {}).get("status") == "solved"
    keep_theirs = lower and carried.get("fast_downward", {}).get("status") == "solved"
    theirs: dict = {}
    worker = None
    if fast_downward and not keep_theirs:
        worker = threading.Thread(
            target=lambda: theirs.update(_fast_downward(domain, problem, limit, satisficing)), daemon=True
        )
    if keep_mine:
        kept = CaseRow.from_json(carried)
        row = replace(kept, fast_downward=None, hybrid=replace(kept.hybrid, from_limit_s=carried["limit_s"]))
        if worker is not None:
            worker.start()
    elif load_survey and "crash" in load_survey:
        row = CaseRow(crash=f"{load_survey['crash']} in the load survey (not run again)")
        if worker is not None:
            worker.start()
    else:
        row = run_hybrid(
            domain,
            problem,
            limit,
            validate,
            wall=WALL_FACTOR * limit + 600,  # a hung child still ends
            planner="gbfs" if satisficing else "astar",
            core=core,
            memory=MEMORY,
            started=worker.start if worker is not None else None,
            load_limit=load_limit,
        )
    row = replace(row, limit_s=limit)
    if worker is not None:
        worker.join()
        row = replace(row, fast_downward=theirs)
    elif keep_theirs and fast_downward:
        kept = {**carried["fast_downward"]}
        if earlier < limit:
            kept["from_limit_s"] = earlier
        row = replace(row, fast_downward=kept)
    return row.judged(satisficing)


def _fast_downward(domain: Path, problem: Path, limit: float, satisficing: bool) -> dict:
    """Fast Downward's A* with LM-cut (or lama-first) on the case: its figures as a row's side."""
    from hybrid.planning import downward

    searches = (LAMA_FIRST,) if satisficing else downward.SEARCHES
    fd = downward.run(
        domain, problem, search_seconds=limit, searches=searches, wall_seconds=WALL_FACTOR * limit + 600
    )
    side = {**fd.to_dict(), "searches_tried": fd.searches_tried}
    if satisficing:
        side["search"] = "lama-first"
    return side


def _load_child(connection, domain: str, problem: str) -> None:
    try:
        connection.send(_load(Path(domain), Path(problem))[1])
    except BaseException as error:
        connection.send(CaseRow(crash=f"{type(error).__name__}: {error}"))
    finally:
        connection.close()


def _load_in_child(domain: Path, problem: Path, wall: float = 600) -> CaseRow:
    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_load_child, args=(send, str(domain), str(problem)))
    child.start()
    send.close()
    row = receive.recv() if receive.poll(wall) else CaseRow(crash=f"killed after {wall:.0f} s")
    child.join(timeout=5)
    if child.is_alive():
        child.kill()
        child.join()
    return row


# ---------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------


def summary(rows: dict[str, dict], limit: float | None) -> dict:
    """Counts over the rows run at ``limit`` (all rows for the load figures)."""
    loaded = [r for r in rows.values() if r.get("loads")]
    solved_rows = [r for r in rows.values() if r.get("limit_s") == limit and "hybrid" in r]
    both = [r for r in solved_rows if "costs_agree" in r]
    return {
        "cases": len(rows),
        "load": len(loaded),
        "refused": len([r for r in rows.values() if r.get("loads") is False]),
        "crashed": len([r for r in rows.values() if "crash" in r]),
        "load_out_of_time": len([r for r in rows.values() if _load_out_of_time(r)]),
        "solve_cases": len([r for r in rows.values() if r.get("limit_s") == limit]),
        "hybrid_solved": len([r for r in solved_rows if r["hybrid"]["status"] == "solved"]),
        "fd_solved": len(
            [
                r
                for r in rows.values()
                if r.get("limit_s") == limit and r.get("fast_downward", {}).get("status") == "solved"
            ]
        ),
        "both_solved": len(both),
        "costs_agree": len([r for r in both if r["costs_agree"]]),
        "up_valid": len([r for r in solved_rows if r["hybrid"].get("up_valid") is True]),
        "up_invalid": len([r for r in solved_rows if r["hybrid"].get("up_valid") is False]),
        "sas_valid": len([r for r in solved_rows if r["hybrid"].get("sas_valid") is True]),
        "sas_invalid": len([r for r in solved_rows if r["hybrid"].get("sas_valid") is False]),
        "replay_failures": len([r for r in solved_rows if r["hybrid"].get("replays") is False]),
    }


def _load_out_of_time(row: dict) -> bool:
    """Whether hybrid's load of the row's case was stopped at its CPU limit (``--load-limit``)."""
    return row.get("loads") is None and "crash" not in row and row.get("hybrid", {}).get("status") == "limit"


def _cells(side: dict | None) -> list[str]:
    """Cost (length), seconds and expansions of one planner's figures."""
    if not side:
        return ["", "", ""]
    status = side.get("status")
    expanded = str(side.get("expanded") or "")
    if status != "solved":
        return [status, "", expanded]
    seconds = side.get("seconds", side.get("search_seconds"))
    return [f"{side['cost']} ({side['length']})", f"{seconds:.2f}" if seconds is not None else "", expanded]


def markdown(report: dict) -> str:
    rows, limit = report["cases"], report["limit_s"]
    s = report["summary"]
    lines = [
        f"Run {report['date']} on {report['machine']}, Python {report['python']}; commands: "
        + ", ".join(f"`{c}`" for c in dict.fromkeys(map(_in_repository, report["commands"])))
        + f"; raw figures in `bench/results/{report.get('results_file', 'ipc.json')}`.",
        "",
        f"- load survey: {s['load']} of {s['cases']} cases load, {s['refused']} refused"
        + (f", {s['crashed']} stopped (not loaded within the 600 s a case is given)" if s["crashed"] else "")
        + (
            f", {s['load_out_of_time']} stopped at the load's CPU limit (`--load-limit`)"
            if s.get("load_out_of_time")
            else ""
        )
        + ".",
    ]
    if s["solve_cases"]:
        lines += [
            f"- solved at {limit:g} s of search each ({s['solve_cases']} cases): hybrid's A* (LM-cut) "
            f"{s['hybrid_solved']}, Fast Downward's A* (LM-cut) {s['fd_solved']}; both {s['both_solved']}, "
            f"and the optimal costs agree on {s['costs_agree']} of them.",
            "- hybrid's plans: every one replays to the goal on the task"
            + (f" except {s['replay_failures']}" if s["replay_failures"] else "")
            + f"; unified-planning's validator calls {s['up_valid']} valid and {s['up_invalid']} invalid "
            "(the others: its reader does not take the files)"
            + (
                f"; of those, replayed on Fast Downward's translation of the files (hybrid.planning.sas), "
                f"{s['sas_valid']} valid and {s['sas_invalid']} invalid"
                if s.get("sas_valid") or s.get("sas_invalid")
                else ""
            )
            + ".",
        ]
    if s["solve_cases"]:
        lines += [
            "",
            f"Per domain, at {limit:g} s: cases run, solved by hybrid / by Fast Downward, optimal costs that agree"
            " where both solved, and the cases that load of all its cases surveyed.",
            "",
            "| domain | loads | run | hybrid | Fast Downward | agree |",
            "|---|---|---|---|---|---|",
        ]
        domains: dict[str, list[dict]] = {}
        for cid, r in sorted(rows.items()):
            domains.setdefault(cid.split("/")[0], []).append(r)
        for name, group in domains.items():
            run = [r for r in group if r.get("limit_s") == limit]
            mine = sum(r.get("hybrid", {}).get("status") == "solved" for r in run)
            theirs = sum(r.get("fast_downward", {}).get("status") == "solved" for r in run)
            agree = [r["costs_agree"] for r in run if "costs_agree" in r]
            loads = sum(bool(r.get("loads")) for r in group)
            lines.append(
                f"| {name} | {loads}/{len(group)} | {len(run)} | {mine} | {theirs} | "
                + (f"{sum(agree)}/{len(agree)}" if agree else "")
                + " |"
            )
    refused = [(cid, r) for cid, r in rows.items() if r.get("loads") is False]
    if refused:
        lines += ["", "Refused:", "", "| case | error | feature (message) |", "|---|---|---|"]
        for cid, r in refused:
            lines.append(f"| {cid} | {r['error']} | {r['message']} |")
    lines += [
        "",
        "Cost (length), seconds of search and expansions; `—`: not run at this limit. A* with LM-cut for"
        " both, Fast Downward's hmax or blind where its LM-cut refuses the task (the `fd search` column).",
        "",
        "| case | atoms | ops | costs | hybrid | s | expanded | Fast Downward | s | expanded | fd search | agree |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cid, r in sorted(rows.items()):
        if not r.get("loads"):
            detail = r.get("crash") or (
                r["hybrid"]["message"] if _load_out_of_time(r) else f"refused: {r.get('error')}"
            )
            lines.append(f"| {cid} | | | | {detail} | | | | | | | |")
            continue
        costs = "unit" if r["unit_costs"] else "general"
        if r.get("limit_s") != limit:
            lines.append(f"| {cid} | {r['atoms']} | {r['operators']} | {costs} | — | | | — | | | | |")
            continue
        fd = r.get("fast_downward")
        search = fd["search"].replace("astar(", "").rstrip(")").rstrip("(") if fd else ""
        agree = {True: "yes", False: "**NO**"}.get(r.get("costs_agree"), "")
        cells = [cid, str(r["atoms"]), str(r["operators"]), costs, *_cells(r.get("hybrid")), *_cells(fd)]
        lines.append("| " + " | ".join([*cells, search, agree]) + " |")
    return "\n".join(lines)


def compiled_markdown(report: dict) -> str:
    """The survey with the compiled core: coverage beside Fast Downward's and beside the Python A*'s
    (bench/results/ipc.json, the same cases at the same limit), then :func:`markdown`'s tables."""
    rows, limit = report["cases"], report["limit_s"]
    python_rows = json.loads(RESULTS.read_text()).get("cases", {}) if RESULTS.is_file() else {}
    run = {cid: r for cid, r in rows.items() if r.get("limit_s") == limit and "hybrid" in r}

    def solved(row: dict | None, side: str) -> bool:
        return bool(row) and row.get(side, {}).get("status") == "solved"

    mine = sum(solved(r, "hybrid") for r in run.values())
    theirs = sum(solved(r, "fast_downward") for r in run.values())
    loaded = {cid: r for cid, r in run.items() if r.get("loads")}
    theirs_loaded = sum(solved(r, "fast_downward") for r in loaded.values())
    earlier = {cid: python_rows.get(cid) for cid in run if python_rows.get(cid, {}).get("limit_s") == limit}
    python_solved = sum(solved(r, "hybrid") for r in earlier.values())
    python_cases = sum(r["hybrid"].get("core") == "python" for r in run.values())
    earlier_fd = sum(solved(r, "fast_downward") for r in earlier.values())
    lines = [
        f"hybrid's A* on the compiled core (the Python A* on the {python_cases} cases with derived predicates) "
        f"solves **{mine}** of {len(run)} at {limit:g} s of search; Fast Downward's A* with LM-cut in the same run "
        f"**{theirs}** ({theirs_loaded} of the cases hybrid loads)"
        + (f": {mine / theirs_loaded:.0%} of Fast Downward's" if theirs_loaded else "")
        + f". On the same cases at the same limit, the Python A*'s run (`bench/results/ipc.json`, {len(earlier)} "
        f"cases) solved {python_solved}, and Fast Downward {earlier_fd} in that run.",
        "",
        markdown(report),
    ]
    return "\n".join(lines)


def satisficing_markdown(report: dict) -> str:
    """The satisficing comparison: coverage of hybrid's gbfs and of lama-first, and plan costs."""
    import statistics

    rows, limit = report["cases"], report["limit_s"]
    run = {cid: r for cid, r in rows.items() if r.get("limit_s") == limit}
    mine = [cid for cid, r in run.items() if r.get("hybrid", {}).get("status") == "solved"]
    theirs = [cid for cid, r in run.items() if r.get("fast_downward", {}).get("status") == "solved"]
    ratios = [r["cost_ratio"] for r in run.values() if r.get("cost_ratio") is not None]
    loaded = [cid for cid, r in run.items() if r.get("loads")]
    loaded_theirs = [cid for cid in loaded if cid in theirs]
    replays = [r["hybrid"].get("replays") for cid, r in run.items() if cid in mine]
    lines = [
        f"Run {report['date']} on {report['machine']}, Python {report['python']}; commands: "
        + ", ".join(f"`{c}`" for c in dict.fromkeys(map(_in_repository, report["commands"])))
        + f"; raw figures in `bench/results/{report.get('results_file', 'ipc-satisficing.json')}`.",
        "",
        f"- {len(run)} cases at {limit:g} s of search each: hybrid's gbfs (h_FF, preferred operators) solved "
        f"{len(mine)}, Fast Downward's lama-first {len(theirs)}"
        + (f": {len(mine) / len(theirs):.0%} of lama-first's coverage" if theirs else "")
        + (
            f", {len(mine) / len(loaded_theirs):.0%} on the {len(loaded)} cases hybrid loads "
            f"(lama-first solved {len(loaded_theirs)} of them)"
            if loaded_theirs
            else ""
        )
        + f"; both {len(ratios)}.",
        "- plan cost, hybrid over lama-first where both solved: "
        + (
            f"median {statistics.median(ratios):.2f}, from {min(ratios):.2f} to {max(ratios):.2f}"
            if ratios
            else "no case both solved"
        )
        + f"; every hybrid plan replays to the goal: {all(replays) if replays else 'none to replay'}.",
        "",
        "| domain | run | hybrid gbfs | lama-first | cost ratio (median) |",
        "|---|---|---|---|---|",
    ]
    domains: dict[str, list[dict]] = {}
    for cid, r in sorted(run.items()):
        domains.setdefault(cid.split("/")[0], []).append(r)
    for name, group in domains.items():
        solved_mine = sum(r.get("hybrid", {}).get("status") == "solved" for r in group)
        solved_theirs = sum(r.get("fast_downward", {}).get("status") == "solved" for r in group)
        group_ratios = [r["cost_ratio"] for r in group if r.get("cost_ratio") is not None]
        ratio = f"{statistics.median(group_ratios):.2f}" if group_ratios else ""
        lines.append(f"| {name} | {len(group)} | {solved_mine} | {solved_theirs} | {ratio} |")
    return "\n".join(lines)


TOTAL_CASES = 440  # cases.tsv: 88 domains, 5 problems each
COVERAGE_TARGET = 0.9  # issue 24: at least 90 % of Fast Downward's coverage, optimal and satisficing


def survey_markdown(report: dict) -> str:
    """The survey at the issue's limit (``--limit 60 --reuse``): how far it got, the coverage of
    each planner against the targets, then :func:`markdown`'s or :func:`satisficing_markdown`'s
    tables."""
    rows, limit = report["cases"], report["limit_s"]
    run = {cid: r for cid, r in rows.items() if r.get("limit_s") == limit}
    satisficing = report.get("benchmark") == "ipc-satisficing"

    def solved(row: dict, side: str) -> bool:
        return row.get(side, {}).get("status") == "solved"

    def carried(row: dict, side: str) -> bool:
        return "from_limit_s" in row.get(side, {})

    mine = sum(solved(r, "hybrid") for r in run.values())
    theirs = sum(solved(r, "fast_downward") for r in run.values())
    both_carried = sum(carried(r, "hybrid") and carried(r, "fast_downward") for r in run.values())
    one_carried = sum(carried(r, "hybrid") != carried(r, "fast_downward") for r in run.values())
    planner, judge = (
        ("gbfs (h_FF, preferred operators)", "lama-first")
        if satisficing
        else (
            "A* (LM-cut)",
            "A* with LM-cut",
        )
    )
    lines = [
        f"Survey at {limit:g} s of CPU time per planner and case, 2 GB: **{len(run)} of {TOTAL_CASES}** cases"
        + (" so far" if len(run) < TOTAL_CASES else "")
        + f" ({both_carried} settled for both planners by the 10 s run, `{report.get('reused')}`, whose"
        f" solved cases need no re-run; {one_carried} with one planner's 10 s figures kept)."
        + (
            f" The other {TOTAL_CASES - len(run)} are still to run: the same command with `--resume` goes on"
            " where this stopped."
            if len(run) < TOTAL_CASES
            else ""
        ),
        "",
        f"- hybrid's {planner} solved **{mine}**, Fast Downward's {judge} **{theirs}**"
        + (
            f": {mine / theirs:.0%} of its coverage (target: at least {COVERAGE_TARGET:.0%}: "
            + ("met" if mine >= COVERAGE_TARGET * theirs else "not met")
            + (" so far" if len(run) < TOTAL_CASES else "")
            + ")"
            if theirs
            else ""
        )
        + ".",
    ]
    if not satisficing:
        agree = [r["costs_agree"] for r in run.values() if "costs_agree" in r]
        lines.append(
            f"- optimal costs where both solved: {sum(agree)} of {len(agree)} agree, "
            f"{len(agree) - sum(agree)} disagreements (target: 0)."
        )
    reused_rows = (
        json.loads((RESULTS.parent / report["reused"]).read_text())["cases"] if report.get("reused") else {}
    )
    fresh = len(run) - both_carried
    if reused_rows:
        earlier_limit = next(iter(reused_rows.values())).get("limit_s")
        earlier_mine = sum(solved(r, "hybrid") for r in reused_rows.values())
        earlier_theirs = sum(solved(r, "fast_downward") for r in reused_rows.values())
        lines.append(
            (
                f"- only {fresh} of these {len(run)} ran at this limit: the cases are taken easiest first, so the"
                " ratio so far says little of the whole survey's."
                if len(run) < TOTAL_CASES
                else f"- {fresh} of the {len(run)} ran at this limit, the others settled by the lower limit's run."
            )
            + f" At {earlier_limit:g} s on the {len(reused_rows)}"
            f" cases of `{report['reused']}`, hybrid solved {earlier_mine} and Fast Downward {earlier_theirs}"
            + (f" ({earlier_mine / earlier_theirs:.0%})" if earlier_theirs else "")
            + "."
        )
    lines += _what_is_left(run, reused_rows, limit)
    commits: dict[str, int] = {}
    for r in run.values():
        if "hybrid" in r and "from_limit_s" not in r["hybrid"]:
            key = r["hybrid"].get("commit", "before the commit was recorded")
            commits[key] = commits.get(key, 0) + 1
    if commits:
        lines.append(
            "- hybrid's code for the rows run at this limit (each row's `commit`): "
            + ", ".join(f"{key} {n}" for key, n in sorted(commits.items(), key=lambda kv: -kv[1]))
            + "."
        )
    lines += [
        "- hybrid's seconds are CPU seconds of its search where it ran at this limit (`clock: cpu` in the"
        " JSON), wall seconds where the 10 s run's figures are kept (`from_limit_s`); Fast Downward's are its"
        " own search time.",
        "",
        satisficing_markdown(report) if satisficing else markdown(report),
    ]
    return "\n".join(lines)


def _what_is_left(run: dict[str, dict], reused_rows: dict[str, dict], limit: float) -> list[str]:
    """A line on the cases still to run and the CPU time they need at most: each planner a case's
    lower-limit row does not settle runs for up to ``limit`` CPU seconds (the load on top)."""
    if not (IPC_OPT / "cases.tsv").is_file():
        return []
    left = [c["id"] for c in read_cases(IPC_OPT) if c["id"] not in run]
    if not left:
        return []
    groups = {"not in the lower-limit run": 0, "solved there by one planner": 0, "solved by neither": 0}
    sides = 0
    for cid in left:
        row = reused_rows.get(cid)
        if row is None:
            groups["not in the lower-limit run"] += 1
            sides += 2
            continue
        solved = sum(row.get(side, {}).get("status") == "solved" for side in ("hybrid", "fast_downward"))
        groups["solved there by one planner" if solved == 1 else "solved by neither"] += 1
        sides += 2 - solved
    return [
        f"- left: {len(left)} cases ("
        + ", ".join(f"{n} {name}" for name, n in groups.items() if n)
        + f"), {sides} planner runs of at most {limit:g} s of CPU each: at most {sides * limit / 3600:.1f}"
        f" hours of CPU, {sides * limit / 7200:.1f} hours on 2 free cores (the runs of a case go side by"
        " side); the dearest come last, and most of those run to the limit."
    ]


def _commit() -> str | None:
    """The checkout's commit (short), with "+" when the model or the planners (what the survey runs
    of hybrid) have changes not committed."""
    import subprocess

    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "hybrid/model", "hybrid/planning", "hybrid/sim.py"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+" if dirty else "")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=Path, default=IPC_OPT, help="the folder holding cases.tsv")
    parser.add_argument("--limit", type=float, default=60.0, help="seconds of search per planner and case")
    parser.add_argument("--domains", help="comma-separated domain names (default: every domain)")
    parser.add_argument("--first", type=int, help="the first N problems of each domain (default: all 5)")
    parser.add_argument("--load-only", action="store_true", help="only the load survey")
    parser.add_argument(
        "--load-limit",
        type=float,
        help="CPU seconds for hybrid's load (parse, ground) before its search, as Fast Downward's "
        "translator has its own (default: --limit, as its --translate-time-limit; 0: none, only the "
        "wall-clock guard)",
    )
    parser.add_argument("--no-fd", action="store_true", help="without Fast Downward")
    parser.add_argument("--no-validate", action="store_true", help="without unified-planning's validator")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="skip the cases bench/results/ipc.json already has at this limit",
    )
    parser.add_argument(
        "--satisficing",
        action="store_true",
        help="hybrid's gbfs beside Fast Downward's lama-first (results in bench/results/ipc-satisficing.json)",
    )
    parser.add_argument(
        "--core",
        choices=("compiled", "python"),
        default="compiled",
        help="hybrid's A*: the compiled core (results in bench/results/ipc-compiled.json) or the Python A* "
        "(bench/results/ipc.json, the load survey's file too)",
    )
    parser.add_argument(
        "--reuse",
        type=Path,
        help="a results file of a run at a lower limit: a planner that solved a case there keeps its "
        "figures and is not run again (a plan within a lower limit is one within this limit)",
    )
    parser.add_argument(
        "--by-problem",
        action="store_true",
        help="every domain's first chosen problem, then every domain's second, ...: a run stopped "
        "part way has covered every domain alike",
    )
    parser.add_argument(
        "--again",
        help="comma-separated case ids (domain/problem) whose hybrid side runs again, with --resume too "
        "(after a change to its search); Fast Downward's side is kept where it solved",
    )
    parser.add_argument(
        "--run-first",
        help="comma-separated case ids (domain/problem) run before every other chosen case, in this "
        "order (each as the rest are: --again and --reuse apply to it alike)",
    )
    parser.add_argument("--section", help="the docs/ipc.md section to write (default: from the run's kind)")
    parser.add_argument("--out", type=Path, help="the results file (default: bench/results/ipc.json)")
    parser.add_argument("--no-docs", action="store_true", help="do not rewrite docs/ipc.md")
    parser.add_argument(
        "--docs-only", action="store_true", help="rewrite docs/ipc.md from the results, run nothing"
    )
    parser.add_argument(
        "--check-unvalidated",
        action="store_true",
        help="the results' solved cases unified-planning's validator could not check: planned again (the "
        "plan only; twice --limit of CPU) and replayed on Fast Downward's translation (hybrid.planning.sas); "
        "the results and docs rewritten, nothing else run",
    )
    args = parser.parse_args(argv)
    compiled_run = args.core == "compiled" and not (args.satisficing or args.load_only)
    args.out = args.out or (
        RESULTS_SATISFICING if args.satisficing else RESULTS_COMPILED if compiled_run else RESULTS
    )
    render, section = (
        (satisficing_markdown, "ipc-satisficing")
        if args.satisficing
        else (compiled_markdown, "ipc-compiled")
        if compiled_run
        else (markdown, "ipc")
    )
    if not (args.cases / "cases.tsv").is_file():
        print(
            f"bench_ipc: no cases.tsv in {args.cases} (the IPC optimal track is not redistributed)",
            file=sys.stderr,
        )
        return 2
    section = args.section or section
    if args.reuse and not args.load_only:
        render = survey_markdown
    if args.docs_only:
        write_docs(render(json.loads(args.out.read_text())), section=section, path=DOCS)
        return 0
    if args.check_unvalidated:
        report = json.loads(args.out.read_text())
        checked = check_unvalidated(report["cases"], args.cases, 2 * args.limit)
        command = _in_repository(
            "python -m bench.bench_ipc " + " ".join(argv if argv is not None else sys.argv[1:])
        )
        report["commands"] = [c for c in report.get("commands", []) if c != command] + [command]
        report["summary"] = summary(report["cases"], report["limit_s"])
        args.out.write_text(json.dumps(report, indent=1) + "\n")
        print(f"bench_ipc: {len(checked)} plans checked on Fast Downward's translation", file=sys.stderr)
        if not args.no_docs:
            write_docs(render(report), section=section, path=DOCS)
        return 0
    chosen = select(read_cases(args.cases), args.domains, args.first)
    carried_rows = json.loads(args.reuse.read_text()).get("cases", {}) if args.reuse else {}
    if args.by_problem:
        chosen = by_problem(chosen, carried_rows)
    if args.run_first:
        chosen = put_first(chosen, [case_id.strip() for case_id in args.run_first.split(",")])
    load_rows = json.loads(RESULTS.read_text()).get("cases", {}) if RESULTS.is_file() else {}
    before = json.loads(args.out.read_text()) if args.out.is_file() else {}
    rows: dict[str, dict] = before.get("cases", {})
    command = _in_repository(
        "python -m bench.bench_ipc " + " ".join(argv if argv is not None else sys.argv[1:])
    )
    commands = [c for c in before.get("commands", []) if c != command] + [command]
    limit = None if args.load_only else args.limit
    load_limit = args.limit if args.load_limit is None else args.load_limit or None
    again = set(args.again.split(",")) if args.again else set()
    unknown = again - {c["id"] for c in chosen}
    if unknown:
        print(f"bench_ipc: --again names no chosen case: {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    if args.resume:
        if args.load_only:  # every row has the load's figures
            chosen = [c for c in chosen if c["id"] not in rows]
        else:
            chosen = [
                c for c in chosen if c["id"] in again or rows.get(c["id"], {}).get("limit_s", "none") != limit
            ]
    commit = _commit()
    report = None
    if compiled_run and chosen:
        from hybrid.planning.compiled import available, warm_up

        if available():
            warm_up()  # once here: the forked children inherit the compiled core
    for number, case in enumerate(chosen, start=1):
        began = time.perf_counter()
        row = run_case(
            case,
            args.cases,
            args.limit,
            args.load_only,
            not args.no_fd,
            not args.no_validate,
            args.satisficing,
            args.core,
            carried=rows.get(case["id"]) if case["id"] in again else carried_rows.get(case["id"]),
            load_survey=None if args.load_only else load_rows.get(case["id"]),
            again=case["id"] in again,
            load_limit=load_limit,
        )
        if row.hybrid is not None and row.hybrid.from_limit_s is None and row.hybrid.commit is None:
            row = replace(row, hybrid=replace(row.hybrid, commit=commit))
        if args.load_only and case["id"] in rows and rows[case["id"]].get("limit_s") is not None:
            kept = rows[case["id"]]  # keep an earlier solve run's figures beside a new load survey
            rows[case["id"]] = {**kept, **row.to_json()}
        else:
            rows[case["id"]] = row.to_json()
        row = rows[case["id"]]
        mine, fd = row.get("hybrid", {}), row.get("fast_downward", {})
        print(
            f"[{number}/{len(chosen)}] {case['id']}: "
            + ("loads" if row.get("loads") else f"REFUSED {row.get('error') or row.get('crash')}")
            + (f"; hybrid {mine.get('status')} {mine.get('cost')}" if mine else "")
            + (f"; fd {fd.get('status')} {fd.get('cost')}" if fd else "")
            + f" ({time.perf_counter() - began:.1f} s)",
            file=sys.stderr,
            flush=True,
        )
        report = {
            "benchmark": "ipc-satisficing" if args.satisficing else "ipc",
            "date": time.strftime("%Y-%m-%d"),
            "python": platform.python_version(),
            "machine": cpu_description(),
            "commands": commands,
            "limit_s": before.get("limit_s") if args.load_only else limit,
            "cases": dict(sorted(rows.items())),
            "results_file": args.out.name,
            "limits": "each planner's search: the limit in CPU seconds (hybrid's Limits(cpu_time=True), "
            "Fast Downward's --search-time-limit); Fast Downward's translator the same limit of its own "
            "(--translate-time-limit; its CPU seconds in translate_seconds), hybrid's load (parse, "
            "ground) a CPU limit of its own too in the rows with load_limit_s (--load-limit, default the "
            "limit; its CPU seconds in load_cpu_seconds), none but the wall-clock guard in the rows "
            "before (load_seconds, wall); 2 GB of address space (hybrid's whole child process, each of "
            "Fast Downward's parts)",
            **({"reused": args.reuse.name} if args.reuse else {}),
        }
        if not args.satisficing:
            report["summary"] = summary(report["cases"], report["limit_s"])
        args.out.parent.mkdir(parents=True, exist_ok=True)
        partial = args.out.with_suffix(".tmp")  # written whole, then renamed: a killed run resumes
        partial.write_text(json.dumps(report, indent=1) + "\n")
        partial.replace(args.out)
    if report is None:
        print(
            "bench_ipc: nothing to run (every chosen case is in the results at this limit)", file=sys.stderr
        )
        return 0
    table = render(report)
    print(table)
    if not args.no_docs:
        write_docs(table, section=section, path=DOCS)
    return 0


if __name__ == "__main__":
    sys.exit(main())
