"""The intention commands: ``hybrid intent cv`` and ``hybrid intent train``.

cli.py calls :func:`add_commands` with its ``add(name, func, help)``; torch, scikit-learn and
matplotlib are imported inside the commands only, so ``import hybrid.cli`` stays light.

- ``cv``: k-fold cross-validation (fixed seed) of every model in ``INTENT_MODELS``, the folds
  grouped by text (the headline: no instruction in a training and a test fold) and, beside it,
  not grouped (as the paper's Table 2 likely was): train / validation / test accuracy as mean and
  standard deviation with macro-F1, the median and interquartile range over ``--seeds`` fold
  seeds; VEIL-500's own environment split (train 1-8, test 9 and 10); the best model's confusion
  matrix as a PNG when ``--figure`` names one (the paper's Fig. 4). ``--json`` gives fractions.
- ``train``: checks that ``--out`` can be written, then fits one network classifier and the scope
  gate (:mod:`hybrid.intent.scope`) on a whole corpus and saves them (weights-only state dict and
  a JSON file with vocabulary, labels and the gate), by default where :func:`hybrid.intent.models.default_classifier_path`
  says, which is where the pipeline looks.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from hybrid.errors import InputFileError, Location, UsageError
from hybrid.text import count

if TYPE_CHECKING:
    from hybrid.intent.corpora import Corpus


def _corpus(args) -> Corpus:
    from hybrid.intent.corpora import load_corpus

    corpus = load_corpus(args.corpus)
    if corpus.notice:
        print(f"hybrid: {corpus.notice}", file=sys.stderr)
    return corpus


def _models(text: str | None) -> dict:
    from hybrid.registry import INTENT_MODELS, intent_models

    if not text:
        return dict(INTENT_MODELS)
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise UsageError(f"unknown model {text!r}", hint=f"choose from {', '.join(INTENT_MODELS)}")
    return intent_models(names)


def _percent(mean: float | None, std: float | None) -> str:
    return "      -      " if mean is None else f"{100 * mean:5.1f} ± {100 * (std or 0):4.1f}"


PAPER_TEST = {"mlp": 0.8957, "perceptron": 0.8574}
"""The paper's 5-fold test accuracies on VEIL-500 (Table 2), likely with its duplicates across folds."""


def _median_iqr(values: list[float]) -> dict:
    import numpy as np

    low, median, high = np.percentile(values, [25, 50, 75]) if values else (math.nan,) * 3
    return {"median": float(median), "q1": float(low), "q3": float(high), "values": list(values)}


