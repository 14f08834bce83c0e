"""Folds for cross-validating the intention classifiers, stratified by objective, and grouped by
text: an instruction written the same way twice (VEIL-500 holds 83 such texts) never falls in a
training and a test fold at once. Below both the evaluation (:mod:`hybrid.intent.evaluate`) and
the out-of-scope gate's calibration (:mod:`hybrid.intent.scope`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hybrid.intent.features import tokenize


def stratified_folds(labels: Sequence[str], folds: int, seed: int) -> list[list[int]]:
    """Sample indices split into ``folds`` test folds, each class spread evenly over them (its
    samples shuffled by ``numpy.random.default_rng(seed)``, then dealt out in turn)."""
    rng = np.random.default_rng(seed)
    out: list[list[int]] = [[] for _ in range(folds)]
    offset = 0
    for label in sorted(set(labels)):
        members = [i for i, x in enumerate(labels) if x == label]
        for j, index in enumerate(rng.permutation(members).tolist()):
            out[(offset + j) % folds].append(index)
        offset += len(members)  # the next class starts where this one stopped: folds stay even in size
    return [sorted(fold) for fold in out]


def text_key(text: str) -> str:
    """What makes two instructions the same text: their words, lower-cased, punctuation and
    spacing dropped ("Boil the water." and "boil the  water" are one)."""
    return " ".join(tokenize(text))


def grouped_folds(labels: Sequence[str], texts: Sequence[str], folds: int, seed: int) -> list[list[int]]:
    """Sample indices split into ``folds`` test folds so that the samples of one text
    (:func:`text_key`) are all in the same fold, each objective spread as evenly as that allows
    (stratified group k-fold, like scikit-learn's StratifiedGroupKFold).

    The groups are shuffled by ``numpy.random.default_rng(seed)`` and taken largest first (a
    stable sort, so equal sizes keep the shuffled order); each goes to the fold where it adds
    least to the squared distance of the fold's per-objective counts from an even share (ties:
    the smaller fold, then the first)."""
    groups: dict[str, list[int]] = {}
    for index, text in enumerate(texts):
        groups.setdefault(text_key(text), []).append(index)
    classes = sorted(set(labels))
    column = {label: j for j, label in enumerate(classes)}
    totals = np.zeros(len(classes))
    for label in labels:
        totals[column[label]] += 1
    target = totals / folds
    members = list(groups.values())
    order = np.random.default_rng(seed).permutation(len(members)).tolist()
    order.sort(key=lambda g: -len(members[g]))
    counts = np.zeros((folds, len(classes)))
    out: list[list[int]] = [[] for _ in range(folds)]
    for g in order:
        added = np.zeros(len(classes))
        for index in members[g]:
            added[column[labels[index]]] += 1
        cost = ((counts + added - target) ** 2).sum(axis=1) - ((counts - target) ** 2).sum(axis=1)
        sizes = counts.sum(axis=1)
        fold = min(range(folds), key=lambda f: (round(cost[f], 9), sizes[f], f))
        counts[fold] += added
        out[fold].extend(members[g])
    return [sorted(fold) for fold in out]
