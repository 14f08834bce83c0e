"""Ground a lifted problem into a :class:`~hybrid.model.task.Task`.

Stage two of the pipeline. Quantifiers are expanded over the objects of their type and, while they
are, facts of static predicates (never changed by an action) and equalities between objects are
evaluated and folded away, so a ``forall`` over a static relation shrinks to the objects it holds
for before anything is multiplied out. Conditions are then brought to disjunctive normal form once
per schema. When a schema's condition is still too large in that form (a ``forall`` over an
implication that mentions a parameter), it is grounded one parameter binding at a time instead: the
binding fixes the static facts, and the ground condition is small. A ground condition that is still
too large is compiled with auxiliary atoms (see :meth:`_Grounder._compile_wide`): each disjunction
inside it becomes an atom that every operator keeps equal to the disjunction, so plans and their
lengths are those of the original task.

Axioms (derived predicates) are grounded with the actions: each is joined like an action whose one
effect adds its derived atom (with its negative conditions relaxed away, as the delete relaxation
does), so the reachable derived atoms and the ground rules come out of the same fixpoint. Each
clause of a ground axiom's condition becomes one :class:`~hybrid.model.task.Axiom`, in its
predicate's stratum; the initial state's derived atoms are evaluated at the end.

Operators are found by a semi-naive, indexed join of each precondition clause with the facts
reachable so far, repeated to the fixpoint of the delete relaxation: each round joins only with the
facts new in the round before, and every literal after the first is looked up by its bound
arguments, so grounding costs about as much as the operators and facts it produces. Only operators
and atoms that some reachable state can use are kept. Atoms are ordered by predicate (declaration
order) and then by their objects' order, operators by schema and then arguments: the same files
always give the same task.
"""

from __future__ import annotations

import gc
import itertools
from collections.abc import Callable, Iterable
from dataclasses import replace
from operator import itemgetter

from hybrid.errors import PDDLSemanticError, UnsupportedFeatureError
from hybrid.model.axioms import AxiomEvaluator
from hybrid.model.lifted import TRUE as LIFTED_TRUE
from hybrid.model.lifted import LiftedEffect, LiftedProblem, Schema
from hybrid.model.task import Atom, Axiom, ConditionalEffect, Operator, Parameter, SchemaInfo, Task

MAX_LIFTED_CLAUSES = 512  # above this, a schema's condition is grounded one binding at a time
MAX_CLAUSES = 20_000  # above this, a ground condition is compiled with auxiliary atoms
AUX_PREDICATE = "hybrid-aux"
AXIOM_SCHEMA = "hybrid-axiom"  # the axioms' stand-in schemas while grounding (never in the Task)  # auxiliary atoms are hybrid-aux-1, hybrid-aux-2, ... (no arguments)

# A literal: (positive, kind, predicate_or_None, terms); kind is "atom" or "eq".
Literal = tuple[bool, str, str | None, tuple[str, ...]]
Clause = tuple[Literal, ...]
GroundAtom = tuple[str, tuple[str, ...]]
GroundClause = tuple[tuple[GroundAtom, ...], tuple[GroundAtom, ...]]

TRUE = ("true",)
FALSE = ("false",)


class _TooLarge(Exception):
    """A disjunctive normal form grew past its limit."""


# ---------------------------------------------------------------------------------------------
# Formulas: negation normal form, DNF
# ---------------------------------------------------------------------------------------------


def _nnf(formula: tuple, negate: bool = False) -> tuple:
    kind = formula[0]
    if kind == "not":
        return _nnf(formula[1], not negate)
    if kind in ("and", "or"):
        flipped = {"and": "or", "or": "and"}[kind] if negate else kind
        return (flipped, tuple(_nnf(f, negate) for f in formula[1]))
    if kind == "true":
        return FALSE if negate else formula
    if kind == "false":
        return TRUE if negate else formula
    return ("not", formula) if negate else formula


def _dnf(formula: tuple, limit: int) -> list[frozenset[Literal]]:
    """Clauses (sets of literals) whose disjunction is the NNF formula; :class:`_TooLarge` past ``limit``."""
    kind = formula[0]
    if kind == "true":
        return [frozenset()]
    if kind == "false":
        return []
    if kind == "or":
        out: list[frozenset[Literal]] = []
        for f in formula[1]:
            out.extend(_dnf(f, limit))
            if len(out) > limit:
                raise _TooLarge
        return _dedupe(out)
    if kind == "and":
        clauses = [frozenset()]
        for f in formula[1]:
            part = _dnf(f, limit)
            if len(clauses) * len(part) > limit:
                raise _TooLarge
            clauses = _dedupe([a | b for a in clauses for b in part])
        return clauses
    positive = kind != "not"
    inner = formula if positive else formula[1]
    if inner[0] == "atom":
        return [frozenset([(positive, "atom", inner[1], inner[2])])]
    if inner[0] == "eq":
        return [frozenset([(positive, "eq", None, (inner[1], inner[2]))])]
    raise AssertionError(f"unexpected formula {formula}")  # _nnf leaves only literals here


def _dedupe(items: Iterable) -> list:
    seen, out = set(), []
    for item in items:
        if item not in seen:
            seen.add(item)
            out.append(item)
    return out


