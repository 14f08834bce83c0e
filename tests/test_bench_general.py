"""bench/bench_general.py's table from a results dict: solved counts, the length ratios against the
optimum and against the satisficing plan kept apart, a system that raised or did not run, and a
domain left partway; the order problems run in, and one real domain run (hybrid's learner alone, a second of
training) resumed from its saved learner and cells."""

from __future__ import annotations

import pytest

from bench.bench_general import PRESETS, SYSTEMS, DomainPlan, _cell, run_domain, run_order, table


def _problem(size: int, results: dict, optimal: int | None, satisficing: int | None = None) -> dict:
    return {
        "size": size,
        "problem": f"p-{size}.pddl",
        "optimal_length": optimal,
        "satisficing_length": satisficing,
        "results": results,
    }


def _solved(length: int, expanded: int | None = None) -> dict:
    return {"solved": True, "length": length, "cpu_s": 0.1, "stopped": None, "expanded": expanded}


FAILED = {"solved": False, "length": None, "cpu_s": 0.1, "stopped": "cycle"}
# the systems' availability in the real runs below: hybrid's learner alone
HYBRID_ONLY = {system: None for system in SYSTEMS} | {"rgnn": "off here", "wl-gbfs": "off here"}


def _results(preset: str, settings: dict, domains: dict) -> dict:
    """A results file's contents as bench_general writes them, for :func:`table`."""
    return {"preset": preset, "date": "D", "machine": "M", "settings": settings, "domains": domains}


def _smoke_settings(domains: dict, **more) -> dict:
    """The smoke preset on ``domains`` with a second of training and no flat DQN."""
    smoke = {k: v for k, v in PRESETS["smoke"].items() if k != "domains"}
    return {**smoke, "domains": domains, "budget_s": {"default": 1.0}, "dqn_problems": 0, **more}


def test_a_cell_counts_and_keeps_the_two_ratios_apart():
    rows = [
        _problem(10, {"hybrid": _solved(12, 30)}, optimal=10),
        _problem(10, {"hybrid": _solved(9, 50)}, optimal=None, satisficing=10),
        _problem(10, {"hybrid": FAILED}, optimal=8),
    ]
    assert _cell(rows, "hybrid") == "2/3 (1.20x, 0.90x sat., 40 exp.)"
    assert _cell(rows, "rgnn") == "-"
    raised = [_problem(10, {"rgnn": {"error": "ValueError: x"}}, optimal=3)]
    assert _cell(raised, "rgnn") == "error (see the JSON)"
    assert _cell([_problem(10, {"wl-gbfs": {"not_available": "wlplan missing"}}, 3)], "wl-gbfs") == (
        "not available"
    )
    no_plan = {"not_run": "A* gave no optimal plan within 3 s"}
    assert _cell([_problem(10, {"flat-dqn": no_plan}, None)], "flat-dqn") == f"not run ({no_plan['not_run']})"


def test_the_table_has_a_row_per_size_and_notes_a_partial_domain():
    settings = {k: v for k, v in PRESETS["medium"].items() if k != "domains"}
    domain = {
        "budget_s": 30.0,
        "train": [[2, 3]],
        "test": [[12, 3], [20, 3]],
        "training": {"hybrid": {"cpu_s": 40.0, "labelled_states": 100, "steps": 7}},
        "problems": [_problem(12, {s: FAILED for s in SYSTEMS}, optimal=20)],
        "finished": False,
    }
    text = table(_results("medium", settings, {"ferry": domain}))
    rows = [line for line in text.splitlines() if line.startswith("| ferry |")]
    assert len(rows) == 2  # one for the results (size 20 has none yet), one for the training
    assert rows[0].startswith("| ferry | 2x3 (run stopped partway) | 12 | 1 | 0/1 |")
    assert "hybrid's training on ferry ran past the budget (40 s)" in text
    assert "hybrid preset, capped at 5,000 iterations with 10 demonstrations" in text


def test_the_first_problems_of_every_size_run_first():
    tests = [(s, f"p{s}-{i}", None) for s in (10, 20) for i in range(3)]
    assert [p for _, p, _ in run_order(tests, 2)] == ["p10-0", "p10-1", "p20-0", "p20-1", "p10-2", "p20-2"]
    assert run_order(tests, None) == tests


@pytest.mark.slow  # a real domain run: about 40 s under load
def test_a_domain_resumes_from_its_saved_learner_and_cells(tmp_path):
    """A real run of one domain (hybrid's learner alone, 1 s of CPU), then a cell taken away: the
    resumed run loads the saved learner (the same training report) and runs that cell only."""
    settings = _smoke_settings({"blocksworld": ([(3, 2)], [(4, 2)])}, first_pass=1)
    saved = []
    first = run_domain("blocksworld", settings, HYBRID_ONLY, tmp_path, saved.append, per_size=1)
    assert not first["finished"] and len(first["problems"]) == 1
    first = run_domain("blocksworld", settings, HYBRID_ONLY, tmp_path, saved.append, first)
    assert first["finished"] and len(first["problems"]) == 2
    training = first["training"]["hybrid"]
    kept = first["problems"][0]["results"]["hybrid-gbfs"]
    del first["problems"][1]["results"]["hybrid"]
    first["finished"] = False
    again = run_domain("blocksworld", settings, HYBRID_ONLY, tmp_path, saved.append, first)
    assert again["training"]["hybrid"] is training  # loaded, not trained again
    assert again["problems"][0]["results"]["hybrid-gbfs"] is kept
    assert "solved" in again["problems"][1]["results"]["hybrid"]
    assert again["finished"] and saved[-1] is again


@pytest.mark.slow  # a real domain run: about 40 s under load
def test_a_domain_plan_gives_hybrid_unlabelled_problems_of_its_sizes(tmp_path):
    """A domain plan's unlabelled sizes reach hybrid's training (the Bellman term on generated
    problems) and the table's training column."""
    settings = _smoke_settings({"blocksworld": DomainPlan([(3, 2)], [(4, 1)], (5,), 1)})
    result = run_domain("blocksworld", settings, HYBRID_ONLY, tmp_path, lambda _: None)
    training = result["training"]["hybrid"]
    assert training["unlabelled_sizes"] == [5] and training["unlabelled_count"] == 1
    assert training["options"]["bellman_weight"] == 1.0  # the term on, with no weight given
    assert result["unlabelled"] == [[5], 1]
    text = table(_results("smoke", settings, {"blocksworld": result}))
    row = next(line for line in text.splitlines() if line.startswith("| blocksworld | 3x2"))
    assert row.startswith("| blocksworld | 3x2; unlabelled 5 x1 | 4 | 1 |")


def test_a_plain_pair_reads_as_a_plan_and_the_issue_presets_have_its_domains():
    assert DomainPlan(*([(3, 2)], [(4, 2)])).unlabelled == ()
    for preset in ("target", "table"):  # the issue's seven domains
        assert set(PRESETS[preset]["domains"]) == set(PRESETS["scale"]["domains"])
