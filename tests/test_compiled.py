"""The compiled A* (hybrid.planning.compiled) against the Python A*, its reference.

With the Python search's dominance pruning and orbit search off (the core does not have them), the
two are the same algorithm, with and without strong stubborn sets: the same heuristic values in
every state, the same expansions in the same order, the same plan. Checked on random tasks (hypothesis draws the seeds; negative conditions,
conditional effects, disjunctive preconditions, action costs including zero) and on every problem
of domains/; every plan replays to the goal at the cost it claims.
"""

from __future__ import annotations

import random
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybrid.model import load_task
from hybrid.planning.exact import explore
from hybrid.planning.heuristics import RelaxedTask
from hybrid.planning.planner import Limits, Status, astar, execute
from hybrid.planning.pruning import SWITCH_OFF, SwitchOff
from hybrid.registry import plan
from hybrid.testing.generators import random_task

from .test_derived import CASES as DERIVED_CASES
from .test_derived import _write as _write_derived

pytest.importorskip("numba", reason="the compiled core needs numba (the 'learn' extra)")

from hybrid.planning import compiled

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = {"dominance": False, "symmetry": False}  # the Python A* without what is not compiled
HEURISTICS = (
    "blind",
    "hmax",
    "lmcut-plain",
    "lmcut",
    "lmcut-facts",
    "max-lmcut-facts",
    "lmcut-facts-incremental",
)


def _with_costs(task, rng: random.Random):
    """``task`` with random action costs 0-5 on its operators (or left at unit costs)."""
    if rng.random() < 0.4:
        return task
    operators = tuple(replace(op, cost=rng.choice((0, 1, 1, 2, 3, 5))) for op in task.operators)
    return replace(task, operators=operators)


def _random(seed: int):
    rng = random.Random(seed)
    task = random_task(rng, atoms=rng.randint(4, 12), operators=rng.randint(4, 24))
    return _with_costs(task, rng)


def _replays(task, result) -> None:
    states = execute(task, result.plan)
    assert task.goal_reached(states[-1])
    assert result.cost == task.plan_cost(result.plan)


def _same_search(
    task,
    heuristic: str,
    prune: bool,
    limits: Limits = Limits(),
    reduce: bool = True,
    switch_off: SwitchOff | None = SWITCH_OFF,
) -> None:
    compiled.warm_up()  # compiling the core in a fresh environment is not the search's time limit
    options = {"heuristic": heuristic, "prune": prune, "reduce": reduce, "switch_off": switch_off}
    python = astar(task, limits, **options, **REFERENCE)
    fast = compiled.astar(task, limits, **options)
    assert fast.stats["core"] == "compiled"
    for key in ("pruned_share", "stubborn_sets_off_after"):  # the switch-off rule's counts
        assert fast.stats.get(key) == python.stats.get(key), (key, python.stats, fast.stats)
    assert fast.status is python.status, (python, fast)
    assert fast.planner == python.planner
    assert (fast.expanded, fast.generated) == (python.expanded, python.generated), (python, fast)
    assert fast.stats["evaluations"] == python.stats["evaluations"]
    assert fast.stats.get("fact_landmark_evaluations") == python.stats.get("fact_landmark_evaluations")
    assert fast.plan == python.plan
    if fast.status is Status.SOLVED:
        assert fast.optimal and fast.cost == python.cost
        _replays(task, fast)


# the switch-off rules drawn: never, the default, and early checks that keep or stop the sets
SWITCH_OFF_RULES = (
    None,
    SWITCH_OFF,
    SwitchOff(after=1, min_pruned=2.0),
    SwitchOff(after=3, min_pruned=0.3),
    SwitchOff(after=5, min_pruned=0.5),
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    heuristic=st.sampled_from(HEURISTICS),
    prune=st.booleans(),
    reduce=st.booleans(),
    switch_off=st.sampled_from(SWITCH_OFF_RULES),
)
def test_compiled_astar_equals_the_python_astar_on_random_tasks(seed, heuristic, prune, reduce, switch_off):
    """The same search, the stubborn sets' switch-off rule included (the same counts, the same
    expansion after which it stops them)."""
    _same_search(_random(seed), heuristic, prune, reduce=reduce, switch_off=switch_off)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), switch_off=st.sampled_from(SWITCH_OFF_RULES[2:]))
