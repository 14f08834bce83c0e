"""Optimal planning on the shared task: breadth-first search and A*.

The planner is the learner's source of goals and optimal reference plans, and the classical
baseline. Both searches take the same :class:`~hybrid.model.task.Task` as the environment and
return a frozen :class:`PlanResult`. Breadth-first search is optimal for unit costs; A* is optimal
with an admissible heuristic (LM-cut by default, conditional effects included; see
:mod:`hybrid.planning.heuristics`) and reopens nodes, so it stays optimal with inconsistent ones.
"Unsolvable" is only returned after the reachable space is exhausted (A* prunes only states with an
infinite heuristic, which have no plan), never guessed; running out of nodes or time gives
``Status.LIMIT``.

Derived predicates: every successor's derived atoms are evaluated by the simulator
(:mod:`hybrid.sim`), the relevance projection and the heuristics read the axioms, and the pruning
passes that reason about operators alone (strong stubborn sets, dominance, symmetry) are off on a
task with axioms (:func:`prunes_with_axioms`).
"""

from __future__ import annotations

import enum
import heapq
import signal
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

from hybrid.errors import UsageError
from hybrid.model.task import Task
from hybrid.planning.dominance import Dominance
from hybrid.planning.heuristics import HEURISTICS, INF, heuristic_for
from hybrid.planning.pruning import SWITCH_OFF, Pruning, StubbornSets, SwitchOff
from hybrid.planning.relevance import Projection, relevant_projection, without_implied_clauses
from hybrid.planning.symmetry import Symmetries, compose, inverse
from hybrid.sim import simulator_of
from hybrid.text import count


class Status(enum.Enum):
    """What a planner concluded. UNSOLVABLE is a proof (the reachable space was exhausted);
    UNSOLVABLE_UNPROVEN is a baseline that stopped without a plan and without claiming a proof."""

    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    UNSOLVABLE_UNPROVEN = "unsolvable (not proven)"
    LIMIT = "limit"
    UNSUPPORTED = "unsupported"
    ERROR = "error"


@dataclass(frozen=True)
class PlanResult:
    """What a planner found. ``plan`` holds operator indices of the task; it is set exactly when
    ``status`` is SOLVED; ``optimal`` says the planner proved the plan shortest."""

    status: Status
    planner: str
    plan: tuple[int, ...] | None = None
    optimal: bool = False
    expanded: int | None = None  # None: the planner does not say (the baselines)
    generated: int | None = None
    seconds: float = 0.0
    message: str = ""
    stats: dict = field(default_factory=dict)
    cost: int | None = None  # the plan's action cost (its length under unit costs); None: no plan

    def __post_init__(self) -> None:
        if (self.status is Status.SOLVED) != (self.plan is not None):
            raise ValueError(f"PlanResult: status {self.status.value} with plan {self.plan!r}")
        if self.optimal and self.status is not Status.SOLVED:
            raise ValueError("PlanResult: only a solved result can be optimal")

    @classmethod
    def unsolvable(
        cls,
        planner: str,
        expanded: int,
        generated: int,
        seconds: float,
        message: str,
        stats: dict | None = None,
    ) -> PlanResult:
        """A search that ran out of states: the proof that no plan exists (or none within its bound)."""
        return cls(
            Status.UNSOLVABLE, planner, None, False, expanded, generated, seconds, message, stats or {}
        )

    @property
    def length(self) -> int | None:
        return None if self.plan is None else len(self.plan)

    def plan_names(self, task: Task) -> list[str]:
        return [task.operators[i].name for i in self.plan or ()]

    def to_dict(self, task: Task) -> dict:
        return {
            "status": self.status.value,
            "planner": self.planner,
            "plan": self.plan_names(task) if self.plan is not None else None,
            "length": self.length,
            "cost": self.cost if self.cost is not None or self.plan is None else task.plan_cost(self.plan),
            "optimal": self.optimal,
            "expanded": self.expanded,
            "generated": self.generated,
            "seconds": round(self.seconds, 6),
            "message": self.message,
            **({"stats": self.stats} if self.stats else {}),
        }


