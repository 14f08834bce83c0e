"""bench/pddlgym_survey.py's results file: a run with --only merges its rows into it."""

from __future__ import annotations

import json

import bench.pddlgym_survey as survey


def _row(domain: str, length: int) -> survey.Row:
    solved = {"status": "solved", "length": length, "seconds": 0.1}
    return survey.Row(domain, "problem1", 3, None, {"ok": True}, dict(solved), dict(solved))


def test_only_replaces_its_domains_rows_in_place(tmp_path, monkeypatch):
    monkeypatch.setattr(survey, "RESULTS", tmp_path / "pddlgym.json")
    survey.write_results([_row("zeta", 4), _row("alpha", 5), _row("mid", 6)], 60.0, 500.0)
    record = survey.write_results([_row("alpha", 7), _row("new", 2)], 10.0, 3.0, partial=True)
    stored = json.loads((tmp_path / "pddlgym.json").read_text())
    assert stored == record
    assert [r["domain"] for r in stored["rows"]] == ["zeta", "alpha", "mid", "new"]  # in their places
    assert [r["hybrid"]["length"] for r in stored["rows"]] == [4, 7, 6, 2]
    assert (stored["time_limit"], stored["seconds"], stored["updated"]) == (60.0, 500.0, ["alpha", "new"])
    assert stored["rows"][1]["verdict"] == "same optimum"
    again = survey.write_results([_row("mid", 6)], 10.0, 1.0, partial=True)
    assert again["updated"] == ["alpha", "mid", "new"] and len(again["rows"]) == 4
    whole = survey.write_results([_row("alpha", 5)], 60.0, 9.0)  # a full run writes only its own rows
    assert [r["domain"] for r in whole["rows"]] == ["alpha"] and "updated" not in whole
