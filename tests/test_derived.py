"""Derived predicates (``:derived``): parsing, stratification, grounding, evaluation after every
successor, and every planner against Fast Downward's optimum.

The hand-written domains below use negation across strata (a derived predicate read negatively by
another axiom, by a precondition and by the goal) and, in one, action costs. Their derived atoms are
checked against an evaluator written here from the lifted axioms (quantifiers over the objects, a
naive fixpoint per stratum), independent of hybrid's ground rules. Fast Downward runs for real
(up-fast-downward's driver on the files); the IPC optimal-track domains with axioms are read from
../shared when it is there.
"""

from __future__ import annotations

import importlib.util
import itertools
import pickle
import random
import warnings
from pathlib import Path

import numpy as np
import pytest

from hybrid.env import HybridEnv
from hybrid.errors import PDDLSemanticError, PDDLWarning
from hybrid.model import load_task
from hybrid.model.cache import task_from_json, task_to_json
from hybrid.model.encode import pack_states, unpack_states
from hybrid.model.parse import parse_files
from hybrid.planning import downward
from hybrid.planning.exact import explore
from hybrid.planning.heuristics import HEURISTICS, RelaxedTask
from hybrid.planning.planner import PLANNERS, Limits
from hybrid.planning.relaxed_plan import RelaxedPlanHeuristic
from hybrid.planning.satisficing import SATISFICING
from hybrid.registry import plan
from hybrid.sim import Simulator, simulator_of

from .conftest import ROOT

IPC_OPT = ROOT.parent / "shared" / "data" / "ipc-opt"
FAST_DOWNWARD = downward.driver() is not None

# reachability in a graph (stratum 0), its negation (1), a goal reading both
REACH_DOMAIN = """
(define (domain reach)
  (:requirements :strips :derived-predicates :negative-preconditions)
  (:predicates (at ?x) (road ?x ?y) (reach ?x) (unreached ?x) (done))
  (:derived (reach ?x) (or (at ?x) (exists (?y) (and (reach ?y) (road ?y ?x)))))
  (:derived (unreached ?x) (not (reach ?x)))
  (:action go :parameters (?x ?y) :precondition (and (at ?x) (road ?x ?y))
     :effect (and (not (at ?x)) (at ?y)))
  (:action cut :parameters (?x ?y) :precondition (and (road ?x ?y) (not (at ?x)) (not (at ?y)))
     :effect (not (road ?x ?y)))
  (:action finish :parameters (?x) :precondition (and (at ?x) (not (unreached ?x))) :effect (done)))
"""
REACH_PROBLEMS = {
    "loop": """(define (problem loop) (:domain reach) (:objects a b c d e)
  (:init (at a) (road a b) (road b c) (road c a) (road d c) (road c e) (road e d))
  (:goal (and (done) (at d) (unreached b))))""",
    "line": """(define (problem line) (:domain reach) (:objects a b c d)
  (:init (at a) (road a b) (road b c) (road c d) (road d a))
  (:goal (and (at c) (unreached a) (unreached b) (done))))""",
}

# three strata (powered; dark reads powered negatively; all-lit reads dark negatively), a
# universally quantified derived atom, action costs, and the negation of a derived atom in the goal
POWER_DOMAIN = """
(define (domain power)
  (:requirements :typing :derived-predicates :negative-preconditions :action-costs
                 :universal-preconditions :existential-preconditions :disjunctive-preconditions)
  (:types node)
  (:predicates (wire ?a ?b - node) (source ?a - node) (broken ?a - node) (closed ?a ?b - node)
               (lamp ?a - node) (powered ?a - node) (dark ?a - node) (all-lit))
  (:functions (total-cost) - number)
  (:derived (powered ?a - node)
     (or (and (source ?a) (not (broken ?a)))
         (exists (?b - node) (and (powered ?b) (wire ?b ?a) (closed ?b ?a)))))
  (:derived (dark ?a) (and (lamp ?a) (not (powered ?a))))
  (:derived (all-lit) (forall (?a - node) (not (dark ?a))))
  (:action close :parameters (?a ?b - node) :precondition (and (wire ?a ?b) (not (closed ?a ?b)))
     :effect (and (closed ?a ?b) (increase (total-cost) 2)))
  (:action open :parameters (?a ?b - node) :precondition (closed ?a ?b)
     :effect (and (not (closed ?a ?b)) (increase (total-cost) 1)))
  (:action repair :parameters (?a - node) :precondition (and (broken ?a) (not (powered ?a)))
     :effect (and (not (broken ?a)) (increase (total-cost) 5))))
"""
POWER_PROBLEMS = {
    "two-sources": """(define (problem two-sources) (:domain power)
  (:objects s1 s2 n1 n2 n3 n4 - node)
  (:init (source s1) (source s2) (broken s1) (lamp n2) (lamp n4)
         (wire s1 n1) (wire n1 n2) (wire s2 n3) (wire n3 n4) (wire n4 n2) (wire n3 n1)
         (closed s1 n1) (closed n3 n1))
  (:goal (and (all-lit) (not (powered n1))))
  (:metric minimize (total-cost)))""",
    "repair": """(define (problem repair) (:domain power)
  (:objects s1 n1 n2 n3 - node)
  (:init (source s1) (broken s1) (lamp n3)
         (wire s1 n1) (wire n1 n2) (wire n2 n3) (wire n1 n3) (closed n1 n2))
  (:goal (all-lit))
  (:metric minimize (total-cost)))""",
}