def _conjunct_literals(formula: tuple) -> Clause:
    """The literals that every clause of the NNF formula contains (its top-level conjuncts)."""
    kind = formula[0]
    if kind == "and":
        out: list[Literal] = []
        for f in formula[1]:
            out.extend(_conjunct_literals(f))
        return tuple(out)
    if kind in ("atom", "eq", "not"):
        clauses = _dnf(formula, 1)
        return tuple(clauses[0])
    return ()


def _getter(indices: tuple[int, ...]) -> Callable[[tuple], tuple]:
    """A function picking ``indices`` out of a tuple, always as a tuple."""
    if not indices:
        return lambda values: ()
    if len(indices) == 1:
        i = indices[0]
        return lambda values: (values[i],)
    return itemgetter(*indices)


# ---------------------------------------------------------------------------------------------
# The join
# ---------------------------------------------------------------------------------------------


class _Facts:
    """Reached facts by predicate, with hash indexes on bound argument positions (built on demand)."""

    def __init__(self) -> None:
        self.by_predicate: dict[str, set[tuple[str, ...]]] = {}
        self.indexes: dict[str, dict[tuple[int, ...], dict[tuple[str, ...], list[tuple[str, ...]]]]] = {}

    def add(self, predicate: str, args: tuple[str, ...]) -> bool:
        known = self.by_predicate.setdefault(predicate, set())
        if args in known:
            return False
        known.add(args)
        for positions, index in self.indexes.get(predicate, {}).items():
            index.setdefault(tuple(args[i] for i in positions), []).append(args)
        return True

    def index(
        self, predicate: str, positions: tuple[int, ...]
    ) -> dict[tuple[str, ...], list[tuple[str, ...]]]:
        by_positions = self.indexes.setdefault(predicate, {})
        index = by_positions.get(positions)
        if index is None:
            index = {}
            for args in self.by_predicate.get(predicate, ()):
                index.setdefault(tuple(args[i] for i in positions), []).append(args)
            by_positions[positions] = index
        return index


class _Join:
    """All parameter bindings of one schema that satisfy one clause's positive literals (joined with
    the reached facts) and its static literals and (in)equalities (checked)."""

    def __init__(self, grounder: _Grounder, params: tuple[tuple[str, str], ...], clause: Clause):
        names = [name for name, _ in params]
        self.n = len(names)
        self.position = {name: i for i, name in enumerate(names)}
        self.domains = [grounder.objects_of_type.get(t, ()) for _, t in params]
        self.domain_sets = [frozenset(d) for d in self.domains]
        self.positives = [(lit[2], lit[3]) for lit in clause if lit[0] and lit[1] == "atom"]
        self.predicates = {pred for pred, _ in self.positives}
        self.checks = [
            lit
            for lit in clause
            if not (lit[0] and lit[1] == "atom") and (lit[1] == "eq" or lit[2] in grounder.static)
        ]
        self.static = grounder.static
        self.static_facts = grounder.static_facts
        # each check as (positive, is equality, predicate, ((is variable, position or constant), ...))
        self.compiled_checks = [
            (
                positive,
                kind == "eq",
                pred,
                tuple((True, self.position[t]) if t.startswith("?") else (False, t) for t in terms),
            )
            for positive, kind, pred, terms in self.checks
        ]
        self.plans = [self._plan(i) for i in range(len(self.positives))]
        # per plan: the checks that can be made after each step (all their variables bound), and
        # those left for the end (a variable no positive literal binds)
        self.check_plans = [self._check_plan(steps) for steps in self.plans]

    def _plan(self, first: int) -> list:
        """The order of the positive literals when literal ``first`` is matched first, and for each
        the positions looked up in an index, how to build the key and which variables it binds."""

        def variables(i: int) -> set[int]:
            return {self.position[t] for t in self.positives[i][1] if t.startswith("?")}

        def known(i: int, bound: set[int]) -> int:
            terms = self.positives[i][1]
            return sum(1 for t in terms if not t.startswith("?") or self.position[t] in bound)

        order, bound = [first], variables(first)
        rest = [i for i in range(len(self.positives)) if i != first]
        while rest:  # greedy: next the literal with the most bound arguments, static ones first
            best = min(rest, key=lambda i: (-known(i, bound), self.positives[i][0] not in self.static, i))
            order.append(best)
            rest.remove(best)
            bound |= variables(best)
        steps = []
        bound = set()
        for i in order:
            pred, terms = self.positives[i]
            key_positions, key_parts, binds = [], [], []
            seen_here: dict[int, int] = {}
            for pos, term in enumerate(terms):
                if not term.startswith("?"):
                    key_positions.append(pos)
                    key_parts.append((False, term))
                elif self.position[term] in bound:
                    key_positions.append(pos)
                    key_parts.append((True, self.position[term]))
                elif self.position[term] in seen_here:
                    binds.append((pos, self.position[term], True))  # repeated variable: must be equal
                else:
                    seen_here[self.position[term]] = pos
                    binds.append((pos, self.position[term], False))
            bound.update(seen_here)
            steps.append((pred, tuple(key_positions), tuple(key_parts), tuple(binds)))
        return steps

    def _check_plan(self, steps: list) -> tuple[list[list], list]:
        """The checks to make after each of ``steps`` (the first step after which all their
        variables are bound) and those left to :meth:`_complete`."""
        bound: set[int] = set()
        after: list[list] = []
        placed: set[int] = set()
        for _, _, key_parts, binds in steps:
            bound.update(var for _, var, _ in binds)
            bound.update(v for is_var, v in key_parts if is_var)
            now = []
            for k, check in enumerate(self.compiled_checks):
                if k not in placed and all(not is_var or v in bound for is_var, v in check[3]):
                    placed.add(k)
                    now.append(check)
            after.append(now)
        late = [check for k, check in enumerate(self.compiled_checks) if k not in placed]
        return after, late

    def _passes(self, binding: list, checks) -> bool:
        static_facts = self.static_facts
        for positive, is_eq, pred, spec in checks:
            values = tuple(binding[v] if is_var else v for is_var, v in spec)
            holds = values[0] == values[1] if is_eq else values in static_facts[pred]
            if holds != positive:
                return False
        return True

    def bindings(
        self, facts: _Facts, first: int, seeds: Iterable[tuple[str, ...]]
    ) -> Iterable[tuple[str, ...]]:
        """Bindings whose literal ``first`` matches one of ``seeds`` (the others any reached fact).

        A static literal or an (in)equality is checked as soon as the join has bound all its
        variables, so a partial binding that breaks it is not extended any further (organic
        synthesis' actions have 30 parameters and dozens of inequalities)."""
        if not self.positives:
            yield from self._complete([None] * self.n, self.compiled_checks)
            return
        steps = self.plans[first]
        checks_after, late = self.check_plans[first]
        passes = self._passes
        pred, key_positions, key_parts, binds = steps[0]
        partial = []
        empty = [None] * self.n
        now = checks_after[0]
        for fact in seeds:
            if any(fact[p] != v for p, (is_var, v) in zip(key_positions, key_parts, strict=True)):
                continue
            binding = self._extend(empty, fact, binds)
            if binding is not None and (not now or passes(binding, now)):
                partial.append(binding)
        for step, (pred, key_positions, key_parts, binds) in enumerate(steps[1:], start=1):
            if not partial:
                return
            index = facts.index(pred, key_positions)
            extended = []
            now = checks_after[step]
            for binding in partial:
                key = tuple(binding[v] if is_var else v for is_var, v in key_parts)
                for fact in index.get(key, ()):
                    new = self._extend(binding, fact, binds)
                    if new is not None and (not now or passes(new, now)):
                        extended.append(new)
            partial = extended
        for binding in partial:
            yield from self._complete(binding, late)

    def _extend(self, binding: list, fact: tuple[str, ...], binds) -> list | None:
        new = list(binding)
        domain_sets = self.domain_sets
        for pos, var, repeated in binds:
            value = fact[pos]
            if repeated:
                if new[var] != value:
                    return None
            elif value not in domain_sets[var]:
                return None
            else:
                new[var] = value
        return new

    def _complete(self, binding: list, checks) -> Iterable[tuple[str, ...]]:
        """Every full binding extending ``binding`` over its free variables' domains that passes
        ``checks`` (the ones the join could not make)."""
        free = [i for i, v in enumerate(binding) if v is None]
        combos = itertools.product(*(self.domains[i] for i in free)) if free else ((),)
        static_facts = self.static_facts
        for combo in combos:
            full = list(binding)
            for i, value in zip(free, combo, strict=True):
                full[i] = value
            ok = True
            for positive, is_eq, pred, spec in checks:
                values = tuple(full[v] if is_var else v for is_var, v in spec)
                holds = values[0] == values[1] if is_eq else values in static_facts[pred]
                if holds != positive:
                    ok = False
                    break
            if ok:
                yield tuple(full)


