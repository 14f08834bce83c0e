"""The study's report: the paper's tables and figures from our runs, an ANOVA, its claims checked.

:func:`write_report` reads a store (:mod:`hybrid.study.store`) and writes ``report.md``,
``report.json`` and PNG figures (matplotlib, Agg) into a folder:

- Table 4 (the fastest configuration that always found the optimal plan) and Table 5 (success
  and learning speed by reward x estimate x memory), beside the paper's numbers;
- Fig. 5 (success against iterations, by factor), Fig. 6 (training return per episode, moving
  average of 10, standard-error band), Fig. 7 (test return), Fig. 8 (the estimated V along the
  reference states beside the exact values), Fig. 10 (the value the agent gives each single atom);
- a factorial ANOVA (statsmodels, type II: main effects, two-way interactions, partial eta
  squared) on success and on learning speed, Bonferroni-corrected pairwise comparisons, and the
  paper's claims marked holds / does not hold with their test statistic.

Success is the paper's: some greedy test episode followed an optimal plan. Learning speed is the
iteration of that first optimal test episode, over the runs that had one (as in the paper). Every
figure is a distribution over seeds: medians and interquartile ranges beside means.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hybrid.study.store import Store

# The paper's Table 5 (Zamani et al. 2018): success %, learning iterations x1K (mean ± SE), 160 runs each.
PAPER_TABLE5 = {
    ("ir", "global", "per"): (90.63, 3.09, 36.15, 6.85),
    ("ir", "global", "uer"): (83.13, 5.60, 47.28, 7.90),
    ("ir", "local", "per"): (90.00, 3.16, 39.57, 7.24),
    ("ir", "local", "uer"): (92.50, 3.23, 43.21, 8.26),
    ("otr", "global", "per"): (86.25, 3.64, 50.95, 10.14),
    ("otr", "global", "uer"): (57.50, 7.50, 66.60, 10.66),
    ("otr", "local", "per"): (85.63, 4.74, 56.86, 10.06),
    ("otr", "local", "uer"): (56.25, 8.21, 66.62, 10.30),
}
# Table 4: the fastest agent with 100 % success, and the three largest factor combinations with it.
PAPER_TABLE4 = [
    ("IR", "UER", "local", "DRL2", "trainable", "1.00", "10.73K ± 5.12K"),
    ("IR/OTR", "PER", "local", "DRL1", "trainable", "1.00", "22.69K ± 5.56K"),
    ("OTR", "PER", "local", "DRL2", "target/trainable", "1.00", "53.57K ± 23.98K"),
    ("IR", "PER/UER", "global", "DRL3", "target", "1.00", "61.39K ± 6.23K"),
]
PAPER_ANOVA = {
    "success": "reward F=36.38 p<.001 ηp²=.36; memory F=29.06 p<.001 ηp²=.31; source F=14.36 p<.001 "
    "ηp²=.18; net F=3.70 p<.05 ηp²=.15; estimate F=.35 p=.559 ηp²=.01",
    "speed": "reward F=73.24 p<.001 ηp²=.54; memory F=23.74 p<.001 ηp²=.28; estimate F=765.61 p<.001 "
    "ηp²=.93 (as printed); source F=.64 p=.428; net F=.93 p=.43",
}
# (claim, response, factor, better level, worse level); better means more success or fewer iterations
DIRECTIONAL_CLAIMS = [
    ("IR beats OTR on success", "success", "reward", "ir", "otr"),
    ("PER beats UER on success", "success", "memory", "per", "uer"),
    ("agents without a target network are more successful", "success", "source", "trainable", "target"),
    ("IR learns faster than OTR", "speed", "reward", "ir", "otr"),
    ("PER learns faster than UER", "speed", "memory", "per", "uer"),
    ("agents without a target network learn faster", "speed", "source", "trainable", "target"),
]
# (claim, response, factor, significant?)
ANOVA_CLAIMS = [
    ("the V estimate has no significant effect on success", "success", "estimate", False),
    ("the network architecture has a significant effect on success", "success", "net", True),
    ("the network architecture has no significant effect on learning speed", "speed", "net", False),
    ("the reward type has a significant effect on learning speed", "speed", "reward", True),
]
ALPHA = 0.05
FIGURE_EPISODES = 300  # Fig. 6: the paper's first 300 episodes
FIGURE_TESTS = 60  # Fig. 7: the first 60 test episodes (300 episodes / 5)


def _quartiles(values) -> tuple[float, float, float] | None:
    if len(values) == 0:
        return None
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return float(median), float(q1), float(q3)


def _kilo(value: float | None) -> str:
    return (
        "—" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value / 1000:.2f}K"
    )


def _q_text(q: tuple[float, float, float] | None) -> str:
    return "—" if q is None else f"{q[0] / 1000:.2f}K [{q[1] / 1000:.2f}–{q[2] / 1000:.2f}]"


def _iqr_text(values) -> str:
    return _q_text(_quartiles(values))


def first_within(row: dict, steps: int) -> int | None:
    """The iteration of the run's first greedy test episode that reached the goal in at most
    ``steps`` steps (None: no such episode)."""
    test = row["curves"]["test"]
    for iteration, length, reached in zip(test["iteration"], test["length"], test["success"], strict=True):
        if reached and length <= steps:
            return int(iteration)
    return None


def within_steps(values: Sequence[str], tasks: Sequence[str]) -> dict[str, int]:
    """``--within``'s values as steps per task: ``N`` for every task of the study, ``TASK=N`` for
    one (a later value wins over an earlier one); a task left out keeps the optimal length."""
    from hybrid.errors import UsageError

    steps: dict[str, int] = {}
    for value in values:
        task, _, number = value.rpartition("=")
        try:
            n = int(number)
        except ValueError:
            raise UsageError(
                f"--within {value!r} is neither STEPS nor TASK=STEPS",
                hint="e.g. --within 8, or --within kitchen/boil-water-paper=8",
            ) from None
        if n < 1:
            raise UsageError(f"--within must be at least 1 step, got {n} in {value!r}")
        if task and task not in tasks:
            raise UsageError(
                f"--within {value!r}: the study has no task {task!r}", hint=f"its tasks: {', '.join(tasks)}"
            )
        steps.update({t: n for t in ([task] if task else tasks)})
    return steps


def _success_text(within: dict[str, int], tasks: Sequence[str]) -> str:
    """What success means in a report, given the steps per task of ``--within``."""
    if not any(t in within for t in tasks):
        return (
            "Success: some greedy test episode followed a plan of the optimal length (the paper's success). "
        )
    if len({within.get(t) for t in tasks}) == 1:
        return (
            f"Success: some greedy test episode reached the goal in at most {within[tasks[0]]} steps "
            "(`--within`; not the optimal length). "
        )
    parts = [f"at most {within[t]} steps on {t}" for t in tasks if t in within]
    rest = [t for t in tasks if t not in within]
    return (
        f"Success: some greedy test episode reached the goal in {', '.join(parts)} (`--within`)"
        + (f", in the optimal number on {', '.join(rest)}" if rest else "")
        + ". "
    )


def _success_label(within: dict[str, int]) -> str:
    """Fig. 5's name for a successful test episode."""
    counts = set(within.values())
    return "optimal" if not within else f"<= {counts.pop()}-step" if len(counts) == 1 else "successful"


