"""Check a PDDL domain and problem and build their lifted model in the same pass.

Stage one of the pipeline, after :mod:`hybrid.model.sexpr`. This pass walks the S-expression tree
of both files once and:

* reports malformed sections, undefined predicates, types, objects and variables, wrong arities,
  type mismatches, a problem written for another domain and unsupported features (numeric
  fluents, durative actions, probabilistic effects...), each with file, line and column and a hint;
* accepts what other planners accept although the grammar does not (sections out of order, a
  parent type that is never declared), with a :class:`~hybrid.errors.PDDLWarning`;
* lists the requirements the domain declares and the features it uses;
* builds the formulas, effects, initial facts and goal of the lifted model
  (:mod:`hybrid.model.lifted`) as it checks them, so :mod:`hybrid.model.parse` only assembles them.

unified-planning's reader stays available as an independent judge and for the baselines. It cannot
hold one name in two namespaces (a type, a predicate, an action and an object all called ``box``),
nor sections out of order, so :attr:`Checked.reader_texts` gives it the files with every clashing
name renamed (one alias per kind of name) and sections in grammar order, and
:attr:`Checked.aliases` maps the aliases back.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cached_property

from hybrid.errors import (
    Location,
    PDDLSemanticError,
    PDDLSyntaxError,
    PDDLWarning,
    UnsupportedFeatureError,
)
from hybrid.model.axioms import stratify
from hybrid.model.lifted import TRUE, Axiom, Formula, LiftedEffect
from hybrid.model.sexpr import BOM, Node, SList, Token, tokenize

SUPPORTED_REQUIREMENTS = {
    ":strips",
    ":typing",
    ":negative-preconditions",
    ":disjunctive-preconditions",
    ":equality",
    ":existential-preconditions",
    ":universal-preconditions",
    ":quantified-preconditions",
    ":conditional-effects",
    ":adl",
    ":action-costs",
    ":derived-predicates",
}
UNSUPPORTED_REQUIREMENTS = {
    ":fluents": "numeric and object fluents",
    ":numeric-fluents": "numeric fluents",
    ":object-fluents": "object fluents",
    ":durative-actions": "durative actions",
    ":duration-inequalities": "duration inequalities",
    ":continuous-effects": "continuous effects",
    ":timed-initial-literals": "timed initial literals",
    ":preferences": "preferences",
    ":constraints": "state trajectory constraints",
    ":time": "PDDL+ processes and events",
    ":hierarchy": "hierarchical tasks (HDDL)",
    ":method-preconditions": "hierarchical tasks (HDDL)",
    ":probabilistic-effects": "probabilistic effects",
    ":rewards": "probabilistic effects",
    ":non-deterministic": "non-deterministic effects",
}
_UNSUPPORTED_SECTIONS = {
    ":durative-action": "durative actions",
    ":constraints": "state trajectory constraints",
    ":process": "PDDL+ processes",
    ":event": "PDDL+ events",
    ":task": "hierarchical tasks (HDDL)",
    ":method": "hierarchical tasks (HDDL)",
}
_UNSUPPORTED_EFFECTS = {
    "probabilistic": "probabilistic effects",
    "oneof": "non-deterministic effects (oneof)",
}
# grammar order of the sections; actions (domain) come after all of these
_DOMAIN_ORDER = (":requirements", ":types", ":constants", ":predicates", ":functions")
_PROBLEM_ORDER = (":domain", ":requirements", ":objects", ":init", ":goal", ":metric")
TOTAL_COST = "total-cost"
_COSTS_ONLY = (
    "hybrid reads the one numeric feature of the IPC's classical tracks, action costs: "
    "(increase (total-cost) N) or (increase (total-cost) (f ?x ...)) with f given in :init"
)
_ACTION_FIELDS = (":parameters", ":precondition", ":effect")
_NUMERIC_EFFECTS = {"increase", "decrease", "assign", "scale-up", "scale-down"}
_NUMERIC_COMPARISONS = {"<", ">", "<=", ">="}
_NAME = re.compile(r"[a-z][a-z0-9_\-]*\Z")
_NUMBERED_NAME = re.compile(r"[0-9][a-z0-9_\-]*\Z")
_KEYWORDS = {
    "and",
    "or",
    "not",
    "imply",
    "exists",
    "forall",
    "when",
    "either",
    "define",
    "domain",
    "problem",
    "object",
}
_CLASSICAL = (
    "hybrid models classical planning: STRIPS with typing, negative and disjunctive "
    "preconditions, equality, quantifiers, conditional effects, action costs and derived predicates"
)

Variables = tuple[tuple[str, str], ...]
Fact = tuple[str, tuple[str, ...]]
# one term of an action's cost: a number, or a cost function with its arguments (variables or
# constants) whose value the problem's :init gives
CostTerm = int | tuple[str, tuple[str, ...]]


@dataclass
class DomainInfo:
    """What the checker learned about a domain: enough to describe and ground it."""

    name: str
    path: str | None
    requirements: tuple[str, ...]
    types: dict[str, str | None]  # type -> parent; "object" -> None
    constants: dict[str, str]  # name -> type, in declaration order
    predicates: dict[str, tuple[str, ...]]  # name -> parameter types
    actions: dict[str, tuple[tuple[str, str], ...]]  # name -> ((variable, type), ...)
    features: set[str] = field(default_factory=set)
    # predicate -> {parameter position: the types of its (either ...)}
    predicate_unions: dict[str, dict[int, tuple[str, ...]]] = field(default_factory=dict)
    # the lifted actions: name -> (precondition, effects), in declaration order
    bodies: dict[str, tuple[Formula, tuple[LiftedEffect, ...]]] = field(default_factory=dict)
    # :functions: name -> parameter types (total-cost and the static cost functions)
    functions: dict[str, tuple[str, ...]] = field(default_factory=dict)
    # action -> its cost terms, summed ((increase (total-cost) ...) effects); absent: no increase
    costs: dict[str, tuple[CostTerm, ...]] = field(default_factory=dict)
    cost_locations: dict[str, Location] = field(default_factory=dict)  # action -> its first increase
    # derived predicates: the axioms in the file's order, the predicates they derive, their strata
    axioms: list[Axiom] = field(default_factory=list)
    derived: set[str] = field(default_factory=set)
    strata: dict[str, int] = field(default_factory=dict)

    def is_subtype(self, sub: str, sup: str) -> bool:
        while sub is not None:
            if sub == sup:
                return True
            sub = self.types.get(sub)
        return False


@dataclass
class ProblemInfo:
    name: str
    path: str | None
    domain_name: str
    objects: dict[str, str]  # problem objects only (not domain constants), declaration order
    features: set[str] = field(default_factory=set)
    init: set[Fact] = field(default_factory=set)  # the true facts
    goal: Formula = TRUE
    function_values: dict[Fact, int] = field(default_factory=dict)  # (= (f a b) 5) facts of :init
    metric: bool = False  # (:metric minimize (total-cost)): the actions' costs count
    init_location: Location | None = None  # where (:init ...) is written


@dataclass
class _Refs:
    """Tokens that name objects, actions or types: the places a rename has to touch."""

    objects: list[Token] = field(default_factory=list)
    actions: list[Token] = field(default_factory=list)
    types: list[Token] = field(default_factory=list)
    replaced: list[tuple[Token, str]] = field(default_factory=list)  # other tokens it must rewrite
    # spans read out of grammar order: (start, end, the pieces' (start, end) in grammar order)
    reorders: list[tuple[int, int, list[tuple[int, int]]]] = field(default_factory=list)
    # effects unified-planning cannot read as written (a forall nested in a forall): (start, end,
    # action), written out again from the lifted effects, which are flat
    rewritten_effects: list[tuple[int, int, str]] = field(default_factory=list)


class _Checker:
    def __init__(self, path: str | None, warnings: list[PDDLWarning] | None = None):
        self.path = path
        self.refs = _Refs()
        self.warnings: list[PDDLWarning] = [] if warnings is None else warnings
        self.nested_forall = False  # whether the effect being read nests a forall in a forall

    # -- error helpers -------------------------------------------------------------------------
    def where(self, node: Node) -> Location:
        return node.location(self.path)

    def syntax(self, node: Node, message: str, hint: str | None = None) -> PDDLSyntaxError:
        return PDDLSyntaxError(message, location=self.where(node), hint=hint)

    def semantic(self, node: Node, message: str, hint: str | None = None) -> PDDLSemanticError:
        return PDDLSemanticError(message, location=self.where(node), hint=hint)

    def unsupported(self, node: Node, feature: str) -> UnsupportedFeatureError:
        return UnsupportedFeatureError(
            f"unsupported PDDL feature: {feature}", location=self.where(node), hint=_CLASSICAL
        )

    def warn(self, node: Node, message: str, hint: str | None = None) -> None:
        self.warnings.append(PDDLWarning(message, location=self.where(node), hint=hint))

    def warn_glued_variables(self, tree: SList) -> None:
        """Warn at every variable the tokenizer split from the name before it (``(aircraft?a)``,
        read as ``(aircraft ?a)``, as Fast Downward reads it)."""
        source = tree.open.source
        text = source.text
        for offset in source.glued_variables():
            start = offset
            while start > 0 and not text[start - 1].isspace() and text[start - 1] not in "();":
                start -= 1
            end = offset + 1
            while end < len(text) and not text[end].isspace() and text[end] not in "();":
                end += 1
            written = text[start:end]
            before, _, after = written.partition("?")
            # unified-planning's reader is given the space
            variable = Token(text[offset:end].lower(), source.token_at(offset), source)
            self.refs.replaced.append((variable, " " + variable.text))
            self.warnings.append(
                PDDLWarning(
                    f"'{written}' has no space before its variable; read as '{before} ?{after}'",
                    location=Location(self.path, *source.line_column(offset)),
                    hint=f"write '{before} ?{after}' (Fast Downward reads it so; other planners "
                    "may read one name)",
                )
            )

    def reorder_sections(self, written: list[SList], ordered: list[SList]) -> None:
        """Say that sections are out of grammar order and note them for unified-planning's text."""
        moved = next(s for s, o in zip(written, ordered, strict=True) if s is not o)
        kind = "domain" if isinstance(self, DomainChecker) else "problem"
        self.warn(
            moved,
            f"section {moved.head} is out of order; read as if in grammar order",
            hint=f"PDDL orders a {kind} as "
            + (
                ":requirements, :types, :constants, :predicates, then the actions"
                if kind == "domain"
                else "(:domain ...), :requirements, :objects, :init, :goal"
            )
            + "; some planners (unified-planning's reader among them) refuse other orders",
        )
        self.refs.reorders.append(
            (written[0].open.offset, written[-1].end, [(s.open.offset, s.end) for s in ordered])
        )

    # -- small pieces ----------------------------------------------------------------------------
    def expect_list(self, node: Node, what: str) -> SList:
        if type(node) is not SList:
            raise self.syntax(node, f"expected {what} in parentheses, found '{node.text}'")
        return node

    def expect_name(self, node: Node, what: str) -> Token:
        if type(node) is not Token:
            raise self.syntax(node, f"expected {what} (a name), found a '(' list")
        if not _NAME.match(node.text) or (
            node.text in _KEYWORDS and not (what == "type name" and node.text == "object")
        ):
            raise self.syntax(node, f"'{node.text}' is not a valid {what}", hint=_name_hint(node.text))
        return node

    def typed_list(
        self,
        items: tuple[Node, ...],
        what: str,
        variables: bool,
        known_types: dict[str, str | None] | None,
        unions: dict[int, tuple[str, ...]] | None = None,
    ) -> list[tuple[Token, str, Token | None]]:
        """Parse ``a b - t c`` into [(a, t), (b, t), (c, object)]; variables start with '?'.

        ``unions`` given (a predicate's parameters), ``- (either t1 t2)`` is read too: the
        entry's type is the types' nearest common ancestor and ``unions[position]`` the types."""
        result: list[tuple[Token, str, Token | None]] = []
        pending: list[Token] = []
        i = 0
        while i < len(items):
            item = items[i]
            if type(item) is Token and item.text == "-":
                if not pending:
                    raise self.syntax(item, f"'-' with no {what} before it")
                if i + 1 >= len(items):
                    raise self.syntax(item, "expected a type after '-'")
                type_node = items[i + 1]
                if type(type_node) is SList:
                    if type_node.head == "either":
                        if unions is None or known_types is None:
                            raise self.unsupported(
                                type_node, "(either ...) types outside predicate declarations"
                            )
                        members = self.either_members(type_node, known_types)
                        for offset in range(len(pending)):
                            unions[len(result) + offset] = members
                        common = _common_ancestor(members, known_types)
                        result.extend((tok, common, None) for tok in pending)
                        pending = []
                        i += 2
                        continue
                    raise self.syntax(type_node, "expected a type name after '-'")
                type_tok = self.expect_name(type_node, "type name")
                if known_types is not None and type_tok.text not in known_types:
                    raise self.semantic(
                        type_tok,
                        f"undefined type '{type_tok.text}'",
                        hint=_suggest(type_tok.text, known_types, "declare it in (:types ...)"),
                    )
                self.refs.types.append(type_tok)
                result.extend((tok, type_tok.text, type_tok) for tok in pending)
                pending = []
                i += 2
                continue
            if type(item) is SList:
                raise self.syntax(item, f"expected a {what}, found a '(' list")
            if variables:
                if not item.text.startswith("?") or not _NAME.match(item.text[1:]):
                    raise self.syntax(
                        item,
                        f"expected a variable such as ?x, found '{item.text}'",
                        hint=_name_hint(item.text),
                    )
            else:
                self.expect_name(item, what)
            pending.append(item)
            i += 1
        result.extend((tok, "object", None) for tok in pending)
        return result


