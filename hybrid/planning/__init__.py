"""Planning on the shared model: search, heuristics, relevance, pruning and exact values.

* :mod:`~hybrid.planning.planner`: ``PlanResult``, ``Status``, ``Limits``; breadth-first search
  and A* (the ``PLANNERS`` registry), optimal on any task the model holds; ``cpu_limit``, a block
  held to a CPU budget (the searches' alarm, for callers such as a policy rollout);
* :mod:`~hybrid.planning.satisficing`: gbfs, weighted A* and anytime search (the ``SATISFICING``
  registry), plans where an optimal one is out of reach, never called optimal unless proven;
* :mod:`~hybrid.planning.heuristics`: blind, hmax and LM-cut on the delete relaxation;
  :mod:`~hybrid.planning.relaxed_plan`: h_FF and its preferred operators (satisficing search);
* :mod:`~hybrid.planning.relevance`: projection onto what the goal can use, and implied precondition
  clauses dropped (both keep optimal plans);
* :mod:`~hybrid.planning.pruning`: strong stubborn sets (partial-order reduction);
* :mod:`~hybrid.planning.dominance`: dominance pruning on atoms only ever asked for true;
* :mod:`~hybrid.planning.symmetry`: interchangeable objects, one state per orbit (orbit search);
* :mod:`~hybrid.planning.exact`: the reachable state graph, true distances, optimal returns;
* :mod:`~hybrid.planning.compiled`: A* at compiled speed (numba); ``TaskPlanner``, its set-up built
  once per task for many searches (from many start states, for several goals).

Running a planner by name, hybrid's or a baseline's, is :func:`hybrid.registry.plan`: the registry
sits above both this package and ``baselines/``, so neither imports the other's registry.
"""

from hybrid.planning.compiled import TaskPlanner
from hybrid.planning.planner import (
    PLANNERS,
    Limits,
    PlanResult,
    Status,
    TimeLimit,
    TimeUp,
    astar,
    bfs,
    cpu_limit,
    execute,
)

__all__ = [
    "PLANNERS",
    "Limits",
    "PlanResult",
    "Status",
    "TaskPlanner",
    "TimeLimit",
    "TimeUp",
    "astar",
    "bfs",
    "cpu_limit",
    "execute",
]