def _frame(rows: list[dict], factors: list[str], within: dict[str, int] | None = None):
    """One record per run; ``within`` (steps per task): success on such a task is a test episode
    that reached the goal in at most that many steps, and the learning speed its iteration (in
    place of the optimal length)."""
    import pandas as pd

    records = []
    for row in rows:
        record = {name: str(row["factors"][name]) for name in factors}
        steps = (within or {}).get(row["task"])
        first = row["first_optimal_iteration"] if steps is None else first_within(row, steps)
        record.update(
            task=row["task"],
            seed=row["seed"],
            label=row["label"],
            success=float(first is not None),
            reached=float(row["success"]),
            speed=float(first) if first is not None else np.nan,
            iterations=row["iterations"],
            seconds=row["seconds"],
        )
        records.append(record)
    return pd.DataFrame.from_records(records)


# -- statistics ---------------------------------------------------------------------------------


def anova(frame, factors: list[str], response: str) -> dict:
    """Type II factorial ANOVA of ``response``: main effects and two-way interactions of the
    factors with more than one level (the task as a blocking factor), partial eta squared.
    Falls back to main effects when the data cannot carry the interactions."""
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    data = frame.dropna(subset=[response])
    varying = [f for f in factors if data[f].nunique() > 1]
    if not varying or len(data) < 4:
        return {"terms": [], "note": f"not enough data for an ANOVA of {response} ({len(data)} runs)"}
    block = " + C(task)" if data["task"].nunique() > 1 else ""
    main = " + ".join(f"C({f})" for f in varying)
    formulas = [f"{response} ~ ({main})**2{block}", f"{response} ~ {main}{block}"] if len(varying) > 1 else []
    formulas.append(f"{response} ~ {main}{block}")
    for formula in formulas:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # rank and constraint warnings: handled below
                model = smf.ols(formula, data=data).fit()
                full_rank = np.linalg.matrix_rank(model.model.exog) == model.model.exog.shape[1]
                if model.df_resid < 1 or (not full_rank and formula != formulas[-1]):
                    continue  # too many terms for the data: a simpler model
                table = anova_lm(model, typ=2)
        except (ValueError, np.linalg.LinAlgError):
            continue
        residual = float(table.loc["Residual", "sum_sq"])
        terms = []
        for term, values in table.iterrows():
            if term == "Residual" or math.isnan(values["F"]):
                continue
            name = term.replace("C(", "").replace(")", "")
            terms.append(
                {
                    "term": name,
                    "df": int(values["df"]),
                    "F": float(values["F"]),
                    "p": float(values["PR(>F)"]),
                    "eta_p2": float(values["sum_sq"] / (values["sum_sq"] + residual))
                    if residual > 0
                    else None,
                }
            )
        return {"formula": formula, "runs": len(data), "df_resid": float(model.df_resid), "terms": terms}
    return {"terms": [], "note": f"the model of {response} has no residual degrees of freedom"}


