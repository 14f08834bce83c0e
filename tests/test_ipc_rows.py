"""bench/bench_ipc.py's one row type: every path (loaded and solved, refused, crashed, kept from a
lower limit) builds a CaseRow, and the results files' rows read back into one unchanged."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench.bench_ipc import CaseRow, HybridSide, _hybrid, _load, put_first, run_hybrid

ROADS = Path(__file__).parent / "pddl" / "roads"
RESULTS = Path(__file__).parent.parent / "bench" / "results"


def _problem() -> Path:
    return sorted((ROADS / "problems").glob("*.pddl"))[0]


def test_a_solved_case_is_a_case_row_with_its_plan_checked():
    row = _hybrid(ROADS / "domain.pddl", _problem(), 10.0, validate=False)
    assert isinstance(row, CaseRow) and row.loads is True and row.atoms > 0
    assert isinstance(row.hybrid, HybridSide)
    assert row.hybrid.status == "solved" and row.hybrid.replays is True and row.hybrid.clock == "cpu"
    data = row.to_json()
    assert data["hybrid"]["cost"] == row.hybrid.cost and "up_valid" not in data["hybrid"]
    assert CaseRow.from_json(json.loads(json.dumps(data))) == row


def test_a_refused_case_and_a_crashed_child_are_case_rows_too(tmp_path):
    broken = tmp_path / "domain.pddl"
    broken.write_text("(define (domain broken) (:action")
    task, row = _load(broken, _problem())
    assert task is None and isinstance(row, CaseRow) and row.loads is False and row.error
    assert set(row.to_json()) == {"loads", "error", "message", "where", "load_seconds", "load_cpu_seconds"}
    crashed = run_hybrid(ROADS / "domain.pddl", _problem(), 10.0, validate=False, wall=0.0)
    assert isinstance(crashed, CaseRow)
    assert crashed.crash is not None or crashed.hybrid is not None  # killed at once, or it was quicker


def _many_blocks(folder: Path, blocks: int) -> Path:
    """A blocksworld problem of ``blocks`` blocks for the project's domain (160: about 2 s of CPU to
    load, 51,520 operators)."""
    names = " ".join(f"b{i}" for i in range(blocks))
    init = " ".join(f"(ontable b{i}) (clear b{i})" for i in range(blocks))
    goal = " ".join(f"(on b{i} b{i + 1})" for i in range(blocks - 1))
    problem = folder / "many-blocks.pddl"
    problem.write_text(
        f"(define (problem many) (:domain blocksworld) (:objects {names} - block)"
        f" (:init {init} (handempty)) (:goal (and {goal})))"
    )
    return problem


def test_the_load_runs_under_a_cpu_limit_of_its_own(tmp_path):
    # as Fast Downward's translator under --translate-time-limit: a load past it is a limit row
    blocks = Path(__file__).parent.parent / "domains" / "blocksworld" / "domain.pddl"
    row = _hybrid(blocks, _many_blocks(tmp_path, 160), 10.0, validate=False, load_limit=0.05)
    assert row.loads is None and row.crash is None and row.load_limit_s == 0.05
    assert row.hybrid.status == "limit" and row.hybrid.message.startswith("load out of time (0.05 s of CPU")
    assert row.load_cpu_seconds < 1.0  # stopped by the alarm (0.3 s), not after the whole 2 s load
    assert CaseRow.from_json(json.loads(json.dumps(row.to_json()))) == row
    within = _hybrid(ROADS / "domain.pddl", _problem(), 10.0, validate=False, load_limit=10.0)
    assert within.loads is True and within.load_limit_s == 10.0 and within.hybrid.status == "solved"
    assert within.load_cpu_seconds is not None and within.load_cpu_seconds <= 10.0


def test_a_planner_side_kept_from_a_lower_limit_says_so():
    from bench.bench_ipc import run_case

    carried = _hybrid(ROADS / "domain.pddl", _problem(), 10.0, validate=False)
    case = {"domain": "domain.pddl", "problem": f"problems/{_problem().name}"}
    row = run_case(
        case,
        ROADS,
        60.0,
        False,
        fast_downward=False,
        validate=False,
        carried={**carried.to_json(), "limit_s": 10.0},
    )
    assert row.hybrid.from_limit_s == 10.0 and row.limit_s == 60.0 and row.hybrid.cost == carried.hybrid.cost


@pytest.mark.parametrize("name", ["ipc-60.json", "ipc-satisficing-60.json", "ipc-compiled.json"])
def test_the_results_rows_read_back_unchanged(name):
    path = RESULTS / name
    if not path.is_file():
        pytest.skip(f"{name} not in bench/results")
    for case, data in json.loads(path.read_text())["cases"].items():
        expected = {
            k: ({s: v for s, v in value.items() if v is not None} if k == "hybrid" else value)
            for k, value in data.items()
        }
        assert CaseRow.from_json(data).to_json() == expected, case


def test_run_first_moves_the_named_cases_to_the_front_in_the_order_named():
    cases = [{"id": f"d{n}/p0{n}"} for n in range(5)]
    ordered = put_first(cases, ["d3/p03", "d1/p01"])
    assert [c["id"] for c in ordered] == ["d3/p03", "d1/p01", "d0/p00", "d2/p02", "d4/p04"]
    with pytest.raises(SystemExit, match="names no chosen case: d9/p09"):
        put_first(cases, ["d9/p09"])
