"""pyperplan and Fast Downward through unified-planning, on the same files as hybrid.

* pyperplan (up-pyperplan) knows STRIPS with typing only. Other features are compiled away with
  unified-planning's compilers first (grounding, which also removes equality, then conditional
  effects, disjunctions and negative conditions); when a compiler fails the result says so,
  status UNSUPPORTED, with the reason.
* Fast Downward (up-fast-downward) runs A* with LM-cut; LM-cut refuses conditional effects, so
  tasks with them run A* with hmax (also optimal), and tasks whose conditions its translator turns
  into axioms run A* with the blind heuristic (the one that supports axioms safely). unified-planning only reports an optimal plan
  when the problem has a quality metric, so plan length is added as one (the files' own metric,
  the total cost, where the task has action costs; pyperplan knows no costs and refuses them).

The plan comes back as unified-planning action instances and is mapped onto the task's operators.
``seconds`` is the planner call; compilation time is in ``stats``.

Limits: the time limit counts from the call, reading the files included. Fast Downward gets what
is left as unified-planning's timeout (its process is stopped then); pyperplan ignores that
timeout, so it runs, compilation included, in a forked child process that is killed at the limit.
Fast Downward's translator output goes into the call's private temporary folder, so runs from one
working folder at the same time do not share it. A plan that maps back to no operator of the task
(a compiler's own action) is dropped from the plan.
"""

from __future__ import annotations

import multiprocessing
import os
import time
import warnings
from collections.abc import Callable

from hybrid.errors import UnsupportedFeatureError
from hybrid.model.parse import Parsed, parse_files
from hybrid.model.task import Task
from hybrid.planning.planner import Limits, PlanResult, Status


def _parsed(task: Task, parsed: Parsed | None) -> Parsed:
    if task.axioms:
        raise UnsupportedFeatureError(
            "the pyperplan and fd baselines read the problem through unified-planning, whose PDDL "
            "reader does not take derived predicates (:derived), and this task has "
            f"{len(task.axioms)} axioms",
            hint="hybrid's own planners (astar, bfs, gbfs, wastar, anytime) read them; Fast Downward "
            "itself reads them on the files (hybrid.planning.downward.run, as bench/bench_ipc.py does)",
        )
    if parsed is not None:
        return parsed
    if not task.source.get("domain"):
        raise ValueError("the task does not remember its files; pass parsed=")
    return parse_files(task.source["domain"], task.source["problem"])


def _problem_with_task_goal(task: Task, parsed: Parsed):
    """unified-planning's problem, with the task's goal (objectives may set their own)."""
    problem = parsed.up_problem.clone()
    to_alias = {original: alias for alias, original in parsed.checked.aliases.items()}
    em = problem.environment.expression_manager

    def fluent(index: int):
        atom = task.atoms[index]
        args = [problem.object(to_alias.get(a, a)) for a in atom.args]
        return problem.fluent(atom.predicate)(*args)

    def bits(mask: int):
        i = 0
        while mask:
            if mask & 1:
                yield i
            mask >>= 1
            i += 1

    clauses = []
    for pos, neg in task.goal:
        literals = [fluent(i) for i in bits(pos)] + [em.Not(fluent(i)) for i in bits(neg)]
        clauses.append(em.And(literals) if literals else em.TRUE())
    problem.clear_goals()
    problem.add_goal(em.Or(clauses) if len(clauses) != 1 else clauses[0])
    from unified_planning.model.metrics import MinimizeSequentialPlanLength

    if task.unit_costs or not problem.quality_metrics:  # under action costs: the files' own metric
        problem.clear_quality_metrics()
        problem.add_quality_metric(MinimizeSequentialPlanLength())
    return problem


def _to_operators(task: Task, parsed: Parsed, actions) -> tuple[int, ...]:
    """Operator indices of ``(action, (object, ...))`` names as unified-planning spells them."""
    aliases = parsed.checked.aliases
    plan = []
    for action, objects in actions:
        schema = aliases.get(action, action)
        args = tuple(aliases.get(o, o) for o in objects)
        key = (schema, args)
        if key not in task.operator_index:
            raise ValueError(
                f"the plan uses ({' '.join((schema, *args))}), which is not an operator of the task"
            )
        plan.append(task.operator_index[key])
    return tuple(plan)


def _remaining(limits: Limits, began: float) -> float | None:
    """Seconds left of the limit counted from ``began`` (None: unbounded; never below 0)."""
    if limits.seconds is None:
        return None
    return max(0.0, limits.seconds - (time.perf_counter() - began))


def _deadline(limits: Limits, began: float) -> float | None:
    """The ``time.perf_counter()`` value at which the limit counted from ``began`` runs out."""
    return None if limits.seconds is None else began + limits.seconds


