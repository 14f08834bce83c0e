"""The report's statistics: one record per run, the factorial ANOVA, the post-hoc tests and the
paper's claims judged by them.

Success is the paper's (some greedy test episode followed an optimal plan, or reached the goal within
``--within`` steps); learning speed the iteration of that first such episode, over the runs that had
one."""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence

import numpy as np

from hybrid.study.report.formats import kilo, p_text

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


def run_frame(rows: list[dict], factors: list[str], within: dict[str, int] | None = None):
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


def welch(x, y) -> tuple[float, float]:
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
                t, p = welch(x, y)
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


PAPER_READING = "blocked"
"""Which reading of a claim the paper's wording matches: it ran factorial ANOVAs over its setups
and read each effect from them, then a Bonferroni post hoc; a pooled test that ignores the task is
not what it did."""


def _term(analysis: dict, response: str, factor: str) -> dict | None:
    return next((t for t in analysis[response]["terms"] if t["term"] == factor), None)


def _anova_text(term: dict, df_resid: float) -> str:
    eta = f", ηp²={term['eta_p2']:.2f}" if term["eta_p2"] is not None else ""
    return f"F({term['df']}, {df_resid:.0f})={term['F']:.2f}, {p_text(term['p'])}{eta}"


def _reading(verdict: bool | None, statistic: str) -> dict:
    return {
        "verdict": "not testable" if verdict is None else "holds" if verdict else "does not hold",
        "statistic": statistic,
    }


def _pooled_f(frame, factor: str, response: str) -> tuple[float, float, int, int] | None:
    """A one-way ANOVA of ``response`` over the factor's levels, every other factor and the task
    ignored (the pooled reading of a significance claim): F, p, df between, df within."""
    from scipy import stats

    if frame is None or factor not in frame:
        return None
    data = frame.dropna(subset=[response])
    groups = [g[response].to_numpy() for _, g in data.groupby(factor) if len(g)]
    if len(groups) < 2 or len(data) <= len(groups):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # constant groups: F is nan or inf, judged below
        f, p = stats.f_oneway(*groups)
    return float(f), float(p), len(groups) - 1, len(data) - len(groups)


