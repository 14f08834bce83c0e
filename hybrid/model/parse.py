"""Parse a PDDL domain and problem into a :class:`LiftedProblem`.

Stage one of the pipeline: :mod:`hybrid.model.sexpr` reads each file into a positioned tree,
:mod:`hybrid.model.check` checks both trees and builds the lifted parts as it goes, and
:func:`parse_texts` assembles them. unified-planning is not imported on this path.

unified-planning's ``PDDLReader`` stays available, for two uses:

* the baselines (pyperplan, Fast Downward) and the cross-checks need its problem object:
  :attr:`Parsed.up_problem` reads the checked text (names renamed where unified-planning would
  reject them, sections in grammar order) on first use;
* as an independent judge: ``parse_texts(..., reader="unified-planning")`` builds the lifted model
  from unified-planning's problem instead, and the tests check that both readers give the same
  grounded task.

Anything unified-planning raises becomes a :class:`~hybrid.errors.HybridError`.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from hybrid.errors import (
    HybridError,
    Location,
    PDDLSyntaxError,
    PDDLWarning,
    UnsupportedFeatureError,
    read_text,
)
from hybrid.model.check import Checked, check_files, declared_unsupported_requirement
from hybrid.model.lifted import FALSE, TRUE, Formula, LiftedEffect, LiftedProblem, Schema
from hybrid.model.sexpr import parse_sexpr

READERS = ("hybrid", "unified-planning")

_environment = None


def _reader_environment():
    """unified-planning's environment used for reading.

    It is unified-planning's global one: its reader builds some expressions (forall effects) in
    the global environment whatever it is given, so a private one fails on valid domains.
    """
    global _environment
    if _environment is None:
        from unified_planning.environment import get_environment

        _environment = get_environment()
        _environment.credits_stream = None
    return _environment


@dataclass(frozen=True)
class Parsed:
    """The lifted model plus what produced it: the checked files, their warnings and (read on
    first use) unified-planning's problem."""

    lifted: LiftedProblem
    checked: Checked

    @property
    def warnings(self) -> tuple[PDDLWarning, ...]:
        return self.checked.warnings

    @cached_property
    def up_problem(self):
        """unified_planning.model.Problem of the same files, names possibly aliased (see
        ``checked.aliases``); raises a HybridError when unified-planning cannot read them."""
        return _read_with_unified_planning(self.checked, self.checked.domain.path, self.checked.problem.path)


def parse_texts(
    domain_text: str,
    problem_text: str,
    domain_path: str | None = None,
    problem_path: str | None = None,
    *,
    reader: str = "hybrid",
) -> Parsed:
    """Check and parse a domain and a problem given as text.

    ``reader`` picks what builds the lifted model: ``"hybrid"`` (the checker's own, the default)
    or ``"unified-planning"`` (its PDDLReader, on the checked text). Warnings about accepted
    non-standard PDDL are issued through :mod:`warnings` and kept in ``Parsed.warnings``.
    """
    if reader not in READERS:
        raise ValueError(f"reader must be one of {READERS}, not {reader!r}")
    domain_tree = _tree(domain_text, domain_path)
    problem_tree = _tree(problem_text, problem_path)
    checked = check_files(domain_tree, domain_text, domain_path, problem_tree, problem_text, problem_path)
    for warning in checked.warnings:
        warning.issue()
    if reader == "hybrid":
        return Parsed(_lifted_from_checked(checked), checked)
    up_problem = _read_with_unified_planning(checked, domain_path, problem_path)
    parsed = Parsed(_to_lifted(checked, up_problem), checked)
    parsed.__dict__["up_problem"] = up_problem  # the cached_property's slot
    return parsed


def _tree(text: str, path: str | None):
    """The file's S-expression tree. A file too malformed to parse that declares a feature hybrid
    does not model is refused for the feature (exit 6), the syntax error named in the hint:
    fixing it would not make the file load."""
    try:
        return parse_sexpr(text, path)
    except PDDLSyntaxError as error:
        unsupported = declared_unsupported_requirement(text, path)
        if unsupported is None:
            raise
        unsupported.hint = (
            f"{unsupported.hint}. The file is also malformed: {error.location}: {error.message}"
        )
        raise unsupported from None


