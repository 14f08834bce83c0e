"""Cross-validation of the intention classifiers (the paper's Table 2 and Fig. 4).

:func:`cross_validate` runs k-fold cross-validation with a fixed seed, the folds grouped by text
(:func:`grouped_folds`: VEIL-500 holds 83 instructions more than once, and no text may be in a
training and a test fold; the headline) or not (:func:`stratified_folds`, as the paper did): per
model, the train, validation (the networks' 5 % early-stopping split; none for the others) and test
accuracy of each fold, their mean and standard deviation, macro-F1 and a confusion matrix summed
over the test folds; and the test accuracy **within the room**, each answer chosen among the
objectives of the room the instruction was given in (VEIL-500's kitchen or living room, as the
pipeline chooses among its domain's objectives; the same figure for a corpus without rooms). :func:`environment_split` does the same once on VEIL-500's own split (train
on environments 1-8, test on 9 and 10). Accuracies are fractions in [0, 1].
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hybrid.intent.corpora import Corpus
from hybrid.intent.folds import grouped_folds, stratified_folds
from hybrid.intent.models import IntentModel, predict

Models = Mapping[str, Callable[[], IntentModel]]  # name -> a fresh model (hybrid.registry.intent_models)


def accuracy(truth: Sequence[str], guess: Sequence[str]) -> float:
    return float(np.mean([a == b for a, b in zip(truth, guess, strict=True)])) if truth else math.nan


def macro_f1(truth: Sequence[str], guess: Sequence[str], labels: Sequence[str]) -> float:
    """The mean over ``labels`` of each class's F1 (0 for a class never predicted nor present
    counts as 0 only if it is present; absent-and-unpredicted classes are left out)."""
    scores = []
    for label in labels:
        tp = sum(a == label and b == label for a, b in zip(truth, guess, strict=True))
        fp = sum(a != label and b == label for a, b in zip(truth, guess, strict=True))
        fn = sum(a == label and b != label for a, b in zip(truth, guess, strict=True))
        if tp + fp + fn == 0:
            continue
        scores.append(2 * tp / (2 * tp + fp + fn))
    return float(np.mean(scores)) if scores else math.nan


def confusion(truth: Sequence[str], guess: Sequence[str], labels: Sequence[str]) -> np.ndarray:
    """counts[i, j]: samples of labels[i] classified as labels[j]."""
    index = {label: i for i, label in enumerate(labels)}
    counts = np.zeros((len(labels), len(labels)), dtype=int)
    for a, b in zip(truth, guess, strict=True):
        counts[index[a], index[b]] += 1
    return counts


@dataclass
class ModelScores:
    """One model's numbers over the folds (fractions)."""

    model: str
    labels: tuple[str, ...]
    train: list[float] = field(default_factory=list)
    validation: list[float] = field(default_factory=list)
    test: list[float] = field(default_factory=list)
    test_within_room: list[float] = field(default_factory=list)
    """Test accuracy with each answer chosen among the objectives of the instruction's room (those
    the training folds hold there; :func:`room_objectives`); equal to ``test`` without rooms."""
    macro_f1: list[float] = field(default_factory=list)
    confusion: np.ndarray | None = None
    seconds: float = 0.0

    def summary(self) -> dict:
        def mean_std(values: list[float]) -> tuple[float | None, float | None]:
            finite = [v for v in values if not math.isnan(v)]
            if not finite:
                return None, None
            return float(np.mean(finite)), float(np.std(finite))

        out: dict = {"model": self.model}
        for name in ("train", "validation", "test", "test_within_room", "macro_f1"):
            mean, std = mean_std(getattr(self, name))
            out[f"{name}_mean"], out[f"{name}_std"] = mean, std
        out["test_folds"] = self.test
        out["seconds"] = round(self.seconds, 3)
        out["confusion"] = self.confusion.tolist() if self.confusion is not None else None
        return out

    def confused_pairs(self, top: int = 5) -> list[tuple[str, str, int]]:
        """The largest off-diagonal cells: (true objective, predicted objective, count)."""
        if self.confusion is None:
            return []
        cells = [
            (self.labels[i], self.labels[j], int(self.confusion[i, j]))
            for i in range(len(self.labels))
            for j in range(len(self.labels))
            if i != j and self.confusion[i, j]
        ]
        return sorted(cells, key=lambda cell: -cell[2])[:top]


def room_objectives(corpus: Corpus, indices: Sequence[int]) -> dict[str, frozenset[str]]:
    """The objectives that the samples ``indices`` carry in each room (VEIL-500: the kitchen's five
    and the living room's five). Samples without a room add nothing."""
    rooms: dict[str, set[str]] = {}
    for i in indices:
        sample = corpus.samples[i]
        if sample.room is not None:
            rooms.setdefault(sample.room, set()).add(sample.objective)
    return {room: frozenset(objectives) for room, objectives in rooms.items()}