def _write(folder: Path, domain: str, problem: str) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "domain.pddl").write_text(domain)
    (folder / "problem.pddl").write_text(problem)
    return folder / "domain.pddl", folder / "problem.pddl"


CASES = [("reach", REACH_DOMAIN, name, text) for name, text in REACH_PROBLEMS.items()] + [
    ("power", POWER_DOMAIN, name, text) for name, text in POWER_PROBLEMS.items()
]


@pytest.fixture(params=CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES])
def case(request, tmp_path):
    domain_name, domain, _, problem = request.param
    domain_path, problem_path = _write(tmp_path / domain_name, domain, problem)
    return domain_path, problem_path, load_task(domain_path, problem_path, use_cache=False)


# -- an independent evaluator of the lifted axioms ----------------------------------------------


class LiftedAxioms:
    """The files' axioms evaluated on sets of ground facts: quantifiers over the objects of their
    type, a naive fixpoint per stratum. Nothing of hybrid's grounding is used."""

    def __init__(self, domain_path: Path, problem_path: Path):
        lifted = parse_files(domain_path, problem_path).lifted
        self.lifted = lifted
        self.objects = lifted.objects_of_type()
        self.strata = dict(lifted.strata)
        derived = set(self.strata)
        changed = {e.predicate for s in lifted.schemas for e in s.effects}
        self.static_facts = {(p, a) for p, a in lifted.init if p not in changed and p not in derived}

    def holds(self, formula, facts: set, binding: dict) -> bool:
        kind = formula[0]
        if kind == "atom":
            return (formula[1], tuple(binding.get(t, t) for t in formula[2])) in facts
        if kind == "eq":
            return binding.get(formula[1], formula[1]) == binding.get(formula[2], formula[2])
        if kind == "not":
            return not self.holds(formula[1], facts, binding)
        if kind == "and":
            return all(self.holds(f, facts, binding) for f in formula[1])
        if kind == "or":
            return any(self.holds(f, facts, binding) for f in formula[1])
        if kind in ("forall", "exists"):
            names = [v for v, _ in formula[1]]
            combos = itertools.product(*(self.objects.get(t, ()) for _, t in formula[1]))
            test = all if kind == "forall" else any
            return test(
                self.holds(formula[2], facts, {**binding, **dict(zip(names, combo, strict=True))})
                for combo in combos
            )
        return kind == "true"

    def derive(self, basic: set) -> set:
        """The derived facts of a state whose basic (non-derived) facts are ``basic``."""
        facts = set(basic) | self.static_facts
        for level in sorted(set(self.strata.values())):
            axioms = [a for a in self.lifted.axioms if self.strata[a.predicate] == level]
            grew = True
            while grew:
                grew = False
                for axiom in axioms:
                    names = [v for v, _ in axiom.parameters]
                    for combo in itertools.product(*(self.objects.get(t, ()) for _, t in axiom.parameters)):
                        fact = (axiom.predicate, combo)
                        if fact not in facts and self.holds(
                            axiom.condition, facts, dict(zip(names, combo, strict=True))
                        ):
                            facts.add(fact)
                            grew = True
        return {f for f in facts if f[0] in self.strata}


