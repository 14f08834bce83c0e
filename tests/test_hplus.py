"""h+ by search (hybrid.planning.hplus): between LM-cut and the optimum on random tasks, equal to the
optimum where nothing is deleted, and below it where an atom must be undone."""

from __future__ import annotations

import random
from dataclasses import replace

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybrid.model.task import ConditionalEffect
from hybrid.planning.exact import explore
from hybrid.planning.heuristics import RelaxedTask
from hybrid.planning.hplus import delete_free, hplus
from hybrid.planning.planner import Status, astar
from hybrid.testing.generators import random_task

from .test_compiled import _with_costs


def _random(seed: int):
    rng = random.Random(seed)
    task = random_task(rng, atoms=rng.randint(4, 10), operators=rng.randint(4, 18))
    return _with_costs(task, rng)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_hplus_lies_between_lmcut_and_the_optimum_in_every_reachable_state(seed):
    task = _random(seed)
    relaxed = RelaxedTask(task)
    for state in explore(task, max_states=2000).states[:12]:
        optimum = astar(task, start=state, heuristic="blind", dominance=False, symmetry=False)
        h = hplus(task, state)
        assert h.status in (Status.SOLVED, Status.UNSOLVABLE)
        if h.status is Status.UNSOLVABLE:  # no relaxed plan: no plan at all
            assert optimum.status is Status.UNSOLVABLE
            assert relaxed.lmcut(state) == float("inf")
            continue
        # each at most h+ (with conditional effects LM-cut's shared budgets can leave it below hmax)
        assert max(relaxed.hmax_value(state), relaxed.lmcut(state)) <= h.cost
        if optimum.status is Status.SOLVED:
            assert h.cost <= optimum.cost


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_hplus_is_the_optimum_of_a_task_that_deletes_nothing(seed):
    """Without deletes and negative conditions the relaxation is the task itself."""
    task = _random(seed)
    operators = tuple(
        replace(
            op,
            preconditions=tuple((pos, 0) for pos, _ in op.preconditions),
            delete=0,
            conditional=tuple(ConditionalEffect(e.condition_true, 0, e.add, 0) for e in op.conditional),
        )
        for op in task.operators
    )
    task = replace(task, operators=operators, goal=tuple((pos, 0) for pos, _ in task.goal))
    optimum = astar(task, heuristic="blind", dominance=False, symmetry=False)
    h = hplus(task)
    assert h.status is optimum.status
    assert h.cost == optimum.cost


def test_hplus_is_below_the_optimum_where_an_atom_must_be_undone():
    """A light that must be on to fetch the key and off at the end: the relaxation never switches
    it off by deleting, only by reaching "the light is off" again for free once it was off."""
    rng = random.Random(0)
    task = random_task(rng, atoms=3, operators=1)
    on, key = 1 << 0, 1 << 1
    switch_on = replace(
        task.operators[0], schema="on", preconditions=((0, on),), add=on, delete=0, conditional=()
    )
    switch_off = replace(switch_on, schema="off", preconditions=((on, 0),), add=1 << 2, delete=on)
    fetch = replace(switch_on, schema="fetch", preconditions=((on, 0),), add=key, delete=0)
    task = replace(task, operators=(switch_on, switch_off, fetch), initial_state=0, goal=((key, on),))
    relaxed = delete_free(task)
    assert all(op.delete == 0 for op in relaxed.operators)
    assert astar(task, heuristic="blind", dominance=False, symmetry=False).cost == 3  # on, fetch, off
    assert hplus(task).cost == 2  # on, fetch: "the light is off" held at the start