def test_stubborn_sets_stopped_by_the_rule_keep_the_optimal_cost(seed, switch_off):
    """Stopping the stubborn sets part way keeps A* optimal: the cost without them, on both cores;
    the rule stops them exactly when they pruned less than its share over its first expansions."""
    task = _random(seed)
    compiled.warm_up()
    without = astar(task, reduce=False, **REFERENCE)
    for search in (compiled.astar, lambda task, **options: astar(task, **options, **REFERENCE)):
        result = search(task, switch_off=switch_off)
        assert result.status is without.status
        assert result.cost == without.cost
        if "stubborn_sets_off_after" in result.stats:
            assert result.stats["stubborn_sets_off_after"] == switch_off.after
            assert result.stats["pruned_share"] <= switch_off.min_pruned  # the share it checked, rounded
        elif result.stats.get("stubborn_sets"):  # not stopped: no check yet, or enough pruned
            assert result.expanded < switch_off.after or switch_off.min_pruned <= 1.0


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seed=st.integers(0, 2**32 - 1),
    store=st.sampled_from(((2, 4), (512, 4), (2, 4096))),
    heuristic=st.sampled_from(("lmcut", "lmcut-facts-incremental")),
)
def test_the_landmark_store_grown_from_almost_nothing_gives_the_same_search(
    monkeypatch, seed, store, heuristic
):
    """The incremental LM-cut's store starts with room for a few landmarks or entries, so nearly
    every search overflows some part of it (a cut or, with lmcut-facts-incremental, a fact landmark
    being recorded) and only the full parts grow: the same search all the same."""
    monkeypatch.setattr(compiled, "LANDMARK_STORE", store)
    _same_search(_random(seed), heuristic, prune=False)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_compiled_heuristics_equal_the_python_ones_in_every_reachable_state(seed):
    task = _random(seed)
    relaxed = RelaxedTask(task)
    search = compiled.CompiledSearch(task)
    for state in explore(task, max_states=5000).states:
        assert search.heuristic("hmax", state) == relaxed.hmax_value(state)
        assert search.heuristic("lmcut-plain", state) == relaxed.lmcut(state)
        assert search.heuristic("lmcut-facts", state) == relaxed.lmcut_facts(state)
        assert search.heuristic("lmcut-facts-incremental", state) == relaxed.lmcut_facts_landmarks(state)[0]


def _domain_problems():
    for domain in sorted((ROOT / "domains").iterdir()):
        for problem in sorted((domain / "problems").glob("*.pddl")):
            yield pytest.param(domain / "domain.pddl", problem, id=f"{domain.name}/{problem.stem}")


@pytest.mark.parametrize(("domain", "problem"), list(_domain_problems()))
def test_compiled_astar_equals_the_python_astar_on_the_domains(domain, problem):
    task = load_task(domain, problem)
    limits = Limits(nodes=3000, seconds=60)
    for heuristic, reduce in (("lmcut", True), ("lmcut-plain", False)):
        _same_search(task, heuristic, prune=True, limits=limits, reduce=reduce)


def test_the_incremental_lmcut_gives_the_python_values_along_a_search():
    task = load_task(ROOT / "domains/kitchen/domain.pddl", ROOT / "domains/kitchen/problems/make-ramen.pddl")
    python = astar(task, heuristic="lmcut", reduce=False, **REFERENCE)
    fast = compiled.astar(task, heuristic="lmcut", reduce=False)
    assert (fast.plan, fast.expanded, fast.stats["evaluations"]) == (
        python.plan,
        python.expanded,
        python.stats["evaluations"],
    )


def test_hybrid_plan_astar_runs_the_compiled_core_and_astar_python_the_reference(tmp_path):
    from hybrid.registry import PYTHON_FIRST_NODES
    from hybrid.testing.generators import write_problem

    domain, problem = write_problem(tmp_path, "blocksworld", 11)
    task = load_task(domain, problem, use_cache=False)
    fast = plan(task, "astar")
    python = plan(task, "astar-python")
    assert python.expanded > PYTHON_FIRST_NODES  # so the Python A*'s first expansions did not settle it
    assert fast.stats["core"] == "compiled" and python.stats["core"] == "python"
    assert fast.status is python.status is Status.SOLVED
    assert fast.cost == python.cost and fast.optimal and python.optimal
    _replays(task, fast)


def test_a_small_task_is_settled_by_the_python_astar_before_the_compiled_core_starts():
    task = load_task(ROOT / "domains/gripper/domain.pddl", ROOT / "domains/gripper/problems/balls-4.pddl")
    by_name = plan(task, "astar")
    python = plan(task, "astar-python")
    assert by_name.stats["core"] == "python" and "first 300 expansions" in by_name.stats["core_note"]
    assert (by_name.status, by_name.plan, by_name.cost) == (python.status, python.plan, python.cost)


