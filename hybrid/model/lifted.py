"""The lifted model: a domain and problem as plain frozen data, before grounding.

:mod:`hybrid.model.check` builds its parts while checking the files and :mod:`hybrid.model.parse`
assembles it (or, as the tests' independent judge, builds it from unified-planning's parsed
problem); :mod:`hybrid.model.ground` turns it into a :class:`~hybrid.model.task.Task`. Formulas are nested
tuples, so the grounder can walk them without knowing anything of unified-planning:

``("and", (f, ...))``, ``("or", (f, ...))``, ``("not", f)``, ``("atom", predicate, terms)``,
``("eq", term, term)``, ``("forall", variables, f)``, ``("exists", variables, f)``,
``("true",)`` and ``("false",)``; a term is a variable ``"?x"`` or an object name, and
``variables`` is a tuple of ``(variable, type)`` pairs. Effects are flat: each literal carries
the variables of every ``forall`` around it and the condition of its ``when``. An axiom
(``(:derived (above ?x ?y) CONDITION)``) is a rule: its predicate holds of the parameters whenever
the condition does (see :mod:`hybrid.model.axioms`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hybrid.errors import Location

Formula = tuple
TRUE: Formula = ("true",)
FALSE: Formula = ("false",)


@dataclass(frozen=True)
class LiftedEffect:
    """``forall variables: when condition: (not) predicate(terms)``."""

    variables: tuple[tuple[str, str], ...]
    condition: Formula
    predicate: str
    terms: tuple[str, ...]
    add: bool


@dataclass(frozen=True)
class Schema:
    """An action schema: name, typed parameters, precondition and effects."""

    name: str
    parameters: tuple[tuple[str, str], ...]
    precondition: Formula
    effects: tuple[LiftedEffect, ...]
    # the terms its (increase (total-cost) ...) effects add: a number, or (function, terms) whose
    # value :init gives; None when it has none (it costs 0 under a metric, 1 without, as in FD)
    cost: tuple | None = None
    # where its first (increase (total-cost) ...) is written (for errors about its cost)
    cost_location: Location | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Axiom:
    """``(:derived (predicate ?x ...) condition)``: ``predicate`` holds of the parameters in every
    state where ``condition`` does (and, in the least fixpoint of all axioms, nowhere else)."""

    predicate: str
    parameters: tuple[tuple[str, str], ...]
    condition: Formula
    location: Location | None = field(default=None, compare=False)  # where the file writes it


@dataclass(frozen=True)
class LiftedProblem:
    """A domain and one of its problems, names as written in the files (lower-cased)."""

    domain_name: str
    problem_name: str
    requirements: tuple[str, ...]
    features: tuple[str, ...]
    types: tuple[tuple[str, str | None], ...]  # (type, parent); the root "object" has parent None
    objects: tuple[tuple[str, str], ...]  # domain constants first, then problem objects
    predicates: tuple[tuple[str, tuple[str, ...]], ...]  # (name, parameter types)
    schemas: tuple[Schema, ...]
    init: frozenset[tuple[str, tuple[str, ...]]]
    goal: Formula
    # action costs: whether (:metric minimize (total-cost)) makes them count, and the cost
    # functions' values from :init, ((function, objects), value) sorted
    metric: bool = False
    function_values: tuple[tuple[tuple[str, tuple[str, ...]], int], ...] = ()
    init_location: Location | None = field(default=None, compare=False)  # the problem's (:init ...)
    # derived predicates: their axioms in the files' order, and each derived predicate's stratum
    # (hybrid.model.axioms.stratify: a predicate read negatively sits in a lower stratum)
    axioms: tuple[Axiom, ...] = ()
    strata: tuple[tuple[str, int], ...] = ()

    @property
    def derived_predicates(self) -> frozenset[str]:
        return frozenset(name for name, _ in self.strata)

    def objects_of_type(self) -> dict[str, tuple[str, ...]]:
        """Every type mapped to its objects, subtypes included, in object order."""
        return objects_by_type(self.types, self.objects)


def objects_by_type(types, objects) -> dict[str, tuple[str, ...]]:
    """Every type mapped to its objects, subtypes included, in object order.

    ``types`` holds (type, parent) pairs, ``objects`` (object, type) pairs.
    """
    parent = dict(types)
    result: dict[str, list[str]] = {name: [] for name, _ in types}
    for obj, obj_type in objects:
        current: str | None = obj_type
        while current is not None:
            result.setdefault(current, []).append(obj)
            current = parent.get(current)
    return {name: tuple(objs) for name, objs in result.items()}


def is_subtype(types, sub: str, sup: str) -> bool:
    """Whether type ``sub`` is ``sup`` or below it in the (type, parent) hierarchy ``types``."""
    parent = dict(types)
    current: str | None = sub
    while current is not None:
        if current == sup:
            return True
        current = parent.get(current)
    return False
