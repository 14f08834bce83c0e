"""bench/bench_planning.py: every mode ends in one publish step (the JSON, the table printed, the
docs section when asked), --before runs the compiled A* under two checkouts side by side, and
--task-planner sets run_astar per start beside one TaskPlanner."""

from __future__ import annotations

import json

import pytest

from bench.bench_planning import (
    before_after_markdown,
    measure_before_after,
    measure_task_planner,
    publish,
    task_planner_markdown,
)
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


def test_task_planner_mode_searches_alike_from_every_start_and_tables_each_problem():
    pytest.importorskip("numba", reason="the compiled core needs numba (the 'learn' extra)")
    report = measure_task_planner(steps=3, seed=0)
    assert set(report["results"]) == {
        f"kitchen/{name}"
        for name in ("boil-water", "make-ramen", "make-affogato", "clean-kitchen", "make-breakfast")
    }
    for row in report["results"].values():
        assert row["same_searches"] and row["starts"] == 4
        assert 0 < row["task_planner_first_call_cpu_s"] <= row["task_planner_cpu_s"]
    table = task_planner_markdown(report)
    assert "--task-planner --steps 3 --seed 0`" in table and "| kitchen/boil-water | 14 | 4 |" in table


def test_the_hardest_searches_table_has_a_row_per_search_and_a_cell_per_node_limit():
    from bench.bench_planning import HARDEST_NODE_LIMITS, veil500_hardest_markdown

    entry = {"status": "limit", "lower_bound": 9, "evaluations": 1870, "cpu_s": 0.33}
    row = {
        "room": "kitchen6",
        "objective": "Making Affogato",
        "goal_atoms": 3,
        "relevant_operators": 1063,
        "lmcut_initial": 6,
        "hmax_initial": 4,
        "gbfs_cost": 14,
        "compiled": [entry] * len(HARDEST_NODE_LIMITS),
        "orbit_search": {**entry, "status": "solved", "lower_bound": 14},
        "largest_class": 10,
    }
    report = {"date": "d", "python": "p", "machine": "m", "command": "c", "searches": 268, "scan_nodes": 3000}
    table = veil500_hardest_markdown({**report, "results": [row]})
    last = table.splitlines()[-1]
    assert last.startswith("| kitchen6 | Making Affogato | 3 | 1,063 | 6 / 4 | 14 | 9 (1,870, 0.33) |")
    assert last.endswith("| solved 14 (1,870, 0.33) | 10 |")
    assert last.count("|") == table.splitlines()[2].count("|")


def test_the_hardest_searches_full_table_shows_each_search_hplus_and_each_downward_configuration():
    from bench.bench_planning import HARDEST_NODE_LIMITS, veil500_hardest_markdown

    entry = {"status": "limit", "lower_bound": 9, "evaluations": 1870, "cpu_s": 0.33}
    solved = {
        "status": "solved",
        "cost": 14,
        "lower_bound": 14,
        "expanded": 14,
        "evaluations": 285,
        "cpu_s": 0.104,
    }
    row = {
        "room": "kitchen6",
        "objective": "Making Affogato",
        "goal_atoms": 3,
        "relevant_operators": 1063,
        "lmcut_initial": 7,
        "hmax_initial": 4,
        "gbfs_cost": 14,
        "compiled": [entry] * len(HARDEST_NODE_LIMITS),
        "orbit_search": entry,
        "largest_class": 10,
        "compiled_full": {**solved, "expanded": 19169, "cpu_s": 22.6},
        "compiled_by_heuristic": {"lmcut-facts": solved},
        "hplus_initial": {"status": "limit", "value": 13, "expanded": 50000, "cpu_s": 60.3},
        "downward": {
            "lmcut": {
                "status": "unsupported",
                "message": "x | This configuration does not support axioms! | y",
            },
            "hmax": {"status": "limit", "expanded": 298787, "run_cpu_s": 60.1, "message": ""},
        },
    }
    report = {
        "date": "d",
        "python": "p",
        "machine": "m",
        "command": "c",
        "searches": 268,
        "scan_nodes": 3000,
        "full_search_cpu_s": 60.0,
        "downward_searches": {"lmcut": "astar(lmcut())", "hmax": "astar(hmax())"},
        "added": {
            "lmcut-facts": {
                "command": "python -m bench.bench_planning --add-heuristic lmcut-facts",
                "date": "d",
            }
        },
        "results": [row],
    }
    lines = veil500_hardest_markdown(report).splitlines()
    assert lines[-1] == (
        "| kitchen6 | Making Affogato | cost 14, 19,169 exp., 22.60 s | cost 14, 14 exp., 0.10 s | "
        "at least 13 (stopped, 60.3 s) | refused (This configuration does not support axioms) | "
        "limit: 298,787 exp., 60.1 s |"
    )
    assert lines[-3].count("|") == lines[-1].count("|")
    assert "--add-heuristic lmcut-facts" in "\n".join(lines)


def test_a_veil500_room_gets_its_goal_written_in_for_fast_downward(tmp_path):
    from types import SimpleNamespace

    from bench.bench_planning import _problem_with_goal
    from hybrid.model.task import Atom

    problem = tmp_path / "room.pddl"
    problem.write_text("(define (problem room) (:domain d) (:init (on a b)) (:goal (and)))\n")
    task = SimpleNamespace(atoms=(Atom("on", ("a", "b")), Atom("hot", ("a",)), Atom("clean", ("b",))))
    out = _problem_with_goal(problem, task, (0b010, 0b100), tmp_path / "goal.pddl")
    assert "(:goal (and (hot a) (not (clean b))))" in out.read_text()
    with pytest.raises(SystemExit, match="no empty"):
        _problem_with_goal(out, task, (0b010, 0), tmp_path / "again.pddl")