@dataclass(frozen=True)
class Limits:
    """Search budget: expanded nodes and seconds (None: unbounded), counted on :meth:`clock`."""

    nodes: int | None = 2_000_000
    seconds: float | None = 300.0
    cpu_time: bool = False
    """True: ``seconds`` is this process's CPU time, as Fast Downward's driver limits its search
    (``RLIMIT_CPU``), so that a loaded machine costs both sides alike; False: wall-clock time."""

    def clock(self) -> float:
        """Now, on the clock the limit counts: CPU seconds of this process or wall seconds."""
        return time.process_time() if self.cpu_time else time.perf_counter()


def prunes_with_axioms(task: Task, requested: bool) -> bool:
    """Whether a pruning pass (strong stubborn sets, dominance, symmetry) runs: as ``requested``,
    but never on a task with axioms. Each reads the operators' conditions and effects, and an
    effect also changes, through the axioms, derived atoms that other operators and the goal read:
    stubborn sets would miss that interference, an atom that only ever helps may feed a derived atom
    read negatively, and an object permutation would have to map the axioms too. Off, the search
    stays optimal, only less pruned."""
    return requested and not task.axioms


def stubborn_pruning(task: Task, requested: bool, rule: SwitchOff | None = SWITCH_OFF) -> Pruning | None:
    """A search's strong stubborn sets as asked, with the switch-off ``rule``
    (:class:`~hybrid.planning.pruning.Pruning`); None where none run (not asked, axioms, or no
    operator to prune: as the compiled core, which then reports none)."""
    return (
        Pruning(StubbornSets(task), rule) if task.operators and prunes_with_axioms(task, requested) else None
    )


def _extract(parents: dict[int, tuple[int, int] | None], state: int) -> tuple[int, ...]:
    plan = []
    while (link := parents[state]) is not None:
        state, op = link
        plan.append(op)
    return tuple(reversed(plan))


def _unfold(
    symmetries: Symmetries, sim, parents: dict[int, tuple[int, int] | None], state: int
) -> tuple[int, ...]:
    """The plan to ``state`` through stored representatives, mapped back to the real states: each
    step's operator renamed by what maps the representatives so far onto the real states."""
    links = []
    while (link := parents[state]) is not None:
        links.append(link)
        state = link[0]
    plan = []
    real_of: dict[str, str] = {}  # representative -> real: the real state is real_of(representative)
    for parent, op in reversed(links):
        plan.append(symmetries.operator_image(op, real_of) if real_of else op)
        _, renaming = symmetries.canonical(sim.successor(parent, op))
        if renaming is not None:
            real_of = compose(inverse(renaming), real_of)
    return tuple(plan)


class TimeUp(Exception):
    """Raised by the alarm of :func:`_alarm` (or :func:`cpu_limit`) inside a block that ran past
    its time limit. ``token`` says which alarm rang; ``progress`` is the :class:`PlanResult`
    (status ``LIMIT``) of the search it stopped, set by that search as the exception passes
    through it (None where none did), so that the search's own wrapper reports how far it got."""

    def __init__(self, token: object) -> None:
        super().__init__(token)
        self.token = token
        self.progress: PlanResult | None = None


_TimeUp = TimeUp  # the earlier private name, still imported by hybrid.general.evaluation


ALARM_GRACE = 0.25  # seconds past the limit before the alarm interrupts what the clock checks missed


@contextmanager
def _alarm(seconds: float | None, cpu_time: bool = False):
    """Raise :class:`TimeUp` in the block once ``seconds`` (plus ``ALARM_GRACE``) have passed,
    of this process's CPU time with ``cpu_time`` (a SIGPROF timer), of wall time otherwise.

    The searches check the clock themselves, but between two checks sits work they cannot split:
    one LM-cut evaluation or the stubborn sets' set-up takes seconds on a task with 100,000
    operators. A SIGALRM timer interrupts those too. It is used only where it is safe: POSIX, the
    main thread, and no SIGALRM handler of the caller's installed; elsewhere the clock checks alone
    hold the limit. The block is given this alarm's token (None when it is not armed), and its
    :class:`TimeUp` carries it: a search lets a caller's alarm pass to the caller.
    """
    timer, signal_name = ("ITIMER_PROF", "SIGPROF") if cpu_time else ("ITIMER_REAL", "SIGALRM")
    usable = (
        seconds is not None
        and hasattr(signal, "setitimer")
        and threading.current_thread() is threading.main_thread()
        and signal.getsignal(getattr(signal, signal_name)) in (signal.SIG_DFL, None)
    )
    if not usable:
        yield None
        return
    armed = [True]
    token = object()  # which alarm rang: an outer alarm's TimeUp passes an inner search

    def ring(signum, frame):
        if armed[0]:
            raise TimeUp(token)

    number, which = getattr(signal, signal_name), getattr(signal, timer)
    previous = signal.signal(number, ring)
    # and again every ALARM_GRACE: an exception raised where Python swallows it (a __del__ run by
    # the garbage collector, as pyparsing's are) must not cost the limit
    signal.setitimer(which, max(seconds, 0.0) + ALARM_GRACE, ALARM_GRACE)
    try:
        yield token
    finally:
        try:
            armed[0] = False
        finally:  # runs even when the alarm rang just as the block ended
            signal.setitimer(which, 0)
            signal.signal(number, previous)


