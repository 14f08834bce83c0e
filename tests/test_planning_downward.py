"""Fast Downward through hybrid.planning.downward: a search stopped at its time limit reports how far
it got (its last progress line), as the IPC survey's rows at the limit need."""

from __future__ import annotations

import pytest

from hybrid.planning import downward
from hybrid.testing.generators import write_problem

pytestmark = pytest.mark.skipif(downward.driver() is None, reason="up-fast-downward is not installed")


@pytest.mark.slow  # Fast Downward's translator and 1 s of its search: 4-5 s of CPU, 14 s at a load of 9
def test_a_search_stopped_at_the_limit_reports_its_expansions_so_far(tmp_path):
    domain, problem = write_problem(tmp_path, "blocksworld", 20)  # far beyond 1 s of A* with LM-cut
    result = downward.run(domain, problem, search_seconds=1, searches=("astar(lmcut())",))
    assert result.status == "limit" and result.message.startswith("out of time (at least ")
    assert result.expanded is not None and result.expanded > 0
    assert f"{result.expanded:,} expansions" in result.message