def _common_ancestor(members: tuple[str, ...], types: dict[str, str | None]) -> str:
    """The nearest type above (or equal to) every one of ``members``."""

    def chain(name: str | None) -> list[str]:
        out = []
        while name is not None:
            out.append(name)
            name = types.get(name)
        return out

    shared = set(chain(members[0]))
    for member in members[1:]:
        shared &= set(chain(member))
    return next((name for name in chain(members[0]) if name in shared), "object")


def declared_unsupported_requirement(text: str, path: str | None) -> UnsupportedFeatureError | None:
    """The first unsupported requirement a file declares, read from its tokens alone: for a file
    too malformed to parse, whose refusal should still name the feature (pddlgym's navigation
    domains declare :probabilistic-effects and lack a ')')."""
    source, pieces = tokenize(text)
    for index, piece in enumerate(pieces):
        if piece != ":requirements" or index == 0 or pieces[index - 1] != "(":
            continue
        for offset, requirement in enumerate(pieces[index + 1 :], start=index + 1):
            if requirement == ")" or not requirement.startswith(":"):
                break
            if requirement in UNSUPPORTED_REQUIREMENTS:
                return UnsupportedFeatureError(
                    f"unsupported PDDL feature: {UNSUPPORTED_REQUIREMENTS[requirement]} "
                    f"(requirement {requirement})",
                    location=Token(requirement, offset, source).location(path),
                    hint=_CLASSICAL,
                )
    return None


