"""Cross-check a grounded task against unified-planning's SequentialSimulator.

On seeded random walks from the initial state, both must agree on the set of applicable ground
actions and on every successor state. This is the reference check of :mod:`hybrid.model.ground`.
"""

from __future__ import annotations

import random
import warnings
from dataclasses import dataclass

from hybrid.model.parse import Parsed
from hybrid.model.task import Task


@dataclass
class CrossCheckReport:
    steps: int
    states_checked: int
    mismatches: list[str]


def crosscheck_with_unified_planning(
    parsed: Parsed, task: Task, walks: int, length: int, rng: random.Random
) -> CrossCheckReport:
    from unified_planning.shortcuts import SequentialSimulator

    problem = parsed.up_problem
    checked = parsed.checked
    aliases = checked.aliases  # unique per alias; its inverse is not (one name, two kinds renamed)
    objects = {
        original: problem.object(checked.reader_name("object", original)) for original, _ in task.objects
    }
    fluent_exps = [problem.fluent(a.predicate)(*(objects[x] for x in a.args)) for a in task.atoms]
    actions = {checked.reader_name("action", s.name): s.name for s in task.schemas}
    mismatches: list[str] = []
    steps = states = 0

    def up_state_bits(up_state) -> int:
        bits = 0
        for i, exp in enumerate(fluent_exps):
            if up_state.get_value(exp).is_true():
                bits |= 1 << i
        return bits

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with SequentialSimulator(problem) as simulator:
            for _walk in range(walks):
                up_state = simulator.get_initial_state()
                state = task.initial_state
                if up_state_bits(up_state) != state:
                    mismatches.append("initial states differ")
                    return CrossCheckReport(steps, states, mismatches)
                for _ in range(length):
                    states += 1
                    up_applicable = {}
                    for action, params in _applicable(simulator, problem, up_state):
                        key = (
                            actions[action.name],
                            tuple(aliases.get(p.object().name, p.object().name) for p in params),
                        )
                        up_applicable[key] = (action, params)
                    ours = {(op.schema, op.args) for op in task.operators if op.applicable(state)}
                    if set(up_applicable) != ours:
                        only_up = sorted(set(up_applicable) - ours)[:3]
                        only_ours = sorted(ours - set(up_applicable))[:3]
                        mismatches.append(
                            f"applicable sets differ in {task.describe(state)}: "
                            f"only unified-planning {only_up}, only hybrid {only_ours}"
                        )
                        break
                    if not ours:
                        break
                    key = rng.choice(sorted(ours))
                    op = task.operators[task.operator_index[key]]
                    state = op.apply(state)
                    up_state = simulator.apply(up_state, *up_applicable[key])
                    steps += 1
                    if up_state_bits(up_state) != state:
                        mismatches.append(f"successor of {op.name} differs: hybrid {task.describe(state)}")
                        break
    return CrossCheckReport(steps, states, mismatches)


def _applicable(simulator, problem, up_state):
    """unified-planning's applicable actions; its grounder crashes on some valid domains
    (miconic, for one), so fall back to testing every well-typed parameter tuple."""
    try:
        return list(simulator.get_applicable_actions(up_state))
    except Exception:
        pass
    import itertools

    found = []
    for action in problem.actions:
        domains = [list(problem.objects(p.type)) for p in action.parameters]
        for combo in itertools.product(*domains):
            params = tuple(problem.environment.expression_manager.ObjectExp(o) for o in combo)
            if simulator.is_applicable(up_state, action, params):
                found.append((action, params))
    return found


def validate_with_unified_planning(parsed: Parsed, task: Task, operators: list[int]) -> bool:
    """unified-planning's PlanValidator on a plan given as operator indices of ``task`` (whose goal
    must be the problem's own)."""
    from unified_planning.plans import ActionInstance, SequentialPlan
    from unified_planning.shortcuts import PlanValidator

    problem = parsed.up_problem
    reader_name = parsed.checked.reader_name
    actions = []
    for index in operators:
        op = task.operators[index]
        action = problem.action(reader_name("action", op.schema))
        params = [problem.object(reader_name("object", a)) for a in op.args]
        actions.append(ActionInstance(action, params))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # by name: the kind check refuses action-cost functions left undefined for some arguments
        with PlanValidator(name="sequential_plan_validator") as validator:
            return bool(validator.validate(problem, SequentialPlan(actions)))
