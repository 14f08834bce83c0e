"""S-expressions with source positions: the first pass over a PDDL file.

Everything later (the checker and model builder in :mod:`hybrid.model.check`, the renaming that
lets unified-planning read names it would otherwise reject) works on this tree, so every error can
point at the file, line and column where the offending token stands.

Tokens and lists are named tuples rather than dataclasses: a file of a few thousand tokens is read
on every cold load, and building tuples is several times cheaper. They are immutable all the same.
A UTF-8 byte-order mark at the start of the text is skipped.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from hybrid.errors import Location, PDDLSyntaxError

# comments, parentheses and names; whitespace is skipped by the regex engine between matches
_TOKEN = re.compile(r";[^\n]*|[()]|[^\s();]+")
BOM = "\ufeff"


class Token(NamedTuple):
    """A name, variable, keyword or number; ``text`` is lower-cased (PDDL is case-insensitive)."""

    text: str
    offset: int
    line: int
    column: int

    def location(self, path: str | None) -> Location:
        return Location(path, self.line, self.column)


class SList(NamedTuple):
    """A parenthesised list; ``open`` is the position of its ``(``, ``end`` the offset just past
    its ``)``."""

    items: tuple[Token | SList, ...]
    open: Token
    end: int

    @property
    def head(self) -> str | None:
        """The text of the first item when it is a token (``and``, ``:action``, a predicate)."""
        if self.items and type(self.items[0]) is Token:
            return self.items[0].text
        return None

    def location(self, path: str | None) -> Location:
        return self.open.location(path)


Node = Token | SList


def parse_sexpr(text: str, path: str | None = None) -> SList:
    """Parse one PDDL file into a single top-level list, or raise :class:`PDDLSyntaxError`."""
    stack: list[tuple[Token, list[Node]]] = []
    top: list[Node] = []
    items = top
    start_at = 1 if text.startswith(BOM) else 0
    line, line_start, last = 1, start_at, start_at
    count = text.count
    rfind = text.rfind
    for match in _TOKEN.finditer(text, start_at):
        piece = match.group()
        start = match.start()
        newlines = count("\n", last, start)
        if newlines:
            line += newlines
            line_start = rfind("\n", last, start) + 1
        last = start
        first = piece[0]
        if first == ";":
            continue
        if first == "(":
            token = Token("(", start, line, start - line_start + 1)
            items = []
            stack.append((token, items))
        elif first == ")":
            if not stack:
                raise PDDLSyntaxError(
                    "unexpected ')': there is no '(' open here",
                    location=Location(path, line, start - line_start + 1),
                    hint="remove this parenthesis or add the missing '(' before it",
                )
            opener, done = stack.pop()
            items = stack[-1][1] if stack else top
            items.append(SList(tuple(done), opener, start + 1))
        else:
            items.append(Token(piece.lower(), start, line, start - line_start + 1))
    if stack:
        opener = _likely_unclosed(text, start_at) or stack[-1][0]
        raise PDDLSyntaxError(
            f"'(' opened here is never closed ({len(stack)} unclosed at end of file)",
            location=opener.location(path),
            hint="add the missing ')' (PDDL needs every '(' closed)",
        )
    if not top:
        raise PDDLSyntaxError("the file is empty: expected '(define ...)'", location=Location(path, 1, 1))
    first_node = top[0]
    if type(first_node) is Token:
        raise PDDLSyntaxError(
            f"expected '(define ...)', found '{first_node.text}'", location=first_node.location(path)
        )
    if len(top) > 1:
        raise PDDLSyntaxError(
            "text after the closing ')' of (define ...)",
            location=top[1].location(path),
            hint="a PDDL file holds exactly one (define ...); check for an extra ')' earlier",
        )
    return first_node


def _likely_unclosed(text: str, start_at: int = 0) -> Token | None:
    """The '(' that most likely lacks its ')': the innermost open list, opened on an earlier line,
    when a later line starts a list at its column or left of it (indentation says it ended)."""
    stack: list[Token] = []
    line, line_start, last, first_on_line = 1, start_at, start_at, True
    for match in _TOKEN.finditer(text, start_at):
        piece, start = match.group(), match.start()
        newlines = text.count("\n", last, start)
        if newlines:
            line += newlines
            line_start = text.rfind("\n", last, start) + 1
            first_on_line = True
        last = start
        if piece[0] == ";":
            continue
        column = start - line_start + 1
        if piece == "(":
            if first_on_line and stack and stack[-1].line < line and column <= stack[-1].column:
                return stack[-1]
            stack.append(Token("(", start, line, column))
        elif piece == ")" and stack:
            stack.pop()
        first_on_line = False
    return None