@dataclass
class TimeLimit:
    """What :func:`cpu_limit` tells its block's caller: ``armed`` (an alarm could be set: else the
    block ran without one) and ``reached`` (the block was stopped at the limit)."""

    armed: bool = False
    reached: bool = False


@contextmanager
def cpu_limit(seconds: float | None):
    """Stop the block once it has taken ``seconds`` of this process's CPU time (plus
    ``ALARM_GRACE``): the alarm's :class:`TimeUp` raised inside the block is caught here, and the
    :class:`TimeLimit` given to the block says ``reached``. A search inside the block is stopped
    wherever it is, a compiled kernel at its next return to Python. An alarm of an enclosing
    caller's passes to that caller. Where no alarm can be armed (``seconds`` None, a thread other
    than the main one, or a SIGPROF handler already installed, as by an enclosing ``cpu_limit``),
    ``armed`` is False and the block runs to its end::

        with cpu_limit(5.0) as limit:
            rollout = policy.rollout(task)
        if limit.reached:
            ...
    """
    limit = TimeLimit()
    token = None
    try:
        with _alarm(seconds, cpu_time=True) as token:
            limit.armed = token is not None
            yield limit
    except TimeUp as rang:
        if token is None or rang.token is not token:
            raise  # an enclosing caller's alarm: its to catch
        limit.reached = True


@contextmanager
def reporting(progress: Callable[[], PlanResult]):
    """A :class:`TimeUp` leaving the block carries ``progress()`` (a search's figures so far, status
    ``LIMIT``), replacing what a search inside it had set: the search whose wrapper armed the alarm
    reports its expansions, not None (see :func:`_projected`)."""
    try:
        yield
    except TimeUp as rang:
        rang.progress = progress()
        raise


def project(task: Task, start: int | None = None) -> Projection:
    """The task a search runs on: the relevant projection of ``task`` without its implied
    precondition clauses (:mod:`hybrid.planning.relevance`), for a search from ``start``."""
    return relevant_projection(without_implied_clauses(task, start))