def _welch(x, y) -> tuple[float, float]:
    """Welch's t-test; scipy's warning of a group whose values are all equal (a success rate of
    1 in a level, say: the test stays valid) is not shown."""
    from scipy import stats

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Precision loss occurred", category=RuntimeWarning)
        return stats.ttest_ind(x, y, equal_var=False)


def post_hoc(frame, factors: list[str], response: str) -> list[dict]:
    """Welch t-tests between every pair of levels of every factor; Bonferroni over all of them."""

    data = frame.dropna(subset=[response])
    tests = []
    for factor in factors:
        for a, b in itertools.combinations(sorted(data[factor].unique()), 2):
            x, y = data.loc[data[factor] == a, response], data.loc[data[factor] == b, response]
            if len(x) < 2 or len(y) < 2:
                continue
            if x.var() == 0 and y.var() == 0:
                t, p = (0.0, 1.0) if x.mean() == y.mean() else (math.inf, 0.0)
            else:
                t, p = _welch(x, y)
            tests.append(
                {
                    "factor": factor,
                    "a": a,
                    "b": b,
                    "mean_a": float(x.mean()),
                    "mean_b": float(y.mean()),
                    "n_a": len(x),
                    "n_b": len(y),
                    "t": float(t),
                    "p": float(p),
                }
            )
    for test in tests:
        test["p_bonferroni"] = min(1.0, test["p"] * len(tests))
    return tests


def _p_text(p: float) -> str:
    return "p<.001" if p < 0.001 else f"p={p:.3f}"


