"""bench/bench_planning.py: every mode ends in one publish step (the JSON, the table printed, the
docs section when asked), and --before runs the compiled A* under two checkouts side by side."""

from __future__ import annotations

import json

import pytest

from bench.bench_planning import before_after_markdown, measure_before_after, publish
from bench.common import ROOT


def test_publish_writes_the_report_and_only_the_section_it_is_given(tmp_path, capsys):
    page = tmp_path / "page.md"
    page.write_text("# Page\n\n<!-- mode:start -->\nold table\n<!-- mode:end -->\n\nprose\n")
    publish({"figure": 1}, tmp_path / "results" / "mode.json", "| new table |", ("mode", page))
    assert json.loads((tmp_path / "results" / "mode.json").read_text()) == {"figure": 1}
    assert "| new table |" in capsys.readouterr().out
    text = page.read_text()
    assert "old table" not in text and "| new table |" in text and text.endswith("prose\n")

    publish({"figure": 2}, tmp_path / "other.json", "| another |")  # no docs asked: the page unchanged
    assert page.read_text() == text
    assert json.loads((tmp_path / "other.json").read_text()) == {"figure": 2}


@pytest.mark.slow  # two fresh processes loading the compiled core: 6-10 s of CPU
def test_before_after_on_the_same_code_is_the_same_search():
    report = measure_before_after(ROOT, rounds=1, limit=60.0)
    assert set(report["results"]) == {"blocksworld-12", "gripper-8"}
    for row in report["results"].values():
        assert row["same_search"] and row["after"]["status"] == "solved"
        assert row["after"]["expanded"] == row["before"]["expanded"] > 0
        assert row["after_over_before"] > 0
    table = before_after_markdown(report)
    blocks = report["results"]["blocksworld-12"]["after"]
    assert f"| blocksworld-12 | {blocks['cost']} | {blocks['expanded']:,} |" in table