# ---------------------------------------------------------------------------------------------
# Grounding
# ---------------------------------------------------------------------------------------------


class _Template:
    """A lifted clause compiled for fast instantiation: each literal's arguments as tuple indices."""

    def __init__(self, clause: Clause, slots: dict[str, int], constants: dict[str, int], static: set[str]):
        self.constants = tuple(constants)
        self.literals = []
        for positive, kind, pred, terms in clause:
            indices = tuple(slots[t] if t.startswith("?") else constants[t] for t in terms)
            code = 2 if kind == "eq" else (1 if pred in static else 0)
            self.literals.append((code, positive, pred, _getter(indices)))


class _Grounder:
    def __init__(self, lifted: LiftedProblem, n_schemas: int | None = None):
        """``lifted.schemas[n_schemas:]`` stand for its axioms (see :func:`ground`)."""
        self.lifted = lifted
        self.n_schemas = len(lifted.schemas) if n_schemas is None else n_schemas
        self.derived = lifted.derived_predicates
        self.objects_of_type = lifted.objects_of_type()
        self.object_order = {name: i for i, (name, _) in enumerate(lifted.objects)}
        self.predicate_order = {name: i for i, (name, _) in enumerate(lifted.predicates)}
        changed = {e.predicate for s in lifted.schemas for e in s.effects} | self.derived
        self.static = {name for name, _ in lifted.predicates if name not in changed}
        self.static_facts: dict[str, set[tuple[str, ...]]] = {p: set() for p in self.static}
        self.init_fluents: set[GroundAtom] = set()
        for pred, args in lifted.init:
            if pred in self.static:
                self.static_facts.setdefault(pred, set()).add(args)
            else:
                self.init_fluents.add((pred, args))
        # auxiliary atoms, in creation order (inner ones first), each with its definition in DNF
        self.aux_definitions: dict[GroundAtom, list[GroundClause]] = {}
        self.aux_of_clauses: dict[tuple, GroundAtom] = {}

    # -- formulas -----------------------------------------------------------------------------
    def _fold(self, formula: tuple, binding: dict[str, str]) -> tuple:
        """Substitute ``binding``, expand quantifiers over their objects and fold in what is known
        statically (static facts, equalities of objects), short-circuiting and/or as it goes."""
        kind = formula[0]
        if kind == "atom":
            terms = tuple(binding.get(t, t) for t in formula[2])
            if formula[1] in self.static and not any(t.startswith("?") for t in terms):
                return TRUE if terms in self.static_facts[formula[1]] else FALSE
            return ("atom", formula[1], terms)
        if kind == "eq":
            a, b = binding.get(formula[1], formula[1]), binding.get(formula[2], formula[2])
            if a == b:
                return TRUE
            if not a.startswith("?") and not b.startswith("?"):
                return FALSE
            return ("eq", a, b)
        if kind == "not":
            inner = self._fold(formula[1], binding)
            if inner[0] in ("true", "false"):
                return FALSE if inner[0] == "true" else TRUE
            return ("not", inner)
        if kind in ("and", "or", "forall", "exists"):
            conjunction = kind in ("and", "forall")
            if kind in ("and", "or"):
                parts: Iterable[tuple] = (self._fold(f, binding) for f in formula[1])
            else:
                parts = self._expand(formula, binding)
            absorbing, neutral = ("false", "true") if conjunction else ("true", "false")
            kept = []
            for part in parts:
                if part[0] == absorbing:
                    return part
                if part[0] != neutral:
                    kept.append(part)
            if not kept:
                return TRUE if conjunction else FALSE
            return kept[0] if len(kept) == 1 else ("and" if conjunction else "or", tuple(kept))
        return formula

    def _expand(self, formula: tuple, binding: dict[str, str]) -> Iterable[tuple]:
        names = [name for name, _ in formula[1]]
        domains = [self.objects_of_type.get(t, ()) for _, t in formula[1]]
        for combo in itertools.product(*domains):
            local = dict(binding)
            local.update(zip(names, combo, strict=True))
            yield self._fold(formula[2], local)

    def _lifted_clauses(self, formula: tuple) -> list[Clause] | None:
        """The DNF clauses of a lifted condition, or None when it is too large to write out liftedly."""
        try:
            clauses = _dnf(_nnf(self._fold(formula, {})), MAX_LIFTED_CLAUSES)
        except _TooLarge:
            return None
        return _dedupe(tuple(sorted(c, key=repr)) for c in clauses)

    def _ground_condition(self, formula: tuple, binding: dict[str, str]) -> list[GroundClause]:
        """The ground DNF of a condition under a full binding; wide parts become auxiliary atoms."""
        folded = _nnf(self._fold(formula, binding))
        try:
            clauses = _dnf(folded, MAX_CLAUSES)
        except _TooLarge:
            try:
                clauses = _dnf(self._compile_wide(folded), MAX_CLAUSES)
            except _TooLarge:
                raise UnsupportedFeatureError(
                    f"a condition has more than {MAX_CLAUSES} alternatives even with auxiliary atoms",
                    hint="split the action into several actions",
                ) from None
        return _dedupe(_ground_clause(c) for c in clauses)

    def _compile_wide(self, formula: tuple) -> tuple:
        """An equivalent NNF formula with a small DNF: every disjunction under a conjunction is
        replaced by an auxiliary atom defined as that disjunction (inner ones first)."""
        kind = formula[0]
        if kind == "or":
            return ("or", tuple(self._compile_wide(f) for f in formula[1]))
        if kind != "and":
            return formula
        parts = []
        for f in formula[1]:
            part = self._compile_wide(f)
            try:
                clauses = _dnf(part, 1)
            except _TooLarge:
                parts.append(("atom", self._aux_atom(part), ()))
                continue
            parts.extend(_literal_formula(lit) for lit in (clauses[0] if clauses else ()))
            if not clauses:
                return FALSE
        return ("and", tuple(parts))

    def _aux_atom(self, formula: tuple) -> str:
        """The predicate of the auxiliary atom that stands for ``formula`` (made on first use)."""
        try:
            clauses = _dedupe(_ground_clause(c) for c in _dnf(formula, MAX_CLAUSES))
        except _TooLarge:
            raise UnsupportedFeatureError(
                f"a condition has a disjunction with more than {MAX_CLAUSES} clauses in disjunctive "
                "normal form, even after static facts are folded in",
                hint="split the action or rewrite nested or/exists inside forall",
            ) from None
        key = tuple(clauses)
        atom = self.aux_of_clauses.get(key)
        if atom is None:
            atom = (f"{AUX_PREDICATE}-{len(self.aux_definitions) + 1}", ())
            self.aux_of_clauses[key] = atom
            self.aux_definitions[atom] = clauses
        return atom[0]

    def _aux_ranks(self) -> dict[GroundAtom, int]:
        """A rank for every auxiliary atom from what it stands for (inner atoms by their own rank),
        the same whatever order the join created them in."""
        key: dict[GroundAtom, tuple] = {}

        def atom_key(atom: GroundAtom) -> tuple:
            if atom in key:
                return (1, key[atom])
            return (0, self.predicate_order[atom[0]], tuple(self.object_order[a] for a in atom[1]))

        for atom, clauses in self.aux_definitions.items():  # creation order: inner atoms first
            key[atom] = tuple(
                sorted(
                    (tuple(sorted(map(atom_key, pos))), tuple(sorted(map(atom_key, neg))))
                    for pos, neg in clauses
                )
            )
        return {atom: rank for rank, atom in enumerate(sorted(key, key=key.__getitem__))}

    def _reached_aux(self, reached: set[GroundAtom]) -> set[GroundAtom]:
        """Auxiliary atoms not yet reached whose definition has a clause of reached atoms."""
        return {
            atom
            for atom, clauses in self.aux_definitions.items()
            if atom not in reached and any(all(a in reached for a in pos) for pos, _ in clauses)
        }

    def _maintain_aux(self, found: dict) -> None:
        """Give every operator that may change what an auxiliary atom reads the effects that keep the
        atom equal to its definition: delete it, and add it when the definition will hold after the
        step (the definition regressed through the operator's effects; an add wins over a delete)."""
        if not self.aux_definitions:
            return
        readers: dict[GroundAtom, list[GroundAtom]] = {}
        for aux, clauses in self.aux_definitions.items():
            for atom in {a for pos, neg in clauses for a in (*pos, *neg)}:
                if atom[0] in self.derived:
                    raise UnsupportedFeatureError(
                        f"a condition too wide to write out reads the derived predicate '{atom[0]}' "
                        "inside a disjunction under a conjunction",
                        hint="hybrid compiles such conditions with auxiliary atoms that the actions "
                        "keep up to date, which derived atoms are not; split the action or the axiom",
                    )
                readers.setdefault(atom, []).append(aux)
        for key, (_, effects) in found.items():
            if key[0] >= self.n_schemas:
                continue  # an axiom: its condition is evaluated in the state itself
            touched = {aux for _, atom, _ in effects for aux in readers.get(atom, ())}
            for aux in self.aux_definitions:  # creation order: inner atoms are settled first
                if aux not in touched:
                    continue
                regressed = _regress(self.aux_definitions[aux], effects)
                try:
                    conditions = _dedupe(_ground_clause(c) for c in _dnf(_nnf(regressed), MAX_CLAUSES))
                except _TooLarge:
                    raise UnsupportedFeatureError(
                        f"the auxiliary atom for a wide condition cannot be kept up to date by "
                        f"{key[0]}: too many clauses",
                        hint="split the action or rewrite nested or/exists inside forall",
                    ) from None
                effects.append((None, aux, False))
                if ((), ()) in conditions:
                    effects.append((None, aux, True))
                else:
                    effects.append((conditions, aux, True))
                for reader in readers.get(aux, ()):
                    touched.add(reader)

    def _initial_aux(self) -> set[GroundAtom]:
        """The auxiliary atoms true in the initial state (inner ones are decided first)."""
        true = set(self.init_fluents)
        for atom, clauses in self.aux_definitions.items():
            if _holds(clauses, true):
                true.add(atom)
        return true - self.init_fluents

    # -- main ---------------------------------------------------------------------------------
    def run(self) -> Task:
        lifted = self.lifted
        self.preconditions: list[list[Clause] | None] = []  # None: ground one binding at a time
        self.joins: list[list[_Join]] = []
        self.templates: list[list[_Template] | None] = []
        self.effect_plans: list[list[tuple]] = []
        for schema in lifted.schemas:
            slots = {name: i for i, (name, _) in enumerate(schema.parameters)}
            clauses = self._lifted_clauses(schema.precondition)
            self.preconditions.append(clauses)
            if clauses is None:
                skeleton = _conjunct_literals(_nnf(self._fold(schema.precondition, {})))
                self.joins.append([_Join(self, schema.parameters, skeleton)])
                self.templates.append(None)
            else:
                self.joins.append([_Join(self, schema.parameters, c) for c in clauses])
                self.templates.append(self._templates(clauses, slots))
            plans = []
            for effect in schema.effects:
                local = dict(slots)
                local.update({name: len(slots) + i for i, (name, _) in enumerate(effect.variables)})
                domains = [self.objects_of_type.get(t, ()) for _, t in effect.variables]
                condition = self._lifted_clauses(effect.condition)
                templates = None if condition is None else self._templates(condition, local)
                constants = _constants(((True, "atom", effect.predicate, effect.terms),), len(local))
                getter = _getter(tuple(local[t] if t.startswith("?") else constants[t] for t in effect.terms))
                plans.append((effect, domains, templates, getter, tuple(constants)))
            self.effect_plans.append(plans)

        facts = _Facts()
        for pred in self.static:
            for args in self.static_facts.get(pred, ()):
                facts.add(pred, args)
        reached: set[GroundAtom] = set(self.init_fluents)
        for pred, args in reached:
            facts.add(pred, args)
        found: dict[tuple[int, tuple[str, ...]], tuple] = {}
        waiting: dict[tuple[int, tuple[str, ...]], list[GroundClause]] = {}  # bound, not yet reached
        seen: set[tuple[int, tuple[str, ...]]] = set()
        pending: list[tuple[list, GroundAtom]] = []  # conditional adds not yet reached
        delta: dict[str, list[tuple[str, ...]]] | None = None  # None: first round, a full join
        while True:
            new_atoms: set[GroundAtom] = set()
            for s_index, schema in enumerate(lifted.schemas):
                for join in self.joins[s_index]:
                    for args in self._round_bindings(join, facts, delta):
                        key = (s_index, args)
                        if key in found or key in seen:
                            continue
                        if self.preconditions[s_index] is not None:
                            found[key] = ground = self._instantiate(s_index, args, None)
                            _collect_adds(ground, reached, new_atoms, pending)
                            continue
                        seen.add(key)
                        binding = dict(zip((n for n, _ in schema.parameters), args, strict=True))
                        clauses = self._ground_condition(schema.precondition, binding)
                        if clauses:
                            waiting[key] = clauses
            for key, clauses in list(waiting.items()):
                if any(all(a in reached for a in pos) for pos, _ in clauses):
                    del waiting[key]
                    found[key] = ground = self._instantiate(key[0], key[1], clauses)
                    _collect_adds(ground, reached, new_atoms, pending)
            still = []
            for condition, atom in pending:
                if atom in reached or atom in new_atoms:
                    continue
                if any(all(a in reached for a in pos) for pos, _ in condition):
                    new_atoms.add(atom)
                else:
                    still.append((condition, atom))
            pending = still
            if self.aux_definitions:
                new_atoms |= self._reached_aux(reached | new_atoms)
            new_atoms -= reached
            if not new_atoms:
                break
            reached |= new_atoms
            delta = {}
            for pred, args in new_atoms:
                if facts.add(pred, args):
                    delta.setdefault(pred, []).append(args)
        return self._assemble(reached, found)

    def _round_bindings(self, join: _Join, facts: _Facts, delta) -> Iterable[tuple[str, ...]]:
        """Bindings new in this round: all of them in the first, then those using a new fact."""
        if delta is None:
            if not join.positives:
                yield from join.bindings(facts, 0, ())
                return
            # first round: start from the literal with the fewest facts
            sizes = [len(facts.by_predicate.get(pred, ())) for pred, _ in join.positives]
            first = min(range(len(sizes)), key=sizes.__getitem__)
            yield from join.bindings(facts, first, list(facts.by_predicate.get(join.positives[first][0], ())))
            return
        if not join.predicates & delta.keys():
            return
        for i, (pred, _) in enumerate(join.positives):
            if pred in delta:
                yield from join.bindings(facts, i, delta[pred])

    def _templates(self, clauses: list[Clause], slots: dict[str, int]) -> list[_Template]:
        constants = _constants((lit for c in clauses for lit in c), len(slots))
        return [_Template(c, slots, constants, self.static) for c in clauses]

    def _instantiate(self, s_index: int, args: tuple[str, ...], clauses: list[GroundClause] | None) -> tuple:
        """Ground clauses and effects of one operator, atoms still as (predicate, args) pairs."""
        if clauses is None:
            clauses = self._ground_templates(self.templates[s_index], args)
        effects = []
        schema = self.lifted.schemas[s_index]
        binding: dict[str, str] | None = None
        for effect, domains, templates, getter, constants in self.effect_plans[s_index]:
            if not domains and templates is not None and len(templates) == 1 and not templates[0].literals:
                effects.append((None, (effect.predicate, getter(args + constants)), effect.add))
                continue  # the common case: an unconditional effect on the parameters
            for combo in itertools.product(*domains):
                values = args + combo
                if templates is None:
                    if binding is None:
                        binding = dict(zip((n for n, _ in schema.parameters), args, strict=True))
                    local = dict(binding)
                    local.update(zip((n for n, _ in effect.variables), combo, strict=True))
                    ground_condition = self._ground_condition(effect.condition, local)
                else:
                    ground_condition = self._ground_templates(templates, values)
                if not ground_condition:
                    continue  # statically false: this effect never fires
                atom = (effect.predicate, getter(values + constants))
                if ground_condition == [((), ())]:
                    effects.append((None, atom, effect.add))
                else:
                    effects.append((ground_condition, atom, effect.add))
        return clauses, effects

    def _ground_templates(self, templates: list[_Template], values: tuple[str, ...]) -> list[GroundClause]:
        out = []
        static_facts = self.static_facts
        for template in templates:
            full = values + template.constants
            pos, neg = [], []
            for code, positive, pred, getter in template.literals:
                terms = getter(full)
                if code == 0:
                    (pos if positive else neg).append((pred, terms))
                elif code == 1:
                    if (terms in static_facts[pred]) != positive:
                        break
                elif (terms[0] == terms[1]) != positive:
                    break
            else:
                out.append((tuple(pos), tuple(neg)))
        return out

    def _assemble(self, reached: set[GroundAtom], found: dict) -> Task:
        lifted = self.lifted
        goal_clauses = self._ground_condition(lifted.goal, {})
        atom_set = set(reached)
        for pos, _ in goal_clauses:
            atom_set.update(pos)
        self._maintain_aux(found)
        aux_order = self._aux_ranks()
        object_order, predicate_order = self.object_order, self.predicate_order
        aux_rank = len(predicate_order)

        def atom_key(atom: GroundAtom):
            if atom in aux_order:
                return aux_rank, (aux_order[atom],)
            return predicate_order[atom[0]], tuple(object_order[a] for a in atom[1])

        ordered = sorted(atom_set, key=atom_key)
        index = {atom: i for i, atom in enumerate(ordered)}
        bit_of = {atom: 1 << i for i, atom in enumerate(ordered)}

        def masks(pos, neg) -> tuple[int, int] | None:
            """Masks of a ground clause, or None when a positive atom is unreachable."""
            p = n = 0
            for atom in pos:
                bit = bit_of.get(atom)
                if bit is None:
                    return None
                p |= bit
            for atom in neg:
                bit = bit_of.get(atom)
                if bit is not None:
                    n |= bit
            if p & n:
                return None
            return p, n

        operators = []
        axioms = []
        names = [s.name for s in lifted.schemas]
        cost_of = _action_costs(lifted) if lifted.metric else None
        strata = dict(lifted.strata)
        for s_index, args in sorted(found, key=lambda k: (k[0], tuple(object_order[a] for a in k[1]))):
            clauses, effects = found[(s_index, args)]
            if s_index >= self.n_schemas:  # an axiom: one ground rule per clause of its condition
                head = effects[0][1]
                head_bit = bit_of[head]
                for clause in _clean_clauses(masks(p, n) for p, n in clauses):
                    if not clause[0] & head_bit:
                        axioms.append(Axiom(index[head], clause[0], clause[1], strata[head[0]]))
                continue
            if len(clauses) == 1:
                clause = masks(*clauses[0])
                if clause is None:
                    continue
                pre = (clause,)
            else:
                pre = _clean_clauses(masks(p, n) for p, n in clauses)
                if not pre:
                    continue
            if all(condition is None for condition, _, _ in effects):  # the common case: STRIPS effects
                add = delete = 0
                for _, atom, is_add in effects:
                    bit = bit_of.get(atom)
                    if bit is None:
                        continue
                    if is_add:
                        add |= bit
                    else:
                        delete |= bit
                cost = cost_of(s_index, args) if cost_of is not None else 1
                operators.append(Operator(names[s_index], args, pre, add, delete & ~add, (), cost))
                continue
            add = delete = 0
            grouped: dict[tuple[int, int], list[int]] = {}
            for condition, atom, is_add in effects:
                bit = index.get(atom)
                if bit is None:
                    continue  # an add never reached (its condition never holds) or a delete of an absent atom
                bit = 1 << bit
                if condition is None:
                    if is_add:
                        add |= bit
                    else:
                        delete |= bit
                    continue
                for clause in _clean_clauses(masks(p, n) for p, n in condition):
                    entry = grouped.setdefault(clause, [0, 0])
                    entry[0 if is_add else 1] |= bit
            conditional = []
            all_deletes = delete
            for entry in grouped.values():
                all_deletes |= entry[1]
            for (cpos, cneg), (cadd, cdel) in grouped.items():
                if cpos == 0 and cneg == 0:
                    add |= cadd
                    delete |= cdel
                    continue
                # (when p (not p)) is (not p); (when (not p) p) is (p) unless the operator may delete p
                if cadd == 0 and cneg == 0 and cpos == cdel and cpos & (cpos - 1) == 0:
                    delete |= cdel
                    continue
                if (
                    cdel == 0
                    and cpos == 0
                    and cneg == cadd
                    and cneg & (cneg - 1) == 0
                    and not cadd & all_deletes
                ):
                    add |= cadd
                    continue
                conditional.append(ConditionalEffect(cpos, cneg, cadd, cdel))
            conditional.sort(key=lambda e: (e.condition_true, e.condition_false, e.add, e.delete))
            cost = cost_of(s_index, args) if cost_of is not None else 1
            operators.append(
                Operator(names[s_index], args, pre, add, delete & ~add, tuple(conditional), cost)
            )

        goal = _clean_clauses(masks(p, n) for p, n in goal_clauses)
        initial = 0
        for atom in self.init_fluents:
            initial |= 1 << index[atom]
        for atom in self._initial_aux():
            if atom in index:
                initial |= 1 << index[atom]
        derived = 0
        if self.derived:
            for atom, i in index.items():
                if atom[0] in self.derived:
                    derived |= 1 << i
        axioms = sorted(set(axioms), key=lambda a: (a.stratum, a.atom, a.condition_true, a.condition_false))
        if derived:
            initial = AxiomEvaluator(axioms, derived)(initial)
        # auxiliary atoms are named by their rank, so names do not depend on the order of the join
        aux_name = {atom[0]: f"{AUX_PREDICATE}-{rank + 1}" for atom, rank in aux_order.items()}
        kept_aux = sorted((rank, atom) for atom, rank in aux_order.items() if atom in index)
        predicates = lifted.predicates + tuple((aux_name[atom[0]], ()) for _, atom in kept_aux)
        schemas = tuple(
            SchemaInfo(s.name, tuple(Parameter(n, t) for n, t in s.parameters))
            for s in lifted.schemas[: self.n_schemas]
        )
        return Task(
            domain_name=lifted.domain_name,
            problem_name=lifted.problem_name,
            requirements=lifted.requirements,
            features=lifted.features,
            types=lifted.types,
            objects=lifted.objects,
            predicates=predicates,
            static_predicates=tuple(name for name, _ in lifted.predicates if name in self.static),
            schemas=schemas,
            atoms=tuple(Atom(aux_name.get(p, p), a) for p, a in ordered),
            operators=tuple(operators),
            initial_state=initial,
            goal=goal,
            axioms=tuple(axioms),
            derived_atoms=derived,
        )