def _name_hint(text: str) -> str:
    """How to fix a token that is not a valid name; a glued dash gets its own advice."""
    if text.startswith("-") and len(text) > 1:
        return f"put a space after the dash: '- {text[1:]}' (a dash glued to a name is not a type)"
    if text.endswith("-") and len(text) > 1:
        return f"put a space before the dash: '{text[:-1]} -'"
    return "names start with a letter and hold letters, digits, '-' and '_'"


def _suggest(name: str, known, fallback: str) -> str:
    import difflib

    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    if close:
        return f"did you mean '{close[0]}'?"
    return fallback


def _in_grammar_order(sections: list[SList], order: tuple[str, ...]) -> list[SList]:
    """The sections sorted into ``order`` (stable; anything not in ``order`` after them)."""
    rank = {head: i for i, head in enumerate(order)}
    return sorted(sections, key=lambda s: rank.get(s.head, len(order)))


# ---------------------------------------------------------------------------------------------
# Domain
# ---------------------------------------------------------------------------------------------


class DomainChecker(_Checker):
    def check(self, tree: SList) -> DomainInfo:
        if tree.head != "define":
            raise self.syntax(tree, f"expected '(define (domain NAME) ...)', found '({tree.head or '...'}'")
        if len(tree.items) < 2:
            raise self.syntax(tree, "expected '(domain NAME)' after 'define'")
        header = self.expect_list(tree.items[1], "(domain NAME)")
        if header.head != "domain":
            if header.head == "problem":
                raise self.syntax(
                    header,
                    "this is a problem file, but a domain file was expected",
                    hint="pass the domain file first, then the problem file",
                )
            raise self.syntax(header, f"expected '(domain NAME)', found '({header.head or '...'}'")
        if len(header.items) != 2:
            raise self.syntax(header, "expected exactly one name in '(domain NAME)'")
        name = self.expect_name(header.items[1], "domain name").text
        self.warn_glued_variables(tree)
        info = DomainInfo(name, self.path, (), {"object": None}, {}, {}, {})
        info.derived = _derived_names(tree)
        sections = []
        seen: set[str] = set()
        for section in tree.items[2:]:
            section = self.expect_list(section, "a domain section such as (:predicates ...)")
            head = section.head
            if head in _UNSUPPORTED_SECTIONS:
                raise self.unsupported(section, _UNSUPPORTED_SECTIONS[head])
            if head in _DOMAIN_ORDER:
                if head in seen:
                    raise self.syntax(
                        section,
                        f"section {head} appears twice",
                        hint="PDDL orders a domain as :requirements, :types, :constants, "
                        ":predicates, then the actions; each section once",
                    )
                seen.add(head)
            elif head not in (":action", ":derived"):
                raise self.syntax(
                    section,
                    f"unknown domain section '{head or '('}'",
                    hint="expected one of :requirements :types :constants :predicates :action :derived",
                )
            sections.append(section)
        ordered = _in_grammar_order(sections, _DOMAIN_ORDER)
        if ordered != sections:
            self.reorder_sections(sections, ordered)
        for section in ordered:
            head = section.head
            if head == ":requirements":
                info.requirements = self.requirements(section)
            elif head == ":types":
                self.types(section, info)
            elif head == ":constants":
                for tok, type_name, _ in self.typed_list(section.items[1:], "constant", False, info.types):
                    if tok.text in info.constants:
                        raise self.semantic(tok, f"constant '{tok.text}' is declared twice")
                    info.constants[tok.text] = type_name
                    self.refs.objects.append(tok)
            elif head == ":predicates":
                self.predicates(section, info)
            elif head == ":functions":
                self.functions(section, info)
            elif head == ":derived":
                self.axiom(section, info)
            else:
                self.action(section, info)
        self.derive_features(info)
        if info.axioms:
            info.strata = stratify(tuple(info.axioms))
        return info

    def requirements(self, section: SList) -> tuple[str, ...]:
        found = []
        for item in section.items[1:]:
            if type(item) is not Token or not item.text.startswith(":"):
                raise self.syntax(item, "expected a requirement such as :strips")
            req = item.text
            if req in UNSUPPORTED_REQUIREMENTS:
                raise self.unsupported(item, f"{UNSUPPORTED_REQUIREMENTS[req]} (requirement {req})")
            if req not in SUPPORTED_REQUIREMENTS:
                raise self.syntax(
                    item,
                    f"unknown requirement '{req}'",
                    hint="supported: " + " ".join(sorted(SUPPORTED_REQUIREMENTS)),
                )
            found.append(req)
        return tuple(found)

    def types(self, section: SList, info: DomainInfo) -> None:
        declared = self.typed_list(section.items[1:], "type name", False, None)
        declared = self.merge_type_declarations(declared)
        for tok, _, _ in declared:
            if tok.text in info.types and tok.text != "object":
                raise self.semantic(tok, f"type '{tok.text}' is declared twice")
            info.types.setdefault(tok.text, "object")
        for tok in self.type_tokens:
            self.refs.types.append(tok)
        for tok, parent, parent_tok in declared:
            if parent_tok is not None and parent not in info.types:
                self.warn(
                    parent_tok,
                    f"parent type '{parent}' is not declared; read as a type under object",
                    hint=f"declare '{parent}' in (:types ...) too",
                )
                info.types[parent] = "object"
            if tok.text != "object":
                info.types[tok.text] = parent
        for tok, _, _ in declared:  # cycles
            seen, current = set(), tok.text
            while current is not None:
                if current in seen:
                    raise self.semantic(tok, f"type '{tok.text}' is its own ancestor (a cycle in :types)")
                seen.add(current)
                current = info.types.get(current)

    def merge_type_declarations(
        self, declared: list[tuple[Token, str, Token | None]]
    ) -> list[tuple[Token, str, Token | None]]:
        """One declaration per type. A type declared twice with the same parent, or under
        ``object`` once and under another type once (storage's ``area - object`` and ``area crate
        - surface``), is merged with a warning, as Fast Downward merges them: its parent is the
        more specific one. Two different parents other than ``object`` are an error (hybrid's
        types have one parent each). ``self.type_tokens`` keeps every declaring token."""
        self.type_tokens = [tok for tok, _, _ in declared]
        first: dict[str, int] = {}
        merged: list[tuple[Token, str, Token | None]] = []
        for entry in declared:
            tok, parent, parent_tok = entry
            if tok.text not in first:
                first[tok.text] = len(merged)
                merged.append(entry)
                continue
            earlier_tok, earlier_parent, _ = merged[first[tok.text]]
            if parent == earlier_parent or parent == "object":
                kept = merged[first[tok.text]]
            elif earlier_parent == "object":
                kept = (earlier_tok, parent, parent_tok)
            else:
                raise self.semantic(
                    tok,
                    f"type '{tok.text}' is declared under two parents, '{earlier_parent}' "
                    f"(line {earlier_tok.line}) and '{parent}'",
                    hint="hybrid's types have one parent each: declare the type once",
                )
            merged[first[tok.text]] = kept
            self.warn(
                tok,
                f"type '{tok.text}' is declared twice (also at line {earlier_tok.line}); merged "
                f"as a type under '{kept[1]}'",
                hint=f"declare '{tok.text}' once, as '{tok.text} - {kept[1]}'",
            )
        return merged

    def predicates(self, section: SList, info: DomainInfo) -> None:
        for item in section.items[1:]:
            decl = self.expect_list(item, "a predicate declaration such as (on ?x ?y)")
            if not decl.items:
                raise self.syntax(decl, "empty predicate declaration")
            name = self.expect_name(decl.items[0], "predicate name").text
            if name in info.predicates:
                raise self.semantic(decl, f"predicate '{name}' is declared twice")
            unions: dict[int, tuple[str, ...]] = {}
            params = self.typed_list(decl.items[1:], "parameter", True, info.types, unions)
            info.predicates[name] = tuple(t for _, t, _ in params)
            if unions:
                info.predicate_unions[name] = unions

    def functions(self, section: SList, info: DomainInfo) -> None:
        """``(:functions (total-cost) - number (road-length ?a ?b - place) - number)``: action
        costs' functions. Whether they are used as action costs only is checked where they are
        used (a numeric condition or another numeric effect is refused by name)."""
        items = section.items[1:]
        i = 0
        while i < len(items):
            decl = items[i]
            if type(decl) is Token and decl.text == "-":
                if i + 1 >= len(items) or type(items[i + 1]) is not Token:
                    raise self.syntax(decl, "expected a type such as 'number' after '-'")
                if items[i + 1].text != "number":
                    raise self.unsupported(
                        items[i + 1], f"object fluents (a function of type {items[i + 1].text})"
                    )
                i += 2
                continue
            decl = self.expect_list(decl, "a function declaration such as (total-cost)")
            if not decl.items:
                raise self.syntax(decl, "empty function declaration")
            name = self.expect_name(decl.items[0], "function name").text
            if name in info.functions:
                raise self.semantic(decl, f"function '{name}' is declared twice")
            params = self.typed_list(decl.items[1:], "parameter", True, info.types)
            info.functions[name] = tuple(t for _, t, _ in params)
            i += 1
        info.features.add("action-costs")

    def either_members(self, node: SList, known_types: dict[str, str | None]) -> tuple[str, ...]:
        """The types of ``(either t1 t2 ...)``, each declared."""
        if len(node.items) < 2:
            raise self.syntax(node, "expected at least one type in (either ...)")
        members = []
        for item in node.items[1:]:
            tok = self.expect_name(item, "type name")
            if tok.text not in known_types:
                raise self.semantic(
                    tok,
                    f"undefined type '{tok.text}'",
                    hint=_suggest(tok.text, known_types, "declare it in (:types ...)"),
                )
            self.refs.types.append(tok)
            members.append(tok.text)
        return tuple(members)

    def action(self, section: SList, info: DomainInfo) -> None:
        items = section.items
        if len(items) < 2:
            raise self.syntax(section, "expected an action name after :action")
        name_tok = self.expect_name(items[1], "action name")
        if name_tok.text in info.actions:
            raise self.semantic(name_tok, f"action '{name_tok.text}' is declared twice")
        self.refs.actions.append(name_tok)
        params: tuple[tuple[str, str], ...] = ()
        precondition: Node | None = None
        effect: Node | None = None
        fields: list[tuple[Token, Node]] = []
        i = 2
        while i < len(items):
            key = items[i]
            if type(key) is not Token or not key.text.startswith(":"):
                raise self.syntax(key, "expected :parameters, :precondition or :effect")
            if i + 1 >= len(items):
                raise self.syntax(key, f"{key.text} has no value")
            if any(k.text == key.text for k, _ in fields):
                raise self.syntax(key, f"{key.text} appears twice in action '{name_tok.text}'")
            value = items[i + 1]
            fields.append((key, value))
            if key.text == ":parameters":
                plist = self.expect_list(value, "a parameter list such as (?x ?y - block)")
                if plist.items and plist.head is not None and not plist.head.startswith("?"):
                    raise self.syntax(
                        plist.items[0],
                        f"expected a variable such as ?x, found '{plist.head}'",
                        hint=_name_hint(plist.head),
                    )
                declared = self.typed_list(plist.items, "parameter", True, info.types)
                names = [tok.text for tok, _, _ in declared]
                for tok, _, _ in declared:
                    if names.count(tok.text) > 1:
                        raise self.semantic(
                            tok, f"parameter {tok.text} appears twice in action '{name_tok.text}'"
                        )
                params = tuple((tok.text, t) for tok, t, _ in declared)
            elif key.text == ":precondition":
                precondition = value
            elif key.text == ":effect":
                effect = value
            elif key.text in (":duration", ":condition"):
                raise self.unsupported(key, "durative actions")
            else:
                raise self.syntax(
                    key,
                    f"unknown action field '{key.text}'",
                    hint="expected :parameters, :precondition or :effect",
                )
            i += 2
        self.field_order(name_tok.text, fields)
        info.actions[name_tok.text] = params
        scope = dict(params)
        pre = TRUE
        if precondition is not None:
            pre = self.condition(precondition, info, scope, objects=info.constants)
        effects: list[LiftedEffect] = []
        self.cost_terms: list[CostTerm] | None = None
        if effect is not None:
            self.nested_forall = False
            self.effect(effect, info, scope, None, (), {}, effects)
            if self.cost_terms is not None:
                info.costs[name_tok.text] = tuple(self.cost_terms)
                info.cost_locations[name_tok.text] = self.cost_location
            if self.nested_forall and type(effect) is SList:
                self.refs.rewritten_effects.append((effect.open.offset, effect.end, name_tok.text))
        info.bodies[name_tok.text] = (pre, tuple(effects))

    def axiom(self, section: SList, info: DomainInfo) -> None:
        """``(:derived (above ?x ?y) CONDITION)``: an axiom of a derived predicate (declared in
        :predicates; an untyped parameter takes the predicate's type there)."""
        items = section.items
        if len(items) != 3:
            raise self.syntax(
                section,
                f"expected '(:derived (PREDICATE ?x ...) CONDITION)', found {len(items) - 1} part(s)",
            )
        head = self.expect_list(items[1], "the derived atom, such as (above ?x ?y)")
        if not head.items:
            raise self.syntax(head, "expected a predicate name in the derived atom")
        name_tok = self.expect_name(head.items[0], "predicate name")
        name = name_tok.text
        if name not in info.predicates:
            raise self.semantic(
                name_tok,
                f"undefined predicate '{name}' in :derived",
                hint=_suggest(name, info.predicates, "declare it in (:predicates ...) too"),
            )
        expected = info.predicates[name]
        declared = self.typed_list(head.items[1:], "parameter", True, info.types)
        if len(declared) != len(expected):
            raise self.semantic(
                head, f"predicate '{name}' takes {len(expected)} argument(s), found {len(declared)}"
            )
        names = [tok.text for tok, _, _ in declared]
        parameters = []
        for (tok, type_name, type_tok), want in zip(declared, expected, strict=True):
            if names.count(tok.text) > 1:
                raise self.semantic(tok, f"parameter {tok.text} appears twice in the derived atom")
            parameters.append((tok.text, want if type_tok is None else type_name))
        info.features.add("derived-predicates")
        scope = dict(parameters)
        condition = self.condition(items[2], info, scope, objects=info.constants)
        info.axioms.append(Axiom(name, tuple(parameters), condition, self.where(section)))

    def field_order(self, action: str, fields: list[tuple[Token, Node]]) -> None:
        """Accept an action's fields in any order, with a warning (Fast Downward and
        unified-planning want :parameters, :precondition, :effect)."""
        ordered = sorted(fields, key=lambda f: _ACTION_FIELDS.index(f[0].text))
        if ordered == fields:
            return
        moved = next(k for (k, _), (o, _) in zip(fields, ordered, strict=True) if k is not o)
        self.warn(
            moved,
            f"{moved.text} of action '{action}' is out of order; read as if in grammar order",
            hint="PDDL orders an action's fields :parameters, :precondition, :effect; "
            "some planners refuse other orders",
        )

        def end(node: Node) -> int:
            return node.end if type(node) is SList else node.offset + len(node.text)

        self.refs.reorders.append(
            (fields[0][0].offset, end(fields[-1][1]), [(k.offset, end(v)) for k, v in ordered])
        )

    # -- formulas ------------------------------------------------------------------------------
    def condition(
        self, node: Node, info: DomainInfo, scope: dict[str, str], objects: dict[str, str]
    ) -> Formula:
        """Check a condition and return it as a lifted formula."""
        if type(node) is Token:
            raise self.syntax(node, f"expected a condition in parentheses, found '{node.text}'")
        head = node.head
        if head is None:
            if not node.items:
                return TRUE  # () is the empty condition
            raise self.syntax(node, "expected a predicate or connective after '('")
        args = node.items[1:]
        if head == "and":
            return ("and", tuple(self.condition(arg, info, scope, objects) for arg in args))
        if head == "or":
            info.features.add("disjunctive-preconditions")
            return ("or", tuple(self.condition(arg, info, scope, objects) for arg in args))
        if head == "not":
            if len(args) != 1:
                raise self.syntax(node, f"'not' takes exactly one condition, found {len(args)}")
            inner = args[0]
            if type(inner) is SList and inner.head == "=":
                info.features.add("equality")
            else:
                info.features.add("negative-preconditions")
            return ("not", self.condition(inner, info, scope, objects))
        if head == "imply":
            if len(args) != 2:
                raise self.syntax(node, f"'imply' takes two conditions, found {len(args)}")
            info.features.add("disjunctive-preconditions")
            premise, conclusion = (self.condition(arg, info, scope, objects) for arg in args)
            return ("or", (("not", premise), conclusion))
        if head in ("exists", "forall"):
            info.features.add("existential-preconditions" if head == "exists" else "universal-preconditions")
            variables, inner_scope = self.quantified(node, info, scope)
            return (head, variables, self.condition(args[1], info, inner_scope, objects))
        if head == "=":
            info.features.add("equality")
            if len(args) != 2:
                raise self.syntax(node, f"'=' compares two terms, found {len(args)}")
            for arg in args:
                if type(arg) is SList:
                    raise self.unsupported(arg, "numeric fluents (a function inside '=')")
                self.term(arg, scope, objects, None, info)
            return ("eq", args[0].text, args[1].text)
        if head in _NUMERIC_COMPARISONS:
            raise self.unsupported(node, f"numeric conditions ('{head}')")
        if head == "when":
            raise self.syntax(node, "'when' is an effect, not a condition")
        return self.atom(node, info, scope, objects)

    def quantified(
        self, node: SList, info: DomainInfo, scope: dict[str, str]
    ) -> tuple[Variables, dict[str, str]]:
        if len(node.items) != 3:
            raise self.syntax(node, f"expected '({node.head} (?x - type) BODY)'")
        vars_node = self.expect_list(node.items[1], "a variable list such as (?x - block)")
        declared = self.typed_list(vars_node.items, "variable", True, info.types)
        inner = dict(scope)
        inner.update((tok.text, t) for tok, t, _ in declared)
        return tuple((tok.text, t) for tok, t, _ in declared), inner

    def atom(self, node: SList, info: DomainInfo, scope: dict[str, str], objects: dict[str, str]) -> Formula:
        name_tok = node.items[0]
        name = name_tok.text
        if name not in info.predicates:
            raise self.semantic(
                name_tok,
                f"undefined predicate '{name}'",
                hint=_suggest(name, info.predicates, "declare it in (:predicates ...)"),
            )
        expected = info.predicates[name]
        args = node.items[1:]
        if len(args) != len(expected):
            shown = " ".join(f"?{chr(ord('a') + k)} - {t}" for k, t in enumerate(expected))
            raise self.semantic(
                node,
                f"predicate '{name}' takes {len(expected)} argument(s), found {len(args)}",
                hint=f"it is declared as ({name} {shown})".replace(f"({name} )", f"({name})"),
            )
        unions = info.predicate_unions.get(name, {})
        for position, (arg, want) in enumerate(zip(args, expected, strict=True), start=1):
            if type(arg) is SList:
                raise self.unsupported(arg, "object or numeric fluents as arguments")
            self.term(arg, scope, objects, (name, position, unions.get(position - 1, want)), info)
        return ("atom", name, tuple(arg.text for arg in args))

    def term(
        self,
        tok: Token,
        scope: dict[str, str],
        objects: dict[str, str],
        slot: tuple[str, int, str | tuple[str, ...]] | None,
        info: DomainInfo,
    ) -> None:
        text = tok.text
        if text.startswith("?"):
            if text not in scope:
                raise self.semantic(
                    tok,
                    f"variable {text} is not bound here",
                    hint="declare it in the action's :parameters or in a forall/exists",
                )
            have = scope[text]
        else:
            if text not in objects:
                kind = "constant" if objects is info.constants else "object"
                raise self.semantic(
                    tok,
                    f"undefined {kind} '{text}'",
                    hint=_suggest(
                        text,
                        objects,
                        "declare it in (:constants ...)"
                        if kind == "constant"
                        else "declare it in (:objects ...)",
                    ),
                )
            have = objects[text]
            self.refs.objects.append(tok)
        if slot is not None:
            predicate, position, want = slot
            if type(want) is tuple:  # (either t1 t2 ...)
                if not any(info.is_subtype(have, member) for member in want):
                    raise self.semantic(
                        tok,
                        f"type mismatch: argument {position} of '{predicate}' must be of type "
                        f"(either {' '.join(want)}), but '{text}' is of type {have}",
                        hint=f"pass something of one of the types {', '.join(want)}",
                    )
            elif not info.is_subtype(have, want):
                raise self.semantic(
                    tok,
                    f"type mismatch: argument {position} of '{predicate}' must be of type "
                    f"{want}, but '{text}' is of type {have}",
                    hint=f"pass something of type {want}, or declare {have} as a subtype of {want}",
                )

    def effect(
        self,
        node: Node,
        info: DomainInfo,
        scope: dict[str, str],
        condition: Formula | None,
        variables: Variables,
        renames: dict[str, str],
        out: list[LiftedEffect],
    ) -> None:
        """Check an effect and append its literals to ``out``, flattened: each under the variables
        of the ``forall`` around it and the condition of its ``when`` (``None`` outside one).

        A nested ``forall`` that reuses a name already bound gets a fresh one (``renames``), so
        flattening cannot capture a variable of the ``when`` condition.
        """
        if type(node) is Token:
            raise self.syntax(node, f"expected an effect in parentheses, found '{node.text}'")
        head = node.head
        args = node.items[1:]
        if head is None:
            if not node.items:
                return
            raise self.syntax(node, "expected a predicate or 'and', 'not', 'forall', 'when' after '('")
        if head == "and":
            for arg in args:
                self.effect(arg, info, scope, condition, variables, renames, out)
        elif head == "not":
            if (
                len(args) != 1
                or type(args[0]) is not SList
                or args[0].head in (None, "and", "not", "when", "forall")
            ):
                raise self.syntax(node, "'not' in an effect takes exactly one atom such as (not (on ?x ?y))")
            out.append(self.effect_literal(args[0], info, scope, condition, variables, renames, False))
        elif head == "forall":
            info.features.add("conditional-effects")
            if variables:
                self.nested_forall = True
            declared, inner = self.quantified(node, info, scope)
            inner_renames = dict(renames)
            bound = {name for name, _ in variables} | {renames.get(v, v) for v in scope}
            new_variables = []
            for name, type_name in declared:
                lifted_name = name
                k = 1
                while lifted_name in bound:
                    lifted_name = f"{name}_{k}"
                    k += 1
                bound.add(lifted_name)
                if lifted_name != name:
                    inner_renames[name] = lifted_name
                else:
                    inner_renames.pop(name, None)
                new_variables.append((lifted_name, type_name))
            self.effect(args[1], info, inner, condition, variables + tuple(new_variables), inner_renames, out)
        elif head == "when":
            if condition is not None:
                raise self.syntax(
                    node,
                    "'when' nested inside 'when' is not PDDL",
                    hint="write one (when (and C1 C2) EFFECT) instead",
                )
            if len(args) != 2:
                raise self.syntax(node, f"'when' takes a condition and an effect, found {len(args)} parts")
            info.features.add("conditional-effects")
            when = self.condition(args[0], info, scope, info.constants)
            if renames:
                when = _rename_variables(when, renames)
            self.effect(args[1], info, scope, when, variables, renames, out)
        elif head in _NUMERIC_EFFECTS:
            self.cost_effect(node, info, scope, condition, variables)
        elif head in _UNSUPPORTED_EFFECTS:
            raise self.unsupported(node, _UNSUPPORTED_EFFECTS[head])
        elif head in ("or", "exists", "imply", "="):
            raise self.syntax(node, f"'{head}' cannot appear in an effect")
        else:
            out.append(self.effect_literal(node, info, scope, condition, variables, renames, True))

    def cost_effect(
        self, node: SList, info: DomainInfo, scope: dict[str, str], condition: Formula | None, variables
    ) -> None:
        """``(increase (total-cost) N)`` or ``(increase (total-cost) (f ?x ...))``: a term of the
        action's cost. Any other numeric effect is refused as numeric fluents."""
        args = node.items[1:]
        target = args[0] if args else None
        is_total_cost = type(target) is SList and target.head == TOTAL_COST and len(target.items) == 1
        if node.head != "increase" or len(args) != 2 or not is_total_cost:
            raise UnsupportedFeatureError(
                f"unsupported PDDL feature: numeric fluents (a numeric effect '{node.head}' other "
                "than (increase (total-cost) ...))",
                location=self.where(node),
                hint=_COSTS_ONLY,
            )
        if TOTAL_COST not in info.functions:
            raise self.semantic(
                target,
                "undefined function 'total-cost'",
                hint="declare it: (:functions (total-cost) - number)",
            )
        if condition is not None or variables:
            raise UnsupportedFeatureError(
                "unsupported PDDL feature: action costs inside a conditional or universal effect",
                location=self.where(node),
                hint="hybrid (as Fast Downward) reads an action's cost from the increases of its "
                "plain effect; move the (increase (total-cost) ...) out of the when/forall",
            )
        amount = args[1]
        if type(amount) is Token:
            term: CostTerm = self.cost_number(amount, "an action's cost")
        else:
            head = amount.head
            if head is None or head not in info.functions or head == TOTAL_COST:
                raise UnsupportedFeatureError(
                    f"unsupported PDDL feature: numeric fluents (a cost '{_text(amount)}' that is "
                    "neither a number nor a declared cost function)",
                    location=self.where(amount),
                    hint=_COSTS_ONLY,
                )
            expected = info.functions[head]
            terms = amount.items[1:]
            if len(terms) != len(expected):
                raise self.semantic(
                    amount, f"function '{head}' takes {len(expected)} argument(s), found {len(terms)}"
                )
            for position, (arg, want) in enumerate(zip(terms, expected, strict=True), start=1):
                if type(arg) is SList:
                    raise self.unsupported(arg, "nested numeric expressions in an action's cost")
                self.term(arg, scope, info.constants, (head, position, want), info)
            term = (head, tuple(arg.text for arg in terms))
        if self.cost_terms is None:
            self.cost_terms = []
            self.cost_location = self.where(node)
        self.cost_terms.append(term)

    def cost_number(self, tok: Token, what: str) -> int:
        """A non-negative integer such as ``5`` (``5.0`` too)."""
        try:
            value = float(tok.text)
        except ValueError:
            raise self.syntax(tok, f"expected a number for {what}, found '{tok.text}'") from None
        if value != int(value) or value < 0:
            raise self.unsupported(
                tok,
                f"a cost of {tok.text} (action costs are non-negative integers, as Fast Downward reads them)",
            )
        return int(value)

    def effect_literal(
        self,
        node: SList,
        info: DomainInfo,
        scope: dict[str, str],
        condition: Formula | None,
        variables: Variables,
        renames: dict[str, str],
        add: bool,
    ) -> LiftedEffect:
        _, predicate, terms = self.atom(node, info, scope, info.constants)
        if predicate in info.derived:
            raise self.semantic(
                node,
                f"an action changes the derived predicate '{predicate}'",
                hint="derived predicates are computed from their axioms (:derived) after every "
                "step; an action may only change the other predicates",
            )
        if renames:
            terms = tuple(renames.get(t, t) for t in terms)
        return LiftedEffect(variables, TRUE if condition is None else condition, predicate, terms, add)

    def derive_features(self, info: DomainInfo) -> None:
        if len(info.types) > 1:
            info.features.add("typing")
        if any(parent not in (None, "object") for parent in info.types.values()):
            info.features.add("type-hierarchy")
        if info.constants:
            info.features.add("constants")
        info.features.add("strips")