def cmd_intent_cv(args) -> int:
    from hybrid.intent.evaluate import cross_validate, environment_split, plot_confusion
    from hybrid.intent.folds import text_key

    corpus = _corpus(args)
    models = _models(args.models)
    if args.folds < 2 or args.folds > min(corpus.counts.values()):
        raise UsageError(
            f"--folds {args.folds}: need 2 to {min(corpus.counts.values())} (the smallest objective's samples)"
        )
    distinct = len({text_key(text) for text in corpus.texts})
    if args.folds > distinct:
        raise UsageError(f"--folds {args.folds}: the corpus has only {distinct} distinct texts")
    if args.seeds < 1:
        raise UsageError(f"--seeds must be at least 1, got {args.seeds}")
    figure = Path(args.figure) if args.figure else None
    started = time.perf_counter()
    grouped, ungrouped, by_seed = [], [], {}
    for name, factory in models.items():
        if not args.json:
            print(f"  cross-validating {name} ...", file=sys.stderr, flush=True)
        runs = {"grouped": [], "ungrouped": [], "grouped_within_room": []}
        for seed in range(args.seed, args.seed + args.seeds):
            for kind, out in (("grouped", grouped), ("ungrouped", ungrouped)):
                (scores,) = cross_validate(
                    corpus, {name: factory}, folds=args.folds, seed=seed, grouped=kind == "grouped"
                )
                if seed == args.seed:
                    out.append(scores)
                runs[kind].append(scores.summary()["test_mean"])
                if kind == "grouped":  # the same fits, each answer among its room's objectives
                    runs["grouped_within_room"].append(scores.summary()["test_within_room_mean"])
        by_seed[name] = {kind: _median_iqr(values) for kind, values in runs.items()}
    has_split = all(sample.environment is not None for sample in corpus.samples)
    split = environment_split(corpus, models, seed=args.seed) if has_split else []
    best = max(grouped, key=lambda s: by_seed[s.model]["grouped"]["median"])
    if figure is not None:
        figure.parent.mkdir(parents=True, exist_ok=True)
        plot_confusion(
            best,
            str(figure),
            f"{corpus.name}, {best.model}: {args.folds} test folds summed (grouped by text)",
        )
    data = {
        "corpus": corpus.name,
        "samples": len(corpus.samples),
        "distinct_texts": distinct,
        "objectives": list(corpus.labels),
        "folds": args.folds,
        "seed": args.seed,
        "seeds": args.seeds,
        "grouping": "by text",
        "unit": "fraction",
        "models": {s.model: s.summary() for s in grouped},
        "ungrouped": {s.model: s.summary() for s in ungrouped},
        "test_over_seeds": by_seed,
        "paper": PAPER_TEST if corpus.name == "VEIL-500" else None,
        "best": best.model,
        "confused": [list(cell) for cell in best.confused_pairs()],
        "environment_split": {s.model: s.summary() for s in split} if split else None,
        "figure": str(figure) if figure else None,
        "seconds": round(time.perf_counter() - started, 1),
    }
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    print(
        f"{corpus.name}: {len(corpus.samples)} samples ({distinct} distinct texts), {len(corpus.labels)} objectives"
    )
    print(
        f"{args.folds}-fold cross-validation grouped by text (no text in a training and a test fold), "
        f"seed {args.seed}; accuracy in % (mean ± std over folds)"
    )
    seeds_header = f"{'grouped, ' + str(args.seeds) + ' seeds':>22}" if args.seeds > 1 else ""
    rooms = sorted({sample.room for sample in corpus.samples if sample.room})
    room_header = f"{'within the room':>16}" if rooms else ""
    print(
        f"  {'model':<11} {'train':>13} {'validation':>13} {'test':>13} {'macro-F1':>13} "
        f"{'ungrouped test':>14}{room_header}{seeds_header}"
    )
    ungrouped_by_name = {s.model: s.summary() for s in ungrouped}
    for s in grouped:
        d = s.summary()
        u = ungrouped_by_name[s.model]
        line = (
            f"  {s.model:<11} {_percent(d['train_mean'], d['train_std'])} "
            f"{_percent(d['validation_mean'], d['validation_std'])} {_percent(d['test_mean'], d['test_std'])} "
            f"{_percent(d['macro_f1_mean'], d['macro_f1_std'])} {_percent(u['test_mean'], u['test_std']):>14}"
        )
        if rooms:
            line += f" {_percent(d['test_within_room_mean'], d['test_within_room_std']):>15}"
        if args.seeds > 1:
            g = by_seed[s.model]["grouped"]
            line += f"   {100 * g['median']:5.1f} [{100 * g['q1']:.1f}-{100 * g['q3']:.1f}]"
        print(line)
    if rooms:
        print(
            f"  (within the room: grouped test, each answer among the objectives of the instruction's room: "
            f"{', '.join(rooms)})"
        )
    if args.seeds > 1:
        print(f"  (last column: median [interquartile range] of the test mean over seeds {args.seed}..)")
    if data["paper"]:
        paper = ", ".join(f"{name} {100 * value:.2f} %" for name, value in PAPER_TEST.items())
        print(f"the paper's test accuracy (folds not grouped): {paper}")
    if split:
        train, test = corpus.environment_split()
        print(f"environment split: train on environments 1-8 ({len(train)}), test on 9 and 10 ({len(test)})")
        for s in split:
            d = s.summary()
            print(
                f"  {s.model:<11} test {100 * d['test_mean']:5.1f} %   macro-F1 {100 * d['macro_f1_mean']:5.1f} %"
            )
    print(f"most confused by {best.model} (true -> predicted: count, grouped folds):")
    for true, guess, times in best.confused_pairs():
        print(f"  {true} -> {guess}: {times}")
    if not best.confused_pairs():
        print("  none")
    if figure:
        print(f"confusion matrix of {best.model}: {figure}")
    return 0


