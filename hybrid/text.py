"""Words for counts in messages: "1 step", "2 steps", "a box", "an item"."""

from __future__ import annotations


def count(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and the noun, plural unless ``n`` is 1 (``plural`` for irregular nouns)."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"


def article(noun: str) -> str:
    """The noun with "a" or "an" in front (by its first letter: "an item", "a box")."""
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"
