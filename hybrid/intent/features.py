"""Features for intention detection: a tokeniser and a binary bag of words.

The paper's classifier (Sec. 3.1) sees an instruction as the set of words it contains, over the
vocabulary of the training samples (687 words on VEIL-500's 469). :class:`Vocabulary` is fitted on a
training fold only, so a test fold's new words are simply unknown, as they would be for a user.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

_WORD = re.compile(r"[a-z0-9]+(?:'[a-z]+)?")


def tokenize(text: str) -> list[str]:
    """Lower-case words and numbers, in order; punctuation and the `` | `` segment marks dropped.
    An apostrophe inside a word is kept (``it's``, ``i'd``)."""
    return _WORD.findall(text.lower().replace("\u2019", "'"))


def stem(word: str) -> str:
    """A crude stem of our own (no download), so that a word's forms count as one word: -ing and
    -ed cut where three letters stay (``boiling`` -> ``boil``, ``filled`` -> ``fill``), -es after
    s, x, z, ch or sh (``dishes`` -> ``dish``), else a final -s but not -ss (``cups`` -> ``cup``,
    ``plates`` -> ``plate``, ``glass`` kept)."""
    for suffix in ("ing", "ed"):
        if word.endswith(suffix) and len(word) - len(suffix) >= 3:
            return word[: -len(suffix)]
    if word.endswith("es") and word[:-2].endswith(("s", "x", "z", "ch", "sh")) and len(word) > 4:
        return word[:-2]
    if word.endswith("s") and not word.endswith("ss") and len(word) > 3:
        return word[:-1]
    return word


@dataclass(frozen=True)
class Vocabulary:
    """The words of a training set, sorted; a text becomes a 0/1 vector over them."""

    words: tuple[str, ...]
    index: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "index", {word: i for i, word in enumerate(self.words)})

    @classmethod
    def fit(cls, texts: Iterable[str], min_count: int = 1) -> Vocabulary:
        """Every word that occurs in at least ``min_count`` of the texts."""
        counts: dict[str, int] = {}
        for text in texts:
            for word in set(tokenize(text)):
                counts[word] = counts.get(word, 0) + 1
        return cls(tuple(sorted(word for word, count in counts.items() if count >= min_count)))

    def __len__(self) -> int:
        return len(self.words)

    def known(self, text: str) -> list[str]:
        """The words of ``text`` that are in the vocabulary, each once, in order of appearance."""
        return list(dict.fromkeys(word for word in tokenize(text) if word in self.index))

    def transform(self, texts: Sequence[str]) -> np.ndarray:
        """A (len(texts), len(vocabulary)) float32 matrix: 1 where the text has the word."""
        matrix = np.zeros((len(texts), len(self.words)), dtype=np.float32)
        for row, text in enumerate(texts):
            columns = [self.index[word] for word in tokenize(text) if word in self.index]
            matrix[row, columns] = 1.0
        return matrix