def check_claims(
    frame, factors: list[str], analysis: dict, comparisons: dict, overestimate: dict | None
) -> list[dict]:
    claims = []
    for claim, response, factor, better, worse in DIRECTIONAL_CLAIMS:
        test = next(
            (
                t
                for t in comparisons[response]
                if t["factor"] == factor and {t["a"], t["b"]} == {better, worse}
            ),
            None,
        )
        if test is None:
            claims.append(
                {
                    "claim": claim,
                    "verdict": "not testable",
                    "statistic": f"fewer than 2 runs with a {response} value at {factor} {better} or {worse}",
                }
            )
            continue
        mean = {test["a"]: test["mean_a"], test["b"]: test["mean_b"]}
        direction = mean[better] > mean[worse] if response == "success" else mean[better] < mean[worse]
        holds = direction and test["p_bonferroni"] < ALPHA
        shown = (lambda v: f"{v:.3f}") if response == "success" else _kilo
        t = test["t"] if test["a"] == better else -test["t"]  # the t of better minus worse, as shown
        claims.append(
            {
                "claim": claim,
                "verdict": "holds" if holds else "does not hold",
                "statistic": f"{better} {shown(mean[better])} vs {worse} {shown(mean[worse])}, "
                f"Welch t={t:.2f}, Bonferroni {_p_text(test['p_bonferroni'])}",
            }
        )
    for claim, response, factor, significant in ANOVA_CLAIMS:
        term = next((t for t in analysis[response]["terms"] if t["term"] == factor), None)
        if term is None:
            claims.append(
                {"claim": claim, "verdict": "not testable", "statistic": f"no ANOVA term for {factor}"}
            )
            continue
        holds = (term["p"] < ALPHA) == significant
        eta = f", ηp²={term['eta_p2']:.2f}" if term["eta_p2"] is not None else ""
        claims.append(
            {
                "claim": claim,
                "verdict": "holds" if holds else "does not hold",
                "statistic": f"F({term['df']}, {analysis[response]['df_resid']:.0f})={term['F']:.2f}, {_p_text(term['p'])}{eta}",
            }
        )
    claim = "global estimation over-estimates V along the reference plan (above V*, and above local)"
    if overestimate is None:
        claims.append(
            {
                "claim": claim,
                "verdict": "not testable",
                "statistic": "no runs with both estimates and exact values",
            }
        )
    else:
        holds = (
            overestimate["global"] > 0
            and overestimate["global"] > overestimate["local"]
            and overestimate["p"] < ALPHA
        )
        claims.append(
            {
                "claim": claim,
                "verdict": "holds" if holds else "does not hold",
                "statistic": f"mean V - V* global {overestimate['global']:+.3f} vs local {overestimate['local']:+.3f}, "
                f"Welch t={overestimate['t']:.2f}, {_p_text(overestimate['p'])}",
            }
        )
    return claims


def _overestimation(rows: list[dict]) -> dict | None:
    """Per run: the mean of (last test's V estimate - exact V) along the reference states."""

    errors: dict[str, list[float]] = {"global": [], "local": []}
    for row in rows:
        estimate = row["factors"].get("estimate", row["config"]["estimate"])
        exact = row["reference"]["exact_values"]
        values = row["curves"]["test"][f"values_{estimate}"]
        if exact and values:
            errors[estimate].append(float(np.mean(np.asarray(values[-1]) - np.asarray(exact))))
    if len(errors["global"]) < 2 or len(errors["local"]) < 2:
        return None
    t, p = _welch(errors["global"], errors["local"])
    return {
        "global": float(np.mean(errors["global"])),
        "local": float(np.mean(errors["local"])),
        "t": float(t),
        "p": float(p),
    }


# -- tables -------------------------------------------------------------------------------------


def table5(frame, factors: list[str]) -> list[dict]:
    if not {"reward", "estimate", "memory"} <= set(factors):
        return []
    out = []
    for (reward, estimate, memory), group in frame.groupby(["reward", "estimate", "memory"], sort=True):
        speeds = group["speed"].dropna()
        p = group["success"].mean()
        out.append(
            {
                "approach": f"{reward.upper()} + {'G' if estimate == 'global' else 'L'} + {memory.upper()}",
                "runs": len(group),
                "success_pct": 100 * p,
                "success_se": 100 * math.sqrt(p * (1 - p) / len(group)),
                "speed_mean": float(speeds.mean()) if len(speeds) else None,
                "speed_se": float(speeds.std(ddof=1) / math.sqrt(len(speeds))) if len(speeds) > 1 else None,
                "speed_quartiles": _quartiles(speeds.to_numpy()),
                "paper": PAPER_TABLE5.get((reward, estimate, memory)),
            }
        )
    return out


def _summary(group) -> dict:
    """A group of runs: how many, the success rate and the learning speed (mean, std, quartiles)."""
    speeds = group["speed"].dropna()
    return {
        "runs": len(group),
        "success_rate": float(group["success"].mean()),
        "speed_mean": float(speeds.mean()) if len(speeds) else None,
        "speed_std": float(speeds.std(ddof=1)) if len(speeds) > 1 else None,
        "speed_quartiles": _quartiles(speeds.to_numpy()),
    }