def _derived_names(tree: SList) -> set[str]:
    """The predicates the domain's :derived sections derive (read before the actions, which may
    come first, are checked against them)."""
    names = set()
    for section in tree.items[2:]:
        if type(section) is SList and section.head == ":derived" and len(section.items) > 1:
            atom = section.items[1]
            if type(atom) is SList and atom.items and type(atom.items[0]) is Token:
                names.add(atom.items[0].text)
    return names


def _text(node: Node) -> str:
    """A node written back as PDDL (for messages)."""
    if type(node) is Token:
        return node.text
    return "(" + " ".join(_text(item) for item in node.items) + ")"


def _rename_variables(formula: Formula, renames: dict[str, str]) -> Formula:
    """``formula`` with its free variables renamed (a quantifier's own variables are left alone)."""
    kind = formula[0]
    if kind == "atom":
        return ("atom", formula[1], tuple(renames.get(t, t) for t in formula[2]))
    if kind == "eq":
        return ("eq", renames.get(formula[1], formula[1]), renames.get(formula[2], formula[2]))
    if kind in ("and", "or"):
        return (kind, tuple(_rename_variables(f, renames) for f in formula[1]))
    if kind == "not":
        return ("not", _rename_variables(formula[1], renames))
    if kind in ("forall", "exists"):
        inner = {k: v for k, v in renames.items() if k not in {name for name, _ in formula[1]}}
        return (kind, formula[1], _rename_variables(formula[2], inner))
    return formula