def check_claims(
    frame, factors: list[str], analysis: dict, comparisons: dict, overestimate: dict | None
) -> list[dict]:
    """The paper's claims, each under two readings: ``pooled`` (a test over all runs that ignores
    the task: Welch t-tests with Bonferroni for the directional claims, a one-way ANOVA for the
    significance claims) and ``blocked`` (the factorial ANOVA with the task as a block, the
    directional ones pointing the claimed way). ``verdict`` and ``statistic`` are the pooled
    reading for the directional claims and the blocked one for the significance claims, as the
    reports before both readings gave them; ``paper_reading`` names the one the paper's wording
    matches (:data:`PAPER_READING`)."""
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
        term = _term(analysis, response, factor)
        if test is None:
            untestable = _reading(
                None, f"fewer than 2 runs with a {response} value at {factor} {better} or {worse}"
            )
            claims.append(
                {
                    "claim": claim,
                    **untestable,
                    "readings": {"pooled": untestable, "blocked": untestable},
                    "paper_reading": PAPER_READING,
                }
            )
            continue
        mean = {test["a"]: test["mean_a"], test["b"]: test["mean_b"]}
        direction = mean[better] > mean[worse] if response == "success" else mean[better] < mean[worse]
        shown = (lambda v: f"{v:.3f}") if response == "success" else kilo
        t = test["t"] if test["a"] == better else -test["t"]  # the t of better minus worse, as shown
        means = f"{better} {shown(mean[better])} vs {worse} {shown(mean[worse])}"
        pooled = _reading(
            direction and test["p_bonferroni"] < ALPHA,
            f"{means}, Welch t={t:.2f}, Bonferroni {p_text(test['p_bonferroni'])}",
        )
        blocked = (
            _reading(None, f"no ANOVA term for {factor}")
            if term is None
            else _reading(
                direction and term["p"] < ALPHA,
                f"{means}, {_anova_text(term, analysis[response]['df_resid'])}",
            )
        )
        claims.append(
            {
                "claim": claim,
                **pooled,
                "readings": {"pooled": pooled, "blocked": blocked},
                "paper_reading": PAPER_READING,
            }
        )
    for claim, response, factor, significant in ANOVA_CLAIMS:
        term = _term(analysis, response, factor)
        blocked = (
            _reading(None, f"no ANOVA term for {factor}")
            if term is None
            else _reading(
                (term["p"] < ALPHA) == significant, _anova_text(term, analysis[response]["df_resid"])
            )
        )
        one_way = _pooled_f(frame, factor, response)
        pooled = (
            _reading(None, f"fewer than two levels of {factor} with {response} values")
            if one_way is None or math.isnan(one_way[0])
            else _reading(
                (one_way[1] < ALPHA) == significant,
                f"one-way F({one_way[2]}, {one_way[3]})={one_way[0]:.2f}, {p_text(one_way[1])}",
            )
        )
        claims.append(
            {
                "claim": claim,
                **blocked,
                "readings": {"pooled": pooled, "blocked": blocked},
                "paper_reading": PAPER_READING,
            }
        )
    claim = "global estimation over-estimates V along the reference plan (above V*, and above local)"
    if overestimate is None:
        untestable = _reading(None, "no runs with both estimates and exact values")
        claims.append(
            {
                "claim": claim,
                **untestable,
                "readings": {"pooled": untestable, "blocked": untestable},
                "paper_reading": PAPER_READING,
            }
        )
    else:
        direction = overestimate["global"] > 0 and overestimate["global"] > overestimate["local"]
        means = f"mean V - V* global {overestimate['global']:+.3f} vs local {overestimate['local']:+.3f}"
        pooled = _reading(
            direction and overestimate["p"] < ALPHA,
            f"{means}, Welch t={overestimate['t']:.2f}, {p_text(overestimate['p'])}",
        )
        term = overestimate.get("blocked")
        blocked = (
            {**pooled, "statistic": f"{pooled['statistic']} (one task: the pooled test)"}
            if term is None
            else _reading(direction and term["p"] < ALPHA, f"{means}, {_anova_text(term, term['df_resid'])}")
        )
        claims.append(
            {
                "claim": claim,
                **pooled,
                "readings": {"pooled": pooled, "blocked": blocked},
                "paper_reading": PAPER_READING,
            }
        )
    return claims


def overestimation(rows: list[dict]) -> dict | None:
    """Per run: the mean of (last test's V estimate - exact V) along the reference states."""

    errors: dict[str, list[float]] = {"global": [], "local": []}
    records = []
    for row in rows:
        estimate = row["factors"].get("estimate", row["config"]["estimate"])
        exact = row["reference"]["exact_values"]
        values = row["curves"]["test"][f"values_{estimate}"]
        if exact and values:
            error = float(np.mean(np.asarray(values[-1]) - np.asarray(exact)))
            errors[estimate].append(error)
            records.append({"estimate": estimate, "task": row["task"], "error": error})
    if len(errors["global"]) < 2 or len(errors["local"]) < 2:
        return None
    t, p = welch(errors["global"], errors["local"])
    return {
        "global": float(np.mean(errors["global"])),
        "local": float(np.mean(errors["local"])),
        "t": float(t),
        "p": float(p),
        "blocked": _blocked_estimate_term(records),
    }


def _blocked_estimate_term(records: list[dict]) -> dict | None:
    """The estimate's term in ``error ~ estimate + task`` (type II), for a study of several tasks
    (the blocked reading of the over-estimation claim); None with one task."""
    import pandas as pd

    frame = pd.DataFrame.from_records(records)
    if frame["task"].nunique() < 2:
        return None
    result = anova(frame, ["estimate"], "error")
    term = next((t for t in result["terms"] if t["term"] == "estimate"), None)
    return None if term is None else {**term, "df_resid": result["df_resid"]}
