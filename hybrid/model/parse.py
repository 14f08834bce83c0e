"""Parse a PDDL domain and problem with unified-planning's reader into a :class:`LiftedProblem`.

Stage one of the pipeline. The files are first checked by :mod:`hybrid.model.check` (which gives
file/line errors and renames names unified-planning cannot read); the checked text goes to
unified-planning's ``PDDLReader``; its problem is translated into the plain lifted model that the
grounder reads. Anything unified-planning raises becomes a :class:`~hybrid.errors.HybridError`.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

from hybrid.errors import (
    HybridError,
    Location,
    PDDLSemanticError,
    PDDLSyntaxError,
    UnsupportedFeatureError,
    read_text,
)
from hybrid.model.check import Checked, check_files
from hybrid.model.lifted import FALSE, TRUE, Formula, LiftedEffect, LiftedProblem, Schema
from hybrid.model.sexpr import parse_sexpr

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
    """The lifted model plus what produced it: the checked files and unified-planning's problem."""

    lifted: LiftedProblem
    checked: Checked
    up_problem: object  # unified_planning.model.Problem, names possibly aliased (see checked.aliases)


def parse_texts(
    domain_text: str, problem_text: str, domain_path: str | None = None, problem_path: str | None = None
) -> Parsed:
    """Check and parse a domain and a problem given as text."""
    domain_tree = parse_sexpr(domain_text, domain_path)
    problem_tree = parse_sexpr(problem_text, problem_path)
    checked = check_files(domain_tree, domain_text, domain_path, problem_tree, problem_text, problem_path)
    up_problem = _read_with_unified_planning(checked, domain_path, problem_path)
    lifted = _to_lifted(checked, up_problem)
    return Parsed(lifted, checked, up_problem)


def parse_files(domain_path: str | Path, problem_path: str | Path) -> Parsed:
    """Check and parse a domain file and a problem file."""
    domain_text = read_text(domain_path, "domain")
    problem_text = read_text(problem_path, "problem")
    return parse_texts(domain_text, problem_text, str(domain_path), str(problem_path))


_LINE = re.compile(r"line:? (\d+), col:? (\d+)")


def _read_with_unified_planning(checked: Checked, domain_path: str | None, problem_path: str | None):
    from unified_planning.io import PDDLReader

    reader = PDDLReader(environment=_reader_environment())
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return reader.parse_problem_string(checked.domain_text, checked.problem_text)
    except HybridError:
        raise
    except Exception as exc:  # unified-planning raises many kinds; all are about the input
        blamed = domain_path
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                PDDLReader(environment=_reader_environment()).parse_problem_string(checked.domain_text, None)
            blamed = problem_path
        except Exception:
            pass
        text = " ".join(str(exc).split())
        match = _LINE.search(text)
        location = Location(blamed, int(match.group(1)), int(match.group(2))) if match else Location(blamed)
        error = PDDLSyntaxError if type(exc).__name__.startswith("Parse") else PDDLSemanticError
        raise error(
            f"unified-planning could not read this file: {text}",
            location=location,
            hint="hybrid's own checks passed; this may be a construct unified-planning does not "
            "accept, please report it if the PDDL is valid",
        ) from None


def _to_lifted(checked: Checked, problem) -> LiftedProblem:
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
        schemas.append(Schema(original(action.name), parameters, precondition, tuple(effects)))
    # keep the files' declaration order of actions
    order = {name: i for i, name in enumerate(domain.actions)}
    schemas.sort(key=lambda s: order.get(s.name, len(order)))

    init = set()
    for fluent_exp, value in problem.explicit_initial_values.items():
        if value.is_true():
            init.add((fluent_exp.fluent().name, tuple(term(a) for a in fluent_exp.args)))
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
    )
