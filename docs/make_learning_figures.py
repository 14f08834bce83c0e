"""Figures for docs/learning.md: learning curves and Q estimates against exact values.

Trains the default configuration (the paper's best) on boil-water-paper for a few seeds, to a
fixed cap (no stop rule, so the curves have equal length), keeps the run folders in a temporary
directory, and draws:

* docs/img/learning-curves.png: training and test return per episode (moving average of 10, with a
  band of one standard error over seeds), the paper's Fig. 6 and 7;
* docs/img/q-estimates.png: the network's value of each state along the optimal reference plan
  (S0..S7) at the end of training, beside the exact optimal values (the paper's Fig. 8).

    .venv/bin/python docs/make_learning_figures.py [--seeds 3] [--iterations 20000]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hybrid.domains import resolve  # noqa: E402
from hybrid.learn import TrainConfig, train  # noqa: E402
from hybrid.learn.runs import read_metrics  # noqa: E402
from hybrid.model import load_task  # noqa: E402


def moving_average(values: list[float], window: int = 10) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if len(values) < window:
        return values
    return np.convolve(values, np.ones(window) / window, mode="valid")


def band(ax, series: list[np.ndarray], label: str, color: str) -> None:
    length = min(len(s) for s in series)
    stacked = np.stack([s[:length] for s in series])
    mean = stacked.mean(axis=0)
    error = stacked.std(axis=0, ddof=1) / np.sqrt(len(series)) if len(series) > 1 else np.zeros(length)
    x = np.arange(length)
    ax.plot(x, mean, color=color, label=label)
    ax.fill_between(x, mean - error, mean + error, color=color, alpha=0.25)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=20_000)
    parser.add_argument("--problem", default="boil-water-paper")
    args = parser.parse_args()
    task = load_task(*resolve("kitchen", args.problem))
    folders = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.seeds):
            folder = Path(tmp) / f"seed{seed}"
            train(task, TrainConfig(seed=seed, iterations=args.iterations, stop="none"), out=folder)
            folders.append((json.loads((folder / "config.json").read_text()), read_metrics(folder)))
    img = ROOT / "docs" / "img"
    img.mkdir(parents=True, exist_ok=True)

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    band(axes[0], [moving_average([m["return"] for m in ms if m["kind"] == "train"]) for _, ms in folders],
         "training episodes", "tab:blue")
    axes[0].set(title="Training return per episode (moving average 10)", xlabel="episode", ylabel="return")
    band(axes[1], [moving_average([m["return"] for m in ms if m["kind"] == "test"], 5) for _, ms in folders],
         "test episodes", "tab:green")
    axes[1].set(title="Greedy test return (moving average 5)", xlabel="test episode (every 5th)", ylabel="return")
    fig.suptitle(f"kitchen/{args.problem}, default configuration, {args.seeds} seeds (band: standard error)")
    fig.tight_layout()
    fig.savefig(img / "learning-curves.png", dpi=110)

    fig, ax = plt.subplots(figsize=(6, 3.6))
    exact = folders[0][0]["exact_values"]
    finals = [np.array([m for m in ms if m["kind"] == "test" and "values" in m][-1]["values"]["local"])
              for _, ms in folders]
    globals_ = [np.array([m for m in ms if m["kind"] == "test" and "values" in m][-1]["values"]["global"])
                for _, ms in folders]
    x = np.arange(len(exact))
    ax.plot(x, exact, "k-o", label="exact optimal value")
    band(ax, finals, "network: max Q of the action group", "tab:blue")
    band(ax, globals_, "network: max Q over all groups", "tab:orange")
    ax.set_xticks(x, [f"S{i}" for i in x])
    ax.set(title="Values along the optimal plan at the end of training", ylabel="value", xlabel="state")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(img / "q-estimates.png", dpi=110)
    print("wrote", img / "learning-curves.png", "and", img / "q-estimates.png")


if __name__ == "__main__":
    main()
