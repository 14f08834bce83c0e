"""pyperplan and Fast Downward through unified-planning, on the same files as hybrid.

* pyperplan (up-pyperplan) knows STRIPS with typing only. Other features are compiled away with
  unified-planning's compilers first (grounding, which also removes equality, then conditional
  effects, disjunctions and negative conditions); when a compiler fails the result says so,
  status UNSUPPORTED, with the reason.
* Fast Downward (up-fast-downward) runs A* with LM-cut; LM-cut refuses conditional effects, so
  tasks with them run A* with hmax (also optimal). unified-planning only reports an optimal plan
  when the problem has a quality metric, so plan length is added as one.

The plan comes back as unified-planning action instances and is mapped onto the task's operators.
``seconds`` is the planner call; compilation time is in ``stats``.
"""

from __future__ import annotations

import time
import warnings

from hybrid.model.parse import Parsed, parse_files
from hybrid.model.task import Task
from hybrid.planner import Limits, PlanResult, Status


def _parsed(task: Task, parsed: Parsed | None) -> Parsed:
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

    problem.clear_quality_metrics()
    problem.add_quality_metric(MinimizeSequentialPlanLength())
    return problem


def _to_operators(task: Task, parsed: Parsed, actions) -> tuple[int, ...]:
    aliases = parsed.checked.aliases
    plan = []
    for instance in actions:
        schema = aliases.get(instance.action.name, instance.action.name)
        args = tuple(aliases.get(p.object().name, p.object().name) for p in instance.actual_parameters)
        key = (schema, args)
        if key not in task.operator_index:
            raise ValueError(
                f"the plan uses ({' '.join((schema, *args))}), which is not an operator of the task"
            )
        plan.append(task.operator_index[key])
    return tuple(plan)


def _solve(
    name: str,
    engine: str,
    params: dict,
    task: Task,
    problem,
    parsed: Parsed,
    limits: Limits,
    compile_seconds: float,
    back,
    optimal_claim: bool,
) -> PlanResult:
    from unified_planning.engines import PlanGenerationResultStatus as S
    from unified_planning.shortcuts import OneshotPlanner

    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with OneshotPlanner(name=engine, params=params) as planner:
                result = planner.solve(problem, timeout=limits.seconds)
    except Exception as exc:  # an engine that refuses the problem, or crashes on it
        return PlanResult(
            Status.UNSUPPORTED,
            name,
            expanded=None,
            generated=None,
            seconds=time.perf_counter() - start,
            message=f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}",
        )
    seconds = time.perf_counter() - start
    stats = {"compile_seconds": round(compile_seconds, 6), "engine_status": result.status.name}
    if optimal_claim and result.status is S.SOLVED_SATISFICING:
        stats["optimality"] = (
            f"{name} is an A* with an admissible heuristic, so optimal; unified-planning "
            "says SOLVED_SATISFICING because it runs the engine as a satisficing one"
        )
    if result.status in (S.SOLVED_OPTIMALLY, S.SOLVED_SATISFICING) and result.plan is not None:
        actions = [back(a) for a in result.plan.actions]
        plan = _to_operators(task, parsed, actions)
        optimal = result.status is S.SOLVED_OPTIMALLY or optimal_claim
        return PlanResult(Status.SOLVED, name, plan, optimal, None, None, seconds=seconds, stats=stats)
    if result.status is S.UNSOLVABLE_PROVEN:
        return PlanResult(
            Status.UNSOLVABLE, name, None, False, None, None, seconds, "proven unsolvable", stats
        )
    if result.status is S.TIMEOUT:
        return PlanResult(
            Status.LIMIT,
            name,
            expanded=None,
            generated=None,
            seconds=seconds,
            stats=stats,
            message="time limit",
        )
    log = " ".join(" ".join(m.message.split())[-200:] for m in result.log_messages or [])
    return PlanResult(
        Status.UNSUPPORTED if result.status is S.UNSUPPORTED_PROBLEM else Status.ERROR,
        name,
        expanded=None,
        generated=None,
        seconds=seconds,
        stats=stats,
        message=f"{result.status.name} {log}".strip(),
    )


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
    name = f"pyperplan-{search}" + (f"({heuristic})" if heuristic else "")
    parsed = _parsed(task, parsed)
    problem = _problem_with_task_goal(task, parsed)
    try:
        problem, back, compile_seconds = _compile_for_pyperplan(problem)
    except Exception as exc:
        return PlanResult(
            Status.UNSUPPORTED,
            name,
            expanded=None,
            generated=None,
            message=f"could not compile the task to STRIPS for pyperplan: {type(exc).__name__}: "
            f"{' '.join(str(exc).split())[:200]}",
        )
    params = {"search": search, "heuristic": heuristic or "blind"}
    return _solve(name, "pyperplan-opt", params, task, problem, parsed, limits, compile_seconds, back, True)


def pyperplan_bfs(task: Task, limits: Limits = Limits(), parsed: Parsed | None = None, **_) -> PlanResult:
    """pyperplan's breadth-first search (optimal for unit costs)."""
    return _pyperplan("bfs", None, task, limits, parsed)


def pyperplan_astar(task: Task, limits: Limits = Limits(), parsed: Parsed | None = None, **_) -> PlanResult:
    """pyperplan's A* with LM-cut."""
    return _pyperplan("astar", "lmcut", task, limits, parsed)


def fast_downward(task: Task, limits: Limits = Limits(), parsed: Parsed | None = None, **_) -> PlanResult:
    """Fast Downward: A* with LM-cut, or with hmax when the task has conditional effects."""
    parsed = _parsed(task, parsed)
    problem = _problem_with_task_goal(task, parsed)
    if problem.kind.has_conditional_effects():
        return _solve(
            "fd-astar(hmax)",
            "fast-downward",
            {"fast_downward_search_config": "astar(hmax())"},
            task,
            problem,
            parsed,
            limits,
            0.0,
            lambda a: a,
            True,
        )
    return _solve(
        "fd-astar(lmcut)", "fast-downward-opt", {}, task, problem, parsed, limits, 0.0, lambda a: a, False
    )