def _facts(task, state: int) -> set:
    return {(a.predicate, a.args) for a in task.state_atoms(state)}


def _check_state(task, reference: LiftedAxioms, state: int) -> None:
    derived_names = set(reference.strata)
    facts = _facts(task, state)
    basic = {f for f in facts if f[0] not in derived_names}
    expected = reference.derive(basic)
    got = {f for f in facts if f[0] in derived_names}
    atoms = {(a.predicate, a.args) for a in task.atoms}
    # hybrid keeps only derived atoms that can ever hold; the others must never be derived
    assert expected <= atoms, expected - atoms
    assert got == expected


# -- parsing, stratification, errors ---------------------------------------------------------------


def test_axioms_are_grounded_and_stratified(case):
    domain_path, problem_path, task = case
    lifted = parse_files(domain_path, problem_path).lifted
    strata = dict(lifted.strata)
    if "all-lit" in strata:
        assert strata == {"powered": 0, "dark": 1, "all-lit": 2}
    else:
        assert strata == {"reach": 0, "unreached": 1}
    assert task.axioms and task.derived_atoms
    assert "derived-predicates" in task.features
    for axiom in task.axioms:  # each rule in its predicate's stratum, deriving a derived atom
        assert task.derived_atoms >> axiom.atom & 1
        assert axiom.stratum == strata[task.atoms[axiom.atom].predicate]
    for op in task.operators:
        assert not (op.add | op.delete) & task.derived_atoms
    summary = task.summary()
    assert summary["axioms"] == len(task.axioms)
    assert summary["derived_atoms"] == task.derived_atoms.bit_count()


def test_unstratifiable_axioms_are_refused_with_file_and_line(tmp_path):
    domain = """(define (domain loop)
  (:requirements :strips :derived-predicates :negative-preconditions)
  (:predicates (p ?x) (q ?x) (r ?x) (s ?x))
  (:derived (r ?x) (s ?x))
  (:derived (p ?x) (and (s ?x) (not (q ?x))))
  (:derived (q ?x) (p ?x))
  (:action a :parameters (?x) :precondition (p ?x) :effect (s ?x)))"""
    problem = "(define (problem l) (:domain loop) (:objects o) (:init) (:goal (q o)))"
    domain_path, problem_path = _write(tmp_path, domain, problem)
    with pytest.raises(
        PDDLSemanticError, match=r"cannot be stratified.*'p' reads the negation of 'q'"
    ) as raised:
        load_task(domain_path, problem_path, use_cache=False)
    assert raised.value.location.path == str(domain_path)
    assert raised.value.location.line == 5


def test_a_derived_predicate_that_reads_its_own_negation_is_refused(tmp_path):
    domain = """(define (domain self)
  (:requirements :strips :derived-predicates :negative-preconditions)
  (:predicates (p) (s))
  (:action a :parameters () :precondition (s) :effect (not (s)))
  (:derived (p) (not (p))))"""
    problem = "(define (problem l) (:domain self) (:init (s)) (:goal (p)))"
    domain_path, problem_path = _write(tmp_path, domain, problem)
    with pytest.raises(PDDLSemanticError, match="negation of itself") as raised:
        load_task(domain_path, problem_path, use_cache=False)
    assert raised.value.location.line == 5


@pytest.mark.parametrize(
    "action, init, message",
    [
        (
            "(:action a :parameters (?x) :precondition (at ?x) :effect (reach ?x))",
            "(at o)",
            "changes the derived",
        ),
        ("(:action a :parameters (?x) :precondition (at ?x) :effect (not (at ?x)))", "(reach o)", "in :init"),
    ],
)
def test_derived_atoms_are_never_written(tmp_path, action, init, message):
    domain = f"""(define (domain d) (:requirements :strips :derived-predicates)
  (:predicates (at ?x) (reach ?x))
  (:derived (reach ?x) (at ?x))
  {action})"""
    problem = f"(define (problem p) (:domain d) (:objects o) (:init {init}) (:goal (reach o)))"
    domain_path, problem_path = _write(tmp_path, domain, problem)
    with pytest.raises(PDDLSemanticError, match=message) as raised:
        load_task(domain_path, problem_path, use_cache=False)
    assert raised.value.location.line is not None


