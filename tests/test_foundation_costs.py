"""bench_foundation's cost part (``--costs``): a cost case is measured beside its unit-cost twin
(the same lifted task grounded without the metric), and the summary sets each cost case against
the unit-cost cases of its size. Run on tests/pddl/roads (a tiny cost domain) and the project's
blocksworld, with samples short enough for the default suite."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.bench_foundation import COST_MEASURES, cost_case_rates, cost_markdown, cost_summary

ROOT = Path(__file__).resolve().parent.parent
ROADS = (ROOT / "tests/pddl/roads/domain.pddl", ROOT / "tests/pddl/roads/problems/detour.pddl")
BLOCKS = (ROOT / "domains/blocksworld/domain.pddl", ROOT / "domains/blocksworld/problems/invert-4.pddl")


@pytest.fixture(scope="module")
def measured(tmp_path_factory) -> dict[str, dict]:
    mp = pytest.MonkeyPatch()
    mp.setenv("HYBRID_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    try:
        return {
            "roads": {"problem": "detour.pddl", **cost_case_rates(*ROADS, seconds=0.02, repeats=1)},
            "blocks": {"problem": "invert-4.pddl", **cost_case_rates(*BLOCKS, seconds=0.02, repeats=1)},
        }
    finally:
        mp.undo()


def test_a_cost_case_is_measured_beside_its_twin(measured):
    roads = measured["roads"]
    assert roads["unit_costs"] is False and roads["cost_range"][1] > 1
    for measure, _ in COST_MEASURES:
        assert roads[measure] > 0 and roads[f"twin_{measure}"] > 0
    blocks = measured["blocks"]
    assert blocks["unit_costs"] is True and "twin_ground_cpu_ms" not in blocks


def test_the_summary_sets_cost_cases_against_unit_cost_neighbours(measured):
    roads, blocks = measured["roads"], measured["blocks"]
    assert blocks["operators"] / 2 <= roads["operators"] <= blocks["operators"] * 2  # neighbours (32, 40)
    summary = cost_summary(measured)
    for measure, _ in COST_MEASURES:
        m = summary[measure]
        assert m["twin_ratio_median"] == pytest.approx(roads[measure] / roads[f"twin_{measure}"])
        assert m["neighbour_ratios"] == {"roads": pytest.approx(roads[measure] / blocks[measure])}
        assert m["met"] == (min(m["twin_ratio_median"], m["neighbour_ratio_median"]) >= 0.8)
    report = {
        "date": "2026-12-24",
        "machine": "test",
        "python": "3",
        "command": "python -m bench.bench_foundation --costs",
        "repeats": 1,
        "seconds_per_sample": 0.02,
        "neighbour_factor": 2.0,
        "within": 0.8,
        "summary": summary,
        "results": measured,
    }
    table = cost_markdown(report)
    assert "| roads/detour |" in table and "blocks/invert-4" not in table