def _projected(
    search,
    name: Callable[[Task, dict], str],
    projection_of: Callable[[Task, int | None], Projection] = project,
):
    """Run ``search`` on the relevant projection of the task, without its implied precondition
    clauses, and map its plan back (see :mod:`hybrid.planning.relevance`: operators keep their
    indices); ``prune=False`` searches the whole task. The time limit counts from
    here: the projection's time is taken off what the search gets, and :func:`_alarm` stops the
    whole call (projection included) when the search's own clock checks come too late.
    ``projection_of(task, start)`` gives the projection (:func:`project`; a caller that keeps one
    per task, :class:`hybrid.planning.compiled.TaskPlanner`, gives its kept one)."""

    def run(task: Task, limits: Limits = Limits(), start: int | None = None, prune: bool = True, **options):
        began = limits.clock()
        if start is not None:
            start = task.derive(start)  # a given start state's derived atoms, as the axioms say
        own_alarm = None
        try:
            with _alarm(limits.seconds, limits.cpu_time) as own_alarm:
                result = _run(task, limits, start, prune, began, options)
        except TimeUp as rang:
            if own_alarm is None or rang.token is not own_alarm:  # a caller's alarm: its to catch
                raise
            seconds = limits.clock() - began
            if rang.progress is not None and rang.progress.status is not Status.LIMIT:
                result = replace(rang.progress, seconds=seconds)  # anytime's best plan so far
            elif rang.progress is not None:  # the search's expansions when the alarm stopped it
                expanded = count(rang.progress.expanded or 0, "expansion")
                result = replace(
                    rang.progress,
                    seconds=seconds,
                    message=f"stopped after {expanded} and {seconds:.2f} s "
                    "(time limit, inside one step of the search)"
                    + (
                        f"; the optimal cost is at least {rang.progress.stats['lower_bound']}"
                        if "lower_bound" in rang.progress.stats
                        else ""
                    ),
                )
            else:
                result = PlanResult(
                    Status.LIMIT,
                    name(task, options),
                    seconds=seconds,
                    message=f"stopped after {seconds:.2f} s (time limit, inside one step of the search)",
                )
        if result.plan is not None:
            result = replace(result, cost=task.plan_cost(result.plan))
        return result

    def _run(task: Task, limits: Limits, start: int | None, prune: bool, began: float, options: dict):
        if not prune:
            return search(task, limits, start=start, **options)
        projection = projection_of(task, start)
        if start is not None:
            start &= projection.relevant_atoms
        if limits.seconds is not None:
            limits = replace(limits, seconds=max(0.0, limits.seconds - (limits.clock() - began)))

        def mapped(result: PlanResult) -> PlanResult:
            plan = projection.original_plan(result.plan) if result.plan is not None else None
            stats = {
                **result.stats,
                "relevant_atoms": projection.relevant_atoms.bit_count(),
                "relevant_operators": len(projection.operators),
            }
            return replace(result, plan=plan, seconds=limits.clock() - began, stats=stats)

        try:
            return mapped(search(projection.task, limits, start=start, **options))
        except TimeUp as rang:  # the search's figures so far, on the task's own operators
            if rang.progress is not None:
                rang.progress = mapped(rang.progress)
            raise

    run.__name__ = search.__name__
    run.__doc__ = search.__doc__
    return run


def _bfs(task: Task, limits: Limits = Limits(), start: int | None = None, reduce: bool = False) -> PlanResult:
    """Breadth-first search, layer by layer, with duplicate detection and the goal test at generation;
    ``reduce`` expands only strong stubborn sets (see :mod:`hybrid.planning.pruning`)."""
    if not task.uniform_costs:
        return _uniform_cost(task, limits, start, reduce)
    began = limits.clock()
    sim = simulator_of(task)
    prune = stubborn_pruning(task, reduce)
    goal = task.goal_reached
    initial = task.initial_state if start is None else start
    if goal(initial):
        return PlanResult(Status.SOLVED, "bfs", (), True, 0, 1, limits.clock() - began)
    parent: dict[int, int | None] = {initial: None}
    layer = [initial]
    expanded = 0
    node_limit = limits.nodes if limits.nodes is not None else INF
    deadline = began + limits.seconds if limits.seconds is not None else INF
    applicable_mask, successor = sim.applicable_mask, sim.successor
    keep, add, has_conditional = sim._keep, sim._add, sim._has_conditional
    if sim.derives:  # every successor through the simulator, which evaluates the axioms
        has_conditional = (True,) * sim.n_operators
    tables, open_bits = sim._tables, sim._all_entries & sim._operator_bits
    # one clause per operator and byte tables built (small tasks): the mask is one lookup per byte
    simple_clauses = sim.n_entries == sim.n_operators and tables is not None
    single_goal = len(task.goal) == 1
    goal_true, goal_false = task.goal[0] if task.goal else (0, 0)
    if limits.clock() > deadline:  # building the simulator's tables took the budget
        return PlanResult(
            Status.LIMIT,
            "bfs",
            None,
            False,
            0,
            1,
            limits.clock() - began,
            "time limit before the search",
        )
    while layer:
        upcoming: list[int] = []
        for state in layer:
            expanded += 1
            if expanded > node_limit or (expanded & 31 == 0 and limits.clock() > deadline):
                return PlanResult(
                    Status.LIMIT,
                    "bfs",
                    None,
                    False,
                    expanded - 1,
                    len(parent),
                    limits.clock() - began,
                    f"stopped after {count(expanded - 1, 'expansion')} (limit)",
                )
            if simple_clauses:  # sim.applicable_mask, inlined in the search's hot loop
                blocked = 0
                for shift, table in tables:
                    blocked |= table[(state >> shift) & 0xFF]
                mask = open_bits & ~blocked
            else:
                mask = applicable_mask(state)
            if prune is not None:
                mask = prune(state, mask)
            while mask:
                low = mask & -mask
                mask ^= low
                op = low.bit_length() - 1
                child = successor(state, op) if has_conditional[op] else (state & keep[op]) | add[op]
                if child in parent:
                    continue
                parent[child] = state
                if (
                    (child & goal_true == goal_true and not child & goal_false)
                    if single_goal
                    else goal(child)
                ):
                    return PlanResult(
                        Status.SOLVED,
                        "bfs",
                        _path(sim, parent, child),
                        True,
                        expanded,
                        len(parent),
                        limits.clock() - began,
                    )
                upcoming.append(child)
        layer = upcoming
    return PlanResult.unsolvable(
        "bfs",
        expanded,
        len(parent),
        limits.clock() - began,
        f"all {count(len(parent), 'reachable state')} explored; none satisfies the goal",
    )


