"""Fast Downward through hybrid.planning.downward: what its exit codes mean (a limit of its
translator or of its search is a limit, not an error), the translator's own limits and time, and a
search stopped at its time limit reporting how far it got (its last progress line), as the IPC
survey's rows at the limit need."""

from __future__ import annotations

import pytest

from hybrid.planning import downward
from hybrid.testing.generators import write_problem

needs_fast_downward = pytest.mark.skipif(
    downward.driver() is None, reason="up-fast-downward is not installed"
)


@pytest.mark.parametrize(
    ("exit_code", "status", "message"),
    [
        (0, "solved", ""),
        (10, "unsolvable", ""),
        (11, "unsolvable", ""),
        (20, "limit", "translator out of memory"),
        (21, "limit", "translator out of time"),
        (22, "limit", "out of memory"),
        (23, "limit", "out of time"),
        (24, "limit", "out of time"),
        (34, "unsupported", ""),
        (1, "error", ""),
        (30, "error", ""),  # its translator's critical error (a crash)
        (-9, "error", ""),
    ],
)
def test_exit_codes_read_as_fast_downward_documents_them(exit_code, status, message):
    assert downward.status_of(exit_code) == (status, message)


@needs_fast_downward
def test_a_solved_run_records_its_translator_time(tmp_path):
    domain, problem = write_problem(tmp_path, "blocksworld", 4)
    result = downward.run(domain, problem, search_seconds=10)
    assert result.status == "solved" and result.exit_code == 0
    assert result.translate_seconds is not None and 0 <= result.translate_seconds < 10
    assert result.to_dict()["translate_seconds"] == result.translate_seconds


@needs_fast_downward
def test_a_translator_out_of_memory_is_a_limit(tmp_path):
    # 60 blocks: 7,260 operators, more than 40 MB of the translator's Python (it stops in 1-4 s)
    domain, problem = write_problem(tmp_path, "blocksworld", 60)
    result = downward.run(domain, problem, search_seconds=5, translate_seconds=60, memory="40M")
    assert (result.status, result.exit_code, result.message) == ("limit", 20, "translator out of memory")
    assert result.translate_seconds is None and result.expanded is None


@needs_fast_downward
@pytest.mark.slow  # 1 s of the translator's CPU and the driver's start: 3-4 s of CPU, 6-15 s under load
def test_the_translator_runs_under_its_own_time_limit(tmp_path):
    domain, problem = write_problem(tmp_path, "blocksworld", 60)  # over 1 s of translation
    result = downward.run(domain, problem, search_seconds=60, translate_seconds=1)
    assert (result.status, result.exit_code, result.message) == ("limit", 21, "translator out of time")
    assert result.translate_seconds is None


@needs_fast_downward
@pytest.mark.slow  # Fast Downward's translator and 1 s of its search: 4-5 s of CPU, 14 s at a load of 9
def test_a_search_stopped_at_the_limit_reports_its_expansions_so_far(tmp_path):
    domain, problem = write_problem(tmp_path, "blocksworld", 20)  # far beyond 1 s of A* with LM-cut
    result = downward.run(domain, problem, search_seconds=1, searches=("astar(lmcut())",))
    assert result.status == "limit" and result.message.startswith("out of time (at least ")
    assert result.expanded is not None and result.expanded > 0
    assert f"{result.expanded:,} expansions" in result.message
    assert result.translate_seconds is not None