# ---------------------------------------------------------------------------------------------
# Problem
# ---------------------------------------------------------------------------------------------


class ProblemChecker(_Checker):
    def __init__(self, path: str | None, domain: DomainInfo, domain_checker: DomainChecker):
        super().__init__(path, domain_checker.warnings)
        self.domain = domain
        self.helper = domain_checker  # re-used for formulas, with this file's path
        self.helper.path = path
        self.helper.refs = self.refs

    def check(self, tree: SList) -> ProblemInfo:
        if tree.head != "define":
            raise self.syntax(tree, f"expected '(define (problem NAME) ...)', found '({tree.head or '...'}'")
        if len(tree.items) < 2:
            raise self.syntax(tree, "expected '(problem NAME)' after 'define'")
        header = self.expect_list(tree.items[1], "(problem NAME)")
        if header.head != "problem":
            if header.head == "domain":
                raise self.syntax(
                    header,
                    "this is a domain file, but a problem file was expected",
                    hint="pass the domain file first, then the problem file",
                )
            raise self.syntax(header, f"expected '(problem NAME)', found '({header.head or '...'}'")
        if len(header.items) != 2:
            raise self.syntax(header, "expected exactly one name in '(problem NAME)'")
        name = self.problem_name(header.items[1])
        self.warn_glued_variables(tree)
        info = ProblemInfo(name, self.path, "", {})
        objects: dict[str, str] = dict(self.domain.constants)
        sections: dict[str | None, SList] = {}
        for section in tree.items[2:]:
            section = self.expect_list(section, "a problem section such as (:init ...)")
            head = section.head
            if head in sections:
                raise self.syntax(section, f"section {head} appears twice")
            if head in _UNSUPPORTED_SECTIONS:
                raise self.unsupported(section, _UNSUPPORTED_SECTIONS[head])
            if head not in _PROBLEM_ORDER:
                raise self.syntax(
                    section,
                    f"unknown problem section '{head or '('}'",
                    hint="expected one of :domain :requirements :objects :init :goal :metric",
                )
            sections[head] = section
        if ":domain" not in sections:
            raise self.syntax(tree, "the problem has no (:domain NAME) section")
        if ":goal" not in sections:
            raise self.syntax(tree, "the problem has no (:goal ...) section")
        if ":init" not in sections:
            raise self.syntax(tree, "the problem has no (:init ...) section")
        written = list(sections.values())
        ordered = _in_grammar_order(written, _PROBLEM_ORDER)
        if ordered != written:
            self.reorder_sections(written, ordered)
        for section in ordered:
            head = section.head
            if head == ":domain":
                if len(section.items) != 2:
                    raise self.syntax(section, "expected '(:domain NAME)'")
                tok = self.expect_name(section.items[1], "domain name")
                info.domain_name = tok.text
                if tok.text != self.domain.name:
                    raise self.semantic(
                        tok,
                        f"this problem is for domain '{tok.text}', but the domain file "
                        f"defines '{self.domain.name}'",
                        hint="pass the matching domain file, or fix the (:domain ...) name",
                    )
            elif head == ":requirements":
                DomainChecker.requirements(self.helper, section)
            elif head == ":objects":
                for tok, type_name, _ in self.typed_list(
                    section.items[1:], "object", False, self.domain.types
                ):
                    if tok.text in info.objects:
                        raise self.semantic(tok, f"object '{tok.text}' is declared twice")
                    if tok.text in self.domain.constants:
                        if self.domain.constants[tok.text] != type_name:
                            raise self.semantic(
                                tok,
                                f"object '{tok.text}' is already a domain constant of type "
                                f"'{self.domain.constants[tok.text]}'",
                            )
                        continue
                    info.objects[tok.text] = type_name
                    objects[tok.text] = type_name
                    self.refs.objects.append(tok)
            elif head == ":init":
                info.init_location = self.where(section)
                for fact in section.items[1:]:
                    if type(fact) is SList and fact.head == "=" and self.domain.functions:
                        self.function_value(fact, objects, info)
                        continue
                    found = self.init_fact(fact, objects)
                    if found is not None:
                        info.init.add(found)
            elif head == ":metric":
                self.metric(section, info)
            else:  # :goal
                if len(section.items) != 2:
                    raise self.syntax(
                        section,
                        "expected exactly one goal condition in (:goal ...)",
                        hint="join several conditions with (and ...)",
                    )
                info.goal = self.helper.condition(section.items[1], self.domain, {}, objects)
        info.features |= self.domain.features
        return info

    def metric(self, section: SList, info: ProblemInfo) -> None:
        """``(:metric minimize (total-cost))``, the only metric hybrid reads."""
        items = section.items[1:]
        if (
            len(items) == 2
            and type(items[0]) is Token
            and items[0].text == "minimize"
            and type(items[1]) is SList
            and items[1].head == TOTAL_COST
            and len(items[1].items) == 1
        ):
            if TOTAL_COST not in self.domain.functions:
                raise self.semantic(
                    items[1],
                    "the metric minimizes (total-cost), but the domain declares no such function",
                    hint="declare it in the domain: (:functions (total-cost) - number)",
                )
            info.metric = True
            return
        raise UnsupportedFeatureError(
            f"unsupported PDDL feature: the plan metric {_text(section)}",
            location=self.where(section),
            hint="hybrid minimizes (total-cost) (action costs) or, without a metric, plan length",
        )

    def function_value(self, fact: SList, objects: dict[str, str], info: ProblemInfo) -> None:
        """``(= (road-length a b) 5)`` in :init: a cost function's value."""
        if len(fact.items) != 3 or type(fact.items[1]) is not SList or type(fact.items[2]) is not Token:
            raise self.syntax(fact, "expected a function value such as (= (road-length a b) 5)")
        function, value = fact.items[1], fact.items[2]
        name = function.head
        if name not in self.domain.functions:
            raise self.semantic(
                function,
                f"undefined function '{name}'",
                hint=_suggest(name or "", self.domain.functions, "declare it in (:functions ...)"),
            )
        expected = self.domain.functions[name]
        args = function.items[1:]
        if len(args) != len(expected):
            raise self.semantic(
                function, f"function '{name}' takes {len(expected)} argument(s), found {len(args)}"
            )
        for position, (arg, want) in enumerate(zip(args, expected, strict=True), start=1):
            if type(arg) is not Token or arg.text.startswith("?"):
                raise self.syntax(arg, f"expected an object as argument {position} of '{name}'")
            self.helper.term(arg, {}, objects, (name, position, want), self.domain)
        key = (name, tuple(arg.text for arg in args))
        if key in info.function_values:
            raise self.semantic(fact, f"({name} {' '.join(key[1])}) is given a value twice in :init")
        info.function_values[key] = self.helper.cost_number(value, f"the value of ({name} ...)")

    def problem_name(self, node: Node) -> str:
        """The problem's name; one that starts with a digit (``(problem 0)``) is accepted with a
        warning, as Fast Downward does, and given a letter for unified-planning's reader."""
        if type(node) is Token and _NUMBERED_NAME.match(node.text):
            self.warn(
                node,
                f"problem name '{node.text}' does not start with a letter; accepted",
                hint=f"PDDL names start with a letter, such as 'problem-{node.text}'",
            )
            self.refs.replaced.append((node, f"problem-{node.text}"))
            return node.text
        return self.expect_name(node, "problem name").text

    def init_fact(self, fact: Node, objects: dict[str, str]) -> Fact | None:
        """Check one fact of :init; return it when it is a true fact (a negated one says nothing
        under the closed-world assumption)."""
        fact = self.expect_list(fact, "a fact such as (on a b)")
        head = fact.head
        if head == "=":
            raise self.unsupported(fact, "numeric fluents (an '=' fact in :init)")
        if head == "at" and "at" not in self.domain.predicates and len(fact.items) == 3:
            raise self.unsupported(fact, "timed initial literals")
        if head in _UNSUPPORTED_EFFECTS and head not in self.domain.predicates:
            raise self.unsupported(fact, f"{_UNSUPPORTED_EFFECTS[head]} in :init")
        negated = head == "not"
        if negated:
            if len(fact.items) != 2:
                raise self.syntax(fact, "'not' takes exactly one fact")
            fact = self.expect_list(fact.items[1], "a fact")
            head = fact.head
        if head is None or head in ("and", "or", "forall", "exists", "when", "imply", "not"):
            raise self.syntax(fact, "expected a ground fact such as (on a b) in :init")
        for arg in fact.items[1:]:
            if type(arg) is Token and arg.text.startswith("?"):
                raise self.semantic(arg, f"variable {arg.text} in :init; facts name objects only")
        _, predicate, terms = self.helper.atom(fact, self.domain, {}, objects)
        if predicate in self.domain.derived:
            raise self.semantic(
                fact,
                f"the derived predicate '{predicate}' in :init",
                hint="its atoms are computed from its axioms (:derived) in every state, the "
                "initial one too; remove the fact",
            )
        return None if negated else (predicate, terms)