def _uniform_cost(task: Task, limits: Limits, start: int | None, reduce: bool) -> PlanResult:
    """Uniform-cost search (Dijkstra): what breadth-first search becomes when operators cost
    different amounts. The goal test is at expansion (a cheaper path may still come), duplicates
    are kept only when reached more cheaply; ``reduce`` expands strong stubborn sets only."""
    began = limits.clock()
    sim = simulator_of(task)
    prune = stubborn_pruning(task, reduce)
    goal = task.goal_reached
    initial = task.initial_state if start is None else start
    costs = [op.cost for op in task.operators]
    best_g: dict[int, int] = {initial: 0}
    parents: dict[int, tuple[int, int] | None] = {initial: None}
    heap = [(0, 0, initial)]
    counter = expanded = 0
    node_limit = limits.nodes if limits.nodes is not None else INF
    deadline = began + limits.seconds if limits.seconds is not None else INF
    applicable_mask, successor = sim.applicable_mask, sim.successor
    closed: set[int] = set()
    while heap:
        g, _, state = heapq.heappop(heap)
        if state in closed:
            continue
        if goal(state):
            return PlanResult(
                Status.SOLVED,
                "ucs",
                _extract(parents, state),
                True,
                expanded,
                len(best_g),
                limits.clock() - began,
            )
        closed.add(state)
        expanded += 1
        if expanded > node_limit or (expanded & 31 == 0 and limits.clock() > deadline):
            return PlanResult(
                Status.LIMIT,
                "ucs",
                None,
                False,
                expanded - 1,
                len(best_g),
                limits.clock() - began,
                f"stopped after {count(expanded - 1, 'expansion')} (limit)",
            )
        mask = applicable_mask(state)
        if prune is not None:
            mask = prune(state, mask)
        while mask:
            low = mask & -mask
            mask ^= low
            op = low.bit_length() - 1
            child = successor(state, op)
            child_g = g + costs[op]
            if child_g < best_g.get(child, INF):
                best_g[child] = child_g
                parents[child] = (state, op)
                counter += 1
                heapq.heappush(heap, (child_g, counter, child))
    return PlanResult.unsolvable(
        "ucs",
        expanded,
        len(best_g),
        limits.clock() - began,
        f"all {count(len(best_g), 'reachable state')} explored; none satisfies the goal",
    )


def _path(sim, parent: dict[int, int | None], state: int) -> tuple[int, ...]:
    """The operators along the parent links to ``state`` (the first operator from each parent that
    produces the child, in operator order, as the search found it)."""
    plan = []
    while (previous := parent[state]) is not None:
        plan.append(next(op for op in sim.applicable(previous) if sim.successor(previous, op) == state))
        state = previous
    return tuple(reversed(plan))