def _action_costs(lifted: LiftedProblem) -> Callable[[int, tuple[str, ...]], int]:
    """A ground operator's action cost (under ``(:metric minimize (total-cost))``) from its schema's
    index and its arguments: the sum of the schema's cost terms, a function term looked up in
    :init's values; a schema without an increase costs 0, as in Fast Downward. Each schema's terms
    are read once here (which of their arguments are parameters, at which position), so that an
    operator's cost is a few lookups as it is built."""
    values = dict(lifted.function_values)
    plans: list[tuple[int, list[tuple[str, tuple[tuple[bool, object], ...]]]]] = []
    for schema in lifted.schemas:
        position = {name: i for i, (name, _) in enumerate(schema.parameters)}
        constant, terms = 0, []
        for term in schema.cost or ():
            if type(term) is int:
                constant += term
                continue
            function, arguments = term
            terms.append((function, tuple((a in position, position.get(a, a)) for a in arguments)))
        plans.append((constant, terms))

    def cost_of(schema_index: int, args: tuple[str, ...]) -> int:
        constant, terms = plans[schema_index]
        cost = constant
        for function, arguments in terms:
            key = (function, tuple(args[at] if is_parameter else at for is_parameter, at in arguments))
            value = values.get(key)
            if value is None:
                schema = lifted.schemas[schema_index]
                written = f" (its cost is written at {schema.cost_location})" if schema.cost_location else ""
                name = f"({' '.join((schema.name, *args))})"
                raise PDDLSemanticError(
                    f"operator {name} costs ({function} {' '.join(key[1])}), which :init "
                    f"gives no value{written}",
                    location=lifted.init_location,
                    hint=f"add (= ({function} {' '.join(key[1])}) N) to the problem's :init",
                )
            cost += value
        return cost

    return cost_of