# ---------------------------------------------------------------------------------------------
# Both files, and the text unified-planning's reader is given
# ---------------------------------------------------------------------------------------------

# kinds of names in the order they keep their spelling: a predicate is never renamed, a type is
# renamed when a predicate has its name, an action when a predicate or a type has it, an object
# when any of the others has it (objects last, so inverting ``aliases`` finds the object's alias)
_KINDS = ("predicate", "type", "action", "object")


@dataclass
class Checked:
    """The outcome of checking both files: their descriptions, the lifted parts built on the way,
    the warnings, and (computed on first use) the text to give unified-planning's reader."""

    domain: DomainInfo
    problem: ProblemInfo
    warnings: tuple[PDDLWarning, ...]
    _sources: tuple  # (domain text, refs, problem text, refs)

    @cached_property
    def renamed(self) -> dict[tuple[str, str], str]:
        """(kind, name) -> the alias unified-planning is given, for every name it would reject."""
        domain, problem = self.domain, self.problem
        names = {
            "predicate": set(domain.predicates),
            "type": set(domain.types),
            "action": set(domain.actions),
            "object": set(domain.constants) | set(problem.objects),
        }
        taken = set().union(*names.values())
        renamed: dict[tuple[str, str], str] = {}
        for rank, kind in enumerate(_KINDS):
            earlier = set().union(*(names[k] for k in _KINDS[:rank]))
            for name in sorted(names[kind] & earlier):
                k = 1
                while f"{name}_{k}" in taken:
                    k += 1
                renamed[(kind, name)] = f"{name}_{k}"
                taken.add(f"{name}_{k}")
        return renamed

    @cached_property
    def aliases(self) -> dict[str, str]:
        """Name given to unified-planning -> name in the files (types, then actions, then objects)."""
        return {alias: name for (_, name), alias in self.renamed.items()}

    @cached_property
    def reader_texts(self) -> tuple[str, str]:
        """Domain and problem text for unified-planning: lower-cased, clashing names renamed,
        sections in grammar order."""
        domain_text, domain_refs, problem_text, problem_refs = self._sources
        rewritten = [
            (start, end, [_effect_text(self.domain.bodies[action][1], self.reader_name)])
            for start, end, action in domain_refs.rewritten_effects
        ]
        return (
            _reader_text(domain_text, domain_refs, self.renamed, rewritten),
            _reader_text(problem_text, problem_refs, self.renamed),
        )

    def reader_name(self, kind: str, name: str) -> str:
        """The name unified-planning knows a ``kind`` ("type", "action", "object") of this name by
        (inverting ``aliases`` is ambiguous when one name is renamed as two kinds)."""
        return self.renamed.get((kind, name), name)

    @property
    def domain_text(self) -> str:
        return self.reader_texts[0]

    @property
    def problem_text(self) -> str:
        return self.reader_texts[1]


