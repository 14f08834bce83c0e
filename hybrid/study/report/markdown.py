"""The report as files: ``report.md`` (the tables, the claims, the ANOVA, the figures) and
``report.json``, written by :func:`write_report` from a store."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path

from hybrid.study.report.figures import (
    FIGURE_EPISODES,
    FIGURE_TESTS,
    curve_figure,
    figure5,
    figure8,
    figure10,
)
from hybrid.study.report.formats import iqr_text, kilo, p_text, quartiles_text
from hybrid.study.report.statistics import (
    ALPHA,
    anova,
    check_claims,
    overestimation,
    post_hoc,
    run_frame,
    within_steps,
)
from hybrid.study.report.tables import PAPER_ANOVA, PAPER_TABLE4, by_task, configurations, table5, trained_on
from hybrid.study.store import Store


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
        lines.append(f"| {term['term']} | {term['df']} | {term['F']:.2f} | {p_text(term['p'])} | {eta} |")
    return [*lines, ""]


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
    frame = run_frame(rows, factors, steps)
    tasks = list(dict.fromkeys(r["task"] for r in rows))

    analysis = {response: anova(frame, factors, response) for response in ("success", "speed")}
    comparisons = {response: post_hoc(frame, factors, response) for response in ("success", "speed")}
    overestimate = overestimation(rows) if "estimate" in factors else None
    claims = check_claims(frame, factors, analysis, comparisons, overestimate)
    table = table5(frame, factors)
    configs = configurations(frame, factors)
    per_task = by_task(frame, spec.iterations)

    files = []
    figures = {
        "fig5_success_vs_iterations.png": lambda p: figure5(
            frame, factors, spec.iterations, p, _success_label(steps)
        ),
        "fig6_training_reward.png": lambda p: curve_figure(
            rows,
            tasks,
            "train",
            FIGURE_EPISODES,
            "Fig. 6: training return per episode\n(moving average of 10; "
            "band: standard error over the runs still running)",
            "training return",
            p,
        ),
        "fig7_test_reward.png": lambda p: curve_figure(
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
        f"learning speed median [IQR] {iqr_text(speeds.to_numpy())}.",
        "",
        "## By task",
        "",
        "| task | runs | success | reached the goal | at the cap | agent-iterations | learning speed median [IQR] |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {t['task']} | {t['runs']} | {t['success_rate']:.1%} | {t['reached_rate']:.1%} | {t['at_cap']} | "
            f"{t['agent_iterations'] / 1e6:.1f}M | {quartiles_text(t['speed_quartiles'])} |"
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
            f"{kilo(c['speed_mean'])} ± {kilo(c['speed_std'])}"
            if c["speed_std"] is not None
            else kilo(c["speed_mean"])
        )
        md.append(
            f"| {c['configuration']} | {c['runs']} | {c['success_rate']:.2f} | {spread} | "
            f"{quartiles_text(c['speed_quartiles'])} |"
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
            quart = quartiles_text(r["speed_quartiles"])
            md.append(
                f"| {r['approach']} | {r['runs']} | {r['success_pct']:.2f} ± {r['success_se']:.2f} | "
                f"{'—' if not paper else f'{paper[0]:.2f} ± {paper[1]:.2f}'} | {speed} | {quart} | "
                f"{'—' if not paper else f'{paper[2]:.2f} ± {paper[3]:.2f}'} |"
            )
        md.append("")
    md += [
        "## The paper's claims",
        "",
        "Each claim under two readings. **Blocked**: the factorial ANOVA below, with the task as a block "
        "(the kind of test the paper ran, and the reading its wording matches: an effect of the "
        "ANOVA, then a post hoc). **Pooled**: all runs in one test that ignores the task (Welch "
        "t-tests with Bonferroni for the directional claims, a one-way ANOVA for the significance "
        f"claims). A directional claim holds when the means point the claimed way and p < {ALPHA}; "
        "a significance claim when the term's significance is as claimed.",
        "",
        "| claim | blocked (the paper's reading) | statistic | pooled | statistic |",
        "|---|---|---|---|---|",
    ]
    md += [
        f"| {c['claim']} | **{c['readings']['blocked']['verdict']}** | {c['readings']['blocked']['statistic']} | "
        f"**{c['readings']['pooled']['verdict']}** | {c['readings']['pooled']['statistic']} |"
        for c in claims
    ]
    md.append("")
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
            shown = (lambda v: f"{v:.3f}") if response == "success" else kilo
            md.append(
                f"| {response} | {t['factor']} | {t['a']} vs {t['b']} | {shown(t['mean_a'])} vs "
                f"{shown(t['mean_b'])} (n {t['n_a']}, {t['n_b']}) | {t['t']:.2f} | {p_text(t['p_bonferroni'])} |"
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
            f"| {c['configuration']} | {c['runs']} | {c['success_rate']:.2f} | {quartiles_text(c['speed_quartiles'])} |"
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