def _collect_adds(ground: tuple, reached: set, new_atoms: set, pending: list) -> None:
    """An operator's adds: unconditional ones are reached, conditional ones wait for their condition."""
    for condition, atom, add in ground[1]:
        if not add or atom in reached:
            continue
        if condition is None:
            new_atoms.add(atom)
        else:
            pending.append((condition, atom))


def _constants(literals: Iterable[Literal], first: int) -> dict[str, int]:
    """Every constant among the literals' terms, numbered from ``first`` in order of appearance."""
    out: dict[str, int] = {}
    for _, _, _, terms in literals:
        for t in terms:
            if not t.startswith("?") and t not in out:
                out[t] = first + len(out)
    return out


def _ground_clause(clause: frozenset[Literal]) -> GroundClause:
    pos = tuple(sorted((lit[2], lit[3]) for lit in clause if lit[0]))
    neg = tuple(sorted((lit[2], lit[3]) for lit in clause if not lit[0]))
    return pos, neg


def _literal_formula(literal: Literal) -> tuple:
    positive, kind, pred, terms = literal
    inner = ("eq", *terms) if kind == "eq" else ("atom", pred, terms)
    return inner if positive else ("not", inner)


def _clauses_formula(clauses: list[GroundClause] | None) -> tuple:
    """A list of ground clauses (None: always true) as a formula."""
    if clauses is None:
        return TRUE
    return (
        "or",
        tuple(
            ("and", (*(("atom", *a) for a in pos), *(("not", ("atom", *a)) for a in neg)))
            for pos, neg in clauses
        ),
    )


