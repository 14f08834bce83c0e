"""Benchmark intention detection: the paper's Table 2 and Fig. 4 on VEIL-500, and the built-in corpus.

    .venv/bin/python bench/bench_intent.py [--corpus PATH] [--seeds N]

VEIL-500 is read from --corpus, else $HYBRID_VEIL500, else ../shared/data/veil500 beside the
project; without it only the built-in kitchen corpus is measured. For each corpus: stratified
5-fold cross-validation with seed 0 of every model (train / validation / test accuracy, macro-F1,
the confusion matrix summed over the test folds), VEIL-500's environment split (train 1-8, test
9 and 10), and the 5-fold test accuracy of the networks and the TF-IDF model for seeds 0..N-1 (how
much the fold draw moves the numbers). Writes bench/results/intent.json (aggregate numbers only:
no corpus text), docs/img/intent-confusion-*.png and the table section of docs/intent.md
(--docs-only: only that section, from the results file).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_foundation import veil500_folder  # noqa: E402

from hybrid.intent.corpora import Corpus, builtin_corpus, read_veil500  # noqa: E402
from hybrid.intent.evaluate import cross_validate, environment_split, plot_confusion  # noqa: E402
from hybrid.registry import INTENT_MODELS, intent_models  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "intent.json"
DOCS = ROOT / "docs" / "intent.md"
IMAGES = ROOT / "docs" / "img"
TARGETS = {"mlp": 0.896, "perceptron_paper": 0.8574, "best": 0.93}
PAPER = {"mlp": (89.57, 4.27), "perceptron": (85.74, None)}
SEEDED = ["mlp", "perceptron", "tfidf"]


def measure(corpus: Corpus, slug: str, seeds: int) -> dict:
    print(f"{corpus.name}: {len(corpus.samples)} samples", file=sys.stderr, flush=True)
    scores = []
    for name in INTENT_MODELS:
        started = time.perf_counter()
        scores.extend(cross_validate(corpus, intent_models([name]), folds=5, seed=0))
        print(f"  {name}: {time.perf_counter() - started:.1f} s", file=sys.stderr, flush=True)
    models = {s.model: s.summary() for s in scores}
    best = max(scores, key=lambda s: models[s.model]["test_mean"])
    figures = {}
    for s in {best.model: best, "mlp": next(x for x in scores if x.model == "mlp")}.values():
        path = IMAGES / f"intent-confusion-{slug}-{s.model}.png"
        plot_confusion(s, str(path), f"{corpus.name}, {s.model}: 5 test folds summed")
        figures[s.model] = str(path.relative_to(ROOT))
    out = {
        "corpus": corpus.name,
        "samples": len(corpus.samples),
        "objectives": list(corpus.labels),
        "counts": corpus.counts,
        "unit": "fraction",
        "models": models,
        "best": best.model,
        "confused": {
            s.model: [list(cell) for cell in s.confused_pairs(6)] for s in scores if s.model != "majority"
        },
        "figures": figures,
    }
    if all(sample.environment is not None for sample in corpus.samples):
        split = environment_split(corpus, INTENT_MODELS, seed=0)
        out["environment_split"] = {s.model: s.summary() for s in split}
        out["environment_split_sizes"] = [len(part) for part in corpus.environment_split()]
    by_seed: dict[str, list[float]] = {}
    for name in SEEDED:
        by_seed[name] = [models[name]["test_mean"]]
        for seed in range(1, seeds):
            (s,) = cross_validate(corpus, intent_models([name]), folds=5, seed=seed)
            by_seed[name].append(s.summary()["test_mean"])
        print(
            f"  {name} over {seeds} seeds: {np.round(by_seed[name], 4).tolist()}", file=sys.stderr, flush=True
        )
    out["test_mean_by_seed"] = by_seed
    return out


def percent(mean: float | None, std: float | None) -> str:
    return "–" if mean is None else f"{100 * mean:.1f} ± {100 * (std or 0):.1f}"


def table(result: dict) -> list[str]:
    lines = [
        f"**{result['corpus']}** ({result['samples']} samples, {len(result['objectives'])} objectives), "
        "stratified 5-fold cross-validation, seed 0; accuracy in % (mean ± standard deviation over the folds):",
        "",
        "| model | train | validation | test | macro-F1 | environment split test (macro-F1) | test, mean over seeds (min–max) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, d in result["models"].items():
        split = result.get("environment_split", {}).get(name)
        split_text = f"{100 * split['test_mean']:.1f} ({100 * split['macro_f1_mean']:.1f})" if split else "–"
        seeds = result["test_mean_by_seed"].get(name)
        seed_text = (
            f"{100 * np.mean(seeds):.1f} ({100 * min(seeds):.1f}–{100 * max(seeds):.1f}, {len(seeds)} seeds)"
            if seeds
            else "–"
        )
        lines.append(
            f"| {name} | {percent(d['train_mean'], d['train_std'])} | "
            f"{percent(d['validation_mean'], d['validation_std'])} | {percent(d['test_mean'], d['test_std'])} | "
            f"{percent(d['macro_f1_mean'], d['macro_f1_std'])} | {split_text} | {seed_text} |"
        )
    if "environment_split_sizes" in result:
        train, test = result["environment_split_sizes"]
        lines += [
            "",
            f"Environment split: {train} samples from environments 1-8 for training, {test} from 9 and 10.",
        ]
    lines += [
        "",
        f"Most confused (true → predicted, count over the test folds), {result['best']} and mlp:",
        "",
    ]
    for name in dict.fromkeys([result["best"], "mlp"]):
        cells = "; ".join(f"{t} → {p} ({n})" for t, p, n in result["confused"][name]) or "none"
        lines.append(f"- {name}: {cells}")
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--corpus", help="VEIL-500's data.xml or folder")
    parser.add_argument("--seeds", type=int, default=5, help="fold seeds for the seed column (default 5)")
    parser.add_argument(
        "--docs-only", action="store_true", help="rewrite docs/intent.md from the results file"
    )
    args = parser.parse_args()
    if args.docs_only:
        write_docs(json.loads(RESULTS.read_text(encoding="utf-8"))["results"])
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
    checks = {}
    if veil:
        best = veil["models"][veil["best"]]["test_mean"]
        checks = {
            "mlp_at_least_89.6": veil["models"]["mlp"]["test_mean"] >= TARGETS["mlp"],
            "best_at_least_93": best >= TARGETS["best"],
            "best_at_least_93_on_every_seed": min(veil["test_mean_by_seed"][veil["best"]]) >= TARGETS["best"],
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
