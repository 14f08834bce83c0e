"""The factorial study: a study's runs (spec), where they train (executors), the result store
(SQLite) and the report (the paper's tables and figures, an ANOVA, its claims checked).

``hybrid study paper`` and ``hybrid report STUDY`` (:mod:`hybrid.cli.study`); docs/study.md.
"""

from hybrid.study.spec import StudySpec, load_study, paper_study
from hybrid.study.store import Store

__all__ = ["Store", "StudySpec", "load_study", "paper_study"]
