"""A* at compiled speed: the search core of :mod:`hybrid.planning.planner` compiled with numba.

The same A* as ``planner.astar(task, heuristic=..., reduce=..., dominance=False, symmetry=False)``
(the Python reference, which stays the definition): the same deferred evaluation (a child is queued
with its parent's f, or the cost of the parent's landmarks it keeps, and gets its own heuristic
value when first popped), the same queue order (f, then larger g, then first queued), the same
heuristics (blind, hmax, LM-cut from scratch and incremental from the parent's landmarks, with
LM-cut's tie rule between preconditions of highest hmax), strong stubborn sets with the same choices
and the same rule that stops them when they prune little (:class:`~hybrid.planning.pruning.SwitchOff`),
unit and general action costs, conditional effects and disjunctive preconditions. So it expands the
same states in the same order and finds the same plan; ``tests/test_compiled.py`` holds it to that
on random tasks and on the domains' problems.

What is compiled: successor generation over the operators' masks (a state is ``W`` 64-bit words),
the closed set (an open-addressing hash table over a pool of states), the open list (a binary
heap), hmax and LM-cut over the delete relaxation that :class:`~hybrid.planning.heuristics.RelaxedTask`
builds and the stubborn sets over the interference that :class:`~hybrid.planning.pruning.StubbornSets`
computes (their lists and masks become flat arrays and bitsets: each is built in one place). The
search runs in chunks of expansions: between two chunks Python checks the clock and grows the
arrays, so the time limit and the planner's alarm hold as they do for the Python search.

Derived predicates (``task.axioms``): every successor's derived atoms are computed again in the
core from the stratified rules (semi-naive, as :class:`~hybrid.model.axioms.AxiomEvaluator`), the
heuristics read the axioms' zero-cost relaxed rules that ``RelaxedTask`` builds, and no stubborn
sets run (:func:`~hybrid.planning.planner.prunes_with_axioms`), as in the Python A*.

Not compiled: dominance pruning and orbit search (a call asking for them by name runs the Python
A*). numba is imported
lazily: without it :func:`unavailable_reason` says why and :func:`run_astar` runs the Python A*. The
first call in a fresh environment compiles the core (numba's ``cache=True`` keeps the machine code
beside the kernels for later processes; docs/planning.md has the cost); :func:`warm_up` does it
before a search's clock starts.

Many searches on one task (from many start states, for several goals): :class:`TaskPlanner` builds
the set-up that :func:`run_astar` builds on every call (the projection, :class:`PreparedTask`) once
and gives the same results.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from hybrid.model.task import Task
from hybrid.planning.compiled.codes import (
    _EVALUATIONS,
    _EXHAUSTED,
    _EXPANDED,
    _FOUND,
    _GROW,
    _GROW_LANDMARKS,
    _HEAP_SIZE,
    _N_STATES,
    _NODE_LIMIT,
    _PRUNE_APPLICABLE,
    _PRUNE_KEPT,
    _PRUNE_OFF_AFTER,
    _SECOND_EVALUATIONS,
    _SOLVED,
    INF,
    N_COUNTERS,
    UNKNOWN,
)
from hybrid.planning.pruning import SWITCH_OFF, SwitchOff
from hybrid.planning.relevance import Projection, implied_atoms, relevant_projection, without_implied_clauses
from hybrid.text import count

CHUNK_EXPANSIONS = 4096  # expansions between two clock checks
LANDMARK_STORE = (4096, 65536)  # the incremental LM-cut's first room: landmarks, list entries
# the Python names
HEURISTIC_KINDS = {
    "blind": 0,
    "hmax": 1,
    "lmcut-plain": 2,
    "lmcut": 3,
    "lmcut-facts": 4,
    "max-lmcut-facts": 5,
    "lmcut-facts-incremental": 6,
}


def unavailable_reason() -> str | None:
    """Why the compiled core cannot run here (None: it can)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return "numba is not installed (pip install numba, or the 'learn' extra): A* runs in Python"
    return None


def available() -> bool:
    return unavailable_reason() is None


def supports(task: Task) -> str | None:
    """Why the compiled core does not take ``task`` (None: it does)."""
    return unavailable_reason()


# -- the task as arrays ------------------------------------------------------------------------


def _words(mask: int, n_words: int) -> np.ndarray:
    return np.frombuffer(mask.to_bytes(8 * n_words, "little"), dtype=np.uint64).copy()