def _effect_text(effects: tuple[LiftedEffect, ...], name) -> str:
    """Flat lifted effects as PDDL, ``(and (forall (VARS) (when COND LITERAL)) ...)``, names as
    ``name(kind, name)`` gives them (unified-planning's aliases)."""

    def term(t: str) -> str:
        return t if t.startswith("?") else name("object", t)

    def variables(pairs) -> str:
        return " ".join(f"{v} - {name('type', t)}" for v, t in pairs)

    def formula(f: Formula) -> str:
        kind = f[0]
        if kind == "atom":
            return "(" + " ".join((f[1], *map(term, f[2]))) + ")"
        if kind == "eq":
            return f"(= {term(f[1])} {term(f[2])})"
        if kind in ("and", "or"):
            return f"({kind} {' '.join(map(formula, f[1]))})"
        if kind == "not":
            return f"(not {formula(f[1])})"
        if kind in ("forall", "exists"):
            return f"({kind} ({variables(f[1])}) {formula(f[2])})"
        return "(and)" if kind == "true" else "(or)"

    parts = []
    for e in effects:
        text = formula(("atom", e.predicate, e.terms))
        if not e.add:
            text = f"(not {text})"
        if e.condition != TRUE:
            text = f"(when {formula(e.condition)} {text})"
        if e.variables:
            text = f"(forall ({variables(e.variables)}) {text})"
        parts.append(text)
    return f"(and {' '.join(parts)})"