def test_an_axiom_of_an_undeclared_predicate_names_it(tmp_path):
    domain = """(define (domain d) (:requirements :strips :derived-predicates)
  (:predicates (at ?x))
  (:derived (reach ?x) (at ?x))
  (:action a :parameters (?x) :precondition (at ?x) :effect (not (at ?x))))"""
    problem = "(define (problem p) (:domain d) (:objects o) (:init (at o)) (:goal (at o)))"
    domain_path, problem_path = _write(tmp_path, domain, problem)
    with pytest.raises(PDDLSemanticError, match="undefined predicate 'reach' in :derived") as raised:
        load_task(domain_path, problem_path, use_cache=False)
    assert raised.value.location.line == 3


# -- evaluation: simulator, batch, environment -------------------------------------------------


def test_every_successor_has_the_derived_atoms_the_axioms_give(case):
    domain_path, problem_path, task = case
    reference = LiftedAxioms(domain_path, problem_path)
    _check_state(task, reference, task.initial_state)
    space = explore(task)
    for state in space.states:
        _check_state(task, reference, state)
    assert len(space.states) > 5


def test_the_batch_path_equals_one_state_at_a_time(case):
    _, _, task = case
    sim = simulator_of(task)
    rng = random.Random(3)
    states, operators = [], []
    for state in explore(task).states:
        applicable = sim.applicable(state)
        if applicable:
            states.append(state)
            operators.append(rng.choice(applicable))
    packed = pack_states(states, sim.n_words)
    batch = unpack_states(sim.successor_batch(packed, np.array(operators)))
    assert batch == [sim.successor(s, op) for s, op in zip(states, operators, strict=True)]
    assert np.array_equal(
        sim.applicable_batch(packed),
        np.array([[sim.applicable_mask(s) >> o & 1 for o in range(sim.n_operators)] for s in states], bool),
    )


def test_operators_applied_by_hand_then_the_reference_axioms_give_the_simulators_states(case):
    domain_path, problem_path, task = case
    reference = LiftedAxioms(domain_path, problem_path)
    sim = simulator_of(task)
    rng = random.Random(11)
    derived_names = set(reference.strata)
    index = task.atom_index
    for _ in range(20):
        state = task.initial_state
        for _ in range(8):
            applicable = [i for i, op in enumerate(task.operators) if op.applicable(state)]
            assert list(sim.applicable(state)) == applicable
            if not applicable:
                break
            op = rng.choice(applicable)
            basic = task.operators[op].apply(state) & ~task.derived_atoms
            facts = {f for f in _facts(task, basic) if f[0] not in derived_names}
            by_hand = basic
            for predicate, args in reference.derive(facts):
                by_hand |= 1 << index[type(task.atoms[0])(predicate, args)]
            state = sim.successor(state, op)
            assert state == by_hand


def test_the_environment_marks_derived_atoms_and_derives_a_given_start(case):
    _, _, task = case
    env = HybridEnv(task)
    observation, _ = env.reset(seed=0)
    assert env.derived_atoms.dtype == bool and env.derived_atoms.shape == observation.shape
    assert [task.atom_names[i] for i in np.flatnonzero(env.derived_atoms)] == [
        str(a) for i, a in enumerate(task.atoms) if task.derived_atoms >> i & 1
    ]
    basic_start = task.initial_state & ~task.derived_atoms
    observation, _ = env.reset(options={"state": basic_start})
    assert env.state == task.initial_state
    sim = simulator_of(task)
    for op in sim.applicable(env.state):
        env.reset(options={"state": task.initial_state})
        _, _, _, _, info = env.step_operator(op)
        assert env.state == sim.successor(task.initial_state, op) and info["operator"] == op


def test_a_task_with_axioms_survives_the_cache_and_pickling(case):
    _, _, task = case
    again = task_from_json(task_to_json(task))
    assert again == task and again.axioms == task.axioms and again.derived_atoms == task.derived_atoms
    sim = simulator_of(task)
    unpickled = pickle.loads(pickle.dumps((task, sim)))
    assert unpickled[1].task is unpickled[0]
    state = task.initial_state
    for op in sim.applicable(state):
        assert unpickled[1].successor(state, op) == sim.successor(state, op)


def test_the_simulator_cache_is_outside_the_task_and_goes_with_it(case):
    import gc

    import hybrid.sim as sim_module

    _, _, task = case
    task = task_from_json(task_to_json(task))  # a fresh object, held only here
    sim = simulator_of(task)
    assert "_simulator" not in vars(task)
    assert simulator_of(task) is sim
    key = id(task)
    del task, sim
    gc.collect()
    assert key not in sim_module._SIMULATORS


