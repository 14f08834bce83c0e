"""Every domain shipped in the pddlgym package, dropped into a domains folder: it plans (with Fast
Downward's optimal length where both answer) or it is refused with the right error class
(unsupported for a feature hybrid does not model, a syntax error for a file that unified-planning's
reader cannot read either).

Slow (``pytest -m slow``): one ``hybrid`` process per step, as bench/pddlgym_survey.py runs them
(that script writes the table of docs/domains.md). Skipped when pddlgym is not installed (it is in
the ``bench`` extra). Speed is not checked here: a domain that hybrid does not solve within the
limit where Fast Downward does is a row of the table, not a failure. The limit per planner is
``$HYBRID_SURVEY_TIME_LIMIT`` seconds (default 20).
"""

from __future__ import annotations

import importlib.util
import os
import sys

import pytest

from .conftest import ROOT

_spec = importlib.util.spec_from_file_location("pddlgym_survey", ROOT / "bench" / "pddlgym_survey.py")
survey = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("pddlgym_survey", survey)  # its dataclasses look their module up there
_spec.loader.exec_module(survey)

SOURCE = survey.pddlgym_folder()
TIME_LIMIT = float(os.environ.get("HYBRID_SURVEY_TIME_LIMIT", "20"))


def _domains():
    if SOURCE is None:
        return [
            pytest.param(None, marks=pytest.mark.skip(reason="pddlgym is not installed (the bench extra)"))
        ]
    return sorted(p.stem for p in SOURCE.glob("*.pddl"))


@pytest.mark.slow
@pytest.mark.parametrize("name", _domains())
def test_pddlgym_domain_plans_or_is_refused_rightly(name, tmp_path):
    folder = survey.drop_in(SOURCE, tmp_path / "domains", [name])[name]
    env = survey.environment(tmp_path / "domains", tmp_path / "cache")
    row = survey.survey_domain(name, folder, TIME_LIMIT, env)
    if row.problem is None:
        pytest.skip("pddlgym ships no problem for this domain")
    if row.malformed:
        return  # a syntax error that unified-planning's reader finds too: the right refusal
    if row.expected_refusal:
        assert not row.load["ok"] and row.load["error"] == "unsupported", (row.expected_refusal, row.load)
        return
    assert row.load["ok"], f"deterministic PDDL that does not load: {row.load}"
    assert row.hybrid["status"] in ("solved", "unsolvable", "limit"), row.hybrid
    ours, theirs = row.hybrid["status"], row.fast_downward.get("status")
    if ours == "solved" and theirs == "solved":
        assert row.hybrid["length"] == row.fast_downward["length"], (row.hybrid, row.fast_downward)
    assert not (ours == "unsolvable" and theirs == "solved"), (row.hybrid, row.fast_downward)
    assert not (ours == "solved" and theirs == "unsolvable"), (row.hybrid, row.fast_downward)
