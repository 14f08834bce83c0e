"""What hybrid is compared against: classical planners run through unified-planning on the same
files. Each entry of ``BASELINES`` takes a :class:`~hybrid.model.task.Task` and limits and returns
a :class:`~hybrid.planning.planner.PlanResult`, like hybrid's own planners, so the CLI, the tests and the
benchmarks treat them alike.
"""

from baselines.classical import fast_downward, pyperplan_astar, pyperplan_bfs

BASELINES = {
    "pyperplan": pyperplan_bfs,
    "pyperplan-astar": pyperplan_astar,
    "fd": fast_downward,
}

__all__ = ["BASELINES"]