def test_axiom_free_tasks_take_the_plain_successor():
    roads = ROOT / "tests" / "pddl" / "roads"
    task = load_task(roads / "domain.pddl", next(iter(sorted((roads / "problems").glob("*.pddl")))))
    sim = Simulator(task)
    assert not task.axioms and not sim.derives
    assert "successor" not in vars(sim)  # the class's method, no derived step bound


# -- planners and heuristics ---------------------------------------------------------------------


def _replays(task, plan_ops) -> bool:
    sim = simulator_of(task)
    state = task.initial_state
    for op in plan_ops:
        if not sim.applicable_mask(state) >> op & 1:
            return False
        state = sim.successor(state, op)
    return task.goal_reached(state)


def test_every_planner_finds_the_optimum_and_every_plan_replays(case):
    _, _, task = case
    space = explore(task)
    optimum = space.cost_distances[task.initial_state]
    assert optimum is not None and optimum > 0
    for name in PLANNERS:
        for prune in (True, False):
            result = plan(task, name, prune=prune)
            assert result.optimal and result.cost == optimum, (name, prune, result)
            assert _replays(task, result.plan)
    for heuristic in HEURISTICS:
        result = plan(task, "astar", heuristic=heuristic)
        assert result.cost == optimum, (heuristic, result)
    for name in SATISFICING:
        result = plan(task, name)
        assert result.status.value == "solved" and _replays(task, result.plan), name
        assert result.cost >= optimum and (not result.optimal or result.cost == optimum)


def test_relaxation_heuristics_are_admissible_and_see_dead_ends_only_where_there_are(case):
    _, _, task = case
    space = explore(task)
    relaxed = RelaxedTask(task)
    ff = RelaxedPlanHeuristic(task)
    for state in space.states:
        distance = space.cost_distances[state]
        hmax_value, lmcut_value = relaxed.hmax_value(state), relaxed.lmcut(state)
        ff_value = ff.value(state)
        if distance is None:
            continue
        assert hmax_value <= lmcut_value <= distance
        assert ff_value != float("inf")


def test_the_relaxed_task_holds_the_axioms_as_zero_cost_rules(case):
    _, _, task = case
    relaxed = RelaxedTask(task)
    rules = [a for a in range(relaxed.n_actions) if relaxed.add[a] and relaxed.add[a][0] < len(task.atoms)]
    axiom_rules = [a for a in rules if task.derived_atoms >> relaxed.add[a][0] & 1]
    assert axiom_rules and all(relaxed.budget[relaxed.owner[a]] == 0 for a in axiom_rules)
    # the negation of a derived atom is never a relaxed atom of its own
    assert not relaxed.negated & task.derived_atoms


# -- Fast Downward, for real ---------------------------------------------------------------------


@pytest.mark.skipif(not FAST_DOWNWARD, reason="up-fast-downward is not installed")
def test_optimal_costs_equal_fast_downwards(case):
    domain_path, problem_path, task = case
    theirs = downward.run(domain_path, problem_path, search_seconds=30)
    assert theirs.status == "solved", theirs
    ours = plan(task, "astar")
    assert ours.cost == theirs.cost
    assert ours.length == len(theirs.plan) or not task.unit_costs  # the same length under unit costs


def _pddlgym_derived() -> list:
    spec = importlib.util.find_spec("pddlgym")  # found, not imported: its import loads gym
    if spec is None or not spec.submodule_search_locations:
        return [
            pytest.param(None, marks=pytest.mark.skip(reason="pddlgym is not installed (the bench extra)"))
        ]
    folder = Path(next(iter(spec.submodule_search_locations))) / "pddl"
    cases = []
    for domain in sorted(folder.glob("*.pddl")):
        if "(:derived" in domain.read_text().lower():  # every pddlgym domain with axioms
            for problem in sorted((folder / domain.stem).glob("*.pddl")):
                cases.append(pytest.param((domain, problem), id=f"{domain.stem}-{problem.stem}"))
    return cases