def _score(
    name: str,
    factory: Callable[[], IntentModel],
    corpus: Corpus,
    splits: list[tuple[list[int], list[int]]],
    seed: int,
) -> ModelScores:
    texts, objectives = corpus.texts, corpus.objectives
    scores = ModelScores(name, corpus.labels)
    scores.confusion = np.zeros((len(corpus.labels), len(corpus.labels)), dtype=int)
    start = time.perf_counter()
    for fold, (train, test) in enumerate(splits):
        model = factory().fit([texts[i] for i in train], [objectives[i] for i in train], seed=seed + fold)
        train_truth = [objectives[i] for i in train]
        test_truth = [objectives[i] for i in test]
        test_guess = predict(model, [texts[i] for i in test])
        in_room = room_objectives(corpus, train)  # the room's objectives as the training folds know them
        room_guess = predict(
            model,
            [texts[i] for i in test],
            [in_room.get(corpus.samples[i].room or "") for i in test],
        )
        scores.train.append(accuracy(train_truth, predict(model, [texts[i] for i in train])))
        scores.validation.append(getattr(model, "history", {}).get("validation_accuracy", math.nan))
        scores.test.append(accuracy(test_truth, test_guess))
        scores.test_within_room.append(accuracy(test_truth, room_guess))
        scores.macro_f1.append(macro_f1(test_truth, test_guess, corpus.labels))
        scores.confusion += confusion(test_truth, test_guess, corpus.labels)
    scores.seconds = time.perf_counter() - start
    return scores


def cross_validate(
    corpus: Corpus, models: Models, folds: int = 5, seed: int = 0, grouped: bool = True
) -> list[ModelScores]:
    """``folds``-fold cross-validation of each model (name -> factory, e.g.
    ``hybrid.registry.intent_models(["mlp", "tfidf"])``), the same folds for all: grouped by text
    (:func:`grouped_folds`) by default, else stratified only (:func:`stratified_folds`)."""
    test_folds = (
        grouped_folds(corpus.objectives, corpus.texts, folds, seed)
        if grouped
        else stratified_folds(corpus.objectives, folds, seed)
    )
    every = set(range(len(corpus.samples)))
    splits = [(sorted(every - set(test)), test) for test in test_folds]
    return [_score(name, factory, corpus, splits, seed) for name, factory in models.items()]


def environment_split(corpus: Corpus, models: Models, seed: int = 0) -> list[ModelScores]:
    """Train on environments 1-8, test on 9 and 10 (VEIL-500's own split), once per model."""
    split = corpus.environment_split()
    return [_score(name, factory, corpus, [split], seed) for name, factory in models.items()]


def plot_confusion(scores: ModelScores, path: str, title: str | None = None) -> None:
    """The confusion matrix as a PNG (rows: true objective, columns: predicted; the paper's Fig. 4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = (
        scores.confusion if scores.confusion is not None else np.zeros((len(scores.labels),) * 2, dtype=int)
    )
    shares = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
    size = 1.0 + 0.6 * len(scores.labels)
    figure, axes = plt.subplots(figsize=(size + 2.5, size + 1.5))
    axes.imshow(shares, cmap="Blues", vmin=0, vmax=1)
    axes.set_xticks(range(len(scores.labels)), scores.labels, rotation=45, ha="right")
    axes.set_yticks(range(len(scores.labels)), scores.labels)
    for i in range(len(scores.labels)):
        for j in range(len(scores.labels)):
            if counts[i, j]:
                colour = "white" if shares[i, j] > 0.5 else "black"
                axes.text(j, i, str(counts[i, j]), ha="center", va="center", color=colour, fontsize=8)
    axes.set_xlabel("predicted objective")
    axes.set_ylabel("true objective")
    axes.set_title(title or f"{scores.model}: test folds summed")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


@dataclass(frozen=True)
class ScopeScores:
    """In-scope texts held out, as the pipeline would answer them: refused by the scope gate, by
    the classifier's threshold, by either; accuracy of the classifier alone and counting a
    refusal as wrong (all fractions of the held-out texts)."""

    samples: int
    refused_by_gate: float
    refused_by_threshold: float
    refused: float
    accuracy: float
    accuracy_refusals_wrong: float


def scope_cross_validate(
    corpus: Corpus,
    factory: Callable[[], IntentModel],
    folds: int = 5,
    seed: int = 0,
    threshold: float = 0.5,
) -> ScopeScores:
    """Grouped ``folds``-fold cross-validation of the pipeline's first stage on in-scope texts:
    the classifier and the scope gate (:class:`hybrid.intent.scope.ScopeGate`, calibrated inside
    each training fold) trained on the training folds, the test fold's texts judged."""
    from hybrid.intent.scope import ScopeGate

    texts, objectives = corpus.texts, corpus.objectives
    gate_no = threshold_no = either = right = right_kept = 0
    every = set(range(len(texts)))
    for fold, test in enumerate(grouped_folds(objectives, texts, folds, seed)):
        train = sorted(every - set(test))
        train_texts, train_labels = [texts[i] for i in train], [objectives[i] for i in train]
        model = factory().fit(train_texts, train_labels, seed=seed + fold)
        gate = ScopeGate().fit(train_texts, train_labels, seed=seed)
        probabilities = model.predict_proba([texts[i] for i in test])
        for i, row in zip(test, probabilities, strict=True):
            by_gate = not gate.judge(texts[i]).in_scope
            by_threshold = bool(row.max() < threshold)
            correct = model.labels[int(np.argmax(row))] == objectives[i]
            gate_no += by_gate
            threshold_no += by_threshold
            either += by_gate or by_threshold
            right += correct
            right_kept += correct and not (by_gate or by_threshold)
    n = len(texts)
    return ScopeScores(n, gate_no / n, threshold_no / n, either / n, right / n, right_kept / n)
