"""The study's report: the paper's tables and figures from our runs, an ANOVA, its claims checked.

:func:`write_report` (:mod:`~hybrid.study.report.markdown`) reads a store (:mod:`hybrid.study.store`)
and writes ``report.md``, ``report.json`` and PNG figures (matplotlib, Agg) into a folder:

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

Its modules: :mod:`~hybrid.study.report.statistics` (the run frame, ANOVA, post-hoc tests, the
claims), :mod:`~hybrid.study.report.tables`, :mod:`~hybrid.study.report.figures`,
:mod:`~hybrid.study.report.markdown` (the files), :mod:`~hybrid.study.report.formats` (numbers as text).
"""

from hybrid.study.report.markdown import write_report

__all__ = ["write_report"]
