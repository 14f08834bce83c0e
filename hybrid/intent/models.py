"""Intention classifiers: texts -> a probability per objective (the paper's Sec. 3.1 and 4.1).

Every model has the same narrow interface (:class:`IntentModel`): ``fit(texts, labels, seed=...)``
and ``predict_proba(texts)``, its classes in ``labels`` (sorted). :data:`hybrid.registry.INTENT_MODELS`
maps the names the command line takes to factories:

- ``mlp``: the paper's network, a binary bag of words -> 50 ReLU units -> 20 % dropout -> softmax,
  cross-entropy, Adam, early stopping on 5 % of the training split (:class:`BagOfWordsNetwork`);
- ``perceptron``, ``keyword``, ``majority``: the baselines (:mod:`baselines.intent`);
- ``tfidf``: TF-IDF of character 2-5-grams with a linear SVM (scikit-learn), the stronger
  contender trained here (:class:`TfidfCharacters`; its options are the variants measured
  against it, with :class:`AveragedModels`, an ensemble, :class:`NestedChoice`, a candidate
  chosen by cross-validation inside the training texts, and :class:`CalibratedEnsemble`, a pool of
  members each calibrated there: ``python -m bench.bench_intent --variants``).

torch and scikit-learn are imported by the models that use them, when they are built. Training is
seeded (a ``torch.Generator``; a fixed ``random_state``) and single-threaded, so a seed gives the
same numbers on every run.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hybrid.errors import InputFileError, Location
from hybrid.intent.features import Vocabulary
from hybrid.intent.scope import ScopeGate

FORMAT = "hybrid-intent-1"


class IntentModel(Protocol):
    """What cross-validation and the pipeline need of a classifier."""

    labels: tuple[str, ...]

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> IntentModel: ...

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray: ...


def predict(
    model: IntentModel, texts: Sequence[str], allowed: Sequence[Collection[str] | None] | None = None
) -> list[str]:
    """The most probable objective of each text (the first in label order on a tie).

    ``allowed``, one entry per text, restricts each text's answer to the objectives its context
    offers (VEIL-500: those of the room the instruction was given in; the pipeline: those of the
    domain); None, or a None entry, leaves every objective open."""
    probabilities = model.predict_proba(texts)
    if allowed is not None:
        mask = np.array(
            [[entry is None or label in entry for label in model.labels] for entry in allowed], dtype=bool
        )
        mask[~mask.any(axis=1)] = True  # a context that offers none of the model's objectives: all open
        probabilities = np.where(mask, probabilities, -np.inf)
    return [model.labels[i] for i in np.argmax(probabilities, axis=1)]


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
    """Run torch on one thread (reproducible, and fair to a loaded machine); restore it after."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@dataclass(frozen=True)
class NetworkConfig:
    """Hyperparameters of the bag-of-words networks (the paper's MLP by default)."""

    hidden: int = 50
    """ReLU units in the hidden layer; 0 for none (the single-layer perceptron)."""
    dropout: float = 0.2
    """Dropout after the hidden layer (and on the input when there is no hidden layer)."""
    learning_rate: float = 1e-3
    """Adam's step size."""
    batch_size: int = 16
    """Samples per gradient step."""
    max_epochs: int = 300
    """A cap on passes over the training samples."""
    patience: int = 10
    """Stop after this many epochs without a lower validation loss; keep the best weights."""
    min_delta: float = 1e-3
    """A validation loss must fall by more than this to count as lower."""
    validation_fraction: float = 0.05
    """The share of the training split held out for early stopping (the paper: 5 %)."""