def cmd_intent_train(args) -> int:
    from hybrid.intent.evaluate import accuracy
    from hybrid.intent.models import BagOfWordsNetwork, default_classifier_path, predict
    from hybrid.intent.scope import ScopeGate
    from hybrid.registry import INTENT_MODELS

    corpus = _corpus(args)
    if args.model not in ("mlp", "perceptron"):
        raise UsageError(f"--model {args.model}: only the networks (mlp, perceptron) can be saved")
    out = Path(args.out) if args.out else default_classifier_path(corpus.name, args.model)
    if out is None:
        raise UsageError(
            "caching is off ($HYBRID_CACHE_DIR), so there is no default place", hint="give --out FILE.pt"
        )
    check_writable(out)
    started = time.perf_counter()
    model = INTENT_MODELS[args.model]().fit(corpus.texts, corpus.objectives, seed=args.seed)
    gate = ScopeGate().fit(corpus.texts, corpus.objectives, seed=args.seed)
    if not isinstance(model, BagOfWordsNetwork):  # the registry's networks all are
        raise UsageError(f"--model {args.model} cannot be saved")
    train_accuracy = accuracy(corpus.objectives, predict(model, corpus.texts))
    extra = {
        "corpus": corpus.name,
        "model": args.model,
        "seed": args.seed,
        "samples": len(corpus.samples),
        "train_accuracy": train_accuracy,
        "history": model.history,
    }
    weights, meta = model.save(out, {**extra, "scope": gate.to_dict()})
    data = {
        **extra,
        "weights": str(weights),
        "meta": str(meta),
        "seconds": round(time.perf_counter() - started, 2),
    }
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(
            f"trained {args.model} on {corpus.name} ({len(corpus.samples)} samples, {len(corpus.labels)} objectives, "
            f"{len(model.vocabulary)} words) in {data['seconds']} s; training accuracy {100 * train_accuracy:.1f} %"
        )
        print(f"saved: {weights} (weights) and {meta} (vocabulary, labels)")
    return 0


def check_writable(out: Path) -> None:
    """Refuse, before any training, a classifier path that cannot be written (exit code 3): its
    folder is created when missing, and a file is opened there and removed again."""
    import tempfile

    if out.is_dir():
        raise InputFileError(
            f"cannot write the classifier to {out}: it is a folder",
            location=Location(str(out)),
            hint="give a file name, e.g. --out classifier.pt",
        )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out.parent, prefix=".hybrid-write-check-"):
            pass
        for path in (out, out.with_suffix(".json"), out.with_suffix(".npz")):
            if path.exists() and not os.access(path, os.W_OK):
                raise PermissionError(f"{path} is read-only")
    except OSError as error:
        raise InputFileError(
            f"cannot write the classifier to {out}: {error.strerror or error}",
            location=Location(str(out)),
            hint="name a folder you can write to (--out)",
        ) from None


def cmd_run(args) -> int:
    from hybrid.pipeline import LOW_CONFIDENCE, agent_config, run_pipeline

    config = None
    if args.iterations is not None:
        if args.iterations < 1:
            raise UsageError(f"--iterations must be at least 1, got {args.iterations}")
        config = agent_config(iterations=args.iterations)
    if not 0.0 <= args.threshold <= 1.0:
        raise UsageError(f"--threshold must be between 0 and 1, got {args.threshold}")

    def notify(message: str) -> None:
        print(f"hybrid: {message}", file=sys.stderr, flush=True)

    result = run_pipeline(
        args.instruction,
        domain=args.domain,
        config=config,
        classifier=args.classifier,
        threshold=args.threshold,
        progress=not args.json and sys.stderr.isatty(),
        notify=notify,
        general=args.general,
        room=args.room,
    )
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0 if result.understood else LOW_CONFIDENCE
    return print_story(result, args.instruction)


def print_story(result, instruction: str) -> int:
    """The pipeline's answer as a short story; returns the exit code."""
    from hybrid.pipeline import LOW_CONFIDENCE

    closest = ", ".join(f"{name} ({score:.0%})" for name, score in result.closest)
    others = ", ".join(f"{name} {score:.0%}" for name, score in result.closest[1:])
    if not result.understood:
        if not result.known_words:
            why = "no word of it is one the classifier knows"
        elif not result.in_scope:
            why = f"it is not about any of {result.domain}'s objectives: {result.scope_reason}"
        else:
            why = "no objective is likely enough"
        print(f"I could not tell what {instruction!r} asks for: {why}.")
        print(f"The closest objectives: {closest}.")
        from hybrid.pipeline import domain_labels

        foreign = [name for name, _ in result.closest[:1] if not domain_labels(result.domain, [name])]
        if foreign:  # the classifier's best reading names no objective here: another domain's classifier
            print(
                f"({foreign[0]}, the classifier's best reading, is no objective of {result.domain}: a classifier "
                f"trained on this domain's instructions reads it better; --classifier FILE, `hybrid intent train`.)"
            )
        return LOW_CONFIDENCE
    print(f"{instruction!r}: that is {result.objective} ({result.confidence:.0%} sure; next: {others}).")
    print(f"Goal ({result.domain}, problem {result.problem}): {' '.join(result.goal)}")
    agent = result.agent
    if agent.get("kind") == "general":
        when = "before" if agent.get("cached") else f"now, in {agent.get('cpu_s')} s of CPU"
        print(f"The domain's general agent answers, no training for this goal (trained {when}: "
              f"{agent.get('steps', 0):,} steps on {agent.get('labelled_states', 0):,} labelled states).")  # fmt: skip
    elif agent.get("cached"):
        print(f"An agent trained for it before answers ({agent['iterations']:,} training iterations).")
    else:
        print(
            f"An agent trained for it now: {agent['iterations']:,} iterations in {agent['training_seconds']} s "
            f"(stopped: {agent['stopped']})."
        )
    verdict = result.verdict or {}
    if result.source == "learned":
        quality = (
            "an optimal plan"
            if verdict.get("optimal")
            else f"a plan (the optimum has {count(result.optimal_length, 'step')})"
        )
        print(f"Its plan reaches the goal in {count(len(result.plan), 'step')}: {quality}.")
    else:
        failure = verdict.get("first_failure")
        where = f": step {failure['step']} {failure['action']} does not apply" if failure else ""
        print(
            f"Its plan cannot be used: {result.fallback}{where} ({count(len(result.learned_plan), 'step')} tried). "
            f"Here is the planner's optimal plan instead ({count(len(result.plan), 'step')}):"
        )
    if agent.get("policy_check"):  # beside the plan: the policy from the other states too
        from hybrid.cli.learn import policy_share_text

        print(f"Its policy: {policy_share_text(agent['policy_check'])}.")
    for step, name in enumerate(result.plan, 1):
        print(f"  {step:3d} {name}")
    print(f"(answered in {result.seconds['total']:.2f} s of wall time)")
    return 0