def by_task(frame, cap: int) -> list[dict]:
    """Each task's runs: success, reached the goal, at the cap, the learning speed
    (the paper's tables pool the two tasks; a task nobody learns hides in the pool)."""
    return [
        {
            "task": task,
            **_summary(group),
            "reached_rate": float(group["reached"].mean()),
            "at_cap": int((group["iterations"] >= cap).sum()),
            "agent_iterations": int(group["iterations"].sum()),
        }
        for task, group in frame.groupby("task", sort=False)
    ]


def configurations(frame, factors: list[str]) -> list[dict]:
    out = [
        {"configuration": label, **{f: group[f].iloc[0] for f in factors}, **_summary(group)}
        for label, group in frame.groupby("label", sort=False)
    ]
    out.sort(key=lambda c: (-c["success_rate"], c["speed_mean"] if c["speed_mean"] is not None else math.inf))
    return out


# -- figures ------------------------------------------------------------------------------------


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


def _curve_figure(rows, tasks, kind: str, length: int, title: str, ylabel: str, path: Path) -> bool:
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


# -- the report ---------------------------------------------------------------------------------


def _anova_markdown(result: dict) -> list[str]:
    if not result["terms"]:
        return [f"_{result.get('note', 'no ANOVA')}_", ""]
    lines = [
        f"`{result['formula']}` (type II; {result['runs']} runs)",
        "",
        "| term | df | F | p | ηp² |",
        "|---|---|---|---|---|",
    ]
    for term in result["terms"]:
        eta = f"{term['eta_p2']:.3f}" if term["eta_p2"] is not None else "—"
        lines.append(f"| {term['term']} | {term['df']} | {term['F']:.2f} | {_p_text(term['p'])} | {eta} |")
    return [*lines, ""]


def trained_on(rows: Sequence[dict]) -> list[dict]:
    """The CPUs the runs were trained on, as their rows' ``worker`` names them (``host:pid (CPU)``;
    rows stored before the CPU was recorded count as None), most runs first."""
    counts: dict[str | None, int] = {}
    for row in rows:
        match = re.search(r"\((.+)\)\s*$", row.get("worker") or "")
        cpu = match.group(1) if match else None
        counts[cpu] = counts.get(cpu, 0) + 1
    return [{"cpu": cpu, "runs": n} for cpu, n in sorted(counts.items(), key=lambda item: -item[1])]


def _trained_on_text(cpus: list[dict]) -> str:
    named = [c for c in cpus if c["cpu"] is not None]
    parts = [f"{c['cpu'] if c['cpu'] else 'CPU not recorded'} ({c['runs']} runs)" for c in cpus]
    text = "Trained on: " + "; ".join(parts) + "."
    if len(named) > 1:
        text += " A run's floats depend on the CPU's arithmetic, so runs of one seed differ between them."
    return text


