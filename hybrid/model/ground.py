"""Ground a lifted problem into a :class:`~hybrid.model.task.Task`.

Stage two of the pipeline. Quantifiers are expanded over the objects of their type; conditions are
brought to disjunctive normal form once per schema; facts of static predicates (never changed by
an action) and equalities are evaluated here and folded away. Operators are found by joining each
precondition clause with the facts reachable so far, repeated to a fixpoint of the delete
relaxation, so only operators and atoms that some reachable state can use are kept. Atoms are
ordered by predicate (declaration order) and then by their objects' order, operators by schema and
then arguments: the same files always give the same task.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable

from hybrid.errors import UnsupportedFeatureError
from hybrid.model.lifted import LiftedProblem
from hybrid.model.task import Atom, ConditionalEffect, Operator, Parameter, SchemaInfo, Task

MAX_CLAUSES = 20_000

# A literal: (positive, kind, predicate_or_None, terms); kind is "atom" or "eq".
Literal = tuple[bool, str, str | None, tuple[str, ...]]
Clause = tuple[Literal, ...]
GroundAtom = tuple[str, tuple[str, ...]]


# ---------------------------------------------------------------------------------------------
# Formulas: quantifier expansion, negation normal form, DNF
# ---------------------------------------------------------------------------------------------


def _substitute(formula: tuple, binding: dict[str, str]) -> tuple:
    kind = formula[0]
    if kind == "atom":
        return ("atom", formula[1], tuple(binding.get(t, t) for t in formula[2]))
    if kind == "eq":
        return ("eq", binding.get(formula[1], formula[1]), binding.get(formula[2], formula[2]))
    if kind in ("and", "or"):
        return (kind, tuple(_substitute(f, binding) for f in formula[1]))
    if kind == "not":
        return ("not", _substitute(formula[1], binding))
    if kind in ("forall", "exists"):
        inner = {k: v for k, v in binding.items() if k not in {name for name, _ in formula[1]}}
        return (kind, formula[1], _substitute(formula[2], inner))
    return formula


def _expand(formula: tuple, objects_of_type: dict[str, tuple[str, ...]]) -> tuple:
    """Replace forall/exists by and/or over the objects of each variable's type."""
    kind = formula[0]
    if kind in ("and", "or"):
        return (kind, tuple(_expand(f, objects_of_type) for f in formula[1]))
    if kind == "not":
        return ("not", _expand(formula[1], objects_of_type))
    if kind in ("forall", "exists"):
        names = [name for name, _ in formula[1]]
        domains = [objects_of_type.get(t, ()) for _, t in formula[1]]
        parts = tuple(
            _expand(_substitute(formula[2], dict(zip(names, combo, strict=True))), objects_of_type)
            for combo in itertools.product(*domains)
        )
        return ("and" if kind == "forall" else "or", parts)
    return formula


def _nnf(formula: tuple, negate: bool = False) -> tuple:
    kind = formula[0]
    if kind == "not":
        return _nnf(formula[1], not negate)
    if kind in ("and", "or"):
        flipped = {"and": "or", "or": "and"}[kind] if negate else kind
        return (flipped, tuple(_nnf(f, negate) for f in formula[1]))
    if kind == "true":
        return ("false",) if negate else formula
    if kind == "false":
        return ("true",) if negate else formula
    return ("not", formula) if negate else formula


def _dnf(formula: tuple, where: str) -> list[frozenset[Literal]]:
    """Clauses (sets of literals) whose disjunction is the NNF formula."""
    kind = formula[0]
    if kind == "true":
        return [frozenset()]
    if kind == "false":
        return []
    if kind == "or":
        out: list[frozenset[Literal]] = []
        for f in formula[1]:
            out.extend(_dnf(f, where))
        return _dedupe(out)
    if kind == "and":
        clauses = [frozenset()]
        for f in formula[1]:
            part = _dnf(f, where)
            clauses = [a | b for a in clauses for b in part]
            if len(clauses) > MAX_CLAUSES:
                raise UnsupportedFeatureError(
                    f"the condition of {where} has more than {MAX_CLAUSES} clauses in disjunctive normal form",
                    hint="split the action or rewrite nested or/exists inside forall",
                )
            clauses = _dedupe(clauses)
        return clauses
    positive = kind != "not"
    inner = formula if positive else formula[1]
    if inner[0] == "atom":
        return [frozenset([(positive, "atom", inner[1], inner[2])])]
    if inner[0] == "eq":
        return [frozenset([(positive, "eq", None, (inner[1], inner[2]))])]
    raise AssertionError(f"unexpected formula {formula}")  # _nnf leaves only literals here


