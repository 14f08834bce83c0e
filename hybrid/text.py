"""Words for counts in messages: "1 step", "2 steps", "a box", "an item"; long lists abridged."""

from __future__ import annotations

from collections.abc import Sequence


def count(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and the noun, plural unless ``n`` is 1 (``plural`` for irregular nouns)."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"


def article(noun: str) -> str:
    """The noun with "a" or "an" in front (by its first letter: "an item", "a box")."""
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


ABRIDGE_FIRST = 8  # a long list's items shown before the gap
ABRIDGE_LAST = 3  # ... and after it


def abridge(items: Sequence, first: int = ABRIDGE_FIRST, last: int = ABRIDGE_LAST) -> list:
    """A long list's first and last items with the gap between them counted (``"... 170 more
    ..."``), for text output; a list no longer than ``first + last + 1`` comes back whole. The
    JSON output keeps every item."""
    if len(items) <= first + last + 1:
        return list(items)
    return [*items[:first], f"... {len(items) - first - last} more ...", *items[len(items) - last :]]