def _rows(masks: list[int], n_words: int) -> np.ndarray:
    out = np.zeros((len(masks), n_words), dtype=np.uint64)
    for i, mask in enumerate(masks):
        out[i] = _words(mask, n_words)
    return out


def _csr(lists) -> tuple[np.ndarray, np.ndarray]:
    starts = np.zeros(len(lists) + 1, dtype=np.int64)
    starts[1:] = np.cumsum([len(x) for x in lists])
    flat = np.fromiter((v for x in lists for v in x), dtype=np.int64, count=int(starts[-1]))
    return starts, flat


def _axiom_arrays(task: Task, w: int) -> tuple:
    """The task's axioms as :func:`~hybrid.planning.compiled.kernels.derive` reads them: the
    derived atoms' mask, the rules sorted by stratum (``stratum_start`` bounds each stratum's), each
    rule's head and condition, and per atom the rules of its own stratum whose positive condition
    reads it (the semi-naive agenda's triggers, as :class:`~hybrid.model.axioms.AxiomEvaluator`'s).
    Empty arrays (no strata) on a task without axioms."""
    rules = sorted(task.axioms, key=lambda axiom: axiom.stratum)
    strata = sorted({axiom.stratum for axiom in rules})
    stratum_start = np.array(
        [*(next(i for i, a in enumerate(rules) if a.stratum == level) for level in strata), len(rules)]
        if rules
        else [0],
        dtype=np.int64,
    )
    heads_of: dict[int, int] = {}  # stratum -> mask of the atoms its rules derive
    for axiom in rules:
        heads_of[axiom.stratum] = heads_of.get(axiom.stratum, 0) | 1 << axiom.atom
    triggers: list[list[int]] = [[] for _ in range(len(task.atoms))]
    for index, axiom in enumerate(rules):
        inside = axiom.condition_true & heads_of[axiom.stratum]
        while inside:
            low = inside & -inside
            inside ^= low
            triggers[low.bit_length() - 1].append(index)
    trigger_start, trigger_rules = _csr(triggers)
    return (
        _words(task.derived_atoms, w),
        stratum_start,
        np.array([axiom.atom for axiom in rules], dtype=np.int64),
        _rows([axiom.condition_true for axiom in rules], w),
        _rows([axiom.condition_false for axiom in rules], w),
        trigger_start,
        trigger_rules,
    )