def parse_files(domain_path: str | Path, problem_path: str | Path, *, reader: str = "hybrid") -> Parsed:
    """Check and parse a domain file and a problem file."""
    domain_text = read_text(domain_path, "domain")
    problem_text = read_text(problem_path, "problem")
    return parse_texts(domain_text, problem_text, str(domain_path), str(problem_path), reader=reader)


def _lifted_from_checked(checked: Checked) -> LiftedProblem:
    domain, problem = checked.domain, checked.problem
    schemas = tuple(
        Schema(
            name, parameters, *domain.bodies[name], domain.costs.get(name), domain.cost_locations.get(name)
        )
        for name, parameters in domain.actions.items()
    )
    return LiftedProblem(
        domain_name=domain.name,
        problem_name=problem.name,
        requirements=domain.requirements,
        features=tuple(sorted(problem.features)),
        types=tuple(domain.types.items()),
        objects=tuple(domain.constants.items()) + tuple(problem.objects.items()),
        predicates=tuple(domain.predicates.items()),
        schemas=schemas,
        init=frozenset(problem.init),
        goal=problem.goal,
        metric=problem.metric,
        function_values=tuple(sorted(problem.function_values.items())),
        init_location=problem.init_location,
        axioms=tuple(domain.axioms),
        strata=tuple(sorted(domain.strata.items())),
    )


# ---------------------------------------------------------------------------------------------
# unified-planning's reader
# ---------------------------------------------------------------------------------------------

_LINE = re.compile(r"line:? (\d+), col:? (\d+)")


def _read_with_unified_planning(checked: Checked, domain_path: str | None, problem_path: str | None):
    from unified_planning.io import PDDLReader

    domain_text, problem_text = checked.reader_texts
    reader = PDDLReader(environment=_reader_environment())
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return reader.parse_problem_string(domain_text, problem_text)
    except HybridError:
        raise
    except Exception as exc:  # unified-planning raises many kinds; all are about the input
        blamed = domain_path
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                PDDLReader(environment=_reader_environment()).parse_problem_string(domain_text, None)
            blamed = problem_path
        except Exception:
            pass
        text = " ".join(str(exc).split())
        match = _LINE.search(text)
        location = Location(blamed, int(match.group(1)), int(match.group(2))) if match else Location(blamed)
        # hybrid's checks passed: the file is PDDL hybrid reads, so this is a limit of the reader
        raise UnsupportedFeatureError(
            f"unified-planning's reader cannot read this file: {text}",
            location=location,
            hint="hybrid's own planners (bfs, astar) read it; the pyperplan and Fast Downward "
            "baselines go through unified-planning, which does not accept this construct",
        ) from None