def _private_sas_file(planner) -> None:
    """Keep Fast Downward's translator output in this call's private folder.

    up-fast-downward runs Fast Downward in the caller's working folder, where the translator writes
    ``output.sas``: two runs from one folder read each other's file (a solvable task came back
    "proven unsolvable"). unified-planning writes the domain, problem and plan files of a call into a
    fresh temporary folder; ``--sas-file`` puts output.sas there too.
    """
    get_cmd = planner._get_cmd

    def private(domain_filename: str, problem_filename: str, plan_filename: str) -> list[str]:
        cmd = list(get_cmd(domain_filename, problem_filename, plan_filename))
        sas_file = os.path.join(os.path.dirname(os.path.abspath(plan_filename)), "output.sas")
        at = cmd.index("--plan-file")
        return [*cmd[:at], "--sas-file", sas_file, *cmd[at:]]

    planner._get_cmd = private


def _run_engine(engine: str, params: dict, problem, deadline: float | None, back) -> dict:
    """Run one engine on a unified-planning problem until ``deadline`` (a ``time.perf_counter()``
    value; None: unbounded); the outcome as plain data (it may cross a process boundary):
    ``outcome`` (an engine status name, or "refused"), ``actions`` as ``(action, (object, ...))``
    names, ``message``, ``seconds``."""
    from unified_planning.shortcuts import OneshotPlanner

    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with OneshotPlanner(name=engine, params=params) as planner:
                if hasattr(planner, "_get_cmd"):
                    _private_sas_file(planner)
                timeout = None if deadline is None else max(0.0, deadline - time.perf_counter())
                result = planner.solve(problem, timeout=timeout)
    except Exception as exc:  # an engine that refuses the problem, or crashes on it
        return {
            "outcome": "refused",
            "message": f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}",
            "seconds": time.perf_counter() - start,
        }
    actions = []
    if result.plan is not None:
        for instance in result.plan.actions:
            original = back(instance)
            if original is None:
                continue  # a compiler's own action (the disjunction remover's goal action)
            actions.append((original.action.name, tuple(p.object().name for p in original.actual_parameters)))
    log = " ".join(" ".join(m.message.split())[-200:] for m in result.log_messages or [])
    return {
        "outcome": result.status.name,
        "actions": actions if result.plan is not None else None,
        "message": log,
        "seconds": time.perf_counter() - start,
    }


def _result(
    name: str, outcome: dict, task: Task, parsed: Parsed, optimal_claim: bool, stats: dict
) -> PlanResult:
    """The PlanResult of an engine's outcome (see :func:`_run_engine`)."""
    seconds = outcome.get("seconds", 0.0)
    status = outcome["outcome"]
    if status == "refused":
        return PlanResult(Status.UNSUPPORTED, name, seconds=seconds, message=outcome["message"], stats=stats)
    stats = {**stats, "engine_status": status}
    if status == "time-limit":
        return PlanResult(Status.LIMIT, name, seconds=seconds, message="time limit", stats=stats)
    if optimal_claim and status == "SOLVED_SATISFICING":
        stats["optimality"] = (
            f"{name} is an A* with an admissible heuristic, so optimal; unified-planning "
            "says SOLVED_SATISFICING because it runs the engine as a satisficing one"
        )
    if status in ("SOLVED_OPTIMALLY", "SOLVED_SATISFICING") and outcome["actions"] is not None:
        plan = _to_operators(task, parsed, outcome["actions"])
        optimal = status == "SOLVED_OPTIMALLY" or optimal_claim
        return PlanResult(Status.SOLVED, name, plan, optimal, None, None, seconds=seconds, stats=stats)
    if status == "UNSOLVABLE_PROVEN":
        return PlanResult(
            Status.UNSOLVABLE, name, None, False, None, None, seconds, "proven unsolvable", stats
        )
    if status == "UNSOLVABLE_INCOMPLETELY":
        return PlanResult(
            Status.UNSOLVABLE_UNPROVEN,
            name,
            seconds=seconds,
            message="the engine found no plan but does not claim a proof",
            stats=stats,
        )
    if status == "TIMEOUT":
        return PlanResult(Status.LIMIT, name, seconds=seconds, message="time limit", stats=stats)
    return PlanResult(
        Status.UNSUPPORTED if status == "UNSUPPORTED_PROBLEM" else Status.ERROR,
        name,
        seconds=seconds,
        stats=stats,
        message=f"{status} {outcome.get('message', '')}".strip(),
    )


