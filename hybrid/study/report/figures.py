"""The report's figures (matplotlib, Agg): the paper's Figs. 5, 6, 7, 8 and 10 from our runs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

FIGURE_EPISODES = 300  # Fig. 6: the paper's first 300 episodes


FIGURE_TESTS = 60  # Fig. 7: the first 60 test episodes (300 episodes / 5)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure5(frame, factors: list[str], cap: int, path: Path, success: str = "optimal") -> bool:
    panels = [f for f in ("reward", "estimate", "memory", "source") if f in factors] or factors[:4]
    if not panels:
        return False
    plt = _plt()
    columns = min(2, len(panels))
    rows_ = math.ceil(len(panels) / columns)
    fig, grid = plt.subplots(rows_, columns, figsize=(5.2 * columns, 3.6 * rows_), squeeze=False)
    axes = [list(grid.flat)]
    sizes = {"drl1": 20, "drl2": 45, "drl3": 80, "drl4": 125}
    for ax, factor in zip(axes[0], panels, strict=False):
        for level, group in frame.groupby(factor):
            points = group.groupby(["label", "task"]).agg(
                success=("success", "mean"), speed=("speed", "median")
            )
            nets = group.groupby(["label", "task"])["net"].first() if "net" in group else None
            x = points["speed"].fillna(cap).to_numpy()
            s = [sizes.get(n, 40) for n in nets] if nets is not None else 40
            ax.scatter(x, points["success"], s=s, alpha=0.55, label=level)
        ax.set_xscale("log")
        ax.set_xlabel(f"median iteration of the first {success} test episode")
        ax.set_title(f"({'abcd'[panels.index(factor)]}) by {factor}")
        ax.legend(fontsize=8)
    for ax in axes[0]:
        ax.set_ylabel("success rate over trials")
    fig.suptitle(
        "Fig. 5: each dot a configuration on a task (size: hidden layers; never: at the cap)", fontsize=9
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _moving_average(values: np.ndarray, window: int = 10) -> np.ndarray:
    if len(values) < window:
        return np.cumsum(values) / np.arange(1, len(values) + 1)
    cumulative = np.cumsum(np.insert(values, 0, 0.0))
    head = cumulative[1:window] / np.arange(1, window)
    return np.concatenate([head, (cumulative[window:] - cumulative[:-window]) / window])


def _methods(rows: list[dict]) -> dict[str, list[dict]]:
    """The paper's figure methods: reward x memory (global estimate only, as in the paper, where run)."""
    chosen = [r for r in rows if r["factors"].get("estimate", "global") == "global"] or rows
    out: dict[str, list[dict]] = {}
    for row in chosen:
        name = "+".join(str(row["factors"].get(k, row["config"][k])).upper() for k in ("reward", "memory"))
        out.setdefault(name, []).append(row)
    return dict(sorted(out.items()))


def curve_figure(rows, tasks, kind: str, length: int, title: str, ylabel: str, path: Path) -> bool:
    plt = _plt()
    fig, axes = plt.subplots(1, len(tasks), figsize=(5.5 * len(tasks), 3.8), squeeze=False)
    drawn = False
    for ax, task in zip(axes[0], tasks, strict=True):
        for name, runs in _methods([r for r in rows if r["task"] == task]).items():
            curves = [np.asarray(r["curves"][kind]["return"][:length], dtype=float) for r in runs]
            curves = [_moving_average(c) for c in curves if len(c)]
            if not curves:
                continue
            longest = max(len(c) for c in curves)
            mean, se = np.full(longest, np.nan), np.full(longest, np.nan)
            for i in range(longest):
                column = np.array([c[i] for c in curves if len(c) > i])
                mean[i] = column.mean()
                se[i] = column.std(ddof=1) / math.sqrt(len(column)) if len(column) > 1 else 0.0
            x = np.arange(1, longest + 1)
            ax.plot(x, mean, label=f"{name} ({len(curves)} runs)")
            ax.fill_between(x, mean - se, mean + se, alpha=0.2)
            drawn = True
        ax.set_title(task, fontsize=9)
        ax.set_xlabel("episode" if kind == "train" else "test episode")
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel(ylabel)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return drawn