def add_commands(add, task_arguments) -> None:
    """Add ``intent cv``, ``intent train`` and ``run`` through the parser's ``add(name, func, help)`` (:mod:`hybrid.cli`)."""
    del task_arguments  # the intent commands take no task

    def show_help(args) -> int:
        parser.print_help()
        return 2

    parser = add(
        "intent", show_help, "intention detection: instructions -> objectives (VEIL-500 or built-in)"
    )
    sub = parser.add_subparsers(dest="intent_command", required=True, parser_class=type(parser))

    def sub_command(name: str, func, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
        p.add_argument(
            "--corpus",
            help="VEIL-500's data.xml or its folder (default: $HYBRID_VEIL500, else hybrid's built-in kitchen corpus)",
        )
        p.add_argument("--seed", type=int, default=0, help="the folds' and the models' seed (default 0)")
        p.set_defaults(func=func)
        return p

    p = sub_command("cv", cmd_intent_cv, "cross-validate the classifiers (the paper's Table 2 and Fig. 4)")
    p.add_argument("--folds", type=int, default=5, help="default 5")
    p.add_argument(
        "--models", help="comma-separated names (default: all: mlp, perceptron, keyword, majority, tfidf)"
    )
    p.add_argument(
        "--seeds", type=int, default=1, help="fold seeds from --seed on: median and IQR over them (default 1)"
    )
    p.add_argument(
        "--figure", help="draw the best model's confusion matrix into this PNG (default: no figure)"
    )
    p.add_argument("--no-figure", action="store_true", help=argparse.SUPPRESS)  # the default now

    p = sub_command(
        "train", cmd_intent_train, "train a classifier on a whole corpus and save it for the pipeline"
    )
    p.add_argument("--model", default="mlp", choices=["mlp", "perceptron"], help="default: mlp (the paper's)")
    p.add_argument("--out", help="the weights file (a .json with vocabulary and labels goes beside it)")

    p = add(
        "run",
        cmd_run,
        "an instruction in words -> objective -> trained agent -> plan, checked against the optimum",
    )
    p.add_argument("instruction", help='what to do, e.g. "fill the kettle and boil the water"')
    p.add_argument(
        "--domain",
        default="kitchen",
        help="the domain whose objectives the instruction names (default kitchen)",
    )
    p.add_argument(
        "--classifier", help="a classifier from `hybrid intent train --out` (default: the built-in one)"
    )
    p.add_argument("--threshold", type=float, default=0.5, help="least confidence to act on (default 0.5)")
    p.add_argument(
        "--iterations",
        type=int,
        help="training cap for a new agent (default: hybrid train's, the hybrid preset's)",
    )
    p.add_argument(
        "--general",
        nargs="?",
        const=True,
        default=False,
        metavar="RUNDIR",
        help="answer with the domain's general agent (one relational agent for all its objectives, "
        "trained once and cached), or with the room agent in RUNDIR; no training per objective",
    )
    p.add_argument(
        "--room",
        help="set the objective's goal on this problem of the domain (a name or a file): a room the "
        "agent never saw",
    )