def _dedupe(clauses: list[frozenset[Literal]]) -> list[frozenset[Literal]]:
    seen, out = set(), []
    for c in clauses:
        if c not in seen:
            seen.add(c)
            out.append(c)
    return out


def _normal_form(formula: tuple, objects_of_type, where: str) -> list[frozenset[Literal]]:
    return _dnf(_nnf(_expand(formula, objects_of_type)), where)


# ---------------------------------------------------------------------------------------------
# Grounding
# ---------------------------------------------------------------------------------------------


class _Grounder:
    def __init__(self, lifted: LiftedProblem):
        self.lifted = lifted
        self.objects_of_type = lifted.objects_of_type()
        self.object_order = {name: i for i, (name, _) in enumerate(lifted.objects)}
        self.predicate_order = {name: i for i, (name, _) in enumerate(lifted.predicates)}
        changed = {e.predicate for s in lifted.schemas for e in s.effects}
        self.static = {name for name, _ in lifted.predicates if name not in changed}
        self.static_facts: dict[str, set[tuple[str, ...]]] = {p: set() for p in self.static}
        self.init_fluents: set[GroundAtom] = set()
        for pred, args in lifted.init:
            if pred in self.static:
                self.static_facts[pred].add(args)
            else:
                self.init_fluents.add((pred, args))

    # -- literal evaluation -------------------------------------------------------------------
    def _static_value(self, literal: Literal) -> bool | None:
        """True/False when the ground literal is decided statically, None for a fluent literal."""
        positive, kind, pred, terms = literal
        if kind == "eq":
            a, b = terms
            if a == b:
                return positive
            if a.startswith("?") or b.startswith("?"):
                return None
            return not positive
        if pred in self.static:
            return (terms in self.static_facts[pred]) == positive
        return None

    def _simplify(self, clauses: Iterable[frozenset[Literal]]) -> list[tuple[Literal, ...]]:
        """Drop clauses with a statically false literal and statically true literals from clauses."""
        out = []
        for clause in clauses:
            kept, dead = [], False
            for literal in clause:
                if all(not t.startswith("?") for t in literal[3]) or (
                    literal[1] == "eq" and literal[3][0] == literal[3][1]
                ):
                    value = self._static_value(literal)
                    if value is False:
                        dead = True
                        break
                    if value is True:
                        continue
                kept.append(literal)
            if not dead:
                out.append(tuple(sorted(kept, key=repr)))
        return _dedupe_tuples(out)

    # -- the join -----------------------------------------------------------------------------
    def _bindings(
        self, params: tuple[tuple[str, str], ...], clause: Clause, facts: dict[str, set[tuple[str, ...]]]
    ) -> Iterable[tuple[str, ...]]:
        """All parameter tuples for which the clause's positive literals are in ``facts`` and its
        static negative literals and (in)equalities hold."""
        names = [name for name, _ in params]
        position = {name: i for i, name in enumerate(names)}
        domains = [self.objects_of_type.get(t, ()) for _, t in params]
        domain_sets = [set(d) for d in domains]
        positives = [lit for lit in clause if lit[0] and lit[1] == "atom"]
        positives.sort(key=lambda lit: (lit[2] not in self.static, len(facts.get(lit[2], ()))))
        checks = [
            lit
            for lit in clause
            if not (lit[0] and lit[1] == "atom") and (lit[1] == "eq" or lit[2] in self.static)
        ]
        partial: list[list[str | None]] = [[None] * len(names)]
        for _, _, pred, terms in positives:
            extended = []
            candidates = facts.get(pred, ())
            for binding in partial:
                for fact in candidates:
                    new = binding
                    ok = True
                    for term, value in zip(terms, fact, strict=True):
                        if term.startswith("?"):
                            i = position[term]
                            bound = new[i]
                            if bound is None:
                                if value not in domain_sets[i]:
                                    ok = False
                                    break
                                if new is binding:
                                    new = list(binding)
                                new[i] = value
                            elif bound != value:
                                ok = False
                                break
                        elif term != value:
                            ok = False
                            break
                    if ok:
                        extended.append(new if new is not binding else list(binding))
            partial = extended
            if not partial:
                return
        for binding in partial:
            free = [i for i, v in enumerate(binding) if v is None]
            for combo in itertools.product(*(domains[i] for i in free)):
                full = list(binding)
                for i, value in zip(free, combo, strict=True):
                    full[i] = value
                substitution = dict(zip(names, full, strict=True))
                if all(self._static_value(_ground_literal(lit, substitution)) is not False for lit in checks):
                    yield tuple(full)

    # -- main ---------------------------------------------------------------------------------
    def run(self) -> Task:
        lifted = self.lifted
        schema_clauses = []
        schema_effects = []
        for schema in lifted.schemas:
            where = f"action '{schema.name}'"
            clauses = self._simplify(_normal_form(schema.precondition, self.objects_of_type, where))
            schema_clauses.append(clauses)
            effects = []
            for effect in schema.effects:
                condition = self._simplify(_normal_form(effect.condition, self.objects_of_type, where))
                effects.append((effect, condition))
            schema_effects.append(effects)

        reached: set[GroundAtom] = set(self.init_fluents)
        facts: dict[str, set[tuple[str, ...]]] = {p: set(a) for p, a in self.static_facts.items()}
        for pred, args in reached:
            facts.setdefault(pred, set()).add(args)
        found: dict[tuple[int, tuple[str, ...]], tuple] = {}
        pending: list[tuple[list, GroundAtom]] = []  # conditional adds not yet reached
        changed: set[str] | None = None  # None: first round, every clause is joined
        while True:
            new_atoms: set[GroundAtom] = set()
            for s_index, schema in enumerate(lifted.schemas):
                for clause in schema_clauses[s_index]:
                    if changed is not None and not any(
                        lit[0] and lit[1] == "atom" and lit[2] in changed for lit in clause
                    ):
                        continue
                    for args in self._bindings(schema.parameters, clause, facts):
                        key = (s_index, args)
                        if key in found:
                            continue
                        ground = self._instantiate(s_index, args, schema_clauses, schema_effects)
                        found[key] = ground
                        for condition, atom, add in ground[1]:
                            if not add or atom in reached:
                                continue
                            if condition is None:
                                new_atoms.add(atom)
                            else:
                                pending.append((condition, atom))
            still = []
            for condition, atom in pending:
                if atom in reached or atom in new_atoms:
                    continue
                if any(all(a in reached for a in pos) for pos, _ in condition):
                    new_atoms.add(atom)
                else:
                    still.append((condition, atom))
            pending = still
            new_atoms -= reached
            if not new_atoms:
                break
            reached |= new_atoms
            for pred, args in new_atoms:
                facts.setdefault(pred, set()).add(args)
            changed = {pred for pred, _ in new_atoms}
        return self._assemble(reached, found)

    def _instantiate(self, s_index: int, args: tuple[str, ...], schema_clauses, schema_effects) -> tuple:
        """Ground clauses and effects of one operator, atoms still as (predicate, args) pairs."""
        schema = self.lifted.schemas[s_index]
        substitution = dict(zip((name for name, _ in schema.parameters), args, strict=True))
        clauses = self._ground_clauses(schema_clauses[s_index], substitution)
        effects = []
        for effect, condition in schema_effects[s_index]:
            names = [name for name, _ in effect.variables]
            domains = [self.objects_of_type.get(t, ()) for _, t in effect.variables]
            for combo in itertools.product(*domains):
                local = dict(substitution)
                local.update(zip(names, combo, strict=True))
                ground_condition = self._ground_clauses(condition, local)
                if not ground_condition:
                    continue  # statically false: this effect never fires
                atom = (effect.predicate, tuple(local.get(t, t) for t in effect.terms))
                if ground_condition == [((), ())]:
                    effects.append((None, atom, effect.add))
                else:
                    effects.append((ground_condition, atom, effect.add))
        return clauses, effects

    def _ground_clauses(
        self, clauses, substitution
    ) -> list[tuple[tuple[GroundAtom, ...], tuple[GroundAtom, ...]]]:
        out = []
        for clause in clauses:
            pos, neg, dead = [], [], False
            for literal in clause:
                ground = _ground_literal(literal, substitution)
                value = self._static_value(ground)
                if value is False:
                    dead = True
                    break
                if value is True:
                    continue
                (pos if ground[0] else neg).append((ground[2], ground[3]))
            if not dead:
                out.append((tuple(pos), tuple(neg)))
        return out

    def _assemble(self, reached: set[GroundAtom], found: dict) -> Task:
        lifted = self.lifted
        goal_clauses = self._ground_clauses(
            self._simplify(_normal_form(lifted.goal, self.objects_of_type, "the goal")), {}
        )
        atom_set = set(reached)
        for pos, _ in goal_clauses:
            atom_set.update(pos)

        def atom_key(atom: GroundAtom):
            return self.predicate_order[atom[0]], tuple(self.object_order[a] for a in atom[1])

        ordered = sorted(atom_set, key=atom_key)
        index = {atom: i for i, atom in enumerate(ordered)}

        def masks(pos, neg) -> tuple[int, int] | None:
            """Masks of a ground clause, or None when a positive atom is unreachable."""
            p = n = 0
            for atom in pos:
                if atom not in index:
                    return None
                p |= 1 << index[atom]
            for atom in neg:
                if atom in index:
                    n |= 1 << index[atom]
            if p & n:
                return None
            return p, n

        operators = []
        for s_index, args in sorted(found, key=lambda k: (k[0], tuple(self.object_order[a] for a in k[1]))):
            clauses, effects = found[(s_index, args)]
            pre = _clean_clauses(masks(p, n) for p, n in clauses)
            if not pre:
                continue
            add = delete = 0
            grouped: dict[tuple[int, int], list[int]] = {}
            for condition, atom, is_add in effects:
                if atom not in index:
                    continue  # an add never reached (its condition never holds) or a delete of an absent atom
                bit = 1 << index[atom]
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
            schema = lifted.schemas[s_index]
            operators.append(Operator(schema.name, args, pre, add, delete & ~add, tuple(conditional)))

        goal = _clean_clauses(masks(p, n) for p, n in goal_clauses)
        initial = 0
        for atom in self.init_fluents:
            initial |= 1 << index[atom]
        schemas = tuple(
            SchemaInfo(s.name, tuple(Parameter(n, t) for n, t in s.parameters)) for s in lifted.schemas
        )
        return Task(
            domain_name=lifted.domain_name,
            problem_name=lifted.problem_name,
            requirements=lifted.requirements,
            features=lifted.features,
            types=lifted.types,
            objects=lifted.objects,
            predicates=lifted.predicates,
            static_predicates=tuple(name for name, _ in lifted.predicates if name in self.static),
            schemas=schemas,
            atoms=tuple(Atom(p, a) for p, a in ordered),
            operators=tuple(operators),
            initial_state=initial,
            goal=goal,
        )


def _ground_literal(literal: Literal, substitution: dict[str, str]) -> Literal:
    positive, kind, pred, terms = literal
    return positive, kind, pred, tuple(substitution.get(t, t) for t in terms)


def _dedupe_tuples(items):
    seen, out = set(), []
    for item in items:
        if item not in seen:
            seen.add(item)
            out.append(item)
    return out


def _clean_clauses(clauses) -> tuple[tuple[int, int], ...]:
    """Drop impossible clauses (None) and duplicates; an always-true clause makes the others moot."""
    kept = _dedupe_tuples(c for c in clauses if c is not None)
    if (0, 0) in kept:
        return ((0, 0),)
    # drop clauses implied by a weaker one (a subset of its literals)
    out = []
    for c in kept:
        if not any(o != c and o[0] & c[0] == o[0] and o[1] & c[1] == o[1] for o in kept):
            out.append(c)
    return tuple(out)


def ground(lifted: LiftedProblem) -> Task:
    """Ground a lifted problem (see the module docstring)."""
    return _Grounder(lifted).run()