def _with_axioms(task, rng: random.Random):
    """``task`` with its last 1-4 atoms made derived (no operator writes them) and 1-2 random
    stratified rules for each: a positive condition on basic atoms and derived ones of its own or a
    lower stratum, a negative one on basic atoms and lower strata only."""
    from hybrid.model.axioms import AxiomEvaluator
    from hybrid.model.task import Axiom, ConditionalEffect

    n = len(task.atoms)
    derived = list(range(n - rng.randint(1, min(4, n - 2)), n))
    basic = [a for a in range(n) if a not in derived]
    stratum = {}
    for atom in derived:  # strata rise with the atom's index
        stratum[atom] = max(stratum.values(), default=0) + rng.choice((0, 0, 1))
    mask = sum(1 << a for a in derived)

    def pick(pool, most):
        return sum(1 << a for a in rng.sample(pool, min(len(pool), rng.randint(0, most))))

    rules = []
    for atom in derived:
        for _ in range(rng.randint(1, 2)):
            same_or_lower = [d for d in derived if stratum[d] <= stratum[atom] and d != atom]
            lower = [d for d in derived if stratum[d] < stratum[atom]]
            true = pick(basic, 2) | pick(same_or_lower, 1)
            false = (pick(basic, 1) | pick(lower, 1)) & ~true
            rules.append(Axiom(atom, true, false, stratum[atom]))
    operators = tuple(
        replace(
            op,
            add=op.add & ~mask,
            delete=op.delete & ~mask,
            conditional=tuple(
                ConditionalEffect(e.condition_true, e.condition_false, e.add & ~mask, e.delete & ~mask)
                for e in op.conditional
            ),
        )
        for op in task.operators
    )
    initial = AxiomEvaluator(tuple(rules), mask)(task.initial_state)
    return replace(task, operators=operators, axioms=tuple(rules), derived_atoms=mask, initial_state=initial)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), heuristic=st.sampled_from(HEURISTICS), prune=st.booleans())
def test_compiled_astar_equals_the_python_astar_on_random_tasks_with_axioms(seed, heuristic, prune):
    """Derived predicates in the core: every successor's derived atoms from the stratified rules
    (semi-naive, as AxiomEvaluator), the heuristics over the axioms' zero-cost relaxed rules, no
    stubborn sets: the same expansions, evaluations and plan as the Python A*."""
    rng = random.Random(seed)
    task = _with_axioms(random_task(rng, atoms=rng.randint(6, 12), operators=rng.randint(4, 24)), rng)
    assert compiled.supports(task) is None
    _same_search(task, heuristic, prune)


@pytest.mark.parametrize("number", range(len(DERIVED_CASES)))
def test_compiled_astar_equals_the_python_astar_on_the_derived_predicate_domains(tmp_path, number):
    _, domain, _, problem = DERIVED_CASES[number]
    task = load_task(*_write_derived(tmp_path, domain, problem), use_cache=False)
    assert task.axioms
    for heuristic in HEURISTICS:
        _same_search(task, heuristic, prune=True)
    assert compiled.supports(task) is None


def test_without_numba_astar_runs_in_python_and_says_why(monkeypatch, tmp_path):
    from hybrid.testing.generators import write_problem

    domain, problem = write_problem(tmp_path, "blocksworld", 11)  # beyond the Python A*'s first expansions
    task = load_task(domain, problem, use_cache=False)
    monkeypatch.setattr(compiled, "unavailable_reason", lambda: "numba is not installed (test)")
    result = plan(task, "astar")
    assert result.status is Status.SOLVED and result.optimal
    assert result.stats["core"] == "python" and result.stats["core_note"] == "numba is not installed (test)"
    asked = plan(task, "astar", symmetry=False)
    assert asked.stats["core"] == "python"


def test_a_cpu_time_limit_holds_on_both_cores(tmp_path):
    """``Limits(cpu_time=True)`` counts this process's CPU seconds, as Fast Downward's driver does:
    the search stops near the limit and reports CPU seconds, on the compiled core and in Python."""
    import time

    from hybrid.testing.generators import write_problem

    domain, problem = write_problem(tmp_path, "blocksworld", 14)
    task = load_task(domain, problem, use_cache=False)
    compiled.warm_up()
    for search in (compiled.astar, astar):
        cpu_before, wall_before = time.process_time(), time.perf_counter()
        result = search(task, Limits(nodes=None, seconds=0.5, cpu_time=True))
        cpu_used, wall_used = time.process_time() - cpu_before, time.perf_counter() - wall_before
        assert result.status is Status.LIMIT and "limit" in result.message
        assert 0.4 < result.seconds <= cpu_used + 0.01 and cpu_used < 2.5
        assert wall_used >= cpu_used - 0.05  # one thread: the CPU seconds are not more than the wall's