def figure8(rows: list[dict], path: Path) -> bool:
    with_values = [r for r in rows if r["reference"]["exact_values"]]
    if not with_values:
        return False
    task = with_values[0]["task"]
    rows = [r for r in with_values if r["task"] == task]
    estimates = sorted({r["factors"].get("estimate", r["config"]["estimate"]) for r in rows})
    plt = _plt()
    fig, axes = plt.subplots(1, len(estimates), figsize=(5.5 * len(estimates), 3.8), squeeze=False)
    drawn = False
    for ax, estimate in zip(axes[0], estimates, strict=True):
        chosen = [r for r in rows if r["factors"].get("estimate", r["config"]["estimate"]) == estimate]
        groups: dict[str, list[dict]] = {}
        for row in chosen:
            name = "+".join(
                str(row["factors"].get(k, row["config"][k])).upper() for k in ("reward", "memory")
            )
            groups.setdefault(name, []).append(row)
        exact_drawn = set()
        for name, runs in sorted(groups.items()):
            last = [
                r["curves"]["test"][f"values_{estimate}"][-1]
                for r in runs
                if r["curves"]["test"][f"values_{estimate}"]
            ]
            if not last:
                continue
            values = np.asarray(last)
            x = np.arange(values.shape[1])
            median = np.median(values, axis=0)
            q1, q3 = np.percentile(values, [25, 75], axis=0)
            line = ax.plot(x, median, marker="o", label=f"{name} ({len(last)} runs)")[0]
            ax.fill_between(x, q1, q3, alpha=0.15, color=line.get_color())
            reward = name.split("+")[0]
            if reward not in exact_drawn:
                ax.plot(
                    x,
                    runs[0]["reference"]["exact_values"],
                    "k--" if reward == "IR" else "k:",
                    label=f"exact V* ({reward})",
                )
                exact_drawn.add(reward)
            drawn = True
        ax.set_xticks(range(len(rows[0]["reference"]["exact_values"])))
        ax.set_xticklabels([f"S{i}" for i in range(len(rows[0]["reference"]["exact_values"]))])
        ax.set_title(f"{task}: {estimate} estimate (median, IQR over runs)", fontsize=9)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("estimated V at the last test episode")
    fig.suptitle("Fig. 8: V along the reference plan's states\nbeside the exact optimal values", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return drawn


def figure10(rows: list[dict], path: Path) -> bool:
    rows = [r for r in rows if r["curves"].get("atoms") and r["optimal"]]
    if not rows:
        return False
    task = rows[0]["task"]
    rows = [r for r in rows if r["task"] == task]
    names = rows[0]["curves"]["atoms"]["names"]
    rewards = sorted({str(r["factors"].get("reward", r["config"]["reward"])) for r in rows})
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 0.35 * len(names) + 1.5))
    height = 0.8 / len(rewards)
    for i, reward in enumerate(rewards):
        chosen = [r for r in rows if str(r["factors"].get("reward", r["config"]["reward"])) == reward]
        values = np.asarray(
            [r["curves"]["atoms"][r["factors"].get("estimate", r["config"]["estimate"])] for r in chosen]
        )
        median = np.median(values, axis=0)
        ax.barh(
            np.arange(len(names)) + i * height,
            median,
            height=height,
            label=f"{reward.upper()} ({len(chosen)} runs)",
        )
    ax.set_yticks(np.arange(len(names)) + 0.4 - height / 2)
    ax.set_yticklabels(names, fontsize=7)
    ax.set_xlabel("V of the state holding this atom alone (median over runs that found the optimum)")
    ax.set_title(f"Fig. 10: the value of each predicate, {task}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