@dataclass(frozen=True)
class CompiledTask:
    """A task's operators, goal and delete relaxation as the arrays the core reads."""

    n_words: int
    model: tuple  # (clause_start, clause_pos, clause_neg, add, delete, cond_start, cond_true,
    #               cond_false, cond_add, cond_delete, cost, goal_pos, goal_neg, and the axioms':
    #               derived, stratum_start, rule_head, rule_true, rule_false, trigger_start, triggers)
    relaxed: tuple  # (pre_start, pre, add_start, add, owner, budget, consumers_start, consumers,
    #                 achievers_start, achievers, owned_start, owned, negated_source, negated_atom,
    #                 sizes: [n_relaxed_atoms, goal_atom, init_atom, n_task_atoms], operator_start)
    cheapest: int  # blind search's estimate off the goal

    @classmethod
    def of(cls, task: Task) -> CompiledTask:
        from hybrid.planning.heuristics import RelaxedTask

        w = max(1, (len(task.atoms) + 63) // 64)
        ops = task.operators
        clauses = [clause for op in ops for clause in op.preconditions]
        clause_start = np.zeros(len(ops) + 1, dtype=np.int64)
        clause_start[1:] = np.cumsum([len(op.preconditions) for op in ops])
        effects = [e for op in ops for e in op.conditional]
        cond_start = np.zeros(len(ops) + 1, dtype=np.int64)
        cond_start[1:] = np.cumsum([len(op.conditional) for op in ops])
        model = (
            clause_start,
            _rows([pos for pos, _ in clauses], w),
            _rows([neg for _, neg in clauses], w),
            _rows([op.add for op in ops], w),
            _rows([op.delete for op in ops], w),
            cond_start,
            _rows([e.condition_true for e in effects], w),
            _rows([e.condition_false for e in effects], w),
            _rows([e.add for e in effects], w),
            _rows([e.delete for e in effects], w),
            np.array([op.cost for op in ops], dtype=np.int64),
            _rows([pos for pos, _ in task.goal], w),
            _rows([neg for _, neg in task.goal], w),
            *_axiom_arrays(task, w),
        )
        r = RelaxedTask(task)
        pre_start, pre = _csr(r.pre)
        add_start, add = _csr(r.add)
        consumers_start, consumers = _csr(r.consumers)
        achievers_start, achievers = _csr(r.achievers)
        owned_start, owned = _csr(r.owned)
        negated = sorted(r.false_atom.items())
        relaxed = (
            pre_start,
            pre,
            add_start,
            add,
            np.array(r.owner, dtype=np.int64),
            np.array(r.budget, dtype=np.int64),
            consumers_start,
            consumers,
            achievers_start,
            achievers,
            owned_start,
            owned,
            np.array([a for a, _ in negated], dtype=np.int64),
            np.array([f for _, f in negated], dtype=np.int64),
            np.array([r.n_atoms + 2, r.goal_atom, r.init_atom, len(task.atoms)], dtype=np.int64),
            np.array(
                [*(a.start for a in r.operator_actions), r.operator_actions[-1].stop if ops else 0],
                dtype=np.int64,
            ),
        )
        cheapest = 1 if task.unit_costs else min((op.cost for op in ops), default=0)
        return cls(w, model, relaxed, cheapest)


# -- the compiled functions, built on first use --------------------------------------------------


@lru_cache(maxsize=1)
def load_kernels():
    """The numba-compiled core (compiled, or loaded from numba's cache, on the first call)."""
    from hybrid.planning.compiled import kernels as compiled_kernels

    return compiled_kernels


# -- the search, driven from Python --------------------------------------------------------------


class CompiledSearch:
    """One task's arrays (``arrays``: given, or built here) and fresh scratch space for the
    compiled core: one search's worth (the kernels stamp their marks with counters that start
    again at every search, so scratch is never shared between two searches)."""

    def __init__(self, task: Task, arrays: CompiledTask | None = None):
        self.task = task
        self.arrays = arrays if arrays is not None else CompiledTask.of(task)
        self.kernels = load_kernels()
        n_relaxed_atoms = int(self.arrays.relaxed[14][0])
        n_actions = len(self.arrays.relaxed[4])
        n_owners = len(self.arrays.relaxed[5])
        n_adds = len(self.arrays.relaxed[3])  # every relaxed action's adds, pushed at most once a pass
        lm_scratch = (
            np.zeros(n_relaxed_atoms, dtype=np.int64),  # mark
            np.zeros(n_relaxed_atoms, dtype=np.int64),  # zone
            np.zeros(n_relaxed_atoms + 1, dtype=np.int64),  # seen
            np.zeros(n_relaxed_atoms + 1, dtype=np.int64),  # stack
            np.zeros(n_owners, dtype=np.int64),  # owner_mark
            np.zeros(n_owners, dtype=np.int64),  # cut_owners
            np.zeros(n_relaxed_atoms, dtype=np.int64),  # seen_stamp
            np.zeros(n_actions, dtype=np.int64),  # cut_actions
            np.zeros(n_actions, dtype=np.int64),  # action_mark
            np.zeros(n_actions, dtype=np.int64),  # fired_mark
            np.zeros(n_relaxed_atoms + n_adds + 1, dtype=np.int64),  # hmax's queue: costs
            np.zeros(n_relaxed_atoms + n_adds + 1, dtype=np.int64),  # and atoms
            np.zeros(n_actions, dtype=np.int64),  # remaining (each action's unreached preconditions)
            np.zeros(n_owners, dtype=np.int64),  # budget (LM-cut's costs left, per operator)
        )
        self.scratch = (
            np.zeros(n_relaxed_atoms, dtype=np.int64),
            np.zeros(n_actions, dtype=np.int64),
            np.zeros(n_actions, dtype=np.int64),
            lm_scratch,
        )

    def state_words(self, state: int) -> np.ndarray:
        return _words(state, self.arrays.n_words)

    def heuristic(self, name: str, state: int) -> float:
        """One heuristic value from the compiled core (math.inf for a dead end), for the tests."""
        value = self.kernels.heuristic_value(
            HEURISTIC_KINDS[name],
            self.state_words(state),
            self.arrays.model,
            self.arrays.relaxed,
            self.arrays.cheapest,
            self.scratch,
            empty_landmarks(),
        )
        return float("inf") if value >= INF else int(value)


def empty_landmarks(landmarks: int = 1024, entries: int = 8192) -> tuple:
    """The incremental LM-cut's store: each landmark's cost, owners and relaxed actions (flat, with
    starts), the pool of the states' landmark lists, and the counts [landmarks, owner entries,
    action entries, pool entries, overflow]. The long arrays hold operator, relaxed action and
    landmark numbers as int32 (half the bytes; the numbers stay far below 2**31)."""
    return (
        np.zeros(landmarks, dtype=np.int64),
        np.zeros(landmarks + 1, dtype=np.int64),
        np.zeros(entries, dtype=np.int32),
        np.zeros(landmarks + 1, dtype=np.int64),
        np.zeros(entries, dtype=np.int32),
        np.zeros(entries, dtype=np.int32),
        np.zeros(5, dtype=np.int64),
    )


def _grown_landmarks(store: tuple) -> tuple:
    """The incremental LM-cut's store with its arrays that are over half full twice as long (every
    one when none is: one large cut did not fit), the counts kept. The four parts grow at their own
    rates (the states' lists fastest), so growing all of them together left most of the memory
    unused (the survey's memory limit counts it all the same)."""
    counts = store[6].copy()
    counts[4] = 0
    used = {  # how much of each array holds entries: the landmarks' costs, owner starts, owners,
        # action starts, actions, and the states' lists
        0: counts[0] + 1,
        1: counts[0] + 2,
        2: counts[1],
        3: counts[0] + 2,
        4: counts[2],
        5: counts[3],
    }
    full = {i for i, part in enumerate(store[:6]) if 2 * used[i] > len(part)}
    if full & {0, 1, 3}:
        full |= {0, 1, 3}  # the landmarks' costs and starts are indexed alike
    if not full:
        full = set(range(6))
    return (*(_grown(part, 2 * len(part)) if i in full else part for i, part in enumerate(store[:6])), counts)


def _table_size(capacity: int) -> int:
    """The hash table's slots for ``capacity`` states: a power of two, at most half full (the kernel
    asks for more room before it passes half)."""
    return 1 << (2 * capacity - 1).bit_length()


def _grown(array: np.ndarray, size: int) -> np.ndarray:
    out = np.empty((size, *array.shape[1:]), dtype=array.dtype)
    out[: len(array)] = array
    return out


def stubborn_tables(task: Task) -> tuple | None:
    """StubbornSets' interference, adders and deleters as operator bitsets (rows of words), or None
    above PRECOMPUTE_OPERATORS operators (the Python search computes those masks when asked; the
    compiled one then expands every applicable operator)."""
    from hybrid.planning.pruning import PRECOMPUTE_OPERATORS, StubbornSets

    if len(task.operators) > PRECOMPUTE_OPERATORS:
        return None
    sets = StubbornSets(task)
    width = _operator_words(task)
    return (_rows(list(sets.interferes), width), _rows(sets.adders, width), _rows(sets.deleters, width))


def _operator_words(task: Task) -> int:
    return max(1, (len(task.operators) + 63) // 64)


@dataclass(frozen=True)
class PreparedTask:
    """What the compiled A* builds for one task before its first expansion and never changes: the
    task's arrays (:class:`CompiledTask`: operators, goal, the delete relaxation) and the stubborn
    sets' tables (:func:`stubborn_tables`; None where the sets do not run). Built once by
    :class:`TaskPlanner` and given to every search on the task."""

    task: Task
    arrays: CompiledTask
    reduce: bool  # stubborn sets asked for and allowed (no axioms)
    tables: tuple | None

    @classmethod
    def of(cls, task: Task, reduce: bool = True) -> PreparedTask:
        from hybrid.planning.planner import prunes_with_axioms

        reduce = prunes_with_axioms(task, reduce)  # no stubborn sets with axioms, as the Python A*
        return cls(task, CompiledTask.of(task), reduce, stubborn_tables(task) if reduce else None)


def compiled_astar(
    task: Task,
    limits,
    heuristic: str | None = None,
    start: int | None = None,
    reduce: bool = True,
    switch_off: SwitchOff | None = SWITCH_OFF,
    prepared: PreparedTask | None = None,
):
    """A* with the compiled core on ``task`` (see the module docstring); a PlanResult. ``reduce``:
    expand strong stubborn sets only, as the Python A*'s ``reduce``, until ``switch_off`` (None:
    never) stops them, as :class:`~hybrid.planning.pruning.Pruning` does. ``prepared``: the task's
    set-up built before (:class:`PreparedTask` of this ``task`` and ``reduce``), else built here."""
    from hybrid.planning.planner import PlanResult, Status, reporting

    began = limits.clock()
    name = heuristic or "lmcut"
    if name not in HEURISTIC_KINDS:
        from hybrid.errors import UsageError

        raise UsageError(
            f"unknown heuristic {name!r} for the compiled A*",
            hint=f"choose one of {', '.join(HEURISTIC_KINDS)}",
        )
    planner = f"astar({name})"
    if prepared is None:
        prepared = PreparedTask.of(task, reduce)
    elif prepared.task is not task or prepared.reduce != (reduce and not task.axioms):
        raise ValueError("compiled_astar: the prepared set-up is another task's, or another reduce's")
    reduce, tables = prepared.reduce, prepared.tables
    search = CompiledSearch(task, prepared.arrays)
    width = _operator_words(task)
    if tables is None:
        tables = tuple(np.zeros((1, width), dtype=np.uint64) for _ in range(3))
    stubborn_scratch = tuple(np.zeros(width, dtype=np.uint64) for _ in range(4))
    reducing = reduce and len(tables[0]) == len(task.operators) and len(task.operators) > 0
    search_kernel, rehash = search.kernels.search, search.kernels.rehash
    n_ops = len(task.operators)
    w = search.arrays.n_words
    capacity = 1024 + 2 * n_ops
    pool = np.zeros((capacity, w), dtype=np.uint64)
    # per state: its words, g, h, parent, operator, landmark list; state, operator and list-length
    # numbers as int32 (the closed table too): 8 W + 36 bytes a state and 4-8 in the table
    table = np.full(_table_size(capacity), -1, dtype=np.int32)
    best_g = np.zeros(capacity, dtype=np.int64)
    h_value = np.full(capacity, UNKNOWN, dtype=np.int64)
    parent = np.full(capacity, -1, dtype=np.int32)
    parent_op = np.full(capacity, -1, dtype=np.int32)
    list_start = np.zeros(capacity, dtype=np.int64)
    list_count = np.zeros(capacity, dtype=np.int32)
    landmarks = empty_landmarks(*LANDMARK_STORE)
    heap_capacity = 1024 + 2 * n_ops
    heap = (  # f, -g, the push counter (first queued first among equals), the state (int32)
        *(np.zeros(heap_capacity, dtype=np.int64) for _ in range(3)),
        np.zeros(heap_capacity, dtype=np.int32),
    )
    initial = task.initial_state if start is None else start
    pool[0] = search.state_words(initial)
    rehash(table, pool, 1)
    heap[0][0] = heap[1][0] = heap[2][0] = heap[3][0] = 0
    counters = np.zeros(N_COUNTERS, dtype=np.int64)
    counters[_N_STATES] = 1
    counters[_HEAP_SIZE] = 1
    node_limit = limits.nodes if limits.nodes is not None else INF
    deadline = began + limits.seconds if limits.seconds is not None else float("inf")
    chunk = 64  # grows while a chunk takes under a tenth of a second

    check_after = switch_off.after if switch_off is not None else 0
    min_pruned = float(switch_off.min_pruned) if switch_off is not None else 0.0

    def pruning_stats() -> dict:
        if not reducing:
            return {"stubborn_sets": False}
        applicable, kept = int(counters[_PRUNE_APPLICABLE]), int(counters[_PRUNE_KEPT])
        off_after = int(counters[_PRUNE_OFF_AFTER])
        return {  # as Pruning.stats
            "stubborn_sets": True,
            "pruned_share": round((applicable - kept) / applicable if applicable else 0.0, 4),
            **({"stubborn_sets_off_after": off_after} if off_after else {}),
        }

    def memory_mb() -> dict:
        """The search's arrays, in MB of address space (what a memory limit counts), by part."""
        parts = {
            "states": (pool,),
            "closed_table": (table,),
            "per_state": (best_g, h_value, parent, parent_op, list_start, list_count),
            "open_list": heap,
            "landmark_lists": landmarks[5:6],  # each evaluated state's landmarks (their numbers)
            "landmark_cuts": landmarks[:5],  # each landmark's cost, operators and relaxed actions
        }
        return {name: round(sum(a.nbytes for a in arrays) / 2**20, 1) for name, arrays in parts.items()}

    def result(status, plan=None, message=""):
        expanded = int(counters[_EXPANDED])
        return PlanResult(
            status,
            planner,
            plan,
            status is Status.SOLVED,
            expanded,
            int(counters[_N_STATES]),
            limits.clock() - began,
            message,
            {
                "evaluations": int(counters[_EVALUATIONS]),
                **(
                    {"fact_landmark_evaluations": int(counters[_SECOND_EVALUATIONS])}
                    if name == "max-lmcut-facts"
                    else {}
                ),
                "core": "compiled",
                **({"lower_bound": least_f()} if status is Status.LIMIT and least_f() is not None else {}),
                **pruning_stats(),
                "memory_mb": memory_mb(),
            },
        )

    def least_f() -> int | None:
        """What a stopped search proved: the open list's least f, at most the optimal cost (h is
        admissible and every state on an optimal path not yet expanded waits there)."""
        return int(heap[0][0]) if int(counters[_HEAP_SIZE]) else None

    def lower_bound() -> str:
        bound = least_f()
        return "" if bound is None else f"; the optimal cost is at least {bound}"

    def stopped():
        seconds = limits.clock() - began
        return result(
            Status.LIMIT,
            message=f"stopped after {count(int(counters[_EXPANDED]), 'expansion')} and {seconds:.2f} s (limit)"
            + lower_bound(),
        )

    # an alarm that stops the search between two chunks takes the expansions counted so far
    with reporting(stopped):
        while True:
            if limits.clock() > deadline:
                return stopped()
            chunk_began = limits.clock()
            outcome = search_kernel(
                search.arrays.model,
                search.arrays.relaxed,
                (pool, table, best_g, h_value, parent, parent_op, list_start, list_count),
                heap,
                counters,
                chunk,
                node_limit,
                HEURISTIC_KINDS[name],
                search.arrays.cheapest,
                search.scratch,
                landmarks,
                reducing,
                tables,
                stubborn_scratch,
                check_after,
                min_pruned,
            )
            if limits.clock() - chunk_began < 0.1:
                chunk = min(chunk * 2, CHUNK_EXPANSIONS * 16)
            if outcome == _SOLVED:
                state = int(counters[_FOUND])
                plan = []
                while parent[state] >= 0:
                    plan.append(int(parent_op[state]))
                    state = int(parent[state])
                return result(Status.SOLVED, tuple(reversed(plan)))
            if outcome == _EXHAUSTED:
                return result(
                    Status.UNSOLVABLE,
                    message="every state with a relaxed plan was explored; none satisfies the goal",
                )
            if outcome == _NODE_LIMIT:
                return result(
                    Status.LIMIT,
                    message=f"stopped after {count(int(counters[_EXPANDED]), 'expansion')} (limit)"
                    + lower_bound(),
                )
            try:
                if outcome == _GROW_LANDMARKS:
                    landmarks = _grown_landmarks(landmarks)
                if outcome == _GROW:
                    n_states, size = int(counters[_N_STATES]), int(counters[_HEAP_SIZE])
                    if n_states + n_ops + 1 > len(pool) or 2 * (n_states + n_ops + 1) > len(table):
                        # by half: every slot counts against a memory limit, touched or not
                        capacity = len(pool) + len(pool) // 2 + n_ops
                        pool = _grown(pool, capacity)
                        best_g = _grown(best_g, capacity)
                        h_value = _grown(h_value, capacity)
                        parent = _grown(parent, capacity)
                        parent_op = _grown(parent_op, capacity)
                        list_start = _grown(list_start, capacity)
                        list_count = _grown(list_count, capacity)
                        table = np.full(_table_size(capacity), -1, dtype=table.dtype)
                        rehash(table, pool, n_states)
                    if size + n_ops + 2 > len(heap[0]):
                        heap = tuple(_grown(part, len(part) + len(part) // 2 + n_ops) for part in heap)
            except MemoryError:  # a memory limit (the IPC survey's 2 GB): the figures so far
                return result(
                    Status.LIMIT,
                    message=f"out of memory after {count(int(counters[_EXPANDED]), 'expansion')} "
                    f"and {int(counters[_N_STATES]):,} states (growing the search's arrays)",
                )


def _astar_core(
    task: Task,
    limits,
    start: int | None = None,
    heuristic: str | None = None,
    reduce: bool = True,
    switch_off: SwitchOff | None = SWITCH_OFF,
    prepared: PreparedTask | None = None,
):
    return compiled_astar(task, limits, heuristic, start, reduce, switch_off, prepared)


def _make_astar():
    from hybrid.planning.planner import _projected

    run = _projected(_astar_core, lambda task, options: f"astar({options.get('heuristic') or 'lmcut'})")
    run.__name__ = "astar"
    run.__doc__ = """A* with the compiled core on the relevant projection of ``task`` (as
    :func:`hybrid.planning.planner.astar`; ``prune=False`` searches the whole task)."""
    return run


def astar(
    task: Task,
    limits=None,
    heuristic: str | None = None,
    start: int | None = None,
    prune: bool = True,
    reduce: bool = True,
    switch_off: SwitchOff | None = SWITCH_OFF,
):
    """A* with the compiled core (see the module docstring), after the relevance projection as the
    Python A* does; ``heuristic`` one of blind, hmax, lmcut (incremental, the default) and
    lmcut-plain (from scratch in every state), as the Python A* names them; ``reduce``: strong
    stubborn sets, as the Python A*'s, with its ``switch_off`` rule."""
    from hybrid.planning.planner import Limits

    options = {"heuristic": heuristic} if heuristic else {}
    return _projected_astar()(
        task, limits or Limits(), start=start, prune=prune, reduce=reduce, switch_off=switch_off, **options
    )


@lru_cache(maxsize=1)
def _projected_astar():
    return _make_astar()


PYTHON_ONLY_OPTIONS = ("dominance", "symmetry")  # the Python A*'s reductions the core lacks


def run_astar(task: Task, limits=None, compiled: bool = True, **options):
    """hybrid's A* by name (``hybrid plan --planner astar``): the compiled core where it runs, the
    Python A* otherwise, with ``stats["core"]`` saying which ran and ``stats["core_note"]`` why the
    compiled one did not (numba missing, a reduction asked for by name).
    ``compiled=False`` (``--planner astar-python``) runs the Python A*, the reference."""
    from hybrid.planning.planner import Limits
    from hybrid.planning.planner import astar as python_astar

    limits = limits or Limits()
    reason = None
    if compiled:
        asked = [name for name in PYTHON_ONLY_OPTIONS if name in options]
        reason = supports(task) or (
            f"{', '.join(asked)} asked for: the Python A* has them" if asked else None
        )
        if reason is None:
            warm_up()  # compiling, or loading numba's cache, is not the search's time
            result = astar(task, limits, **options)
            # a search the alarm stopped in its set-up has no figures of its own yet
            return (
                result
                if "core" in result.stats
                else replace(result, stats={**result.stats, "core": "compiled"})
            )
    result = python_astar(task, limits, **options)
    stats = {**result.stats, "core": "python", **({"core_note": reason} if reason else {})}
    return replace(result, stats=stats)


class TaskPlanner:
    """hybrid's A* on the compiled core for many searches on one task: its set-up built once and
    reused by every call, where :func:`run_astar` builds it again for each.

    A search's set-up is the implied-clause pass and the relevance projection
    (:func:`hybrid.planning.planner.project`), then the projected task's arrays, delete relaxation
    and stubborn sets' tables (:class:`PreparedTask`): 50-70 ms on a VEIL-500 kitchen, where a
    labelling search from a state near the goal takes a few milliseconds. :meth:`plan` gives what
    ``run_astar(task, limits, start=start, ...)`` gives (the same plan, expansions and figures; ``tests/
    test_compiled.py``), from the kept set-up:

    * the implied-clause pass reads the task's operators and initial state, not the goal, so it runs
      once; a start state that keeps its implications (every state reachable from the initial one
      does: they are inductive) searches the same projection; another start gets its own, unkept;
    * each goal asked for (``goal=(must_hold, must_not_hold)``, the task's own by default) keeps
      its projection and prepared set-up, the last ``goals_kept`` of them.

    Without numba every call runs the Python A*, which builds its set-up each time (``stats
    ["core_note"]`` says why)::

        planner = TaskPlanner(task)
        for state in states:
            result = planner.plan(start=state, limits=Limits(nodes=20_000, seconds=None))
    """

    def __init__(
        self,
        task: Task,
        heuristic: str | None = None,
        reduce: bool = True,
        switch_off: SwitchOff | None = SWITCH_OFF,
        goals_kept: int = 16,
    ):
        if heuristic is not None and heuristic not in HEURISTIC_KINDS:
            from hybrid.errors import UsageError

            raise UsageError(
                f"unknown heuristic {heuristic!r} for the compiled A*",
                hint=f"choose one of {', '.join(HEURISTIC_KINDS)}",
            )
        self.task = task
        self.options = {
            "reduce": reduce,
            "switch_off": switch_off,
            **({"heuristic": heuristic} if heuristic else {}),
        }
        self.goals_kept = goals_kept
        self.reason = unavailable_reason()
        self._implied = implied_atoms(task)  # what a start must keep to search the kept projection
        self._without_implied = without_implied_clauses(task)
        self._kept: dict[tuple, tuple] = {}  # goal -> (the task with it, its projection, its set-up)

    def _keeps_implications(self, start: int) -> bool:
        """Whether ``start`` holds every atom its atoms imply (:func:`~hybrid.planning.relevance.
        implied_atoms`), so that the implied-clause pass from it is the one from the initial state."""
        implied = self._implied
        rest = start
        while rest:
            low = rest & -rest
            rest ^= low
            if implied[low.bit_length() - 1] & ~start:
                return False
        return True

    def _task_for(self, goal: tuple[tuple[int, int], ...]) -> Task:
        return self.task if goal == self.task.goal else replace(self.task, goal=goal)

    def _for_goal(self, goal: tuple[tuple[int, int], ...]) -> tuple:
        kept = self._kept.pop(goal, None)  # popped and put back: the most recent last
        if kept is None:
            task = self._task_for(goal)
            projection = relevant_projection(replace(self._without_implied, goal=goal))
            kept = (task, projection, PreparedTask.of(projection.task, self.options["reduce"]))
            if len(self._kept) >= self.goals_kept:
                self._kept.pop(next(iter(self._kept)))
        self._kept[goal] = kept
        return kept

    def plan(self, start: int | None = None, limits=None, goal: tuple[int, int] | None = None):
        """Optimal A* from ``start`` (the initial state by default) to ``goal`` (must-hold and
        must-not-hold masks; the task's own goal by default) under ``limits``: a PlanResult, as
        :func:`run_astar` gives it."""
        from hybrid.planning.planner import Limits, _projected, project

        limits = limits or Limits()
        clauses = self.task.goal if goal is None else (tuple(goal),)
        if self.reason is not None:
            return run_astar(self._task_for(clauses), limits, start=start, **self.options)
        task, projection, prepared = self._for_goal(clauses)
        warm_up()

        def projection_of(searched: Task, start: int | None) -> Projection:
            if start is None or self._keeps_implications(start):
                return projection
            return project(searched, start)

        def search(searched: Task, limits, start=None, **options):
            kept = prepared if searched is prepared.task else None
            return _astar_core(searched, limits, start, prepared=kept, **options)

        name = f"astar({self.options.get('heuristic') or 'lmcut'})"
        result = _projected(search, lambda task, options: name, projection_of)(
            task, limits, start=start, **self.options
        )
        return (
            result if "core" in result.stats else replace(result, stats={**result.stats, "core": "compiled"})
        )


@lru_cache(maxsize=1)
def warm_up() -> float:
    """Compile the core, or load it from numba's cache, once per process, on a two-atom task
    (every task gives the kernels the same argument types); the seconds it took."""
    from hybrid.model.task import Atom, Operator, SchemaInfo
    from hybrid.planning.planner import Limits

    began = time.perf_counter()
    tiny = Task(
        domain_name="warm-up",
        problem_name="warm-up",
        requirements=(),
        features=(),
        types=(("object", None),),
        objects=(),
        predicates=(("p", ()), ("q", ())),
        static_predicates=(),
        schemas=(SchemaInfo("step", ()),),
        atoms=(Atom("p", ()), Atom("q", ())),
        operators=(Operator("step", (), ((1, 0),), 2, 1),),
        initial_state=1,
        goal=((2, 0),),
    )
    for name in HEURISTIC_KINDS:
        compiled_astar(tiny, Limits(seconds=None), name, reduce=name == "lmcut")
    return time.perf_counter() - began
