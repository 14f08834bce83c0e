"""bench/bench_gbfs_learned.py: gbfs-learned and LM-cut A* side by side on generated blocksworld
problems, every plan replayed, the rows resumable, the docs table from them."""

from __future__ import annotations

import json

import bench.bench_gbfs_learned as bench
from hybrid.general import train_general
from hybrid.general.generators import domain_file, write_problems


def test_both_planners_run_on_each_problem_and_the_table_counts_them(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "OUT", tmp_path / "gbfs-learned.json")
    problems = write_problems("blocksworld", 3, 3, seed=1, out=tmp_path / "train")
    run = tmp_path / "run"
    train_general(domain_file("blocksworld"), problems, seed=0, out=run, steps=30, layers=3, width=8)
    rows = bench.measure(run, [4], count=2, seed=0, limit_s=20.0, rows=[])
    assert sorted((r["problem"], r["planner"]) for r in rows) == [
        (f"blocksworld-4-00{i}", planner) for i in (1, 2) for planner in ("astar", "gbfs-learned")
    ]
    assert all(r["replays"] for r in rows if r["status"] == "solved")
    assert {r["status"] for r in rows if r["planner"] == "astar"} == {"solved"}
    # a second run with the rows already there runs nothing more
    assert bench.measure(run, [4], count=2, seed=0, limit_s=20.0, rows=list(rows)) == rows
    table = bench.table(json.loads(bench.OUT.read_text()))
    assert "| 4 | 2 |" in table and "fewer expansions or A* unsolved" in table


def test_another_model_keeps_astars_rows_at_the_same_limit():
    rows = [
        {"problem": "blocksworld-4-001", "planner": "gbfs-learned"},
        {"problem": "blocksworld-4-001", "planner": "astar"},
    ]
    before = {"model": "a", "limit_cpu_s": 60.0, "rows": rows}
    assert bench.resumed_rows(before, "a", 60.0) == rows
    assert bench.resumed_rows(before, "b", 60.0) == rows[1:]
    assert bench.resumed_rows(before, "a", 20.0) == [] and bench.resumed_rows({}, "a", 60.0) == []
