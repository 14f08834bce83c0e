"""The comparator: a learned (or any) plan against the planner's, step by step.

Verdicts: is the plan valid (every step applicable in turn; if not, the first failing step and its
unmet preconditions), does it reach the goal (if not, which goal literals fail), its length against
the optimum, its redundant steps (each of which can be removed with the plan still valid and still
reaching the goal), the groups of steps that action elimination removes together (a step and the
later steps that only served it, Nakhost and Müller 2010), the first step where it leaves the
reference plan, and whether it is an optimal plan in another order (a permutation of the reference,
or simply another optimal plan).
Classical semantics: the whole plan is executed, even past the goal.

Under action costs "optimal" means cheapest: the plan's cost (the sum of its operators' costs)
against the optimal cost, beside its length against the reference's; on a unit-cost task the two
are the same number.

A plan is given as :class:`~hybrid.plans.PlanStep` objects (from a plan file) or as the task's
operator indices (what ``info["operator"]`` of the environment holds). A given reference plan must
be valid and reach the goal; otherwise :func:`compare` raises a
:class:`~hybrid.errors.PlanFileError` saying where it fails.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

from hybrid.errors import Location, PlanFileError, UsageError
from hybrid.model.task import Task
from hybrid.plans import PlanStep
from hybrid.sim import simulator_of
from hybrid.text import abridge, count

UNREACHABLE_GOAL = (
    "(the goal can never hold: every alternative of it contradicts itself or needs a static fact "
    "that is false)"
)


@dataclass(frozen=True)
class Failure:
    """The first step that cannot be applied."""

    step: int  # 1-based
    action: str
    line: int | None
    missing: list[str]  # atoms that must hold but do not
    forbidden: list[str]  # atoms that must not hold but do
    reason: str


@dataclass(frozen=True)
class Divergence:
    step: int  # 1-based: the first step that differs from the reference
    learned: str | None  # None: the learned plan ended here
    reference: str | None  # None: the reference ended here
    state: list[str]  # the state before that step


@dataclass
class Comparison:
    valid: bool
    reaches_goal: bool
    length: int
    optimal_length: int | None
    optimal: bool | None  # valid, reaches the goal, and as short as the optimum
    length_ratio: float | None
    first_failure: Failure | None
    unmet_goal: list[str]
    redundant_steps: list[int]  # 1-based
    eliminable: list[list[int]]  # 1-based groups removed together by greedy action elimination
    reduced_length: int | None  # length after action elimination
    divergence: Divergence | None
    same_actions_as_reference: bool  # a permutation of the reference plan
    reordered_optimal: bool  # optimal, and not the reference plan itself
    solvable: bool | None = None  # False: the planner proved no plan reaches the goal
    reference: list[str] = field(default_factory=list)
    reference_source: str = ""
    final_state: list[str] = field(default_factory=list)
    cost: int | None = None  # the sum of its operators' costs (None: a step is not an operator)
    optimal_cost: int | None = None  # the cheapest plan's cost; its length under unit costs
    cost_ratio: float | None = None
    unit_costs: bool = True  # every operator costs 1: cost and length are one figure

    def to_dict(self) -> dict:
        return asdict(self)


def _run(task: Task, operators: list[int | None]) -> tuple[int, int | None]:
    """Execute; return (state reached, index of the first step that fails or None)."""
    state = task.initial_state
    sim = simulator_of(task)
    for i, op in enumerate(operators):
        if op is None or not task.operators[op].applicable(state):
            return state, i
        state = sim.successor(state, op)
    return state, None


def _works(task: Task, operators: list[int | None]) -> bool:
    state, failed = _run(task, operators)
    return failed is None and task.goal_reached(state)


def _unmet(task: Task, clauses, state: int) -> tuple[list[str], list[str]]:
    """The literals of the clause closest to holding (fewest unmet), as atoms."""
    best = min(clauses, key=lambda c: (c[0] & ~state).bit_count() + (c[1] & state).bit_count())
    return task.describe(best[0] & ~state), task.describe(best[1] & state)


def as_steps(task: Task, plan: Sequence[PlanStep | int]) -> list[PlanStep]:
    """Plan steps from plan-file steps or operator indices (an index becomes a step without a line)."""
    steps = []
    for item in plan:
        if isinstance(item, PlanStep):
            steps.append(item)
            continue
        index = int(item) if hasattr(item, "__index__") else None  # numpy integers too
        if index is None or not 0 <= index < len(task.operators):
            raise UsageError(
                f"plan step {len(steps) + 1} is {item!r}, not an operator of {task.name}",
                hint=f"give PlanStep objects or operator indices 0..{len(task.operators) - 1}",
            )
        op = task.operators[index]
        steps.append(PlanStep(None, op.schema, tuple(op.args), index))
    return steps


def check_reference(task: Task, steps: list[PlanStep], source: str = "") -> None:
    """Raise PlanFileError unless the reference plan applies step by step and reaches the goal."""
    state, failed = _run(task, [s.operator for s in steps])
    hint = "a reference must be a valid plan that reaches the goal; without one, hybrid's A* gives it"
    if failed is not None:
        step = steps[failed]
        detail = "no reachable state allows it"
        if step.operator is not None:
            missing, forbidden = _unmet(task, task.operators[step.operator].preconditions, state)
            detail = "; ".join(
                [f"needs {' '.join(missing)}"] * bool(missing)
                + [f"must not have {' '.join(forbidden)}"] * bool(forbidden)
            )
        raise PlanFileError(
            f"the reference plan is not valid: step {failed + 1} {step.name} cannot be applied ({detail})",
            location=Location(source or None, step.line, 1 if step.line else None),
            hint=hint,
        )
    if not task.goal_reached(state):
        missing = UNREACHABLE_GOAL
        if task.goal:
            positive, negative = _unmet(task, task.goal, state)
            missing = " ".join(positive + [f"(not {a})" for a in negative])
        raise PlanFileError(
            f"the reference plan does not reach the goal: missing {missing}",
            location=Location(source or None),
            hint=hint,
        )


def compare(
    task: Task,
    steps: Sequence[PlanStep | int],
    reference: Sequence[PlanStep | int] | None = None,
    optimal_length: int | None = None,
    reference_source: str = "",
    optimal_cost: int | None = None,
) -> Comparison:
    """Compare a plan with a reference plan and the optimum.

    ``steps`` and ``reference`` are plan-file steps or operator indices. Without a reference,
    hybrid's A* finds an optimal plan and it is the reference; a given reference must be valid and
    reach the goal (else :class:`~hybrid.errors.PlanFileError`). ``optimal_cost`` is the cheapest
    plan's cost; on a unit-cost task ``optimal_length`` stands for it, and on a task with action
    costs a given reference without ``optimal_cost`` says nothing of the optimum.
    """
    steps = as_steps(task, steps)
    solvable: bool | None = None
    if reference is not None:
        reference_steps = as_steps(task, reference)
        check_reference(task, reference_steps, reference_source)
        reference = [s.operator for s in reference_steps]
        solvable = True
    else:
        from hybrid.planning.planner import Status, astar

        result = astar(task)
        if result.status is Status.SOLVED:
            reference = list(result.plan)
            optimal_length = result.length
            optimal_cost = result.cost
            reference_source = reference_source or result.planner
            solvable = True
        else:
            reference = []
            reference_source = f"{result.planner}: {result.status.value}"
            solvable = False if result.status is Status.UNSOLVABLE else None
    operators = [s.operator for s in steps]
    state, failed = _run(task, operators)
    failure = None
    if failed is not None:
        step = steps[failed]
        if step.operator is None:
            failure = Failure(
                failed + 1,
                step.name,
                step.line,
                [],
                [],
                "no reachable state allows this action (the grounder pruned it)",
            )
        else:
            missing, forbidden = _unmet(task, task.operators[step.operator].preconditions, state)
            failure = Failure(
                failed + 1, step.name, step.line, missing, forbidden, "preconditions do not hold"
            )
    valid = failure is None
    reaches = valid and task.goal_reached(state)
    unmet_goal: list[str] = []
    if valid and not reaches and task.goal:
        missing, forbidden = _unmet(task, task.goal, state)
        unmet_goal = missing + [f"(not {a})" for a in forbidden]
    elif valid and not task.goal:
        unmet_goal = [UNREACHABLE_GOAL]
    redundant = (
        [i + 1 for i in range(len(operators)) if _works(task, operators[:i] + operators[i + 1 :])]
        if reaches
        else []
    )
    eliminable, reduced = _action_elimination(task, operators) if reaches else ([], None)
    divergence = None
    walk = task.initial_state
    for i in range(max(len(operators), len(reference))):
        mine = operators[i] if i < len(operators) else None
        theirs = reference[i] if i < len(reference) else None
        if i >= len(operators) or i >= len(reference) or mine != theirs:
            divergence = Divergence(
                i + 1,
                steps[i].name if i < len(steps) else None,
                task.operators[theirs].name if theirs is not None else None,
                task.describe(walk),
            )
            break
        walk = simulator_of(task).successor(walk, mine)
    unit = task.unit_costs
    if optimal_cost is None and unit:
        optimal_cost = optimal_length
    cost = None if None in operators else task.plan_cost(operators)
    optimal = None
    if optimal_cost is not None:
        optimal = reaches and cost == optimal_cost
    same_actions = valid and Counter(operators) == Counter(reference)
    return Comparison(
        valid=valid,
        reaches_goal=reaches,
        length=len(operators),
        optimal_length=optimal_length,
        optimal=optimal,
        # no ratio against an optimum of 0 (the goal holds at the start): "optimal" says it all
        length_ratio=(len(operators) / optimal_length) if optimal_length and reaches else None,
        first_failure=failure,
        unmet_goal=unmet_goal,
        redundant_steps=redundant,
        eliminable=eliminable,
        reduced_length=reduced,
        divergence=divergence,
        same_actions_as_reference=same_actions,
        reordered_optimal=bool(optimal) and operators != reference,
        reference=[task.operators[i].name for i in reference],
        reference_source=reference_source,
        final_state=task.describe(state),
        solvable=solvable,
        cost=cost,
        optimal_cost=optimal_cost,
        cost_ratio=(cost / optimal_cost) if optimal_cost and reaches and cost is not None else None,
        unit_costs=unit,
    )


def _action_elimination(task: Task, operators: list[int | None]) -> tuple[list[list[int]], int]:
    """Greedy action elimination: try dropping each step together with the later steps that then no
    longer apply; keep the drop when the rest still reaches the goal."""
    kept = list(range(len(operators)))  # positions in the original plan
    groups: list[list[int]] = []
    i = 0
    while i < len(kept):
        state = task.initial_state
        for position in kept[:i]:
            state = simulator_of(task).successor(state, operators[position])
        dropped = [kept[i]]
        rest = []
        for position in kept[i + 1 :]:
            op = operators[position]
            if task.operators[op].applicable(state):
                state = simulator_of(task).successor(state, op)
                rest.append(position)
            else:
                dropped.append(position)
        if task.goal_reached(state):
            groups.append([p + 1 for p in dropped])
            kept = kept[:i] + rest
        else:
            i += 1
    return groups, len(kept)


def render(comparison: Comparison) -> str:
    """The verdict in words."""
    c = comparison
    lines = []
    if c.valid:
        lines.append(f"valid: yes ({count(c.length, 'step')})")
    else:
        f = c.first_failure
        where = f" (line {f.line})" if f.line else ""
        lines.append(f"valid: NO, step {f.step} {f.action}{where} cannot be applied: {f.reason}")
        if f.missing:
            lines.append(f"  needs {' '.join(f.missing)}")
        if f.forbidden:
            lines.append(f"  must not have {' '.join(f.forbidden)}")
    if c.valid:
        lines.append(
            "reaches the goal: yes"
            if c.reaches_goal
            else f"reaches the goal: NO, missing {' '.join(c.unmet_goal)}"
        )
    if not c.unit_costs and c.optimal_cost is not None:
        verdict = "yes" if c.optimal else "no"
        ratio = f", ratio {c.cost_ratio:.2f}" if c.cost_ratio is not None else ""
        if not c.reaches_goal:
            verdict = "no (it does not reach the goal)"
        reference = f", the optimal plan's length {c.optimal_length}" if c.optimal_length is not None else ""
        lines.append(
            f"optimal: {verdict} (cost {c.cost}, optimum {c.optimal_cost}{ratio}; length {c.length}{reference})"
        )
    elif not c.unit_costs:
        pass  # a reference without the optimal cost: nothing to say of optimality
    elif c.optimal_length is not None and c.reaches_goal:
        verdict = "yes" if c.optimal else "no"
        ratio = f", ratio {c.length_ratio:.2f}" if c.length_ratio is not None else ""
        lines.append(f"optimal: {verdict} (length {c.length}, optimum {c.optimal_length}{ratio})")
    elif c.optimal_length is not None:
        lines.append(
            f"optimal: no (it does not reach the goal; length {c.length}, optimum {c.optimal_length})"
        )
    if c.redundant_steps:
        steps = abridge(c.redundant_steps)
        total = f" ({len(c.redundant_steps)} in all)" if len(steps) < len(c.redundant_steps) else ""
        lines.append(f"redundant steps (each removable on its own): {', '.join(map(str, steps))}{total}")
    if c.eliminable:
        groups = "; ".join(abridge([", ".join(map(str, g)) for g in c.eliminable]))  # --json: every group
        lines.append(f"action elimination removes steps {groups} (length {c.length} -> {c.reduced_length})")
    if c.solvable is False:
        lines.append(f"the task has no plan: {c.reference_source} (the reachable states were exhausted)")
    elif c.divergence is None:
        lines.append("same as the reference plan")
    else:
        d = c.divergence
        lines.append(
            f"leaves the reference at step {d.step}: {d.learned or '(plan ends)'} "
            f"instead of {d.reference or '(reference ends)'}"
        )
    if c.reordered_optimal:
        kind = "the reference's actions in another order" if c.same_actions_as_reference else "other actions"
        lines.append(f"an optimal plan in another order ({kind})")
    return "\n".join(lines)
