"""Constants shared by the compiled A*'s driver and its numba kernels (no numba here)."""

INF = 1 << 62  # the compiled core's infinity (an int64); the Python heuristics' math.inf
UNKNOWN = -1  # a stored state whose heuristic is not computed yet
# max-lmcut-facts: PARTIAL - h, LM-cut h known and the fact landmarks' value not yet (see kernels.search)
PARTIAL = -2

# what one chunk of the search ended with
_CONTINUE, _SOLVED, _EXHAUSTED, _GROW, _NODE_LIMIT, _TIME_CHECK, _GROW_LANDMARKS = 0, 1, 2, 3, 4, 5, 6
# the positions in the counters array (the last four: the stubborn sets' switch-off rule's counts,
# as hybrid.planning.pruning.Pruning keeps them; _PRUNE_OFF_AFTER 0 while they run)
(
    _N_STATES,
    _HEAP_SIZE,
    _COUNTER,
    _EXPANDED,
    _EVALUATIONS,
    _FOUND,
    _STAMP,
    _PRUNE_CALLS,
    _PRUNE_APPLICABLE,
    _PRUNE_KEPT,
    _PRUNE_OFF_AFTER,
    _SECOND_EVALUATIONS,  # max-lmcut-facts: the fact-landmark passes (at most the evaluations)
) = range(12)
N_COUNTERS = 12