@pytest.mark.skipif(not FAST_DOWNWARD, reason="up-fast-downward is not installed")
@pytest.mark.parametrize("paths", _pddlgym_derived())
def test_pddlgym_domains_with_axioms_plan_with_fast_downwards_cost(paths):
    domain, problem = paths
    task = load_task(domain, problem, use_cache=False)
    assert task.axioms
    ours = plan(task, "astar")
    theirs = downward.run(domain, problem, search_seconds=30)
    assert theirs.status == "solved" and ours.cost == theirs.cost
    assert _replays(task, ours.plan)


def _ipc_cases(first: int) -> list:
    if not IPC_OPT.is_dir():
        return [
            pytest.param(
                None, marks=pytest.mark.skip(reason=f"IPC optimal-track cases not found at {IPC_OPT}")
            )
        ]
    cases = []
    for name in ("optical-telegraphs", "philosophers", "psr-middle", "psr-large"):
        for number, problem in enumerate(sorted((IPC_OPT / name).glob("p*.pddl"))[:first]):
            marks = [pytest.mark.slow] if number >= 2 else []  # the larger ones load in 1-4 s each
            cases.append(
                pytest.param(
                    (IPC_OPT / name / "domain.pddl", problem), id=f"{name}-{problem.stem}", marks=marks
                )
            )
    return cases


@pytest.mark.parametrize("paths", _ipc_cases(5))
def test_ipc_domains_with_axioms_load(paths):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PDDLWarning)
        task = load_task(*paths, use_cache=False)
    assert task.axioms and task.operators and task.goal


def _small_ipc_cases() -> list:
    """The first problem of each domain and the second of two (optical-telegraphs' second and
    psr-large's take Fast Downward 30 s and 1,144 expansions; hybrid's LM-cut is slower there)."""
    cases = _ipc_cases(2)
    return [
        c
        for c in cases
        if c.values[0] is None or not c.id.startswith(("optical-telegraphs-p02", "psr-large-p02"))
    ]


@pytest.mark.slow
@pytest.mark.skipif(not FAST_DOWNWARD, reason="up-fast-downward is not installed")
@pytest.mark.parametrize("paths", _small_ipc_cases())
def test_small_ipc_cases_with_axioms_cost_what_fast_downward_finds(paths):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PDDLWarning)
        task = load_task(*paths, use_cache=False)
    ours = plan(task, "astar", limits=Limits(seconds=120))
    theirs = downward.run(*paths, search_seconds=120)
    assert ours.status.value == theirs.status == "solved", (ours, theirs)
    assert ours.cost == theirs.cost
    assert _replays(task, ours.plan)


def test_the_vector_environment_steps_and_resets_with_the_axioms(case):
    from hybrid.vector import HybridVectorEnv

    _, _, task = case
    env = HybridVectorEnv(task, num_envs=3)
    assert np.array_equal(env.derived_atoms, HybridEnv(task).derived_atoms)
    basic_start = task.initial_state & ~task.derived_atoms
    env.reset(seed=0, options={"state": basic_start})
    sim = simulator_of(task)
    expected = [task.initial_state] * 3
    assert unpack_states(env._states) == expected
    rng = random.Random(5)
    for _ in range(6):
        operators = [rng.choice(sim.applicable(s)) if sim.applicable(s) else 0 for s in expected]
        actions = np.stack([env.groups.encode(op) for op in operators])
        env.step(actions)
        after = [sim.successor(s, op) for s, op in zip(expected, operators, strict=True)]
        if any(task.goal_reached(s) for s in after):
            break  # the copies reset themselves: stop comparing
        expected = after
        assert unpack_states(env._states) == expected


def test_the_environment_passes_gymnasiums_checker_on_a_task_with_axioms(case):
    from gymnasium.utils.env_checker import check_env

    _, _, task = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(HybridEnv(task), skip_render_check=True)


def test_hybrid_inspect_counts_axioms_and_lists_derived_atoms(case, capsys):
    import json

    from hybrid.cli import main

    domain_path, problem_path, task = case
    assert main(["inspect", str(domain_path), str(problem_path), "--atoms", "--json", "--no-cache"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["axioms"] == len(task.axioms) and data["derived_atoms"] == task.derived_atoms.bit_count()
    assert data["derived_atom_list"] == [
        str(a) for i, a in enumerate(task.atoms) if task.derived_atoms >> i & 1
    ]
    assert main(["inspect", str(domain_path), str(problem_path), "--no-cache"]) == 0
    assert f"axioms       {len(task.axioms)} ground" in capsys.readouterr().out
