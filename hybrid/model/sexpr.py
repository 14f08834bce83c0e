"""S-expressions with source positions: the first pass over a PDDL file.

Everything later (the checker and model builder in :mod:`hybrid.model.check`, the renaming that
lets unified-planning read names it would otherwise reject) works on this tree, so every error can
point at the file, line and column where the offending token stands.

Tokens and lists are named tuples rather than dataclasses, and a token's position (offset, line,
column) is derived from its index only when asked for: a file is read on every cold load, and this
keeps reading to one regex pass and one tuple per token. They are immutable all the same. A UTF-8
byte-order mark at the start of the text is skipped.
"""

from __future__ import annotations

import bisect
import re
from typing import NamedTuple

from hybrid.errors import Location, PDDLSyntaxError

# comments, parentheses and names; whitespace is skipped by the regex engine between matches. A
# '?' always starts a token, as Fast Downward's reader splits before it: ``(aircraft?a)`` is
# ``(aircraft ?a)`` (zenotravel's domain writes it so); the checker warns where that happened.
_TOKEN = re.compile(r";[^\n]*|[()]|[^\s();?]+|\?[^\s();?]*")
# a '?' glued to what stands before it (outside comments: checked per match)
_GLUED = re.compile(r"[^\s();?]\?")
_NEWLINE = re.compile(r"\n")
BOM = "\ufeff"


class Source:
    """One file's text. Where each token starts, and where each line starts, are computed on first
    use (an error, a warning, a rewrite for unified-planning), not while reading."""

    __slots__ = ("_line_starts", "_offsets", "start_at", "text")

    def __init__(self, text: str, start_at: int):
        self.text = text
        self.start_at = start_at  # 1 after a byte-order mark
        self._offsets: list[int] | None = None
        self._line_starts: list[int] | None = None

    def glued_variables(self) -> list[int]:
        """Offsets of every '?' glued to the name before it outside comments (``(aircraft?a)``):
        the tokenizer split them as Fast Downward does, and the checker warns at each."""
        text = self.text
        spaced = sum(text.count(before + "?") for before in " \t\n\r()?")
        if spaced == text.count("?"):  # every '?' follows a space or a parenthesis: none glued
            return []
        found = []
        for match in _GLUED.finditer(text, self.start_at):
            offset = match.start() + 1
            line_start = text.rfind("\n", 0, offset) + 1
            if ";" not in text[line_start:offset]:
                found.append(offset)
        return found

    def offset(self, index: int) -> int:
        """Offset in the text of the token with this index (comments count as tokens)."""
        if self._offsets is None:
            self._offsets = [m.start() for m in _TOKEN.finditer(self.text, self.start_at)]
        return self._offsets[index]

    def token_at(self, offset: int) -> int:
        """The index of the token that starts at ``offset``."""
        self.offset(0)
        return bisect.bisect_left(self._offsets, offset)

    def line_column(self, offset: int) -> tuple[int, int]:
        """1-based line and column of an offset."""
        if self._line_starts is None:
            self._line_starts = [self.start_at] + [m.end() for m in _NEWLINE.finditer(self.text)]
        line = bisect.bisect_right(self._line_starts, offset)
        return line, offset - self._line_starts[line - 1] + 1


class Token(NamedTuple):
    """A name, variable, keyword or number; ``text`` is lower-cased (PDDL is case-insensitive).
    ``index`` counts the file's tokens; ``offset``, ``line`` and ``column`` are derived from it."""

    text: str
    index: int
    source: Source

    @property
    def offset(self) -> int:
        return self.source.offset(self.index)

    @property
    def line(self) -> int:
        return self.source.line_column(self.offset)[0]

    @property
    def column(self) -> int:
        return self.source.line_column(self.offset)[1]

    def location(self, path: str | None) -> Location:
        return Location(path, *self.source.line_column(self.offset))


class SList(NamedTuple):
    """A parenthesised list; ``open`` is its ``(``, ``close`` the index of its ``)`` token."""

    items: tuple[Token | SList, ...]
    open: Token
    close: int

    @property
    def head(self) -> str | None:
        """The text of the first item when it is a token (``and``, ``:action``, a predicate)."""
        if self.items and type(self.items[0]) is Token:
            return self.items[0].text
        return None

    @property
    def end(self) -> int:
        """The offset just past the closing ``)``."""
        return self.open.source.offset(self.close) + 1

    def location(self, path: str | None) -> Location:
        return self.open.location(path)


Node = Token | SList


def tokenize(text: str) -> tuple[Source, list[str]]:
    """The file's source and its tokens (comments included), lower-cased."""
    start_at = 1 if text.startswith(BOM) else 0
    # lower-casing changes no token boundary, so token i of the lowered text is token i of the text
    return Source(text, start_at), _TOKEN.findall(text.lower(), start_at)


def parse_sexpr(text: str, path: str | None = None) -> SList:
    """Parse one PDDL file into a single top-level list, or raise :class:`PDDLSyntaxError`."""
    source, pieces = tokenize(text)
    start_at = source.start_at
    stack: list[tuple[Token, list[Node]]] = []
    top: list[Node] = []
    items = top
    for index, piece in enumerate(pieces):
        first = piece[0]
        if first == ";":
            continue
        if first == "(":
            items = []
            stack.append((Token("(", index, source), items))
        elif first == ")":
            if not stack:
                raise PDDLSyntaxError(
                    "unexpected ')': there is no '(' open here",
                    location=Token(")", index, source).location(path),
                    hint="remove this parenthesis or add the missing '(' before it",
                )
            opener, done = stack.pop()
            items = stack[-1][1] if stack else top
            items.append(SList(tuple(done), opener, index))
        else:
            items.append(Token(piece, index, source))
    if stack:
        unclosed = _likely_unclosed(text, start_at)
        raise PDDLSyntaxError(
            f"'(' opened here is never closed ({len(stack)} unclosed at end of file)",
            location=Location(path, *unclosed) if unclosed else stack[-1][0].location(path),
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


def _likely_unclosed(text: str, start_at: int = 0) -> tuple[int, int] | None:
    """Line and column of the '(' that most likely lacks its ')': the innermost open list, opened
    on an earlier line, when a later line starts with a list at or left of the indentation of the
    line that opened it (indentation says it ended; continuation lines indented deeper, as in
    ``:precondition (and (p)`` followed by ``(q)``, say nothing)."""
    stack: list[tuple[int, int, int]] = []  # (line, column, indentation of that line)
    line, line_start, last, first_on_line, indent = 1, start_at, start_at, True, 1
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
        if first_on_line:
            indent = column
        if piece == "(":
            if first_on_line and stack and stack[-1][0] < line and column <= stack[-1][2]:
                return stack[-1][:2]
            stack.append((line, column, indent))
        elif piece == ")" and stack:
            stack.pop()
        first_on_line = False
    return None