def _regress(definition: list[GroundClause], effects: list) -> tuple:
    """The formula over the state before an operator that says ``definition`` holds after it.

    After the step an atom q holds when an effect adds it, or it held and no effect deletes it.
    """
    adds: dict[GroundAtom, list[tuple]] = {}
    deletes: dict[GroundAtom, list[tuple]] = {}
    for condition, atom, is_add in effects:
        (adds if is_add else deletes).setdefault(atom, []).append(_clauses_formula(condition))

    def after(atom: GroundAtom) -> tuple:
        if atom not in adds and atom not in deletes:
            return ("atom", *atom)
        kept: tuple = ("atom", *atom)
        if atom in deletes:
            kept = ("and", (kept, ("not", ("or", tuple(deletes[atom])))))
        return ("or", (*adds.get(atom, ()), kept))

    return (
        "or",
        tuple(
            ("and", (*(after(a) for a in pos), *(("not", after(a)) for a in neg))) for pos, neg in definition
        ),
    )


def _holds(clauses: list[GroundClause], atoms: set[GroundAtom]) -> bool:
    return any(all(a in atoms for a in pos) and not any(a in atoms for a in neg) for pos, neg in clauses)


def _clean_clauses(clauses) -> tuple[tuple[int, int], ...]:
    """Drop impossible clauses (None) and duplicates; an always-true clause makes the others moot."""
    kept = _dedupe(c for c in clauses if c is not None)
    if (0, 0) in kept:
        return ((0, 0),)
    if len(kept) == 1:
        return tuple(kept)
    # drop clauses implied by a weaker one (a subset of its literals)
    out = []
    for c in kept:
        if not any(o != c and o[0] & c[0] == o[0] and o[1] & c[1] == o[1] for o in kept):
            out.append(c)
    return tuple(out)


def ground(lifted: LiftedProblem) -> Task:
    """Ground a lifted problem (see the module docstring).

    The cyclic garbage collector is paused meanwhile: grounding makes many small tuples and no
    cycles, and the collector's passes over them took a third of the time.
    """
    n_schemas = len(lifted.schemas)
    if lifted.axioms:  # each axiom grounded as an action adding its derived atom (module docstring)
        rules = tuple(
            Schema(
                f"{AXIOM_SCHEMA}-{k + 1}",
                axiom.parameters,
                axiom.condition,
                (
                    LiftedEffect(
                        (), LIFTED_TRUE, axiom.predicate, tuple(n for n, _ in axiom.parameters), True
                    ),
                ),
            )
            for k, axiom in enumerate(lifted.axioms)
        )
        lifted = replace(lifted, schemas=lifted.schemas + rules)
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _Grounder(lifted, n_schemas).run()
    finally:
        if collecting:
            gc.enable()