class BagOfWordsNetwork:
    """A binary bag of words through a small torch network, trained with early stopping.

    After ``fit``: ``vocabulary``, ``labels``, ``network`` (a ``torch.nn.Sequential``), and
    ``history`` (epochs run, best epoch, validation accuracy at the best epoch).
    """

    def __init__(self, config: NetworkConfig | None = None) -> None:
        self.config = config or NetworkConfig()
        self.labels: tuple[str, ...] = ()
        self.vocabulary = Vocabulary(())
        self.network: Any = None
        self.history: dict[str, float] = {}

    def _build(self, inputs: int, outputs: int, generator: Any) -> Any:
        import torch

        config = self.config
        if config.hidden:
            layers = [
                torch.nn.Linear(inputs, config.hidden),
                torch.nn.ReLU(),
                torch.nn.Dropout(config.dropout),
                torch.nn.Linear(config.hidden, outputs),
            ]
        else:
            layers = [torch.nn.Dropout(config.dropout), torch.nn.Linear(inputs, outputs)]
        network = torch.nn.Sequential(*layers)
        with torch.no_grad():  # initialise from the seeded generator, not torch's global one
            for layer in network:
                if isinstance(layer, torch.nn.Linear):
                    bound = 1.0 / math.sqrt(layer.in_features)
                    layer.weight.uniform_(-bound, bound, generator=generator)
                    layer.bias.uniform_(-bound, bound, generator=generator)
        return network

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> BagOfWordsNetwork:
        import torch

        config = self.config
        generator = torch.Generator().manual_seed(seed)
        order = torch.randperm(len(texts), generator=generator).tolist()
        held = max(1, round(config.validation_fraction * len(texts))) if len(texts) > 1 else 0
        validation, training = order[:held], order[held:]
        self.labels = tuple(sorted(set(labels)))
        self.vocabulary = Vocabulary.fit(texts)  # the training fold's words (its validation part too)
        class_of = {label: i for i, label in enumerate(self.labels)}
        features = torch.from_numpy(self.vocabulary.transform(texts))
        targets = torch.tensor([class_of[label] for label in labels])
        # Dropout draws from torch's global generator: fork it (the caller's state is restored
        # after) and seed it from this run's generator, so that a seed gives the same network.
        with one_torch_thread(), torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(torch.randint(2**62, (1,), generator=generator)))
            self.network = self._build(len(self.vocabulary), len(self.labels), generator)
            optimiser = torch.optim.Adam(self.network.parameters(), lr=config.learning_rate)
            loss_function = torch.nn.CrossEntropyLoss()
            train_x, train_y = features[training], targets[training]
            valid_x, valid_y = features[validation], targets[validation]
            best_loss, best_epoch, best_state, epoch = math.inf, 0, None, 0
            for epoch in range(1, config.max_epochs + 1):
                self.network.train()
                permutation = torch.randperm(len(training), generator=generator)
                for start in range(0, len(training), config.batch_size):
                    batch = permutation[start : start + config.batch_size]
                    optimiser.zero_grad()
                    loss_function(self.network(train_x[batch]), train_y[batch]).backward()
                    optimiser.step()
                if not validation:
                    best_epoch, best_state = epoch, None
                    continue
                self.network.eval()
                with torch.no_grad():
                    loss = loss_function(self.network(valid_x), valid_y).item()
                if loss < best_loss - config.min_delta:
                    best_loss, best_epoch = loss, epoch
                    best_state = {k: v.clone() for k, v in self.network.state_dict().items()}
                elif epoch - best_epoch >= config.patience:
                    break
            if best_state is not None:
                self.network.load_state_dict(best_state)
            self.network.eval()
            with torch.no_grad():
                valid_accuracy = (
                    (self.network(valid_x).argmax(1) == valid_y).float().mean().item()
                    if validation
                    else math.nan
                )
        self.history = {"epochs": epoch, "best_epoch": best_epoch, "validation_accuracy": valid_accuracy}
        return self

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray:
        import torch

        with one_torch_thread(), torch.no_grad():
            self.network.eval()
            logits = self.network(torch.from_numpy(self.vocabulary.transform(texts)))
            return torch.softmax(logits, dim=1).numpy()

    # -- saving: weights only (a state dict) beside a JSON file with the vocabulary and the labels

    def save(self, path: str | Path, extra: dict | None = None) -> tuple[Path, Path]:
        """Write ``path`` (the state dict, torch.save) and ``path`` with ``.json`` (vocabulary,
        labels, config, and ``extra``); returns both paths."""
        import torch

        weights = Path(path)
        weights.parent.mkdir(parents=True, exist_ok=True)
        meta = weights.with_suffix(".json")
        torch.save(self.network.state_dict(), weights)
        data = {
            "format": FORMAT,
            "weights": weights.name,
            "config": asdict(self.config),
            "labels": list(self.labels),
            "vocabulary": list(self.vocabulary.words),
            **(extra or {}),
        }
        meta.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        return weights, meta

    @classmethod
    def load(cls, path: str | Path) -> BagOfWordsNetwork:
        """A classifier written by :meth:`save` (the weights file or its .json)."""
        import torch

        weights = Path(path).with_suffix(".pt") if Path(path).suffix == ".json" else Path(path)
        meta = weights.with_suffix(".json")
        hint = "train one with `hybrid intent train --out FILE.pt`"
        try:
            data = json.loads(meta.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputFileError(
                f"classifier not found: {meta}", location=Location(str(meta)), hint=hint
            ) from None
        except (OSError, ValueError) as error:
            raise InputFileError(
                f"cannot read classifier {meta}: {error}", location=Location(str(meta)), hint=hint
            ) from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise InputFileError(
                f"{meta} is not a hybrid intent classifier (format {FORMAT})",
                location=Location(str(meta)),
                hint=hint,
            )
        model = cls(NetworkConfig(**data["config"]))
        model.labels = tuple(data["labels"])
        model.vocabulary = Vocabulary(tuple(data["vocabulary"]))
        model.network = model._build(
            len(model.vocabulary), len(model.labels), torch.Generator().manual_seed(0)
        )
        try:
            state = torch.load(weights, weights_only=True)
            model.network.load_state_dict(state)
        except (OSError, RuntimeError, ValueError) as error:
            raise InputFileError(
                f"cannot read classifier weights {weights}: {error}",
                location=Location(str(weights)),
                hint=hint,
            ) from None
        model.network.eval()
        model.history = dict(data.get("history", {}))
        return model


class TfidfCharacters:
    """TF-IDF of character 2-5-grams inside words (sublinear counts), a linear SVM on them
    (scikit-learn's LinearSVC, one against the rest). Character n-grams make it robust to typos and
    inflections (``boil``, ``boiling``, ``boild``). ``predict_proba`` is the softmax of the SVM's
    decision values: scores that rank the objectives, not calibrated probabilities.

    The defaults are the ``tfidf`` model; the options are the variants measured against it
    (``python -m bench.bench_intent --variants``): ``char_range`` and ``analyzer`` (``char_wb``
    inside words, ``char`` across them), ``word_range`` (word n-grams of :func:`tokenize`'s words
    beside the characters, in one feature space; None for none), ``stems`` (the word features of
    :func:`~hybrid.intent.features.stem`'s stems instead), ``classifier`` (``svm``, or ``logistic``
    for logistic regression, whose probabilities are its own), ``C`` and ``class_weight``, and
    ``latent`` (latent semantic analysis: the training texts' word TF-IDF reduced to this many
    dimensions by a truncated SVD, each text's vector normalised and scaled by ``latent_weight``,
    beside the characters; None for none): words that share their texts get near vectors, so an
    objective learnt on one word reaches the words it co-occurs with."""

    def __init__(
        self,
        C: float = 1.0,
        *,
        char_range: tuple[int, int] = (2, 5),
        analyzer: str = "char_wb",
        word_range: tuple[int, int] | None = None,
        stems: bool = False,
        classifier: str = "svm",
        class_weight: str | None = None,
        latent: int | None = None,
        latent_weight: float = 1.0,
    ) -> None:
        self.C = C
        self.latent = latent
        self.latent_weight = latent_weight
        self.char_range = char_range
        self.analyzer = analyzer
        self.word_range = word_range
        self.stems = stems
        self.classifier = classifier
        self.class_weight = class_weight
        self.labels: tuple[str, ...] = ()
        self.pipeline: Any = None

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> TfidfCharacters:
        from sklearn.feature_extraction.text import TfidfVectorizer
        from sklearn.linear_model import LogisticRegression
        from sklearn.pipeline import make_pipeline, make_union
        from sklearn.svm import LinearSVC

        from hybrid.intent.features import stem, tokenize

        features = TfidfVectorizer(analyzer=self.analyzer, ngram_range=self.char_range, sublinear_tf=True)
        if self.word_range is not None:
            words = (lambda text: [stem(w) for w in tokenize(text)]) if self.stems else tokenize
            features = make_union(
                features,
                TfidfVectorizer(
                    tokenizer=words,
                    lowercase=False,
                    token_pattern=None,
                    ngram_range=self.word_range,
                    sublinear_tf=True,
                ),
            )
        if self.latent is not None:
            from sklearn.decomposition import TruncatedSVD
            from sklearn.preprocessing import FunctionTransformer, Normalizer

            latent = make_pipeline(
                TfidfVectorizer(tokenizer=tokenize, lowercase=False, token_pattern=None, sublinear_tf=True),
                TruncatedSVD(n_components=self.latent, random_state=seed),
                Normalizer(),
                FunctionTransformer(_scaled, kw_args={"weight": self.latent_weight}),
            )
            features = make_union(features, latent)
        if self.classifier == "svm":
            model: Any = LinearSVC(C=self.C, class_weight=self.class_weight, random_state=seed)
        elif self.classifier == "logistic":
            model = LogisticRegression(C=self.C, class_weight=self.class_weight, max_iter=5000)
        else:
            raise ValueError(f"unknown classifier {self.classifier!r}: svm or logistic")
        self.pipeline = make_pipeline(features, model)
        self.pipeline.fit(list(texts), list(labels))
        self.labels = tuple(self.pipeline.classes_)
        return self

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray:
        if self.classifier == "logistic":
            return np.asarray(self.pipeline.predict_proba(list(texts)), dtype=float)
        scores = np.asarray(self.pipeline.decision_function(list(texts)), dtype=float)
        if scores.ndim == 1:  # two classes: one decision value, for the second
            scores = np.stack([-scores, scores], axis=1)
        scores = np.exp(scores - scores.max(axis=1, keepdims=True))
        return scores / scores.sum(axis=1, keepdims=True)


def _scaled(features: np.ndarray, weight: float) -> np.ndarray:
    """The latent features' weight beside the characters (a module-level function: picklable)."""
    return weight * features


class AveragedModels:
    """The weighted mean of several models' probabilities (an ensemble: e.g. the TF-IDF SVM and
    the paper's MLP). Each member is fitted on the same texts with the same seed; ``labels`` are
    the members' (all sorted, so the same)."""

    def __init__(self, members: Sequence[Callable[[], IntentModel]], weights: Sequence[float] | None = None):
        self.factories = list(members)
        self.weights = np.asarray(
            weights if weights is not None else [1.0] * len(self.factories), dtype=float
        )
        self.members: list[IntentModel] = []
        self.labels: tuple[str, ...] = ()

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> AveragedModels:
        self.members = [factory().fit(texts, labels, seed=seed) for factory in self.factories]
        self.labels = self.members[0].labels
        if any(member.labels != self.labels for member in self.members):
            raise ValueError("the averaged models disagree on their labels")
        return self

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray:
        total = sum(w * m.predict_proba(texts) for w, m in zip(self.weights, self.members, strict=True))
        return total / self.weights.sum()


class NestedChoice:
    """One of several candidate models, chosen on the training texts alone: ``fit`` cross-validates
    every candidate inside the texts it is given (``folds`` folds grouped by text,
    :func:`hybrid.intent.folds.grouped_folds`, seeded by ``seed``), keeps the candidate with the
    best mean held-out accuracy (ties: the first named) and refits it on all of them. Inside an
    outer cross-validation this is nested CV: the choice never sees the outer test fold.

    After ``fit``: ``chosen`` (the candidate's name), ``inner_accuracy`` (name -> mean accuracy),
    ``model`` (the refitted candidate)."""

    def __init__(self, candidates: Mapping[str, Callable[[], IntentModel]], folds: int = 4) -> None:
        self.candidates = dict(candidates)
        self.folds = folds
        self.chosen = ""
        self.inner_accuracy: dict[str, float] = {}
        self.model: Any = None
        self.labels: tuple[str, ...] = ()

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> NestedChoice:
        from hybrid.intent.folds import grouped_folds

        texts, labels = list(texts), list(labels)
        inner = grouped_folds(labels, texts, self.folds, seed)
        every = set(range(len(texts)))
        self.inner_accuracy = {}
        for name, factory in self.candidates.items():
            right = 0
            for fold, held in enumerate(inner):
                train = sorted(every - set(held))
                model = factory().fit([texts[i] for i in train], [labels[i] for i in train], seed=seed + fold)
                guesses = predict(model, [texts[i] for i in held])
                right += sum(guess == labels[i] for guess, i in zip(guesses, held, strict=True))
            self.inner_accuracy[name] = right / len(texts)
        self.chosen = max(self.inner_accuracy, key=lambda name: self.inner_accuracy[name])  # first on ties
        self.model = self.candidates[self.chosen]().fit(texts, labels, seed=seed)
        self.labels = self.model.labels
        return self

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray:
        return self.model.predict_proba(texts)


TEMPERATURES = tuple(float(t) for t in np.geomspace(0.03, 30.0, 41))
"""The temperatures :class:`CalibratedEnsemble` tries for each member (log-spaced)."""


def _log_probabilities(model: IntentModel, texts: Sequence[str]) -> np.ndarray:
    return np.log(np.clip(model.predict_proba(texts), 1e-12, None))


def _pooled(
    logs: Sequence[np.ndarray], temperatures: Sequence[float], weights: Sequence[float]
) -> np.ndarray:
    """The log-linear pool: softmax of the weighted sum of each member's log-probabilities divided by
    its temperature."""
    total = sum(w * log / t for log, t, w in zip(logs, temperatures, weights, strict=True))
    total = total - total.max(axis=1, keepdims=True)
    pooled = np.exp(total)
    return pooled / pooled.sum(axis=1, keepdims=True)


def _log_loss(probabilities: np.ndarray, truth: np.ndarray) -> float:
    return float(-np.mean(np.log(np.clip(probabilities[np.arange(len(truth)), truth], 1e-12, None))))


def weight_grid(members: int, step: float = 0.1) -> list[tuple[float, ...]]:
    """Every weight vector of ``members`` non-negative multiples of ``step`` summing to 1."""
    units = round(1 / step)

    def split(left: int, parts: int) -> Iterator[tuple[int, ...]]:
        if parts == 1:
            yield (left,)
            return
        for first in range(left + 1):
            for rest in split(left - first, parts - 1):
                yield (first, *rest)

    return [tuple(k / units for k in combo) for combo in split(units, members)]


class CalibratedEnsemble:
    """Several models pooled after each is calibrated, every choice made on the training texts
    alone. ``fit`` cross-validates each member inside the texts it is given (``folds`` folds grouped
    by text, :func:`hybrid.intent.folds.grouped_folds`, seeded by ``seed``), fits each member's
    temperature on its held-out log-probabilities (the one of :data:`TEMPERATURES` with the least
    log-loss: an SVM's softmax of decision values is far too flat, a network's too sharp), then the
    members' weights (the point of :func:`weight_grid` with the least held-out log-loss of the
    pooled probabilities), and refits every member on all the texts. ``predict_proba`` is the
    log-linear pool (:func:`_pooled`). Inside an outer cross-validation this is nested CV.

    After ``fit``: ``temperatures`` and ``weights`` (one per member, in the order given),
    ``inner_log_loss`` (the pooled held-out log-loss at the chosen weights)."""

    def __init__(self, members: Mapping[str, Callable[[], IntentModel]], folds: int = 4) -> None:
        self.factories = dict(members)
        self.folds = folds
        self.members: list[IntentModel] = []
        self.temperatures: tuple[float, ...] = ()
        self.weights: tuple[float, ...] = ()
        self.inner_log_loss = math.nan
        self.labels: tuple[str, ...] = ()

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> CalibratedEnsemble:
        from hybrid.intent.folds import grouped_folds

        texts, labels = list(texts), list(labels)
        self.labels = tuple(sorted(set(labels)))
        index = {label: k for k, label in enumerate(self.labels)}
        truth = np.array([index[label] for label in labels])
        held_out = [np.zeros((len(texts), len(self.labels))) for _ in self.factories]
        every = set(range(len(texts)))
        for fold, held in enumerate(grouped_folds(labels, texts, self.folds, seed)):
            train = sorted(every - set(held))
            for m, factory in enumerate(self.factories.values()):
                model = factory().fit([texts[i] for i in train], [labels[i] for i in train], seed=seed + fold)
                columns = [index[label] for label in model.labels]  # a fold may lack an objective
                held_out[m][np.ix_(held, columns)] = _log_probabilities(model, [texts[i] for i in held])
                missing = sorted(set(range(len(self.labels))) - set(columns))
                if missing:
                    held_out[m][np.ix_(held, missing)] = np.log(1e-12)
        self.temperatures = tuple(
            min(TEMPERATURES, key=lambda t, log=log: _log_loss(_pooled([log], [t], [1.0]), truth))
            for log in held_out
        )
        losses = {
            weights: _log_loss(_pooled(held_out, self.temperatures, weights), truth)
            for weights in weight_grid(len(held_out))
        }
        self.weights = min(losses, key=losses.__getitem__)  # the first on ties
        self.inner_log_loss = losses[self.weights]
        self.members = [factory().fit(texts, labels, seed=seed) for factory in self.factories.values()]
        if any(member.labels != self.labels for member in self.members):
            raise ValueError("the pooled models disagree on their labels")
        return self

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray:
        logs = [_log_probabilities(member, texts) for member in self.members]
        return _pooled(logs, self.temperatures, self.weights)


def default_classifier_path(corpus_name: str | None = None, model: str = "mlp") -> Path | None:
    """Where ``hybrid intent train`` saves and the pipeline loads a classifier: the cache folder's
    ``intent/`` (``$HYBRID_CACHE_DIR``), None when caching is off. The default corpus is the
    built-in one."""
    from hybrid.intent.corpora import BUILTIN_NAME
    from hybrid.model.cache import cache_dir

    corpus_name = corpus_name or BUILTIN_NAME
    folder = cache_dir()
    if folder is None:
        return None
    slug = re.sub(r"[^a-z0-9]+", "-", corpus_name.lower()).strip("-")
    return folder / "intent" / f"{slug}-{model}.pt"


class FrozenNetwork:
    """A trained bag-of-words network for prediction only, in numpy: no torch import, so a
    command that only classifies starts fast. Built from a :class:`BagOfWordsNetwork` (dropout is
    the identity at prediction time) and kept as a ``.npz`` beside the classifier's files."""

    def __init__(
        self, vocabulary: Vocabulary, labels: tuple[str, ...], layers: list[tuple[np.ndarray, np.ndarray]]
    ):
        self.vocabulary = vocabulary
        self.labels = labels
        self.layers = layers
        self.scope: ScopeGate | None = None
        """The scope gate saved with the classifier (:mod:`hybrid.intent.scope`), set by the pipeline."""

    @classmethod
    def from_network(cls, model: BagOfWordsNetwork) -> FrozenNetwork:
        import torch

        layers = [
            (layer.weight.detach().numpy().copy(), layer.bias.detach().numpy().copy())
            for layer in model.network
            if isinstance(layer, torch.nn.Linear)
        ]
        return cls(model.vocabulary, model.labels, layers)

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> FrozenNetwork:
        raise TypeError("a FrozenNetwork is trained already: fit a BagOfWordsNetwork and freeze it")

    def predict_proba(self, texts: Sequence[str]) -> np.ndarray:
        values = self.vocabulary.transform(texts)
        for i, (weight, bias) in enumerate(self.layers):
            values = values @ weight.T + bias
            if i < len(self.layers) - 1:
                values = np.maximum(values, 0.0)
        values = np.exp(values - values.max(axis=1, keepdims=True))
        return values / values.sum(axis=1, keepdims=True)

    def save(self, path: str | Path) -> None:
        arrays = {
            f"{kind}{i}": array
            for i, layer in enumerate(self.layers)
            for kind, array in zip("wb", layer, strict=True)
        }
        with open(path, "wb") as handle:
            np.savez(
                handle,
                labels=np.array(self.labels),
                vocabulary=np.array(self.vocabulary.words),
                **arrays,
            )

    @classmethod
    def load(cls, path: str | Path) -> FrozenNetwork:
        with np.load(path, allow_pickle=False) as data:
            count = sum(1 for key in data.files if key.startswith("w"))
            layers = [(data[f"w{i}"], data[f"b{i}"]) for i in range(count)]
            return cls(Vocabulary(tuple(data["vocabulary"].tolist())), tuple(data["labels"].tolist()), layers)