def _in_child_process(work: Callable[[], dict], timeout: float | None) -> dict:
    """``work()`` in a forked child process, killed when it runs past ``timeout`` seconds (then the
    outcome is "time-limit"). pyperplan runs in-process and ignores unified-planning's timeout; a
    child process is the only way to stop it. Without fork (Windows), it runs here, unbounded."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return work()
    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)

    def child() -> None:
        try:
            send.send(work())
        except BaseException as exc:  # the parent must hear from its child whatever happens
            send.send({"outcome": "refused", "message": f"{type(exc).__name__}: {exc}"[:300]})

    start = time.perf_counter()
    process = context.Process(target=child, daemon=True)
    process.start()
    send.close()
    try:
        if receive.poll(timeout):
            try:
                return receive.recv()
            except EOFError:
                return {"outcome": "ERROR", "message": f"the planner process died (exit {process.exitcode})"}
        return {"outcome": "time-limit", "seconds": time.perf_counter() - start}
    finally:
        if process.is_alive():
            process.kill()
        process.join()
        receive.close()


def _compile_for_pyperplan(problem):
    """Compile away what pyperplan lacks; returns (problem, map back, seconds)."""
    from unified_planning.engines import CompilationKind
    from unified_planning.shortcuts import Compiler

    start = time.perf_counter()
    maps = []
    kind = problem.kind
    steps = []
    if (
        kind.has_equalities()
        or kind.has_existential_conditions()
        or kind.has_universal_conditions()
        or kind.has_conditional_effects()
        or kind.has_forall_effects()
    ):
        steps.append(("fast-downward-reachability-grounder", CompilationKind.GROUNDING))
    steps += [
        ("up_conditional_effects_remover", CompilationKind.CONDITIONAL_EFFECTS_REMOVING),
        ("up_disjunctive_conditions_remover", CompilationKind.DISJUNCTIVE_CONDITIONS_REMOVING),
        ("up_negative_conditions_remover", CompilationKind.NEGATIVE_CONDITIONS_REMOVING),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for engine, kind_needed in steps:
            kind = problem.kind
            needed = {
                CompilationKind.GROUNDING: True,
                CompilationKind.CONDITIONAL_EFFECTS_REMOVING: kind.has_conditional_effects(),
                CompilationKind.DISJUNCTIVE_CONDITIONS_REMOVING: kind.has_disjunctive_conditions(),
                CompilationKind.NEGATIVE_CONDITIONS_REMOVING: kind.has_negative_conditions(),
            }[kind_needed]
            if not needed:
                continue
            with Compiler(name=engine) as compiler:
                result = compiler.compile(problem, kind_needed)
            problem = result.problem
            maps.append(result.map_back_action_instance)

    def back(instance):
        for map_back in reversed(maps):
            instance = map_back(instance)
        return instance

    return problem, back, time.perf_counter() - start


def _pyperplan(
    search: str, heuristic: str | None, task: Task, limits: Limits, parsed: Parsed | None
) -> PlanResult:
    began = time.perf_counter()
    name = f"pyperplan-{search}" + (f"({heuristic})" if heuristic else "")
    parsed = _parsed(task, parsed)
    problem = _problem_with_task_goal(task, parsed)
    params = {"search": search, "heuristic": heuristic or "blind"}

    def work() -> dict:
        try:
            compiled, back, compile_seconds = _compile_for_pyperplan(problem)
        except Exception as exc:
            return {
                "outcome": "refused",
                "message": "could not compile the task to STRIPS for pyperplan: "
                f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}",
            }
        return {
            **_run_engine("pyperplan-opt", params, compiled, None, back),
            "compile_seconds": compile_seconds,
        }

    outcome = _in_child_process(work, _remaining(limits, began))
    stats = {"compile_seconds": round(outcome.get("compile_seconds", 0.0), 6)}
    return _result(name, outcome, task, parsed, True, stats)


def pyperplan_bfs(task: Task, limits: Limits = Limits(), parsed: Parsed | None = None, **_) -> PlanResult:
    """pyperplan's breadth-first search (optimal for unit costs)."""
    return _pyperplan("bfs", None, task, limits, parsed)


def pyperplan_astar(task: Task, limits: Limits = Limits(), parsed: Parsed | None = None, **_) -> PlanResult:
    """pyperplan's A* with LM-cut."""
    return _pyperplan("astar", "lmcut", task, limits, parsed)


def fast_downward(task: Task, limits: Limits = Limits(), parsed: Parsed | None = None, **_) -> PlanResult:
    """Fast Downward: A* with LM-cut, or with hmax when the task has conditional effects; A* with
    the blind heuristic when its translator compiles a condition into axioms, which neither LM-cut
    nor hmax supports (universal or negated complex conditions, as in the IPC fridge domain)."""
    began = time.perf_counter()
    parsed = _parsed(task, parsed)
    problem = _problem_with_task_goal(task, parsed)
    if problem.kind.has_conditional_effects():
        name, engine, params, claim = (
            "fd-astar(hmax)",
            "fast-downward",
            {"fast_downward_search_config": "astar(hmax())"},
            True,
        )
    else:
        name, engine, params, claim = "fd-astar(lmcut)", "fast-downward-opt", {}, False
    outcome = _run_engine(engine, params, problem, _deadline(limits, began), lambda a: a)
    if outcome["outcome"] == "UNSUPPORTED_PROBLEM" and "support axioms" in outcome.get("message", ""):
        name, claim = "fd-astar(blind)", True
        blind = {"fast_downward_search_config": "astar(blind())"}
        outcome = _run_engine("fast-downward", blind, problem, _deadline(limits, began), lambda a: a)
    return _result(name, outcome, task, parsed, claim, {"compile_seconds": 0.0})