def _astar(
    task: Task,
    limits: Limits = Limits(),
    heuristic: str | None = None,
    start: int | None = None,
    reduce: bool = True,
    dominance: bool = True,
    symmetry: bool = True,
    switch_off: SwitchOff | None = SWITCH_OFF,
) -> PlanResult:
    """A* with an admissible heuristic (default: LM-cut, see :mod:`hybrid.planning.heuristics`).

    The heuristic of a state is computed when the state is first popped; a child enters the queue
    with a key from its parent's estimate, and a state whose own f is higher goes back into the
    queue. Every key is at most g + h* of its state (h(parent) <= h*(parent) <= 1 + h*(child)), so
    no state on an optimal path is passed over and plans stay optimal; states never popped cost no
    heuristic call. With the incremental LM-cut the key is also at least the cost of the parent's
    landmarks the child keeps (landmarks of the child: a lower bound on its h*), which costs no
    heuristic call and sends a child that only wastes a step straight to the next f-layer.

    ``reduce`` expands strong stubborn sets only (:mod:`hybrid.planning.pruning`), until
    ``switch_off`` (None: never) stops them for pruning too little; ``dominance``
    drops a state when a stored one reached as cheaply has the same atoms plus positive ones
    (:mod:`hybrid.planning.dominance`), checked when it is popped, before its heuristic is computed;
    ``symmetry`` stores one state of each orbit of interchangeable objects
    (:mod:`hybrid.planning.symmetry`) and maps the plan back to the real states. A state stored
    under another one's name gets a fresh LM-cut (its parent's landmarks are not its own).
    """
    began = limits.clock()
    name = heuristic or heuristic_for(task)
    if name not in HEURISTICS:
        raise UsageError(f"unknown heuristic {name!r}", hint=f"choose one of {', '.join(HEURISTICS)}")
    h: Callable[..., float] = HEURISTICS[name](task)
    uses_parent = getattr(h, "uses_parent", False)  # h(state, parent, operator): see IncrementalLMCut
    # the larger of two parts (MaxLMCutFacts), the second asked for only when the first alone does not
    # send the state on to a later key
    lazy = getattr(h, "lazy", False)
    partial: set[int] = set()  # states whose first part is their h_value, the second not yet asked
    planner = f"astar({name})"
    sim = simulator_of(task)
    prune = stubborn_pruning(task, reduce, switch_off)
    dominating = Dominance(task) if prunes_with_axioms(task, dominance) else None
    if not dominating:
        dominating = None  # no positive atoms
    symmetries = Symmetries(task) if prunes_with_axioms(task, symmetry) else None
    if not symmetries:
        symmetries = None  # no interchangeable objects
    canonical = symmetries.canonical if symmetries is not None else None
    renamed: set[int] = set()  # states stored under a renaming of their parent's successor
    goal = task.goal_reached
    initial = task.initial_state if start is None else start
    costs = None if task.unit_costs else [op.cost for op in task.operators]
    best_g: dict[int, int] = {initial: 0}
    if dominating is not None:
        dominating.add(initial)
    parents: dict[int, tuple[int, int] | None] = {initial: None}
    h_value: dict[int, float] = {}
    counter = 0
    heap = [(0, 0, counter, initial)]
    expanded = evaluations = second_evaluations = 0
    node_limit = limits.nodes if limits.nodes is not None else INF
    deadline = began + limits.seconds if limits.seconds is not None else INF
    applicable_mask, successor = sim.applicable_mask, sim.successor
    sim.applicable_mask(initial)  # build the simulator's tables now, inside the time limit

    def statistics() -> dict:
        return {
            "evaluations": evaluations,
            **({"fact_landmark_evaluations": second_evaluations} if lazy else {}),
            **({"dominated": dominating.pruned} if dominating else {}),
            **(prune.stats() if prune is not None else {}),
        }

    taken: list[int] = []  # the key of the last entry taken from the open list

    def stopped() -> PlanResult:
        """The search's figures at a limit, with the lower bound it proved: the key of the last entry
        taken from the open list (keys are taken in order, each the least then, and the open list
        always holds a state of every optimal path not yet expanded, with a key at most the optimum:
        the heuristic is admissible), or the least key waiting where none was taken."""
        seconds = limits.clock() - began
        bound = taken[-1] if taken else heap[0][0] if heap else None
        return PlanResult(
            Status.LIMIT,
            planner,
            None,
            False,
            expanded,
            len(best_g),
            seconds,
            f"stopped after {count(expanded, 'expansion')} and {seconds:.2f} s (limit)"
            + ("" if bound is None else f"; the optimal cost is at least {bound}"),
            {**statistics(), **({"lower_bound": bound} if bound is not None else {})},
        )

    if limits.clock() > deadline:  # the heuristic's and the simulator's set-up took the budget
        return stopped()
    with reporting(stopped):  # an alarm stopping the search takes its figures so far
        while heap:
            key, negative_g, _, state = heapq.heappop(heap)
            taken[:] = (key,)
            g = -negative_g
            if g > best_g[state]:
                continue  # a stale entry: the state was reached more cheaply since
            estimate = h_value.get(state)
            if state in partial:  # its first part known, the second not yet: now it is needed
                partial.discard(state)
                estimate = h_value[state] = max(estimate, h.second(state))
                second_evaluations += 1
                if g + estimate > key:
                    counter += 1
                    heapq.heappush(heap, (g + estimate, negative_g, counter, state))
                    continue
            elif estimate is None:
                if dominating is not None and dominating.dominated(state, g, best_g):
                    continue  # a state stored since holds more and was reached as cheaply
                link = parents[state] if uses_parent and state not in renamed else None
                first = h.first if lazy else h
                estimate = h_value[state] = first(state) if link is None else first(state, *link)
                evaluations += 1
                if limits.clock() > deadline:  # one LM-cut call can take long on a big task
                    return stopped()
                if estimate == INF:
                    continue  # no relaxed plan: no plan from here
                if lazy and g + estimate <= key:
                    estimate = h_value[state] = max(estimate, h.second(state))
                    second_evaluations += 1
                elif lazy:
                    partial.add(state)
                if g + estimate > key:
                    counter += 1
                    heapq.heappush(heap, (g + estimate, negative_g, counter, state))
                    continue
            if goal(state):
                return PlanResult(
                    Status.SOLVED,
                    planner,
                    _extract(parents, state)
                    if symmetries is None
                    else _unfold(symmetries, sim, parents, state),
                    True,
                    expanded,
                    len(best_g),
                    limits.clock() - began,
                    stats=statistics(),
                )
            expanded += 1
            if expanded >= node_limit or limits.clock() > deadline:
                return stopped()
            mask = applicable_mask(state)
            if prune is not None:
                mask = prune(state, mask)
            child_g = g + 1
            # <= g + h*(child) on an optimal path, as h(state) <= cost(op) + h*(child) there
            child_key = max(key, g + estimate)
            while mask:
                low = mask & -mask
                mask ^= low
                op = low.bit_length() - 1
                if costs is not None:
                    child_g = g + costs[op]
                child = successor(state, op)
                renaming = None
                if canonical is not None:
                    child, renaming = canonical(child)
                if child_g < best_g.get(child, INF):
                    known = h_value.get(child)
                    if known == INF:
                        continue
                    if dominating is not None and child not in best_g:
                        dominating.add(child)
                    best_g[child] = child_g
                    parents[child] = (state, op)
                    if renaming is not None:
                        renamed.add(child)
                    elif canonical is not None:
                        renamed.discard(child)
                    if known is not None:
                        child_f = child_g + known
                    elif uses_parent:  # the parent's landmarks that the child keeps: no heuristic call
                        child_f = max(child_key, child_g + h.inherited(state, op))
                    else:
                        child_f = child_key
                    counter += 1
                    heapq.heappush(heap, (child_f, -child_g, counter, child))
        return PlanResult.unsolvable(
            planner,
            expanded,
            len(best_g),
            limits.clock() - began,
            "every state with a relaxed plan was explored; none satisfies the goal",
            statistics(),
        )


bfs = _projected(_bfs, lambda task, options: "bfs" if task.uniform_costs else "ucs")
astar = _projected(_astar, lambda task, options: f"astar({options.get('heuristic') or heuristic_for(task)})")

PLANNERS: dict[str, Callable[..., PlanResult]] = {"bfs": bfs, "astar": astar}


def execute(task: Task, operators, start: int | None = None) -> list[int]:
    """The states a sequence of operators visits (it must be applicable step by step)."""
    state = task.initial_state if start is None else start
    states = [state]
    for op in operators:
        if not task.operators[op].applicable(state):
            raise ValueError(f"{task.operators[op].name} is not applicable in {task.describe(state)}")
        state = simulator_of(task).successor(state, op)
        states.append(state)
    return states