def _reader_text(
    text: str,
    refs: _Refs,
    renamed: dict[tuple[str, str], str],
    replaced_spans: list[tuple[int, int, list]] = (),
) -> str:
    """The text with every renamed token replaced, every out-of-order span put in order and each
    of ``replaced_spans`` (start, end, [new text]) replaced."""
    edits = sorted(
        {
            (tok.offset, tok.text, renamed[(kind, tok.text)])
            for group, kind in ((refs.objects, "object"), (refs.actions, "action"), (refs.types, "type"))
            for tok in group
            if (kind, tok.text) in renamed
        }
        | {(tok.offset, tok.text, replacement) for tok, replacement in refs.replaced}
    )
    reorders = sorted([*refs.reorders, *replaced_spans], key=lambda span: span[:2])

    def plain(start: int, end: int) -> str:
        # slices of the original text, lowered one by one: offsets stay those of the tokens
        pieces, last = [], start
        for offset, name, alias in edits:
            if start <= offset < end:
                pieces.append(text[last:offset].lower())
                pieces.append(alias)
                last = offset + len(name)
        pieces.append(text[last:end].lower())
        return "".join(pieces)

    def render(start: int, end: int) -> str:
        pieces, position = [], start
        for span_start, span_end, parts in reorders:  # sections contain actions: spans nest
            if position <= span_start and span_end <= end:
                pieces.append(plain(position, span_start))
                pieces.append("\n".join(part if type(part) is str else render(*part) for part in parts))
                position = span_end
        pieces.append(plain(position, end))
        return "".join(pieces)

    return render(1 if text.startswith(BOM) else 0, len(text))


def check_files(
    domain_tree: SList,
    domain_text: str,
    domain_path: str | None,
    problem_tree: SList,
    problem_text: str,
    problem_path: str | None,
) -> Checked:
    """Check both files; return their descriptions, lifted parts and warnings."""
    domain_checker = DomainChecker(domain_path)
    domain = domain_checker.check(domain_tree)
    domain_refs = domain_checker.refs
    problem_checker = ProblemChecker(problem_path, domain, domain_checker)
    problem = problem_checker.check(problem_tree)
    problem_refs = problem_checker.refs
    sources = (domain_text, domain_refs, problem_text, problem_refs)
    return Checked(domain, problem, tuple(domain_checker.warnings), sources)