def test_the_time_limit_holds(tmp_path):
    from hybrid.testing.generators import write_problem

    domain, problem = write_problem(tmp_path, "blocksworld", 14)
    task = load_task(domain, problem, use_cache=False)
    result = compiled.astar(task, Limits(seconds=0.5))
    assert result.status is Status.LIMIT and result.seconds < 2.5
    assert "limit" in result.message
    by_name = plan(task, "astar", Limits(seconds=0.5))
    # by name, the Python A*'s first expansions come first: the limit holds across both cores
    assert by_name.status is Status.LIMIT and by_name.seconds < 2.5


@pytest.mark.parametrize("heuristic", HEURISTICS)
def test_plan_astar_python_takes_every_heuristic(capsys, heuristic):
    """``hybrid plan --planner astar-python --heuristic X``: the Python A* (the reference) with X,
    the same optimal cost as the compiled core's with X."""
    import json

    from hybrid.cli import main

    costs = {}
    for planner in ("astar-python", "astar"):
        code = main(
            ["plan", "blocksworld", "sussman", "--planner", planner, "--heuristic", heuristic, "--json"]
        )
        data = json.loads(capsys.readouterr().out)
        assert code == 0 and data["status"] == "solved" and data["optimal"]
        assert data["planner"] == f"astar({heuristic})"
        costs[planner] = data["cost"]
    assert costs["astar-python"] == costs["astar"] == 6


def test_an_alarm_stopping_the_compiled_core_carries_its_expansions(tmp_path):
    """An alarm ringing while the core searches (inside a chunk: its Python side takes the signal
    when the kernel returns) leaves with the expansions counted so far, not None: the search's own
    wrapper reports them (the IPC survey's rows at the limit had none), a caller's alarm passes."""
    from hybrid.planning.planner import TimeUp, _alarm
    from hybrid.testing.generators import write_problem

    domain, problem = write_problem(tmp_path, "blocksworld", 14)
    task = load_task(domain, problem, use_cache=False)
    compiled.warm_up()
    with pytest.raises(TimeUp) as caught, _alarm(0.2, cpu_time=True):
        compiled.astar(task, Limits(nodes=None, seconds=None))
    progress = caught.value.progress
    assert progress is not None and progress.status is Status.LIMIT
    assert progress.expanded > 0 and progress.stats["core"] == "compiled"


def test_running_out_of_memory_while_growing_stops_with_the_figures_so_far(monkeypatch, tmp_path):
    """A MemoryError while the core grows its arrays (the IPC survey's 2 GB address-space limit)
    ends the search as LIMIT with its expansions and the arrays' sizes, not a bare exception."""
    from hybrid.testing.generators import write_problem

    domain, problem = write_problem(tmp_path, "blocksworld", 14)
    task = load_task(domain, problem, use_cache=False)
    compiled.warm_up()

    def no_room(array, size):
        raise MemoryError

    monkeypatch.setattr(compiled, "_grown", no_room)
    result = compiled.astar(task, Limits(nodes=None, seconds=60))
    assert result.status is Status.LIMIT and result.message.startswith("out of memory after ")
    assert result.expanded > 0 and result.stats["memory_mb"]["states"] > 0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_the_lower_bound_of_a_search_stopped_at_any_node_limit_is_at_most_the_optimum(seed):
    """On both cores, whatever expansion the node limit stops at: the state taken last and not
    expanded counts (before it was put back, the bound read from the open list could exceed the
    optimum by one at the end of an f-layer: 51 of 400 seeded random tasks)."""
    task = _random(seed)
    compiled.warm_up()
    full = compiled.astar(task, Limits(nodes=None, seconds=None))
    if full.status is not Status.SOLVED:
        return
    for nodes in range(1, full.expanded + 1):
        for result in (
            compiled.astar(task, Limits(nodes=nodes, seconds=None)),
            astar(task, Limits(nodes=nodes, seconds=None), **REFERENCE),
        ):
            if result.status is Status.LIMIT:
                assert result.stats["lower_bound"] <= full.cost, (nodes, result)
                assert result.message.endswith(f"the optimal cost is at least {result.stats['lower_bound']}")


def test_a_stopped_search_says_the_lower_bound_it_proved():
    # the open list's least f when the node limit stops it: at most the optimum the full search finds
    task = load_task(ROOT / "domains/kitchen/domain.pddl", ROOT / "domains/kitchen/problems/make-ramen.pddl")
    optimum = compiled.astar(task, Limits(nodes=None, seconds=60)).cost
    for nodes in (5, 20, 50):
        stopped = compiled.astar(task, Limits(nodes=nodes, seconds=60))
        assert stopped.status is Status.LIMIT
        bound = int(stopped.message.rsplit("the optimal cost is at least ", 1)[1])
        assert 0 < bound <= optimum and stopped.stats["lower_bound"] == bound


