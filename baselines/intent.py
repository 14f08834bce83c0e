"""Intention baselines (the paper's Table 2 and two floors), with hybrid's classifier interface
(:class:`hybrid.intent.models.IntentModel`): ``fit(texts, labels, seed=...)``, ``predict_proba``.

- :class:`Perceptron`: the paper's single-layer perceptron, the binary bag of words straight into
  a softmax (no hidden layer), trained as the MLP is (Adam, cross-entropy, early stopping on 5 %).
- :class:`KeywordBaseline`: each training word that points at one objective in most of the
  samples it occurs in becomes that objective's keyword; a text goes to the objective whose
  keywords it matches best.
- :class:`MajorityClass`: always the most frequent objective of the training split (the floor).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

from hybrid.intent.features import tokenize
from hybrid.intent.models import BagOfWordsNetwork, NetworkConfig


class Perceptron(BagOfWordsNetwork):
    """The single-layer perceptron: the MLP's training with no hidden layer."""

    def __init__(self, config: NetworkConfig | None = None) -> None:
        super().__init__(config or NetworkConfig(hidden=0))


class MajorityClass:
    """The most frequent training objective, whatever the text (ties: the first in label order)."""

    def __init__(self) -> None:
        self.labels: tuple[str, ...] = ()
        self.prior = np.zeros(0)

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> MajorityClass:
        counts = Counter(labels)
        self.labels = tuple(sorted(counts))
        self.prior = np.array([counts[label] for label in self.labels], dtype=float) / len(labels)
        return self

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray:
        return np.tile(self.prior, (len(texts), 1))


class KeywordBaseline:
    """Keywords learned from the training split.

    A word is a keyword of objective ``o`` when it occurs in at least ``min_count`` training
    samples and at least ``purity`` of those are labelled ``o``; its weight is that share. A text's
    score for ``o`` is the sum of the weights of ``o``'s keywords it contains; no keyword at all
    falls back to the class prior (the majority class).
    """

    def __init__(self, min_count: int = 2, purity: float = 0.6) -> None:
        self.min_count = min_count
        self.purity = purity
        self.labels: tuple[str, ...] = ()
        self.keywords: dict[str, tuple[int, float]] = {}
        self.prior = np.zeros(0)

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> KeywordBaseline:
        counts = Counter(labels)
        self.labels = tuple(sorted(counts))
        self.prior = np.array([counts[label] for label in self.labels], dtype=float) / len(labels)
        index = {label: i for i, label in enumerate(self.labels)}
        per_word: dict[str, Counter] = {}
        for text, label in zip(texts, labels, strict=True):
            for word in set(tokenize(text)):
                per_word.setdefault(word, Counter())[label] += 1
        self.keywords = {}
        for word, by_label in per_word.items():
            total = sum(by_label.values())
            label, count = max(by_label.items(), key=lambda item: (item[1], item[0]))
            if total >= self.min_count and count / total >= self.purity:
                self.keywords[word] = (index[label], count / total)
        return self

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray:
        scores = np.zeros((len(texts), len(self.labels)))
        for row, text in enumerate(texts):
            for word in set(tokenize(text)):
                if word in self.keywords:
                    column, weight = self.keywords[word]
                    scores[row, column] += weight
        totals = scores.sum(axis=1, keepdims=True)
        none = totals[:, 0] == 0
        scores[none] = self.prior
        totals[none] = 1.0
        return scores / totals
