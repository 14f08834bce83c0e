"""The names users type for planners: hybrid's own and the baselines', in one place.

It sits above :mod:`hybrid.planning` and ``baselines/`` (which imports the planning package for
``PlanResult`` and ``Limits``), so that neither of them imports the other's registry. The CLI's
``--planner`` choices and the parametrized tests read :data:`PLANNER_NAMES`.
"""

from __future__ import annotations

from hybrid.errors import UsageError
from hybrid.model.task import Task
from hybrid.planning.planner import PLANNERS, Limits, PlanResult

BASELINE_NAMES = ("pyperplan", "pyperplan-astar", "fd")  # the keys of baselines.BASELINES
PLANNER_NAMES = (*PLANNERS, *BASELINE_NAMES)


def plan(task: Task, planner: str = "astar", limits: Limits = Limits(), **options) -> PlanResult:
    """Run one of hybrid's own planners (``PLANNERS``) or a baseline (``pyperplan``, ``fd``)."""
    if planner in PLANNERS:
        return PLANNERS[planner](task, limits, **options)
    if planner in BASELINE_NAMES:
        from baselines import BASELINES  # unified-planning is imported only when a baseline runs

        return BASELINES[planner](task, limits, **options)
    raise UsageError(f"unknown planner {planner!r}", hint=f"choose one of {', '.join(PLANNER_NAMES)}")
