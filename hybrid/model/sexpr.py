"""S-expressions with source positions: the first pass over a PDDL file.

Everything later (the checker in :mod:`hybrid.model.check`, the renaming that lets
unified-planning read names it would otherwise reject) works on this tree, so every error can
point at the file, line and column where the offending token stands.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from hybrid.errors import Location, PDDLSyntaxError

_TOKEN = re.compile(r"\s+|;[^\n]*|\(|\)|[^\s();]+")


@dataclass(frozen=True, slots=True)
class Token:
    """A name, variable, keyword or number; ``text`` is lower-cased (PDDL is case-insensitive)."""

    text: str
    offset: int
    line: int
    column: int

    def location(self, path: str | None) -> Location:
        return Location(path, self.line, self.column)


@dataclass(frozen=True, slots=True)
class SList:
    """A parenthesised list; ``open`` is the position of its ``(``."""

    items: tuple[Token | SList, ...]
    open: Token

    @property
    def head(self) -> str | None:
        """The text of the first item when it is a token (``and``, ``:action``, a predicate)."""
        if self.items and isinstance(self.items[0], Token):
            return self.items[0].text
        return None

    def location(self, path: str | None) -> Location:
        return self.open.location(path)


Node = Token | SList


def parse_sexpr(text: str, path: str | None = None) -> SList:
    """Parse one PDDL file into a single top-level list, or raise :class:`PDDLSyntaxError`."""
    stack: list[tuple[Token, list[Node]]] = []
    top: list[Node] = []
    line, line_start = 1, 0
    for match in _TOKEN.finditer(text):
        piece = match.group()
        start = match.start()
        if piece[0] in " \t\r\n\f\v" or piece[0] == ";":
            newlines = piece.count("\n")
            if newlines:
                line += newlines
                line_start = start + piece.rindex("\n") + 1
            continue
        token = Token(piece.lower(), start, line, start - line_start + 1)
        if piece == "(":
            stack.append((token, []))
        elif piece == ")":
            if not stack:
                raise PDDLSyntaxError(
                    "unexpected ')': there is no '(' open here",
                    location=token.location(path),
                    hint="remove this parenthesis or add the missing '(' before it",
                )
            opener, items = stack.pop()
            node = SList(tuple(items), opener)
            (stack[-1][1] if stack else top).append(node)
        else:
            (stack[-1][1] if stack else top).append(token)
    if stack:
        opener = _likely_unclosed(text) or stack[-1][0]
        raise PDDLSyntaxError(
            f"'(' opened here is never closed ({len(stack)} unclosed at end of file)",
            location=opener.location(path),
            hint="add the missing ')' (PDDL needs every '(' closed)",
        )
    if not top:
        raise PDDLSyntaxError("the file is empty: expected '(define ...)'", location=Location(path, 1, 1))
    first = top[0]
    if isinstance(first, Token):
        raise PDDLSyntaxError(f"expected '(define ...)', found '{first.text}'", location=first.location(path))
    if len(top) > 1:
        extra = top[1]
        where = extra.location(path)
        raise PDDLSyntaxError(
            "text after the closing ')' of (define ...)",
            location=where,
            hint="a PDDL file holds exactly one (define ...); check for an extra ')' earlier",
        )
    return first


def _likely_unclosed(text: str) -> Token | None:
    """The '(' that most likely lacks its ')': the innermost open list, opened on an earlier line,
    when a later line starts a list at its column or left of it (indentation says it ended)."""
    stack: list[Token] = []
    line, line_start, first_on_line = 1, 0, True
    for match in _TOKEN.finditer(text):
        piece, start = match.group(), match.start()
        if piece[0] in " \t\r\n\f\v" or piece[0] == ";":
            newlines = piece.count("\n")
            if newlines:
                line += newlines
                line_start = start + piece.rindex("\n") + 1
                first_on_line = True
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