def _to_lifted(checked: Checked, problem) -> LiftedProblem:
    """The lifted model from unified-planning's problem (names mapped back to the files')."""
    aliases = checked.aliases

    def original(name: str) -> str:
        return aliases.get(name, name)

    domain, prob = checked.domain, checked.problem

    def term(node) -> str:
        if node.is_parameter_exp():
            return "?" + node.parameter().name
        if node.is_variable_exp():
            return "?" + node.variable().name
        if node.is_object_exp():
            return original(node.object().name)
        raise UnsupportedFeatureError(
            f"unsupported term {node} (object or numeric fluents)", location=Location(domain.path)
        )

    def formula(node) -> Formula:
        if node.is_and():
            return ("and", tuple(formula(a) for a in node.args))
        if node.is_or():
            return ("or", tuple(formula(a) for a in node.args))
        if node.is_not():
            return ("not", formula(node.arg(0)))
        if node.is_implies():
            return ("or", (("not", formula(node.arg(0))), formula(node.arg(1))))
        if node.is_iff():
            a, b = formula(node.arg(0)), formula(node.arg(1))
            return ("or", (("and", (a, b)), ("and", (("not", a), ("not", b)))))
        if node.is_exists() or node.is_forall():
            variables = tuple(("?" + v.name, original(v.type.name)) for v in node.variables())
            return ("exists" if node.is_exists() else "forall", variables, formula(node.arg(0)))
        if node.is_fluent_exp():
            return ("atom", node.fluent().name, tuple(term(a) for a in node.args))
        if node.is_equals():
            return ("eq", term(node.arg(0)), term(node.arg(1)))
        if node.is_true():
            return TRUE
        if node.is_false():
            return FALSE
        raise UnsupportedFeatureError(f"unsupported expression {node}", location=Location(domain.path))

    from unified_planning.model.metrics import MinimizeActionCosts

    cost_metric = next((m for m in problem.quality_metrics if isinstance(m, MinimizeActionCosts)), None)

    def cost_terms(action) -> tuple | None:
        """The action's cost as hybrid's checker writes it: numbers and (function, terms)."""
        expression = cost_metric.get_action_cost(action)
        if expression is None:
            return None
        terms: list = []
        stack = [expression]
        while stack:
            node = stack.pop()
            if node.is_plus():
                stack.extend(reversed(node.args))
            elif node.is_int_constant() or node.is_real_constant():
                value = node.constant_value()
                if value != 0:
                    terms.append(int(value))
            elif node.is_fluent_exp():
                terms.append((node.fluent().name, tuple(term(a) for a in node.args)))
            else:
                raise UnsupportedFeatureError(
                    f"unsupported action cost {expression} of '{original(action.name)}'",
                    location=Location(domain.path),
                )
        return tuple(terms) or None

    schemas = []
    for action in problem.actions:
        if not hasattr(action, "preconditions"):
            raise UnsupportedFeatureError(
                f"unsupported action kind for '{action.name}'", location=Location(domain.path)
            )
        pre = [formula(p) for p in action.preconditions]
        precondition = pre[0] if len(pre) == 1 else ("and", tuple(pre)) if pre else TRUE
        effects = []
        for effect in action.effects:
            if not effect.is_assignment() or not effect.value.is_bool_constant():
                raise UnsupportedFeatureError(
                    f"unsupported effect '{effect}' in action '{original(action.name)}'",
                    location=Location(domain.path),
                    hint="only true/false effects",
                )
            variables = tuple(("?" + v.name, original(v.type.name)) for v in effect.forall)
            condition = formula(effect.condition) if effect.is_conditional() else TRUE
            effects.append(
                LiftedEffect(
                    variables,
                    condition,
                    effect.fluent.fluent().name,
                    tuple(term(a) for a in effect.fluent.args),
                    effect.value.is_true(),
                )
            )
        parameters = tuple(("?" + p.name, original(p.type.name)) for p in action.parameters)
        cost = cost_terms(action) if cost_metric is not None else None
        schemas.append(Schema(original(action.name), parameters, precondition, tuple(effects), cost))
    # keep the files' declaration order of actions
    order = {name: i for i, name in enumerate(domain.actions)}
    schemas.sort(key=lambda s: order.get(s.name, len(order)))

    init = set()
    function_values = {}
    for fluent_exp, value in problem.explicit_initial_values.items():
        key = (fluent_exp.fluent().name, tuple(term(a) for a in fluent_exp.args))
        if value.is_true():
            init.add(key)
        elif value.is_int_constant() or value.is_real_constant():
            function_values[key] = int(value.constant_value())
    goals = [formula(g) for g in problem.goals]
    goal = goals[0] if len(goals) == 1 else ("and", tuple(goals)) if goals else TRUE

    objects = tuple(domain.constants.items()) + tuple(prob.objects.items())
    return LiftedProblem(
        domain_name=domain.name,
        problem_name=prob.name,
        requirements=domain.requirements,
        features=tuple(sorted(prob.features)),
        types=tuple(domain.types.items()),
        objects=objects,
        predicates=tuple(domain.predicates.items()),
        schemas=tuple(schemas),
        init=frozenset(init),
        goal=goal,
        metric=cost_metric is not None,
        function_values=tuple(sorted(function_values.items())),
    )