def write_report(
    store: Store,
    out: str | Path,
    command: str = "hybrid report",
    task: str | None = None,
    within: int | Sequence[str] | None = None,
    source: str | None = None,
) -> dict:
    """Write the report of ``store`` into ``out``; returns what report.json holds (files, claims).
    ``source``: what the errors call the runs (default: the store's path).
    ``task``: the runs of that one task of the study only. ``within``: success is reaching the
    goal in at most that many steps (a reference longer than the optimum, such as the paper's
    annotated sequence), not in the optimal number: one number for every task, or ``--within``'s
    values (``N``, ``TASK=N``: :func:`within_steps`)."""
    from hybrid.errors import UsageError

    out = Path(out)
    spec = store.spec()
    rows = store.rows()
    source = source or str(store.path)
    if spec is None or not rows:
        raise UsageError(f"{source} holds no finished runs yet", hint="run `hybrid study` first")
    expected = len(spec.runs())
    if task is not None:
        if task not in spec.tasks:
            raise UsageError(
                f"the study {spec.name!r} has no task {task!r}", hint=f"its tasks: {', '.join(spec.tasks)}"
            )
        rows = [r for r in rows if r["task"] == task]
        expected = sum(run.task == task for run in spec.runs())
        if not rows:
            raise UsageError(
                f"{source} holds no finished runs of {task} yet", hint="run `hybrid study` first"
            )
    values = [] if within is None else [str(within)] if isinstance(within, int) else list(within)
    steps = {t: n for t, n in within_steps(values, spec.tasks).items() if task is None or t == task}
    out.mkdir(parents=True, exist_ok=True)
    factors = list(spec.factors)
    frame = _frame(rows, factors, steps)
    tasks = list(dict.fromkeys(r["task"] for r in rows))

    analysis = {response: anova(frame, factors, response) for response in ("success", "speed")}
    comparisons = {response: post_hoc(frame, factors, response) for response in ("success", "speed")}
    overestimate = _overestimation(rows) if "estimate" in factors else None
    claims = check_claims(frame, factors, analysis, comparisons, overestimate)
    table = table5(frame, factors)
    configs = configurations(frame, factors)
    per_task = by_task(frame, spec.iterations)

    files = []
    figures = {
        "fig5_success_vs_iterations.png": lambda p: figure5(
            frame, factors, spec.iterations, p, _success_label(steps)
        ),
        "fig6_training_reward.png": lambda p: _curve_figure(
            rows,
            tasks,
            "train",
            FIGURE_EPISODES,
            "Fig. 6: training return per episode\n(moving average of 10; "
            "band: standard error over the runs still running)",
            "training return",
            p,
        ),
        "fig7_test_reward.png": lambda p: _curve_figure(
            rows,
            tasks,
            "test",
            FIGURE_TESTS,
            "Fig. 7: test return per test episode\n(moving average of 10; band: standard error)",
            "test return",
            p,
        ),
        "fig8_values.png": lambda p: figure8(rows, p),
        "fig10_atom_values.png": lambda p: figure10(rows, p),
    }
    for name, draw in figures.items():
        if draw(out / name):
            files.append(name)

    speeds = frame["speed"].dropna()
    cpus = trained_on(rows)
    md = [
        f"# Study report: {spec.name}",
        "",
        f"Generated by `{command}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} from `{Path(source).name}`: "
        + (
            f"{len(rows)} of the {expected} runs of {task}, in a study of "
            if task
            else f"{len(rows)} of {expected} runs: "
        )
        + f"{len(spec.configurations())} configurations x {spec.trials} trial(s) x {len(spec.tasks)} task(s), "
        f"cap {spec.iterations:,} iterations, stop rule {spec.stop}.",
        "",
        _trained_on_text(cpus),
        "",
        _success_text(steps, tasks)
        + "Learning speed: the iteration of the first such episode, over the runs that had one. "
        f"Overall: success {frame['success'].mean():.1%}, reached the goal {frame['reached'].mean():.1%}; "
        f"learning speed median [IQR] {_iqr_text(speeds.to_numpy())}.",
        "",
        "## By task",
        "",
        "| task | runs | success | reached the goal | at the cap | agent-iterations | learning speed median [IQR] |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {t['task']} | {t['runs']} | {t['success_rate']:.1%} | {t['reached_rate']:.1%} | {t['at_cap']} | "
            f"{t['agent_iterations'] / 1e6:.1f}M | {_q_text(t['speed_quartiles'])} |"
            for t in per_task
        ),
        "",
        *(["The tables below pool the tasks, as the paper's do.", ""] if len(tasks) > 1 else []),
        "## Table 4: the fastest configurations with a success rate of 1",
        "",
        "| configuration | runs | success | learning speed mean ± std | median [IQR] |",
        "|---|---|---|---|---|",
    ]
    best = [c for c in configs if c["success_rate"] == 1.0][:4] or configs[:4]
    if not any(c["success_rate"] == 1.0 for c in configs):
        md[-2:-2] = [
            "_No configuration succeeded in every run; the best four by success, then speed:_",
            "",
        ]
    for c in best:
        spread = (
            f"{_kilo(c['speed_mean'])} ± {_kilo(c['speed_std'])}"
            if c["speed_std"] is not None
            else _kilo(c["speed_mean"])
        )
        md.append(
            f"| {c['configuration']} | {c['runs']} | {c['success_rate']:.2f} | {spread} | "
            f"{_q_text(c['speed_quartiles'])} |"
        )
    md += [
        "",
        "The paper's Table 4 (reward, memory, estimate, network, source, success, speed):",
        "",
        "| reward | memory | estimate | network | source | success | learning speed |",
        "|---|---|---|---|---|---|---|",
    ]
    md += [f"| {' | '.join(r)} |" for r in PAPER_TABLE4]
    md.append("")
    if table:
        md += [
            "## Table 5: by reward, estimate and memory",
            "",
            "| approach | runs | success % (± SE) | paper | iterations x1K mean ± SE | median [IQR] | paper |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in table:
            paper = r["paper"]
            speed = (
                f"{r['speed_mean'] / 1000:.2f} ± {r['speed_se'] / 1000:.2f}"
                if r["speed_se"] is not None
                else "—"
                if r["speed_mean"] is None
                else f"{r['speed_mean'] / 1000:.2f}"
            )
            quart = _q_text(r["speed_quartiles"])
            md.append(
                f"| {r['approach']} | {r['runs']} | {r['success_pct']:.2f} ± {r['success_se']:.2f} | "
                f"{'—' if not paper else f'{paper[0]:.2f} ± {paper[1]:.2f}'} | {speed} | {quart} | "
                f"{'—' if not paper else f'{paper[2]:.2f} ± {paper[3]:.2f}'} |"
            )
        md.append("")
    md += ["## The paper's claims", "", "| claim | verdict | statistic |", "|---|---|---|"]
    md += [f"| {c['claim']} | **{c['verdict']}** | {c['statistic']} |" for c in claims]
    md += [
        "",
        f"Directional claims hold when the means point the claimed way and the Bonferroni-corrected "
        f"Welch test gives p < {ALPHA}; ANOVA claims when the term's significance is as claimed.",
        "",
    ]
    md += [
        "## ANOVA",
        "",
        "The paper ran mixed-design ANOVAs (architecture between, the rest within); here "
        "every factor is crossed in a between-runs factorial model with the task as a block.",
        "",
        "### Success",
        "",
        *_anova_markdown(analysis["success"]),
        f"Paper: {PAPER_ANOVA['success']}.",
        "",
        "### Learning speed",
        "",
        *_anova_markdown(analysis["speed"]),
        f"Paper: {PAPER_ANOVA['speed']}.",
        "",
    ]
    md += [
        "## Post-hoc comparisons (Welch t-tests, Bonferroni)",
        "",
        "| response | factor | levels | means | t | p (Bonferroni) |",
        "|---|---|---|---|---|---|",
    ]
    for response in ("success", "speed"):
        for t in comparisons[response]:
            shown = (lambda v: f"{v:.3f}") if response == "success" else _kilo
            md.append(
                f"| {response} | {t['factor']} | {t['a']} vs {t['b']} | {shown(t['mean_a'])} vs "
                f"{shown(t['mean_b'])} (n {t['n_a']}, {t['n_b']}) | {t['t']:.2f} | {_p_text(t['p_bonferroni'])} |"
            )
    md += [
        "",
        "## Every configuration",
        "",
        "| configuration | runs | success | speed median [IQR] |",
        "|---|---|---|---|",
    ]
    for c in configs:
        md.append(
            f"| {c['configuration']} | {c['runs']} | {c['success_rate']:.2f} | {_q_text(c['speed_quartiles'])} |"
        )
    md += ["", "## Figures", ""]
    captions = {
        "fig5_success_vs_iterations.png": "Fig. 5: success rate against learning speed, by factor",
        "fig6_training_reward.png": "Fig. 6: training return per episode",
        "fig7_test_reward.png": "Fig. 7: test return",
        "fig8_values.png": "Fig. 8: estimated V along the reference states beside the exact values",
        "fig10_atom_values.png": "Fig. 10: the value of each single atom",
    }
    for name in files:
        md += [f"![{captions[name]}]({name})", ""]
    missing = [captions[n] for n in figures if n not in files]
    if missing:
        md += [f"Not drawn (the runs hold no data for them): {'; '.join(missing)}.", ""]
    files.insert(0, "report.md")
    files.insert(1, "report.json")
    (out / "report.md").write_text("\n".join(md), encoding="utf-8")
    report = {
        "study": spec.name,
        "task": task,
        "within": steps,
        "runs": len(rows),
        "expected_runs": expected,
        "files": files,
        "claims": claims,
        "anova": analysis,
        "post_hoc": comparisons,
        "table5": table,
        "tasks": per_task,
        "configurations": configs,
        "overestimation": overestimate,
        "trained_on": cpus,
    }
    (out / "report.json").write_text(json.dumps(report, indent=2, default=str) + "\n", encoding="utf-8")
    return report
