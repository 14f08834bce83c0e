"""Benchmark intention detection: the paper's Table 2 and Fig. 4 on VEIL-500, and the built-in corpus,
with folds grouped by text, and the scope gate's refusals.

    nice -n 10 .venv/bin/python -m bench.bench_intent [--corpus PATH] [--seeds N]

VEIL-500 is read from --corpus, else $HYBRID_VEIL500, else ../shared/data/veil500 beside the
project; without it only the built-in kitchen corpus is measured. For each corpus: 5-fold
cross-validation of every model with folds grouped by text (the headline: no instruction in a
training and a test fold) and not grouped (as the paper's likely were), for fold seeds 0..N-1
(median and interquartile range of the test accuracy), the seed-0 table (train / validation /
test accuracy, macro-F1, the confusion matrix summed over the grouped test folds), VEIL-500's
environment split (train 1-8, test 9 and 10), the grouped figure again with each answer chosen
among the objectives of the instruction's room (VEIL-500's kitchen or living room); and the pipeline's first stage on in-scope texts
held out (grouped folds: the scope gate's and the classifier threshold's false refusals) and on
the 100 out-of-scope requests of tests/data/out_of_scope.txt (the share refused). Writes
bench/results/intent.json (aggregate numbers only: no corpus text), docs/img/intent-confusion-*.png,
the table section of docs/intent.md and the intent section of docs/benchmarks.md (--docs-only:
only those sections, from the results file).

    nice -n 10 .venv/bin/python -m bench.bench_intent --variants [--only NAME,...]

measures the candidates for the stronger model (:data:`VARIANTS`: features, classifiers, an
ensemble with the MLP, a choice by nested cross-validation) on VEIL-500's grouped folds, each answer
within the instruction's room, over the same fold seeds, and the pairs of objectives one room
holds (``pairs``: how well the text alone tells each two apart, and how many of their words they
share), and what bounds the tfidf model there (``ceiling``: held-out words never seen in training, its
learning curve); into bench/results/intent-variants.json as each finishes (a variant measured already is
kept: the run resumes), and the variants section of docs/intent.md.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from bench.common import ROOT, veil500_folder
from bench.common import write_docs as write_section
from hybrid.intent.corpora import Corpus, builtin_corpus, read_veil500
from hybrid.intent.evaluate import (
    cross_validate,
    environment_split,
    plot_confusion,
    scope_cross_validate,
)
from hybrid.intent.features import tokenize
from hybrid.intent.folds import text_key
from hybrid.intent.models import (
    AveragedModels,
    BagOfWordsNetwork,
    CalibratedEnsemble,
    NestedChoice,
    TfidfCharacters,
)
from hybrid.intent.scope import FUNCTION_WORDS, ScopeGate
from hybrid.pipeline import THRESHOLD
from hybrid.registry import INTENT_MODELS, intent_models

RESULTS = ROOT / "bench" / "results" / "intent.json"
DOCS = ROOT / "docs" / "intent.md"
IMAGES = ROOT / "docs" / "img"
TARGETS = {"mlp": 0.896, "perceptron_paper": 0.8574, "best_grouped": 0.93, "out_of_scope_refused": 0.95}
PAPER = {"mlp": (89.57, 4.27), "perceptron": (85.74, None)}


OUT_OF_SCOPE = ROOT / "tests" / "data" / "out_of_scope.txt"


OUT_OF_SCOPE_FRESH = ROOT / "tests" / "data" / "out_of_scope_fresh.txt"


def out_of_scope_requests(path: Path = OUT_OF_SCOPE) -> list[str]:
    lines = path.read_text(encoding="utf-8").splitlines()
    return [line.strip() for line in lines if line.strip() and not line.startswith("#")]


def refusals(network: BagOfWordsNetwork, gate: ScopeGate, requests: list[str]) -> dict:
    by_gate = [not gate.judge(text).in_scope for text in requests]
    by_threshold = [bool(row.max() < THRESHOLD) for row in network.predict_proba(requests)]
    return {
        "requests": len(requests),
        "refused_by_gate": sum(by_gate) / len(requests),
        "refused_by_threshold": sum(by_threshold) / len(requests),
        "refused": sum(a or b for a, b in zip(by_gate, by_threshold, strict=True)) / len(requests),
    }


def spread(values: list[float]) -> dict:
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3), "values": values}


def scope(corpus: Corpus, seeds: int) -> dict:
    """The pipeline's first stage (the MLP at the pipeline's threshold and the scope gate) on
    held-out in-scope texts and on the out-of-scope list."""
    started = time.perf_counter()
    held_out = scope_cross_validate(corpus, INTENT_MODELS["mlp"], folds=5, seed=0, threshold=THRESHOLD)
    gate_only = [  # the gate alone needs no network: every fold seed
        scope_cross_validate(corpus, INTENT_MODELS["majority"], folds=5, seed=seed).refused_by_gate
        for seed in range(seeds)
    ]
    network = BagOfWordsNetwork().fit(corpus.texts, corpus.objectives, seed=0)
    gate = ScopeGate().fit(corpus.texts, corpus.objectives, seed=0)
    print(f"  scope: {time.perf_counter() - started:.1f} s", file=sys.stderr, flush=True)
    return {
        "threshold": THRESHOLD,
        "min_cue_share": gate.min_cue_share,
        "cues": len(gate.cues),
        "held_out": vars(held_out),
        "gate_false_refusals_by_seed": spread(gate_only),
        "out_of_scope": refusals(network, gate, out_of_scope_requests()),
        "out_of_scope_fresh": refusals(network, gate, out_of_scope_requests(OUT_OF_SCOPE_FRESH)),
    }


def measure(corpus: Corpus, slug: str, seeds: int) -> dict:
    print(f"{corpus.name}: {len(corpus.samples)} samples", file=sys.stderr, flush=True)
    grouped, ungrouped, by_seed = [], [], {}
    for name in INTENT_MODELS:
        started = time.perf_counter()
        runs: dict[str, list[float]] = {"grouped": [], "ungrouped": [], "grouped_within_room": []}
        for seed in range(seeds):
            for kind, out in (("grouped", grouped), ("ungrouped", ungrouped)):
                (s,) = cross_validate(
                    corpus, intent_models([name]), folds=5, seed=seed, grouped=kind == "grouped"
                )
                if seed == 0:
                    out.append(s)
                runs[kind].append(s.summary()["test_mean"])
                if kind == "grouped":  # the same fits, each answer among its room's objectives
                    runs["grouped_within_room"].append(s.summary()["test_within_room_mean"])
        by_seed[name] = {kind: spread(values) for kind, values in runs.items()}
        print(
            f"  {name}: {time.perf_counter() - started:.1f} s; grouped {np.round(runs['grouped'], 4).tolist()}, "
            f"ungrouped {np.round(runs['ungrouped'], 4).tolist()}",
            file=sys.stderr,
            flush=True,
        )
    models = {s.model: s.summary() for s in grouped}
    best = max(grouped, key=lambda s: by_seed[s.model]["grouped"]["median"])
    figures = {}
    for s in {best.model: best, "mlp": next(x for x in grouped if x.model == "mlp")}.values():
        path = IMAGES / f"intent-confusion-{slug}-{s.model}.png"
        plot_confusion(s, str(path), f"{corpus.name}, {s.model}: 5 test folds grouped by text, summed")
        figures[s.model] = str(path.relative_to(ROOT))
    out = {
        "corpus": corpus.name,
        "samples": len(corpus.samples),
        "distinct_texts": len({text_key(text) for text in corpus.texts}),
        "objectives": list(corpus.labels),
        "counts": corpus.counts,
        "unit": "fraction",
        "grouping": "by text",
        "rooms": sorted({sample.room for sample in corpus.samples if sample.room}),
        "models": models,
        "ungrouped": {s.model: s.summary() for s in ungrouped},
        "test_by_seed": by_seed,
        "best": best.model,
        "confused": {
            s.model: [list(cell) for cell in s.confused_pairs(6)] for s in grouped if s.model != "majority"
        },
        "figures": figures,
    }
    if all(sample.environment is not None for sample in corpus.samples):
        split = environment_split(corpus, INTENT_MODELS, seed=0)
        out["environment_split"] = {s.model: s.summary() for s in split}
        out["environment_split_sizes"] = [len(part) for part in corpus.environment_split()]
    out["scope"] = scope(corpus, seeds)
    return out


def percent(mean: float | None, std: float | None) -> str:
    return "–" if mean is None else f"{100 * mean:.1f} ± {100 * (std or 0):.1f}"


def median_iqr(d: dict) -> str:
    return f"{100 * d['median']:.1f} [{100 * d['q1']:.1f}–{100 * d['q3']:.1f}]"


def table(result: dict) -> list[str]:
    seeds = len(next(iter(result["test_by_seed"].values()))["grouped"]["values"])
    paper = result["corpus"] == "VEIL-500"
    rooms = bool(result.get("rooms"))  # a column for the answers chosen within the instruction's room
    lines = [
        f"**{result['corpus']}** ({result['samples']} samples, {result['distinct_texts']} distinct texts, "
        f"{len(result['objectives'])} objectives), 5-fold cross-validation. Test accuracy in %: median "
        f"[interquartile range] over {seeds} fold seeds, folds grouped by text (the headline) and not; "
        "then seed 0's grouped folds (mean ± standard deviation over the folds):",
        "",
        "| model | **test, grouped** |"
        + (" grouped, within the room |" if rooms else "")
        + " test, not grouped |"
        + (" paper (not grouped) |" if paper else "")
        + " train | validation | test | macro-F1 | environment split test (macro-F1) |",
        "|---|---|" + ("---|" if rooms else "") + "---|" + ("---|" if paper else "") + "---|---|---|---|---|",
    ]
    for name, d in result["models"].items():
        split = result.get("environment_split", {}).get(name)
        split_text = f"{100 * split['test_mean']:.1f} ({100 * split['macro_f1_mean']:.1f})" if split else "–"
        spread = result["test_by_seed"][name]
        paper_text = ""
        if paper:
            value = PAPER.get(name)
            paper_text = (
                f" {value[0]:.2f}" + (f" ± {value[1]:.2f}" if value[1] else "") + " |" if value else " – |"
            )
        room_text = f" {median_iqr(spread['grouped_within_room'])} |" if rooms else ""
        lines.append(
            f"| {name} | **{median_iqr(spread['grouped'])}** |{room_text} {median_iqr(spread['ungrouped'])} |{paper_text} "
            f"{percent(d['train_mean'], d['train_std'])} | {percent(d['validation_mean'], d['validation_std'])} | "
            f"{percent(d['test_mean'], d['test_std'])} | {percent(d['macro_f1_mean'], d['macro_f1_std'])} | "
            f"{split_text} |"
        )
    if rooms:
        lines += [
            "",
            "Grouped, within the room: the same grouped folds and fits, each test instruction's answer chosen "
            f"among the objectives of the room it was given in ({', '.join(result['rooms'])}; those the "
            "training folds hold there), as the pipeline chooses among its domain's objectives.",
        ]
    if "environment_split_sizes" in result:
        train, test = result["environment_split_sizes"]
        lines += [
            "",
            f"Environment split: {train} samples from environments 1-8 for training, {test} from 9 and 10.",
        ]
    lines += [
        "",
        f"Most confused (true → predicted, count over seed 0's grouped test folds), {result['best']} and mlp:",
        "",
    ]
    for name in dict.fromkeys([result["best"], "mlp"]):
        cells = "; ".join(f"{t} → {p} ({n})" for t, p, n in result["confused"][name]) or "none"
        lines.append(f"- {name}: {cells}")
    scope = result["scope"]
    held, oos = scope["held_out"], scope["out_of_scope"]
    gate = scope["gate_false_refusals_by_seed"]
    lines += [
        "",
        f"Refusals (the pipeline's first stage: the mlp at threshold {scope['threshold']}, the scope gate with "
        f"{scope['cues']} cue words, least cue share {scope['min_cue_share']:.2f}): of the "
        f"{oos['requests']} out-of-scope requests of `tests/data/out_of_scope.txt`, "
        f"**{100 * oos['refused']:.0f} % refused** (the gate alone {100 * oos['refused_by_gate']:.0f} %, "
        f"the threshold alone {100 * oos['refused_by_threshold']:.0f} %). In-scope texts held out (grouped "
        f"folds, seed 0): **{100 * held['refused']:.1f} % refused** (the gate {100 * held['refused_by_gate']:.1f} %, "
        f"the threshold {100 * held['refused_by_threshold']:.1f} %); accuracy {100 * held['accuracy']:.1f} %, "
        f"{100 * held['accuracy_refusals_wrong']:.1f} % counting a refusal as wrong. The gate's false refusals "
        f"over {len(gate['values'])} fold seeds: {median_iqr(gate)} %.",
    ]
    fresh = scope.get("out_of_scope_fresh")
    if fresh:
        lines[-1] += (
            f" The second list (`tests/data/out_of_scope_fresh.txt`, {fresh['requests']} requests written after "
            f"the gate was final): **{100 * fresh['refused']:.0f} % refused**."
        )
    return lines


def write_docs(results: list[dict]) -> None:
    lines = ["<!-- table:start (bench/bench_intent.py writes this section) -->", ""]
    for result in results:
        lines += [*table(result), ""]
    lines.append("<!-- table:end -->")
    text = (
        DOCS.read_text(encoding="utf-8") if DOCS.is_file() else "<!-- table:start -->\n<!-- table:end -->\n"
    )
    head, _, rest = text.partition("<!-- table:start")
    _, _, tail = rest.partition("<!-- table:end -->")
    DOCS.write_text(head + "\n".join(lines) + tail, encoding="utf-8")
    write_section(summary(results), "intent")


def summary(results: list[dict]) -> str:
    """The intent section of docs/benchmarks.md."""
    lines = [
        "`nice -n 10 .venv/bin/python -m bench.bench_intent` (VEIL-500 from `--corpus`, `$HYBRID_VEIL500` or",
        "`../shared/data/veil500`) writes `bench/results/intent.json`, the tables of [intent.md](intent.md)",
        "and this section. Test accuracy in %, median [interquartile range] over 5 fold seeds of 5-fold",
        "cross-validation, folds grouped by text (no instruction in a training and a test fold) and not:",
        "",
        "| corpus | model | grouped | not grouped | paper |",
        "|---|---|---|---|---|",
    ]
    for result in results:
        for name in ("mlp", "perceptron", "tfidf", "keyword"):
            spread = result["test_by_seed"][name]
            value = PAPER.get(name) if result["corpus"] == "VEIL-500" else None
            lines.append(
                f"| {result['corpus']} | {name} | {median_iqr(spread['grouped'])} | "
                f"{median_iqr(spread['ungrouped'])} | {f'{value[0]:.2f}' if value else '–'} |"
            )
    lines.append("")
    veil = next((result for result in results if result["corpus"] == "VEIL-500"), None)
    if veil:
        mlp = veil["test_by_seed"]["mlp"]["ungrouped"]["median"]
        best = veil["test_by_seed"][veil["best"]]["grouped"]["median"]
        in_room = veil["test_by_seed"][veil["best"]].get("grouped_within_room")
        lines += [
            f"Targets on VEIL-500: the MLP at least {100 * TARGETS['mlp']:.1f} % on the paper's (ungrouped) folds: "
            f"{'met' if mlp >= TARGETS['mlp'] else 'not met'} ({100 * mlp:.1f} %); the stronger model at least "
            f"{100 * TARGETS['best_grouped']:.0f} % on grouped folds: "
            f"{'met' if best >= TARGETS['best_grouped'] else '**not met**'} ({veil['best']} {100 * best:.1f} %"
            + (
                f"; {100 * in_room['median']:.1f} % with each answer among the objectives of the instruction's room"
                if in_room
                else ""
            )
            + ").",
            "",
        ]
        if VARIANTS_RESULTS.is_file():  # the candidates measured for the stronger model
            variants = json.loads(VARIANTS_RESULTS.read_text(encoding="utf-8"))["variants"]
            top = max(variants, key=lambda name: variants[name]["grouped_within_room"]["median"])
            lines += [
                f"The stronger model's candidates (`--variants`, {len(variants)} measured, within the room): the best "
                f"{top} {median_iqr(variants[top]['grouped_within_room'])} %; "
                + (
                    "one reaches"
                    if variants[top]["grouped_within_room"]["median"] >= TARGETS["best_grouped"]
                    else "none reaches"
                )
                + f" {100 * TARGETS['best_grouped']:.0f} % ([intent.md](intent.md)).",
                "",
            ]
    for result in results:
        held, oos = result["scope"]["held_out"], result["scope"]["out_of_scope"]
        lines.append(
            f"- {result['corpus']}: out-of-scope requests refused {100 * oos['refused']:.0f} % (of "
            f"{oos['requests']}); in-scope texts held out refused {100 * held['refused']:.1f} % "
            f"(the scope gate {100 * held['refused_by_gate']:.1f} %, the threshold {100 * held['refused_by_threshold']:.1f} %)"
            + (
                f"; the second list refused {100 * result['scope']['out_of_scope_fresh']['refused']:.0f} %."
                if "out_of_scope_fresh" in result["scope"]
                else "."
            )
        )
    return "\n".join(lines)


VARIANTS_RESULTS = ROOT / "bench" / "results" / "intent-variants.json"


def _tfidf(**options):
    return lambda: TfidfCharacters(**options)


NESTED_CANDIDATES = {
    "characters 2-5, C 1 (tfidf)": _tfidf(),
    "C 0.5": _tfidf(C=0.5),
    "C 2": _tfidf(C=2.0),
    "characters 1-6": _tfidf(char_range=(1, 6)),
    "characters + words 1-2": _tfidf(word_range=(1, 2)),
}
"""The grid the nested choice picks from, inside each training fold."""

LATENT_CANDIDATES = {
    "none (tfidf)": _tfidf(),
    "50 dimensions at weight 0.5": _tfidf(latent=50, latent_weight=0.5),
    "50 at weight 1": _tfidf(latent=50, latent_weight=1.0),
    "100 at weight 0.5": _tfidf(latent=100, latent_weight=0.5),
    "100 at weight 1": _tfidf(latent=100, latent_weight=1.0),
}
"""The latent semantic features' grid, fixed before any was measured: the nested choice picks one
(or none) inside each training fold."""

CALIBRATED_LINEAR = {
    "characters 2-5 (tfidf)": _tfidf(),
    "characters + words 1-2": _tfidf(word_range=(1, 2)),
    "characters 1-6": _tfidf(char_range=(1, 6)),
}
CALIBRATED_WITH_MLP = {"characters 2-5 (tfidf)": _tfidf(), "the MLP": BagOfWordsNetwork}
"""The members the calibrated ensembles pool (each calibrated and weighted inside the training fold)."""

VARIANTS: dict[str, tuple[str, object]] = {
    "tfidf": ("the adopted model: TF-IDF of character 2-5-grams inside words, linear SVM, C 1", _tfidf()),
    "char 1-6": ("character 1-6-grams", _tfidf(char_range=(1, 6))),
    "char 3-6 across words": (
        "character 3-6-grams across word boundaries",
        _tfidf(char_range=(3, 6), analyzer="char"),
    ),
    "char + words 1-2": ("characters 2-5 and word 1-2-grams, one SVM", _tfidf(word_range=(1, 2))),
    "char + stems 1-2": (
        "characters 2-5 and our stems' 1-2-grams (-ing, -ed, -es, -s cut)",
        _tfidf(word_range=(1, 2), stems=True),
    ),
    "balanced classes": ("the SVM's class weights balanced", _tfidf(class_weight="balanced")),
    "logistic C 10": (
        "logistic regression on the characters (calibrated probabilities), C 10",
        _tfidf(classifier="logistic", C=10.0),
    ),
    "tfidf + mlp": (
        "the mean of the SVM's softmax and the paper's MLP's probabilities",
        lambda: AveragedModels([_tfidf(), BagOfWordsNetwork]),
    ),
    "nested choice": (
        "C, n-grams or words chosen inside each training fold by grouped 4-fold CV among "
        + ", ".join(NESTED_CANDIDATES),
        lambda: NestedChoice(NESTED_CANDIDATES, folds=4),
    ),
    "calibrated svms": (
        "a log-linear pool of three SVMs (" + ", ".join(CALIBRATED_LINEAR) + "), each member's temperature "
        "and the weights fitted on grouped 4-fold held-out log-loss inside each training fold",
        lambda: CalibratedEnsemble(CALIBRATED_LINEAR, folds=4),
    ),
    "calibrated svm + mlp": (
        "the same pool of the tfidf SVM and the paper's MLP, each calibrated inside the training fold",
        lambda: CalibratedEnsemble(CALIBRATED_WITH_MLP, folds=4),
    ),
    "latent semantic (nested)": (
        "the characters with latent semantic features beside them (the training texts' word TF-IDF by a "
        "truncated SVD, normalised, weighted), dimensions and weight chosen inside each training fold by "
        "grouped 4-fold CV among " + "; ".join(LATENT_CANDIDATES),
        lambda: NestedChoice(LATENT_CANDIDATES, folds=4),
    ),
}
"""Candidates for the stronger model: name -> (what it is, a factory), measured by --variants."""


def measure_variant(corpus: Corpus, factory, seeds: int) -> dict:
    """Grouped 5-fold test accuracy, free and within the room, for fold seeds 0..seeds-1; for a
    nested choice, which candidate each fold chose."""
    started, cpu = time.perf_counter(), time.process_time()
    free, room, made = [], [], []

    def tracked():  # keeps the models, to read which candidate a nested choice took
        made.append(factory())
        return made[-1]

    for seed in range(seeds):
        (s,) = cross_validate(corpus, {"variant": tracked}, folds=5, seed=seed)
        free.append(s.summary()["test_mean"])
        room.append(s.summary()["test_within_room_mean"])
    chosen: dict[str, int] = {}
    for model in made:
        if getattr(model, "chosen", None):
            chosen[model.chosen] = chosen.get(model.chosen, 0) + 1
    pooled = [model for model in made if isinstance(model, CalibratedEnsemble)]
    out = {
        "grouped": spread(free),
        "grouped_within_room": spread(room),
        "cpu_seconds": round(time.process_time() - cpu, 1),
        "wall_seconds": round(time.perf_counter() - started, 1),
    }
    if chosen:
        out["chosen"] = chosen
    if pooled:  # each member's weight and temperature, median over the training folds
        out["members"] = {
            name: {
                "weight": float(np.median([m.weights[k] for m in pooled])),
                "temperature": float(np.median([m.temperatures[k] for m in pooled])),
            }
            for k, name in enumerate(pooled[0].factories)
        }
    return out


def content_words(texts: list[str]) -> set[str]:
    """Words of at least two of ``texts`` that are no English function word (the scope gate's list)."""
    counts: dict[str, int] = {}
    for text in texts:
        for word in set(tokenize(text)):
            counts[word] = counts.get(word, 0) + 1
    return {word for word, n in counts.items() if n >= 2 and word not in FUNCTION_WORDS}


def measure_pairs(corpus: Corpus, seeds: int) -> list[dict]:
    """For every two objectives of one room: the tfidf model's grouped 5-fold test accuracy on
    their samples alone (median over fold seeds; 50 % is chance), and the share of each one's
    content words that the other's texts use too."""
    from dataclasses import replace

    rooms: dict[str, list[str]] = {}
    for sample in corpus.samples:
        if sample.objective not in rooms.setdefault(sample.room or "", []):
            rooms[sample.room or ""].append(sample.objective)
    out = []
    for room, objectives in sorted(rooms.items()):
        objectives = sorted(objectives)
        for i, a in enumerate(objectives):
            for b in objectives[i + 1 :]:
                pair = replace(corpus, samples=tuple(x for x in corpus.samples if x.objective in (a, b)))
                values = [
                    cross_validate(pair, {"tfidf": _tfidf()}, folds=5, seed=seed)[0].summary()["test_mean"]
                    for seed in range(seeds)
                ]
                words_a = content_words([x.text for x in pair.samples if x.objective == a])
                words_b = content_words([x.text for x in pair.samples if x.objective == b])
                out.append(
                    {
                        "room": room,
                        "objectives": [a, b],
                        "samples": len(pair.samples),
                        "accuracy": spread(values),
                        "shared_words": len(words_a & words_b),
                        "words": [len(words_a), len(words_b)],
                    }
                )
    return out


CURVE_FRACTIONS = (0.25, 0.5, 0.625, 0.75, 0.875, 1.0)
"""The shares of each training fold's texts the learning curve trains on; the line is fitted to
those of at least CURVE_FIT_FROM (the end nearest the whole fold: a curve flattens as it grows)."""
CURVE_FIT_FROM = 0.5
CURVE_DRAWS = 3
"""Seeded draws of each share below the whole fold, their answers averaged (one draw is noisy)."""


def measure_ceiling(corpus: Corpus, seeds: int) -> dict:
    """What bounds the adopted tfidf model on the grouped folds (fold seeds 0..seeds-1, the
    headline's folds, each answer within the room): the held-out texts' content words (no function
    word) that no training text holds, its accuracy on the texts with such a word and on the
    others; and its learning curve, trained on a seeded share of each training fold's texts (whole
    texts: a duplicated text stays together; :data:`CURVE_DRAWS` draws of each share) and tested
    on the same test fold, with the line through accuracy against log2 of the training samples
    (its upper part, :data:`CURVE_FIT_FROM`) and where that line reaches the 93 % target."""
    from hybrid.intent.evaluate import room_objectives
    from hybrid.intent.folds import grouped_folds
    from hybrid.intent.models import predict

    texts, objectives = corpus.texts, corpus.objectives
    rooms = [sample.room or "" for sample in corpus.samples]
    words = [set(tokenize(text)) - FUNCTION_WORDS for text in texts]
    every = set(range(len(texts)))
    per_seed = []
    for seed in range(seeds):
        held_out = new_words = right_new = right_known = 0
        unseen_shares = []
        curve = {f: [0, 0] for f in CURVE_FRACTIONS}  # fraction -> [right, training samples]
        for fold, test in enumerate(grouped_folds(objectives, texts, 5, seed)):
            train = sorted(every - set(test))
            groups: dict[str, list[int]] = {}
            for i in train:
                groups.setdefault(text_key(texts[i]), []).append(i)
            order = list(groups.values())
            for fraction in CURVE_FRACTIONS:
                for draw in range(1 if fraction == 1.0 else CURVE_DRAWS):
                    rng = np.random.default_rng([seed, fold, draw])
                    shuffled = [order[k] for k in rng.permutation(len(order))]
                    part = sorted(i for group in shuffled[: round(fraction * len(shuffled))] for i in group)
                    model = _tfidf()().fit(
                        [texts[i] for i in part], [objectives[i] for i in part], seed=seed + fold
                    )
                    in_room = room_objectives(corpus, part)
                    guesses = predict(model, [texts[i] for i in test], [in_room.get(rooms[i]) for i in test])
                    right = [guess == objectives[i] for i, guess in zip(test, guesses, strict=True)]
                    draws = 1 if fraction == 1.0 else CURVE_DRAWS
                    curve[fraction][0] += sum(right) / draws
                    curve[fraction][1] += len(part) / draws
                if fraction == 1.0:
                    full = right  # the whole training fold's answers: the headline's
            seen = set().union(*(words[i] for i in train))
            for i, is_right in zip(test, full, strict=True):
                unseen = words[i] - seen
                held_out += 1
                new_words += bool(unseen)
                right_new += bool(unseen) and is_right
                right_known += not unseen and is_right
                unseen_shares.append(len(unseen) / len(words[i]) if words[i] else 0.0)
        accuracies = [curve[f][0] / held_out for f in CURVE_FRACTIONS]
        sizes = [curve[f][1] / 5 for f in CURVE_FRACTIONS]  # training samples, mean over the folds
        fitted = [k for k, f in enumerate(CURVE_FRACTIONS) if f >= CURVE_FIT_FROM]
        slope, intercept = np.polyfit(np.log2([sizes[k] for k in fitted]), [accuracies[k] for k in fitted], 1)
        per_seed.append(
            {
                "some_unseen": new_words / held_out,
                "unseen_word_share": float(np.mean(unseen_shares)),
                "tfidf_with_new_words": right_new / new_words if new_words else 1.0,
                "tfidf_without_new_words": right_known / (held_out - new_words)
                if held_out > new_words
                else 1.0,
                "tfidf": accuracies[-1],
                "curve": accuracies,
                "training_samples": sizes,
                "points_per_doubling": float(slope),
                "samples_for_target": float(2 ** ((TARGETS["best_grouped"] - intercept) / slope))
                if slope > 0
                else float("inf"),
            }
        )
    out = {
        key: spread([s[key] for s in per_seed])
        for key in per_seed[0]
        if key not in ("curve", "training_samples")
    }
    out["curve"] = {
        f"{fraction:g}": {
            "training_samples": float(np.median([s["training_samples"][k] for s in per_seed])),
            "accuracy": spread([s["curve"][k] for s in per_seed]),
        }
        for k, fraction in enumerate(CURVE_FRACTIONS)
    }
    return out


def variants_table(data: dict) -> str:
    seeds = data.get("seeds", 5)
    lines = [
        f"VEIL-500, 5-fold cross-validation grouped by text, test accuracy in %: median [interquartile "
        f"range] over {seeds} fold seeds (the same folds as the table above), free and with each answer "
        "among the objectives of the instruction's room (the headline's column). Written by "
        "`nice -n 10 .venv/bin/python -m bench.bench_intent --variants`.",
        "",
        "| variant | what it is | grouped | **grouped, within the room** | CPU s |",
        "|---|---|---|---|---|",
    ]
    for name, result in data["variants"].items():
        what = VARIANTS[name][0] if name in VARIANTS else ""
        chosen = result.get("chosen")
        if chosen:
            what += (
                " (chosen in the "
                + str(sum(chosen.values()))
                + " training folds: "
                + ", ".join(f"{k} {v}" for k, v in sorted(chosen.items(), key=lambda kv: -kv[1]))
                + ")"
            )
        members = result.get("members")
        if members:
            what += (
                f" (median over the {5 * seeds} training folds: "
                + ", ".join(
                    f"{k} weight {m['weight']:.2f}, temperature {m['temperature']:.2f}"
                    for k, m in members.items()
                )
                + ")"
            )
        lines.append(
            f"| {name} | {what} | {median_iqr(result['grouped'])} | **{median_iqr(result['grouped_within_room'])}** "
            f"| {result['cpu_seconds']:.0f} |"
        )
    ceiling = data.get("ceiling")
    if ceiling:
        c = {key: median_iqr(value) for key, value in ceiling.items() if key != "curve"}
        points = ", ".join(
            f"{point['training_samples']:.0f} samples {median_iqr(point['accuracy'])}"
            for point in ceiling["curve"].values()
        )
        slope, needed = ceiling["points_per_doubling"], ceiling["samples_for_target"]
        lines += [
            "",
            "What bounds the tfidf model (`--only ceiling`; the same grouped folds, each answer within the "
            "room, medians [IQR] over the fold seeds, in %): a held-out text holds a content word (no "
            f"function word) that no training text has in {c['some_unseen']} of cases (of a text's content "
            f"words {c['unseen_word_share']} are new, on average); tfidf answers {c['tfidf_with_new_words']} "
            f"of those texts right and {c['tfidf_without_new_words']} of the others ({c['tfidf']} in all). "
            f"Its learning curve, trained on a share of each training fold's texts (whole texts, "
            f"{CURVE_DRAWS} seeded draws of each share): {points}; "
            f"{100 * slope['median']:.1f} points [{100 * slope['q1']:.1f}–{100 * slope['q3']:.1f}] a doubling "
            f"of the training samples (the line through the points from half the fold up), so it reaches 93 % "
            f"at about {needed['median']:,.0f} training samples [{needed['q1']:,.0f}–{needed['q3']:,.0f}], "
            f"{needed['median'] / ceiling['curve']['1']['training_samples']:.1f} times a training fold's "
            "(a line in log samples; learning curves flatten, so if anything more).",
        ]
    pairs = data.get("pairs")
    if pairs:
        lines += [
            "",
            "Can the text alone tell two objectives of one room apart? The tfidf model trained and tested on "
            "the two objectives' samples only (grouped 5-fold, median [IQR] over the fold seeds; 50 % is "
            "chance), and their content words (words of at least two of an objective's texts, no function "
            "word) that both use:",
            "",
            "| room | objectives | samples | accuracy, two-way | content words (each) | shared |",
            "|---|---|---|---|---|---|",
        ]
        for pair in sorted(pairs, key=lambda p: p["accuracy"]["median"]):
            a, b = pair["objectives"]
            lines.append(
                f"| {pair['room']} | {a} / {b} | {pair['samples']} | {median_iqr(pair['accuracy'])} | "
                f"{pair['words'][0]} / {pair['words'][1]} | {pair['shared_words']} |"
            )
    return "\n".join(lines)


def run_variants(corpus_path: str | None, seeds: int, only: list[str] | None) -> int:
    path = veil500_folder(corpus_path)
    if not ((Path(path) / "data.xml").is_file() or Path(path).is_file()):
        print(f"VEIL-500 not found at {path}: the variants are measured on it only", file=sys.stderr)
        return 3
    corpus = read_veil500(path)
    data = (
        json.loads(VARIANTS_RESULTS.read_text(encoding="utf-8"))
        if VARIANTS_RESULTS.is_file()
        else {"corpus": corpus.name, "seeds": seeds, "variants": {}}
    )
    if data.get("seeds") != seeds:
        print(
            f"{VARIANTS_RESULTS} holds {data.get('seeds')} seeds, not {seeds}: starting afresh",
            file=sys.stderr,
        )
        data = {"corpus": corpus.name, "seeds": seeds, "variants": {}}

    def save() -> None:  # merged with what another run (--only) wrote meanwhile
        if VARIANTS_RESULTS.is_file():
            there = json.loads(VARIANTS_RESULTS.read_text(encoding="utf-8"))
            if there.get("seeds") == seeds:
                data["variants"] = {**there["variants"], **data["variants"]}
                for part in ("pairs", "ceiling"):
                    if part in there:
                        data.setdefault(part, there[part])
        data["variants"] = {name: data["variants"][name] for name in VARIANTS if name in data["variants"]}
        VARIANTS_RESULTS.parent.mkdir(parents=True, exist_ok=True)
        VARIANTS_RESULTS.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        write_section(variants_table(data), "variants", path=DOCS)

    for name, (_, factory) in VARIANTS.items():
        if (only and name not in only) or name in data["variants"]:
            continue
        print(f"  variant {name} ...", file=sys.stderr, flush=True)
        data["variants"][name] = measure_variant(corpus, factory, seeds)
        result = data["variants"][name]
        print(
            f"  {name}: within the room {median_iqr(result['grouped_within_room'])}, "
            f"{result['cpu_seconds']:.0f} s CPU",
            file=sys.stderr,
            flush=True,
        )
        save()
    if (not only or "pairs" in only) and "pairs" not in data:
        print("  pairs ...", file=sys.stderr, flush=True)
        data["pairs"] = measure_pairs(corpus, seeds)
        save()
    if (not only or "ceiling" in only) and "ceiling" not in data:
        print("  ceiling ...", file=sys.stderr, flush=True)
        data["ceiling"] = measure_ceiling(corpus, seeds)
        save()
    save()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--corpus", help="VEIL-500's data.xml or folder")
    parser.add_argument("--seeds", type=int, default=5, help="fold seeds for the seed column (default 5)")
    parser.add_argument(
        "--docs-only", action="store_true", help="rewrite docs/intent.md from the results file"
    )
    parser.add_argument(
        "--scope-only", action="store_true", help="measure only the refusals again (into the results file)"
    )
    parser.add_argument(
        "--variants",
        action="store_true",
        help="measure the stronger model's candidates (VARIANTS) and the pairs",
    )
    parser.add_argument("--only", help="with --variants: these variants only (comma-separated; 'pairs' too)")
    args = parser.parse_args()
    if args.variants:
        return run_variants(args.corpus, args.seeds, args.only.split(",") if args.only else None)
    if args.docs_only:
        if VARIANTS_RESULTS.is_file():
            write_section(
                variants_table(json.loads(VARIANTS_RESULTS.read_text(encoding="utf-8"))),
                "variants",
                path=DOCS,
            )
        write_docs(json.loads(RESULTS.read_text(encoding="utf-8"))["results"])
        return 0
    if args.scope_only:  # measure the refusals again into the results file
        data = json.loads(RESULTS.read_text(encoding="utf-8"))
        for result in data["results"]:
            corpus = (
                builtin_corpus()
                if result["corpus"] != "VEIL-500"
                else read_veil500(veil500_folder(args.corpus))
            )
            result["scope"] = scope(corpus, args.seeds)
        RESULTS.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        write_docs(data["results"])
        return 0
    IMAGES.mkdir(parents=True, exist_ok=True)
    path = veil500_folder(args.corpus)
    results = []
    if (Path(path) / "data.xml").is_file() or Path(path).is_file():
        results.append(measure(read_veil500(path), "veil500", args.seeds))
    else:
        print(f"VEIL-500 not found at {path}: measuring the built-in corpus only", file=sys.stderr)
    results.append(measure(builtin_corpus(), "kitchen", args.seeds))
    veil = results[0] if results[0]["corpus"] == "VEIL-500" else None
    kitchen = results[-1]
    checks = {
        "out_of_scope_refused_at_least_95": kitchen["scope"]["out_of_scope"]["refused"]
        >= TARGETS["out_of_scope_refused"]
    }
    if veil:
        checks |= {
            "mlp_ungrouped_at_least_89.6": veil["test_by_seed"]["mlp"]["ungrouped"]["median"]
            >= TARGETS["mlp"],
            "best_grouped_at_least_93": veil["test_by_seed"][veil["best"]]["grouped"]["median"]
            >= TARGETS["best_grouped"],
            "best_grouped_within_room_at_least_93": max(
                spread["grouped_within_room"]["median"] for spread in veil["test_by_seed"].values()
            )
            >= TARGETS["best_grouped"],
        }
    data = {
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
        "targets": TARGETS,
        "paper": PAPER,
        "checks": checks,
        "results": results,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    write_docs(results)
    print(json.dumps(checks))
    return 0


if __name__ == "__main__":
    sys.exit(main())
