"""Check a PDDL domain and problem before unified-planning reads them.

unified-planning's reader is the model builder, but its messages rarely say which file is wrong
or what was expected, and it rejects some valid PDDL (an object named like a predicate, such as
the preposition ``on`` beside the predicate ``on``). This pass walks the S-expression tree of
both files and:

* reports malformed sections, undefined predicates, types, objects and variables, wrong arities,
  type mismatches, a problem written for another domain and unsupported features, each with
  file, line and column and a hint;
* lists the requirements the domain declares and the features it uses;
* renames names that unified-planning cannot tell apart, so that :mod:`hybrid.model.parse` can
  hand it the text and map the names back afterwards.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from hybrid.errors import Location, PDDLSemanticError, PDDLSyntaxError, UnsupportedFeatureError
from hybrid.model.sexpr import Node, SList, Token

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
}
UNSUPPORTED_REQUIREMENTS = {
    ":fluents": "numeric and object fluents",
    ":numeric-fluents": "numeric fluents",
    ":object-fluents": "object fluents",
    ":durative-actions": "durative actions",
    ":duration-inequalities": "duration inequalities",
    ":continuous-effects": "continuous effects",
    ":derived-predicates": "derived predicates",
    ":timed-initial-literals": "timed initial literals",
    ":preferences": "preferences",
    ":constraints": "state trajectory constraints",
    ":action-costs": "action costs",
    ":time": "PDDL+ processes and events",
    ":hierarchy": "hierarchical tasks (HDDL)",
    ":method-preconditions": "hierarchical tasks (HDDL)",
}
_UNSUPPORTED_SECTIONS = {
    ":functions": "numeric fluents (:functions)",
    ":durative-action": "durative actions",
    ":derived": "derived predicates (:derived)",
    ":constraints": "state trajectory constraints",
    ":process": "PDDL+ processes",
    ":event": "PDDL+ events",
    ":task": "hierarchical tasks (HDDL)",
    ":method": "hierarchical tasks (HDDL)",
    ":metric": "plan metrics (action costs)",
}
_DOMAIN_ORDER = [":requirements", ":types", ":constants", ":predicates"]
_NUMERIC_EFFECTS = {"increase", "decrease", "assign", "scale-up", "scale-down"}
_NUMERIC_COMPARISONS = {"<", ">", "<=", ">="}
_NAME = re.compile(r"[a-z][a-z0-9_\-]*\Z")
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


@dataclass
class _Refs:
    """Tokens that name objects, actions or types: the places a rename has to touch."""

    objects: list[Token] = field(default_factory=list)
    actions: list[Token] = field(default_factory=list)
    types: list[Token] = field(default_factory=list)


class _Checker:
    def __init__(self, path: str | None):
        self.path = path
        self.refs = _Refs()

    # -- error helpers -------------------------------------------------------------------------
    def where(self, node: Node) -> Location:
        return node.location(self.path)

    def syntax(self, node: Node, message: str, hint: str | None = None) -> PDDLSyntaxError:
        return PDDLSyntaxError(message, location=self.where(node), hint=hint)

    def semantic(self, node: Node, message: str, hint: str | None = None) -> PDDLSemanticError:
        return PDDLSemanticError(message, location=self.where(node), hint=hint)

    def unsupported(self, node: Node, feature: str) -> UnsupportedFeatureError:
        return UnsupportedFeatureError(
            f"unsupported PDDL feature: {feature}",
            location=self.where(node),
            hint="hybrid models classical planning: STRIPS with typing, negative and disjunctive "
            "preconditions, equality, quantifiers and conditional effects",
        )

    # -- small pieces ----------------------------------------------------------------------------
    def expect_list(self, node: Node, what: str) -> SList:
        if not isinstance(node, SList):
            raise self.syntax(node, f"expected {what} in parentheses, found '{node.text}'")
        return node

    def expect_name(self, node: Node, what: str) -> Token:
        if not isinstance(node, Token):
            raise self.syntax(node, f"expected {what} (a name), found a '(' list")
        if not _NAME.match(node.text) or (
            node.text in _KEYWORDS and not (what == "type name" and node.text == "object")
        ):
            raise self.syntax(
                node,
                f"'{node.text}' is not a valid {what}",
                hint="names start with a letter and hold letters, digits, '-' and '_'",
            )
        return node

    def typed_list(
        self, items: tuple[Node, ...], what: str, variables: bool, known_types: dict[str, str | None] | None
    ) -> list[tuple[Token, str, Token | None]]:
        """Parse ``a b - t c`` into [(a, t), (b, t), (c, object)]; variables start with '?'."""
        result: list[tuple[Token, str, Token | None]] = []
        pending: list[Token] = []
        i = 0
        while i < len(items):
            item = items[i]
            if isinstance(item, Token) and item.text == "-":
                if not pending:
                    raise self.syntax(item, f"'-' with no {what} before it")
                if i + 1 >= len(items):
                    raise self.syntax(item, "expected a type after '-'")
                type_node = items[i + 1]
                if isinstance(type_node, SList):
                    if type_node.head == "either":
                        raise self.unsupported(type_node, "(either ...) types")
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
            if isinstance(item, SList):
                raise self.syntax(item, f"expected a {what}, found a '(' list")
            if variables:
                if not item.text.startswith("?") or not _NAME.match(item.text[1:]):
                    raise self.syntax(item, f"expected a variable such as ?x, found '{item.text}'")
            else:
                self.expect_name(item, what)
            pending.append(item)
            i += 1
        result.extend((tok, "object", None) for tok in pending)
        return result


def _suggest(name: str, known, fallback: str) -> str:
    import difflib

    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    if close:
        return f"did you mean '{close[0]}'?"
    return fallback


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
        info = DomainInfo(name, self.path, (), {"object": None}, {}, {}, {})
        seen_order = -1
        sections = tree.items[2:]
        for section in sections:
            section = self.expect_list(section, "a domain section such as (:predicates ...)")
            head = section.head
            if head in _UNSUPPORTED_SECTIONS:
                raise self.unsupported(section, _UNSUPPORTED_SECTIONS[head])
            if head in _DOMAIN_ORDER:
                position = _DOMAIN_ORDER.index(head)
                if position <= seen_order:
                    raise self.syntax(
                        section,
                        f"section {head} is out of place",
                        hint="PDDL orders a domain as :requirements, :types, :constants, "
                        ":predicates, then the actions; each section once",
                    )
                seen_order = position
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
            elif head == ":action":
                seen_order = len(_DOMAIN_ORDER)
                self.action(section, info)
            else:
                raise self.syntax(
                    section,
                    f"unknown domain section '{head or '('}'",
                    hint="expected one of :requirements :types :constants :predicates :action",
                )
        self.derive_features(info)
        return info

    def requirements(self, section: SList) -> tuple[str, ...]:
        found = []
        for item in section.items[1:]:
            if not isinstance(item, Token) or not item.text.startswith(":"):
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
        for tok, _, _ in declared:
            if tok.text in info.types and tok.text != "object":
                raise self.semantic(tok, f"type '{tok.text}' is declared twice")
            info.types.setdefault(tok.text, "object")
            self.refs.types.append(tok)
        for tok, parent, parent_tok in declared:
            if parent_tok is not None and parent not in info.types:
                raise self.semantic(
                    parent_tok,
                    f"undefined parent type '{parent}'",
                    hint=f"declare '{parent}' in (:types ...) too",
                )
            if tok.text != "object":
                info.types[tok.text] = parent
        for tok, _, _ in declared:  # cycles
            seen, current = set(), tok.text
            while current is not None:
                if current in seen:
                    raise self.semantic(tok, f"type '{tok.text}' is its own ancestor (a cycle in :types)")
                seen.add(current)
                current = info.types.get(current)

    def predicates(self, section: SList, info: DomainInfo) -> None:
        for item in section.items[1:]:
            decl = self.expect_list(item, "a predicate declaration such as (on ?x ?y)")
            if not decl.items:
                raise self.syntax(decl, "empty predicate declaration")
            name = self.expect_name(decl.items[0], "predicate name").text
            if name in info.predicates:
                raise self.semantic(decl, f"predicate '{name}' is declared twice")
            params = self.typed_list(decl.items[1:], "parameter", True, info.types)
            info.predicates[name] = tuple(t for _, t, _ in params)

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
        i = 2
        while i < len(items):
            key = items[i]
            if not isinstance(key, Token) or not key.text.startswith(":"):
                raise self.syntax(key, "expected :parameters, :precondition or :effect")
            if i + 1 >= len(items):
                raise self.syntax(key, f"{key.text} has no value")
            value = items[i + 1]
            if key.text == ":parameters":
                plist = self.expect_list(value, "a parameter list such as (?x ?y - block)")
                if plist.items and plist.head is not None and not plist.head.startswith("?"):
                    raise self.syntax(plist.items[0], f"expected a variable such as ?x, found '{plist.head}'")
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
        info.actions[name_tok.text] = params
        scope = dict(params)
        if precondition is not None:
            self.condition(precondition, info, scope, objects=info.constants)
        if effect is not None:
            self.effect(effect, info, scope, inside_when=False)

    # -- formulas ------------------------------------------------------------------------------
    def condition(self, node: Node, info: DomainInfo, scope: dict[str, str], objects: dict[str, str]) -> None:
        if isinstance(node, Token):
            raise self.syntax(node, f"expected a condition in parentheses, found '{node.text}'")
        head = node.head
        if head is None:
            if not node.items:
                return  # () is the empty condition
            raise self.syntax(node, "expected a predicate or connective after '('")
        args = node.items[1:]
        if head in ("and", "or"):
            if head == "or":
                info.features.add("disjunctive-preconditions")
            for arg in args:
                self.condition(arg, info, scope, objects)
        elif head == "not":
            if len(args) != 1:
                raise self.syntax(node, f"'not' takes exactly one condition, found {len(args)}")
            inner = args[0]
            if isinstance(inner, SList) and inner.head == "=":
                info.features.add("equality")
            else:
                info.features.add("negative-preconditions")
            self.condition(inner, info, scope, objects)
        elif head == "imply":
            if len(args) != 2:
                raise self.syntax(node, f"'imply' takes two conditions, found {len(args)}")
            info.features.add("disjunctive-preconditions")
            for arg in args:
                self.condition(arg, info, scope, objects)
        elif head in ("exists", "forall"):
            info.features.add("existential-preconditions" if head == "exists" else "universal-preconditions")
            inner_scope = self.quantified(node, info, scope)
            self.condition(args[1], info, inner_scope, objects)
        elif head == "=":
            info.features.add("equality")
            if len(args) != 2:
                raise self.syntax(node, f"'=' compares two terms, found {len(args)}")
            for arg in args:
                if isinstance(arg, SList):
                    raise self.unsupported(arg, "numeric fluents (a function inside '=')")
                self.term(arg, scope, objects, None, info, node)
        elif head in _NUMERIC_COMPARISONS:
            raise self.unsupported(node, f"numeric conditions ('{head}')")
        elif head == "when":
            raise self.syntax(node, "'when' is an effect, not a condition")
        else:
            self.atom(node, info, scope, objects)

    def quantified(self, node: SList, info: DomainInfo, scope: dict[str, str]) -> dict[str, str]:
        if len(node.items) != 3:
            raise self.syntax(node, f"expected '({node.head} (?x - type) BODY)'")
        vars_node = self.expect_list(node.items[1], "a variable list such as (?x - block)")
        declared = self.typed_list(vars_node.items, "variable", True, info.types)
        inner = dict(scope)
        inner.update((tok.text, t) for tok, t, _ in declared)
        return inner

    def atom(self, node: SList, info: DomainInfo, scope: dict[str, str], objects: dict[str, str]) -> None:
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
        for position, (arg, want) in enumerate(zip(args, expected, strict=True), start=1):
            if isinstance(arg, SList):
                raise self.unsupported(arg, "object or numeric fluents as arguments")
            self.term(arg, scope, objects, (name, position, want), info, node)

    def term(
        self,
        tok: Token,
        scope: dict[str, str],
        objects: dict[str, str],
        slot: tuple[str, int, str] | None,
        info: DomainInfo,
        atom: SList,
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
            if not info.is_subtype(have, want):
                raise self.semantic(
                    tok,
                    f"type mismatch: argument {position} of '{predicate}' must be of type "
                    f"{want}, but '{text}' is of type {have}",
                    hint=f"pass something of type {want}, or declare {have} as a subtype of {want}",
                )

    def effect(self, node: Node, info: DomainInfo, scope: dict[str, str], inside_when: bool) -> None:
        if isinstance(node, Token):
            raise self.syntax(node, f"expected an effect in parentheses, found '{node.text}'")
        head = node.head
        args = node.items[1:]
        if head is None:
            if not node.items:
                return
            raise self.syntax(node, "expected a predicate or 'and', 'not', 'forall', 'when' after '('")
        if head == "and":
            for arg in args:
                self.effect(arg, info, scope, inside_when)
        elif head == "not":
            if (
                len(args) != 1
                or not isinstance(args[0], SList)
                or args[0].head in (None, "and", "not", "when", "forall")
            ):
                raise self.syntax(node, "'not' in an effect takes exactly one atom such as (not (on ?x ?y))")
            self.atom(args[0], info, scope, info.constants)
        elif head == "forall":
            info.features.add("conditional-effects")
            inner = self.quantified(node, info, scope)
            self.effect(args[1], info, inner, inside_when)
        elif head == "when":
            if inside_when:
                raise self.syntax(
                    node,
                    "'when' nested inside 'when' is not PDDL",
                    hint="write one (when (and C1 C2) EFFECT) instead",
                )
            if len(args) != 2:
                raise self.syntax(node, f"'when' takes a condition and an effect, found {len(args)} parts")
            info.features.add("conditional-effects")
            self.condition(args[0], info, scope, info.constants)
            self.effect(args[1], info, scope, inside_when=True)
        elif head in _NUMERIC_EFFECTS:
            raise self.unsupported(node, f"numeric effects ('{head}')")
        elif head in ("or", "exists", "imply", "="):
            raise self.syntax(node, f"'{head}' cannot appear in an effect")
        else:
            self.atom(node, info, scope, info.constants)

    def derive_features(self, info: DomainInfo) -> None:
        if len(info.types) > 1:
            info.features.add("typing")
        if any(parent not in (None, "object") for parent in info.types.values()):
            info.features.add("type-hierarchy")
        if info.constants:
            info.features.add("constants")
        info.features.add("strips")


# ---------------------------------------------------------------------------------------------
# Problem
# ---------------------------------------------------------------------------------------------


class ProblemChecker(_Checker):
    def __init__(self, path: str | None, domain: DomainInfo, domain_checker: DomainChecker):
        super().__init__(path)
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
        name = self.expect_name(header.items[1], "problem name").text
        info = ProblemInfo(name, self.path, "", {})
        objects: dict[str, str] = dict(self.domain.constants)
        sections = {}
        for section in tree.items[2:]:
            section = self.expect_list(section, "a problem section such as (:init ...)")
            head = section.head
            if head in sections:
                raise self.syntax(section, f"section {head} appears twice")
            sections[head] = section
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
                if ":goal" in sections:
                    raise self.syntax(section, "section :init must come before :goal")
                for fact in section.items[1:]:
                    self.init_fact(fact, objects)
            elif head == ":goal":
                if len(section.items) != 2:
                    raise self.syntax(
                        section,
                        "expected exactly one goal condition in (:goal ...)",
                        hint="join several conditions with (and ...)",
                    )
                self.helper.condition(section.items[1], self.domain, {}, objects)
            elif head in _UNSUPPORTED_SECTIONS:
                raise self.unsupported(section, _UNSUPPORTED_SECTIONS[head])
            else:
                raise self.syntax(
                    section,
                    f"unknown problem section '{head or '('}'",
                    hint="expected one of :domain :requirements :objects :init :goal",
                )
        if ":domain" not in sections:
            raise self.syntax(tree, "the problem has no (:domain NAME) section")
        if ":goal" not in sections:
            raise self.syntax(tree, "the problem has no (:goal ...) section")
        if ":init" not in sections:
            raise self.syntax(tree, "the problem has no (:init ...) section")
        info.features |= self.domain.features
        return info

    def init_fact(self, fact: Node, objects: dict[str, str]) -> None:
        fact = self.expect_list(fact, "a fact such as (on a b)")
        head = fact.head
        if head == "=":
            raise self.unsupported(fact, "numeric fluents (an '=' fact in :init)")
        if head == "at" and "at" not in self.domain.predicates and len(fact.items) == 3:
            raise self.unsupported(fact, "timed initial literals")
        if head == "not":
            if len(fact.items) != 2:
                raise self.syntax(fact, "'not' takes exactly one fact")
            fact = self.expect_list(fact.items[1], "a fact")
            head = fact.head
        if head is None or head in ("and", "or", "forall", "exists", "when", "imply"):
            raise self.syntax(fact, "expected a ground fact such as (on a b) in :init")
        for arg in fact.items[1:]:
            if isinstance(arg, Token) and arg.text.startswith("?"):
                raise self.semantic(arg, f"variable {arg.text} in :init; facts name objects only")
        self.helper.atom(fact, self.domain, {}, objects)


@dataclass
class Checked:
    """The outcome of checking both files: their descriptions and the text to give unified-planning."""

    domain: DomainInfo
    problem: ProblemInfo
    domain_text: str
    problem_text: str
    aliases: dict[str, str]  # name given to unified-planning -> name in the files


def check_files(
    domain_tree: SList,
    domain_text: str,
    domain_path: str | None,
    problem_tree: SList,
    problem_text: str,
    problem_path: str | None,
) -> Checked:
    """Check both files; return their descriptions and the texts, renamed where needed."""
    domain_checker = DomainChecker(domain_path)
    domain = domain_checker.check(domain_tree)
    domain_refs = domain_checker.refs
    problem_checker = ProblemChecker(problem_path, domain, domain_checker)
    problem = problem_checker.check(problem_tree)
    problem_refs = problem_checker.refs

    predicates = set(domain.predicates)
    taken = (
        predicates | set(domain.types) | set(domain.actions) | set(domain.constants) | set(problem.objects)
    )
    aliases: dict[str, str] = {}
    renamed: dict[str, str] = {}

    def alias_for(name: str) -> str:
        if name not in renamed:
            k = 1
            while f"{name}_{k}" in taken:
                k += 1
            renamed[name] = f"{name}_{k}"
            taken.add(renamed[name])
            aliases[renamed[name]] = name
        return renamed[name]

    object_names = set(domain.constants) | set(problem.objects)
    for name in sorted(object_names & (predicates | set(domain.types) | set(domain.actions))):
        alias_for(name)
    for name in sorted(set(domain.actions) & (predicates | set(domain.types))):
        alias_for(name)
    for name in sorted(set(domain.types) & predicates):
        alias_for(name)

    def rewrite(text: str, refs: _Refs) -> str:
        lowered = text.lower()
        if not renamed:
            return lowered
        edits = []
        for group, kind in ((refs.objects, "object"), (refs.actions, "action"), (refs.types, "type")):
            for tok in group:
                if tok.text in renamed and _kind_clashes(tok.text, kind, domain, object_names):
                    edits.append(tok)
        pieces, last = [], 0
        for tok in sorted(set(edits), key=lambda t: t.offset):
            pieces.append(lowered[last : tok.offset])
            pieces.append(renamed[tok.text])
            last = tok.offset + len(tok.text)
        pieces.append(lowered[last:])
        return "".join(pieces)

    return Checked(
        domain, problem, rewrite(domain_text, domain_refs), rewrite(problem_text, problem_refs), aliases
    )


def _kind_clashes(name: str, kind: str, domain: DomainInfo, object_names: set[str]) -> bool:
    """Whether a token of this kind is the one that was renamed (predicates are never renamed)."""
    if kind == "object":
        return name in object_names
    if kind == "action":
        return name not in object_names
    return name not in object_names and name not in domain.actions