def _walk_states(task, rng: random.Random, steps: int) -> list[int]:
    """The initial state and the states of a seeded random walk from it (ending at dead ends)."""
    from hybrid.sim import simulator_of

    sim = simulator_of(task)
    states = [task.initial_state]
    for _ in range(steps):
        applicable = list(sim.applicable(states[-1]))
        if not applicable:
            break
        states.append(sim.successor(states[-1], rng.choice(applicable)))
    return states


def _same_result(kept, fresh) -> None:
    assert (kept.status, kept.planner, kept.plan, kept.optimal, kept.cost) == (
        fresh.status,
        fresh.planner,
        fresh.plan,
        fresh.optimal,
        fresh.cost,
    )
    assert (kept.expanded, kept.generated) == (fresh.expanded, fresh.generated)
    drop = ("memory_mb",)
    assert {k: v for k, v in kept.stats.items() if k not in drop} == {
        k: v for k, v in fresh.stats.items() if k not in drop
    }


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), axioms=st.booleans(), reduce=st.booleans())
def test_a_task_planner_gives_what_run_astar_gives_from_every_start_and_for_every_goal(seed, axioms, reduce):
    """TaskPlanner's kept set-up searches as run_astar's fresh one does: from the states of a walk
    (which keep the implications the projection was built on), from an arbitrary state (which need
    not: it gets a projection of its own), for the task's goal and another one, asked twice."""
    rng = random.Random(seed)
    task = random_task(rng, atoms=rng.randint(6, 12), operators=rng.randint(4, 24))
    task = _with_axioms(task, rng) if axioms else _with_costs(task, rng)
    compiled.warm_up()
    planner = compiled.TaskPlanner(task, reduce=reduce)
    limits = Limits(nodes=5_000, seconds=None)
    starts = [*_walk_states(task, rng, 4), rng.getrandbits(len(task.atoms)) & ~task.derived_atoms]
    other = (rng.getrandbits(len(task.atoms)) & rng.getrandbits(len(task.atoms)) & ~task.derived_atoms, 0)
    for goal in (None, other, None):
        searched = task if goal is None else replace(task, goal=(other,))
        for start in starts:
            kept = planner.plan(start=start, limits=limits, goal=goal)
            _same_result(kept, compiled.run_astar(searched, limits, start=start, reduce=reduce))
            if kept.status is Status.SOLVED:
                _replays_from(searched, kept, start)
    assert len(planner._kept) == len({task.goal, (other,)})  # one set-up per goal, kept


def _replays_from(task, result, start: int) -> None:
    states = execute(task, result.plan, start=task.derive(start))
    assert task.goal_reached(states[-1])


def test_a_task_planner_reuses_its_set_up_on_a_kitchen_and_keeps_the_last_goals():
    from hybrid.domains import resolve
    from hybrid.objectives import goal_masks

    task = load_task(*resolve("kitchen", "make-ramen"))
    compiled.warm_up()
    planner = compiled.TaskPlanner(task, goals_kept=1)
    states = _walk_states(task, random.Random(3), 6)
    first = planner.plan(start=states[-1])
    prepared = planner._kept[task.goal][2]
    again = planner.plan(start=states[-1])
    assert planner._kept[task.goal][2] is prepared  # the same set-up, not a new one
    _same_result(again, first)
    _same_result(first, compiled.run_astar(task, start=states[-1]))
    assert first.status is Status.SOLVED and first.stats["core"] == "compiled"
    water = goal_masks(task, ["(state bowl water)"])
    small = planner.plan(goal=water)
    assert small.status is Status.SOLVED and small.cost == len(small.plan) >= 1
    assert list(planner._kept) == [(water,)]  # goals_kept=1: the older goal's set-up let go


def test_a_task_planner_refuses_an_unknown_heuristic_and_runs_in_python_without_numba(monkeypatch):
    from hybrid.errors import UsageError

    task = _random(7)
    with pytest.raises(UsageError, match="unknown heuristic 'ff' for the compiled A"):
        compiled.TaskPlanner(task, heuristic="ff")
    monkeypatch.setattr(compiled, "unavailable_reason", lambda: "numba is not installed (test)")
    result = compiled.TaskPlanner(task).plan()
    assert result.stats["core"] == "python" and result.stats["core_note"] == "numba is not installed (test)"
