"""Goal-conditioned room agents (hybrid.general.rooms, hybrid.veil500.room_goals, hybrid run --general).

The fast tests check the pieces on the kitchen (negative goal literals as relations, an objective
in another room, the plan neighbourhood's labels against A*, same seed same weights, a saved agent
loaded back, the pipeline's fallback with a general agent); the slow one trains the kitchen's
agent and asks it for every objective. VEIL-500 tests read ../shared/data/veil500 and skip when it
is absent.
"""

from __future__ import annotations

import random

import pytest
import torch

from hybrid.errors import PDDLSemanticError, UsageError
from hybrid.general.rooms import (
    RoomGraphs,
    RoomPolicy,
    RoomVocabulary,
    check_goals,
    goal_atoms,
    goal_in_room,
    hindsight_goals,
    plan_neighbourhood,
    substituted_goals,
    train_room_agent,
)
from hybrid.model import load_task
from hybrid.planning.planner import Limits, astar
from hybrid.sim import simulator_of
from tests.conftest import TINY_ROOM_AGENT, VEIL, by_name, project_paths

FORWARDS = [{"readout": "mlp"}, {"readout": "additive"}, {"readout": "additive", "nullary_to_objects": False}]
"""the network shapes the numpy forward passes are checked on"""


def test_objective_goals_are_the_domains_objectives(kitchen_goals):
    names = [g.name for g in kitchen_goals]
    assert {"boil-water", "make-ramen", "make-affogato", "clean-kitchen", "make-breakfast"} <= set(names)
    boil = by_name(kitchen_goals, "boil-water")
    assert "(not (state sink_knob tap_on))" in goal_atoms(boil.task)


def test_negative_goal_literals_are_relations_of_their_own(kitchen_goals):
    task = by_name(kitchen_goals, "boil-water").task
    vocabulary = RoomVocabulary.of(task)
    index = vocabulary.relation_index
    graphs = RoomGraphs(task, vocabulary)
    tap = task.atom_index[next(a for a in task.atoms if str(a) == "(state sink_knob tap_on)")]

    def negative_facts(state: int) -> set[str]:
        relations, _ = graphs.facts(state)
        names = {vocabulary.relations[r][0] for r in relations}
        return {n for n in names if n.endswith("-not")}

    assert "state@goal-not" in index and "state@done-not" in index
    assert negative_facts(task.initial_state) == {"state@done-not"}  # the tap is off at the start
    assert negative_facts(task.initial_state | 1 << tap) == {"state@goal-not"}


def test_an_objective_in_another_room(kitchen_goals):
    boil = by_name(kitchen_goals, "boil-water").task
    ramen_room = load_task(*project_paths("kitchen", "make-ramen"))
    with pytest.raises(PDDLSemanticError, match="kettle is not an object of kitchen/make-ramen"):
        goal_in_room(boil, ramen_room)
    moved = goal_in_room(boil, load_task(*project_paths("kitchen", "boil-water-paper")))
    assert goal_atoms(moved) == goal_atoms(boil)
    assert moved.problem_name == "boil-water-paper"


def test_plan_neighbourhood_labels_are_optimal_costs(kitchen_goals):
    task = by_name(kitchen_goals, "clean-kitchen").task
    labels = plan_neighbourhood(task, 0, random.Random(0), successors=None, limit_nodes=100_000)
    sim = simulator_of(task)
    values = {s.state: s.value for s in labels}
    assert values[task.initial_state] == astar(task).cost
    for labelled in random.Random(1).sample(labels, 8):
        assert labelled.value == astar(task, start=labelled.state).cost
    with_q = [s for s in labels if s.q_labels]
    assert with_q, "the plan's states get Q labels"
    for labelled in with_q:
        assert min(labelled.q_labels) == labelled.value
        assert sorted(labelled.operators) == sorted(sim.applicable(labelled.state))


@pytest.mark.parametrize("name", ["clean-kitchen", "boil-water"])
def test_bounds_settle_the_labels_a_search_gives(kitchen_goals, name, monkeypatch):
    """Successors settled by their bounds (LM-cut below, a step into a labelled state or the rest of
    the plan above) get the optimal costs A* gives them, with fewer searches."""
    from hybrid.general import rooms

    task = by_name(kitchen_goals, name).task
    search, searches = rooms.run_astar, []

    def counted(*args, **kwargs):
        searches.append(kwargs.get("start"))
        return search(*args, **kwargs)

    monkeypatch.setattr(rooms, "run_astar", counted)
    settled = plan_neighbourhood(task, 0, random.Random(0), successors=None, limit_nodes=20_000)
    by_bounds = len(searches)
    searched = plan_neighbourhood(task, 0, random.Random(0), None, 20_000, bounds=False)
    assert by_bounds < len(searches) - by_bounds
    values = {s.state: s.value for s in searched}
    assert all(values[s.state] == s.value for s in settled if s.state in values)
    for labelled in random.Random(2).sample(settled, 10):
        assert labelled.value == astar(task, start=labelled.state).cost
    plan_states = {s.state: s for s in searched if s.q_labels}
    for labelled in (s for s in settled if s.q_labels):
        other = plan_states[labelled.state]
        ours = sorted(zip(labelled.operators, labelled.q_labels, strict=True))
        assert ours == sorted(zip(other.operators, other.q_labels, strict=True))


def test_a_sampled_neighbourhood_keeps_the_plans_next_step_and_the_step_back(kitchen_goals):
    task = by_name(kitchen_goals, "boil-water").task
    labels = plan_neighbourhood(task, 0, random.Random(0), successors=1, limit_nodes=5_000)
    values = {s.state: s.value for s in labels}
    sim = simulator_of(task)
    listed = [s for s in labels if s.q_labels]
    assert listed and any(len(s.operators) < len(sim.applicable(s.state)) for s in listed)
    costs = task.operator_costs
    for labelled in listed:
        assert min(labelled.q_labels) == labelled.value  # the plan's next step is listed
        for op, after, q in zip(labelled.operators, labelled.successors, labelled.q_labels, strict=True):
            assert sim.successor(labelled.state, op) == after and values[after] + costs[op] == q
    path = [task.initial_state]
    for op in astar(task, Limits(nodes=5_000, seconds=None)).plan:
        path.append(sim.successor(path[-1], op))
    by_state = {s.state: s for s in listed}
    for i, state in enumerate(path[:-1]):
        after = {sim.successor(state, op) for op in sim.applicable(state)}
        assert path[i + 1] in by_state[state].successors
        if i and path[i - 1] in after:  # the step back, where there is one
            assert path[i - 1] in by_state[state].successors


def test_hindsight_goals_are_reachable_changes_of_the_asked_predicates(kitchen_goals):
    goals = hindsight_goals(kitchen_goals, 2, seed=0, walk_steps=12)
    again = hindsight_goals(kitchen_goals, 2, seed=0, walk_steps=12)
    assert [(g.name, goal_atoms(g.task)) for g in goals] == [(g.name, goal_atoms(g.task)) for g in again]
    other = hindsight_goals(kitchen_goals, 2, seed=1, walk_steps=12)
    assert [goal_atoms(g.task) for g in goals] != [goal_atoms(g.task) for g in other]
    rooms = {g.room: g.task for g in kitchen_goals}
    assert goals and {g.room for g in goals} <= set(rooms) and {g.objective for g in goals} == {"hindsight"}
    asked = {
        atom.strip("()").removeprefix("not (").split()[0]
        for g in kitchen_goals
        for atom in goal_atoms(g.task)
    }
    for goal in goals:
        task = goal.task
        assert task.initial_state == rooms[goal.room].initial_state
        holds, forbidden = task.goal[0]
        assert 1 <= (holds | forbidden).bit_count() <= 3
        assert not task.initial_state & holds and task.initial_state & forbidden == forbidden  # all changed
        assert {atom.strip("()").removeprefix("not (").split()[0] for atom in goal_atoms(task)} <= asked
        assert astar(task, Limits(nodes=50_000, seconds=None)).plan is not None  # a walk reached it
    with pytest.raises(UsageError, match="per_room >= 0"):
        hindsight_goals(kitchen_goals, -1, seed=0)


def test_a_substituted_goal_swaps_one_object_of_one_atom(kitchen_goals):
    goals = substituted_goals(kitchen_goals, seed=0)
    assert [goal_atoms(g.task) for g in goals] == [
        goal_atoms(g.task) for g in substituted_goals(kitchen_goals, 0)
    ]
    originals = {g.name: g for g in kitchen_goals}
    assert goals and {g.objective for g in goals} == {"substituted"}
    for goal in goals:
        original = originals[goal.name.removesuffix(" swapped")]
        before, after = set(goal_atoms(original.task)), set(goal_atoms(goal.task))
        (dropped,), (added,) = before - after, after - before
        assert dropped.startswith("(not ") == added.startswith("(not ")  # asked as the original asks
        old, new = (a.removeprefix("(not ").strip("()").split() for a in (dropped, added))
        assert old[0] == new[0] and len(old) == len(new)
        assert sum(x != y for x, y in zip(old[1:], new[1:], strict=True)) == 1
        (holds, forbidden), (was_held, was_forbidden) = goal.task.goal[0], original.task.goal[0]
        start = goal.task.initial_state
        assert not start & holds & ~was_held  # the new atom is still to be done
        assert start & forbidden & ~was_forbidden == forbidden & ~was_forbidden


def test_same_seed_same_weights_and_a_saved_agent_loads_back(kitchen_goals, tmp_path):
    goals = [by_name(kitchen_goals, "boil-water"), by_name(kitchen_goals, "clean-kitchen")]
    options = {**TINY_ROOM_AGENT, "random_states": False, "successors": 1}
    first = train_room_agent(goals, seed=3, out=tmp_path / "a", **options)
    second = train_room_agent(goals, seed=3, **options)
    for (name, a), (_, b) in zip(
        first.network.state_dict().items(), second.network.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), name
    loaded = RoomPolicy.load(tmp_path / "a")
    task = goals[0].task
    assert loaded.values(task, [task.initial_state]) == pytest.approx(
        first.values(task, [task.initial_state])
    )
    assert isinstance(loaded.graphs(task), RoomGraphs)
    report = check_goals(loaded, goals, optimal_limit_nodes=5_000)
    assert [row["goal"] for row in report["goals"]] == ["boil-water", "clean-kitchen"]
    assert all(row["optimal_length"] for row in report["goals"])


def test_a_label_seed_keeps_the_labels_and_the_weights_seed_draws_other_weights(kitchen_goals, tmp_path):
    """label_seed seeds the labels' draws (their cache keys) apart from the weights' seed: seeds 1
    and 2 on seed 0's labels read the same cached labels and train other weights."""
    goals = [by_name(kitchen_goals, "boil-water")]
    options = {**TINY_ROOM_AGENT, "random_states": False, "successors": 1, "label_cache": tmp_path / "labels"}
    zero = train_room_agent(goals, seed=0, **options)
    cached = sorted((tmp_path / "labels").iterdir())
    other = train_room_agent(goals, seed=1, label_seed=0, **options)
    assert sorted((tmp_path / "labels").iterdir()) == cached  # no labels of another seed drawn
    assert other.config["label_seed"] == 0 and other.config["seed"] == 1
    assert other.config["training"]["labelled_states"] == zero.config["training"]["labelled_states"]
    assert any(
        not torch.equal(a, b)
        for a, b in zip(zero.network.state_dict().values(), other.network.state_dict().values(), strict=True)
    )
    train_room_agent(goals, seed=1, **options)  # its own seed's labels: another cache file
    assert len(list((tmp_path / "labels").iterdir())) == len(cached) + 1


def test_decision_states_weighted_into_the_batches(kitchen_goals):
    goals = [by_name(kitchen_goals, "boil-water")]
    options = {**TINY_ROOM_AGENT, "random_states": False, "successors": 1, "seed": 3, "rank_weight": 1.0}
    uniform = train_room_agent(goals, **options)
    weighted = train_room_agent(goals, decision_weight=20, **options)
    training = weighted.config["training"]
    assert 0 < training["decision_states"] < training["labelled_states"]
    assert training["decision_weight"] == 20 and uniform.config["training"]["decision_weight"] == 1
    assert training["decision_states"] == uniform.config["training"]["decision_states"]
    assert any(  # other batches drawn, other weights
        not torch.equal(a, b)
        for a, b in zip(
            uniform.network.state_dict().values(), weighted.network.state_dict().values(), strict=True
        )
    )
    with pytest.raises(UsageError, match="decision_weight must be at least 1"):
        train_room_agent(goals, decision_weight=0, **options)


def test_a_plain_general_policy_folder_is_not_a_room_agent(kitchen_goals, tmp_path):
    from hybrid.general.policy import GeneralPolicy

    agent = train_room_agent([kitchen_goals[0]], random_states=False, successors=1, **TINY_ROOM_AGENT)
    GeneralPolicy(agent.network, agent.domain_text, {}).save(tmp_path / "plain")
    with pytest.raises(UsageError, match="not a room agent"):
        RoomPolicy.load(tmp_path / "plain")


def test_the_pipeline_keeps_the_planners_fallback_for_a_general_agent(kitchen_goals, tmp_path):
    from hybrid.pipeline import run_pipeline

    boil = [by_name(kitchen_goals, "boil-water")]
    train_room_agent(boil, random_states=False, successors=1, out=tmp_path / "agent", **TINY_ROOM_AGENT)
    result = run_pipeline("fill the kettle and boil the water", general=tmp_path / "agent")
    assert result.objective == "boil-water"
    assert result.agent["kind"] == "general" and result.agent["cached"]
    if result.source == "planner":  # three steps of training rarely reach the goal
        assert "general agent" in result.fallback
        assert len(result.plan) == result.optimal_length
    else:
        assert result.verdict["reaches_goal"]
    moved = run_pipeline(
        "fill the kettle and boil the water", general=tmp_path / "agent", room="boil-water-paper"
    )
    assert moved.problem == "boil-water-paper" and moved.plan


@pytest.mark.parametrize("options", FORWARDS)
def test_the_numpy_forward_equals_torchs(kitchen_goals, tmp_path, options):
    goals = [by_name(kitchen_goals, "boil-water"), by_name(kitchen_goals, "boil-water-paper-goal")]
    train_room_agent(
        goals, random_states=False, successors=1, out=tmp_path / "a", **options, **TINY_ROOM_AGENT
    )
    with_torch, with_numpy = RoomPolicy.load(tmp_path / "a"), RoomPolicy.load(tmp_path / "a", frozen=True)
    assert with_numpy.frozen is not None and with_torch.frozen is None
    assert with_torch.network.nullary_to_objects == options.get("nullary_to_objects", True)
    assert with_numpy.frozen.nullary_to_objects == with_torch.network.nullary_to_objects
    for goal in goals:
        task = goal.task
        states = simulator_of(task).random_walk(random.Random(0), 20)
        expected = with_torch.values(task, states)
        assert with_numpy.values(task, states) == pytest.approx(expected, abs=1e-5)
        assert with_numpy.values(task, states[:1]) == pytest.approx(expected[:1], abs=1e-5)
        assert with_numpy.choose(task, states[-1]) == with_torch.choose(task, states[-1])


def test_a_room_agent_remembers_its_values_and_choices(kitchen_goals):
    from hybrid.general.policy import GeneralPolicy

    goal = by_name(kitchen_goals, "boil-water")
    agent = train_room_agent([goal], random_states=False, successors=1, **TINY_ROOM_AGENT)
    task = goal.task
    first = agent.choose(task, task.initial_state)
    known, choices = agent._memory(task)
    assert choices == {task.initial_state: first} and known
    assert GeneralPolicy.choose(agent, task, task.initial_state) == first
    with torch.no_grad():  # another network: a remembered value is not computed again
        for parameter in agent.network.parameters():
            parameter.add_(1.0)
    assert agent.values(task, [task.initial_state])[0] == known[task.initial_state]


def test_neighbourhood_labels_are_kept_and_read_back(kitchen_goals, tmp_path):
    from hybrid.general.rooms import neighbourhood_labels

    goal = by_name(kitchen_goals, "boil-water")
    fresh = neighbourhood_labels(goal, 2, seed=0, successors=2, limit_nodes=5_000, cache=tmp_path)
    assert len(list(tmp_path.glob("*.json"))) == 1
    again = neighbourhood_labels(goal, 2, seed=0, successors=2, limit_nodes=5_000, cache=tmp_path)
    assert again == fresh and {s.problem for s in again} == {2}
    other = neighbourhood_labels(goal, 0, seed=1, successors=2, limit_nodes=5_000, cache=tmp_path)
    assert len(list(tmp_path.glob("*.json"))) == 2 and other  # another seed, another entry
    assert any(s.successors for s in fresh if s.q_labels), "complete states keep their successors"


def test_a_room_vocabulary_refuses_another_domain(kitchen_goals):
    vocabulary = RoomVocabulary.of(kitchen_goals[0].task)
    blocks = load_task(*project_paths("blocksworld", "sussman"))
    with pytest.raises(UsageError, match="not of the domain the policy was trained on"):
        vocabulary.check(blocks, "room")
    vocabulary.check(kitchen_goals[1].task, "room")  # the same domain passes
    assert len(vocabulary.relations) == len(vocabulary.plain().relations) + 2 * len(
        kitchen_goals[0].task.predicates
    )


def test_hybrid_check_on_a_room_agent(kitchen_goals, tmp_path, capsys):
    import json

    from hybrid.cli import main

    boil = [by_name(kitchen_goals, "boil-water")]
    train_room_agent(
        boil, random_states=False, successors=1, out=tmp_path / "agent", domain="kitchen", **TINY_ROOM_AGENT
    )
    code = main(["check", str(tmp_path / "agent"), "--check-sample", "2", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert data["domain"] == "kitchen" and data["start_states_per_goal"] == 2
    assert {row["goal"] for row in data["goals"]} == {g.name for g in kitchen_goals}
    assert set(data["objectives"]) == {g.objective for g in kitchen_goals}
    for row in data["goals"]:
        assert row["optimal_length"] is not None and row["policy_check"]["states"] == 2
    expected = 12 if data["coverage"] < 1 else 15 if any(
        r["policy_check"]["reaches_goal"] < 1 for r in data["goals"]
    ) else 0  # fmt: skip
    assert code == expected
    train_room_agent(boil, random_states=False, successors=1, out=tmp_path / "nameless", **TINY_ROOM_AGENT)
    assert main(["check", str(tmp_path / "nameless")]) == 2
    assert "names no domain" in capsys.readouterr().err


@pytest.mark.slow
def test_one_kitchen_agent_solves_the_objectives(kitchen_goals):
    """Trained once on every objective (about two minutes of CPU), the greedy policy reaches some
    objectives' goals from their initial states. Measured with seed 0 on a loaded machine: 5 of the
    6 in one run, 2 of the 6 in another (the random-walk labels are A*'s within a wall-clock limit,
    so the training sets differ with the load); both boil-water goals were solved in both."""
    agent = train_room_agent(kitchen_goals, seed=0, steps=1000, layers=6)
    report = check_goals(agent, kitchen_goals)
    solved = {row["goal"] for row in report["goals"] if row["solved"]}
    assert {"boil-water", "boil-water-paper-goal"} <= solved, report["goals"]


needs_veil = pytest.mark.skipif(
    not (VEIL / "data.xml").is_file(), reason=f"VEIL-500 not found at {VEIL} (../shared/data/veil500)"
)


@needs_veil
@pytest.mark.slow
def test_veil500_room_goals_follow_the_corpus_split(tmp_path):
    from hybrid.veil500.importer import import_corpus
    from hybrid.veil500.room_goals import environment_of, room_goals

    import_corpus(VEIL, tmp_path / "import")
    train, test = room_goals(tmp_path / "import", "train"), room_goals(tmp_path / "import", "test")
    assert train and test
    assert {environment_of(g.room) for g in train} <= set(range(1, 9))
    assert {environment_of(g.room) for g in test} == {9, 10}
    assert len({g.name for g in train + test}) == len(train) + len(test)
    assert len(train) + len(test) == len(room_goals(tmp_path / "import", "all"))


@pytest.mark.parametrize("options", FORWARDS)
def test_a_greedy_steps_values_near_its_state_equal_the_whole_batchs(kitchen_goals, tmp_path, options):
    """values_near computes again only what a step can change: the same values as values()."""
    from hybrid.model.task import set_bits

    goals = [by_name(kitchen_goals, "boil-water"), by_name(kitchen_goals, "clean-kitchen")]
    train_room_agent(
        goals, random_states=False, successors=1, out=tmp_path / "a", **options, **TINY_ROOM_AGENT
    )
    network = RoomPolicy.load(tmp_path / "a", frozen=True).frozen
    checked = 0
    for goal in goals:
        task, sim = goal.task, simulator_of(goal.task)
        graphs = RoomGraphs(task, network.vocabulary)
        for state in sim.random_walk(random.Random(1), 12):
            successors = [sim.successor(state, op) for op in set_bits(sim.applicable_mask(state))]
            whole = network.values([(graphs, s) for s in successors])
            near = network.values_near(graphs, state, successors)
            assert near == pytest.approx(whole, abs=1e-5)
            assert network.values_near(graphs, state, successors, 3) == pytest.approx(
                network.values([(graphs, s) for s in successors], 3), abs=1e-5
            )
            checked += len(successors)
    assert checked > 100


def test_values_near_takes_its_parents_embeddings_from_the_step_before(kitchen_goals, tmp_path):
    """A walk's next state is one of the step's successors: values_near reads its embeddings as
    the call before kept them (keep_traces) and gives the values a network without them gives."""
    from hybrid.general.frozen import FrozenNetwork
    from hybrid.model.task import set_bits

    goals = [by_name(kitchen_goals, "clean-kitchen")]
    train_room_agent(goals, random_states=False, successors=1, out=tmp_path / "a", **TINY_ROOM_AGENT)
    kept = RoomPolicy.load(tmp_path / "a", frozen=True).frozen
    fresh = RoomPolicy.load(tmp_path / "a", frozen=True).frozen
    fresh.keep_traces = False
    assert isinstance(kept, FrozenNetwork) and kept.keep_traces
    task, sim = goals[0].task, simulator_of(goals[0].task)
    graphs, reused = RoomGraphs(task, kept.vocabulary), 0
    for state in sim.random_walk(random.Random(2), 15):
        successors = [sim.successor(state, op) for op in set_bits(sim.applicable_mask(state))]
        reused += kept._kept_trace(graphs, state, kept.layers) is not None
        assert kept.values_near(graphs, state, successors) == pytest.approx(
            fresh.values_near(graphs, state, successors), abs=1e-5
        )
        assert fresh._kept_trace(graphs, state, fresh.layers) is None
    assert reused >= 10


def test_the_greedy_plan_is_the_same_by_either_forward_and_any_blas_threads(kitchen_goals, tmp_path):
    """The greedy step by values_near on one BLAS thread takes the same operators as every successor
    computed whole on BLAS's own threads (the code before), ties within the margin included."""
    goals = [g for g in kitchen_goals if g.name in ("boil-water", "clean-kitchen", "make-breakfast")]
    train_room_agent(goals, random_states=False, successors=1, out=tmp_path / "a", **TINY_ROOM_AGENT)
    for goal in goals:
        plans = []
        for incremental, threads in ((True, 1), (False, None), (False, 1)):
            policy = RoomPolicy.load(tmp_path / "a", frozen=True)
            policy.incremental, policy.frozen.blas_threads = incremental, threads
            rollout = policy.rollout(goal.task, cap=40)
            plans.append((rollout.plan, rollout.stopped))
        assert plans[0] == plans[1] == plans[2], goal.name


def test_scores_within_the_tie_margin_go_to_the_first_operator():
    import numpy as np

    from hybrid.general.policy import greedy_choice

    costs, values = np.ones(3), np.array([2.0 + 3e-7, 2.0, 5.0])
    no_goal = np.zeros(3, dtype=bool)
    assert greedy_choice(costs, no_goal, values, 1.0) == 1  # exact: the least, however little less
    assert greedy_choice(costs, no_goal, values, 1.0, tie=1e-4) == 0  # within the margin: the first
    assert greedy_choice(costs, no_goal, np.array([2.0 + 1e-3, 2.0, 5.0]), 1.0, tie=1e-4) == 1


def test_covering_goals_ask_one_kind_of_atom_the_goals_never_ask(kitchen_goals):
    from hybrid.general.rooms import atom_class, covering_goals, object_profiles, shared_objects
    from hybrid.model.task import set_bits

    goals = covering_goals(kitchen_goals, seed=0)
    named = shared_objects(kitchen_goals)  # what every room has, by name in the atoms' kinds
    assert named == frozenset.intersection(*(frozenset(n for n, _ in g.task.objects) for g in kitchen_goals))
    assert goals and {g.objective for g in goals} == {"covering"}
    assert [goal_atoms(g.task) for g in goals] == [
        goal_atoms(g.task) for g in covering_goals(kitchen_goals, 0)
    ]
    assert covering_goals(kitchen_goals, 0, per_class=0) == []
    asked = set()
    for goal in kitchen_goals:
        holds, forbidden = goal.task.goal[0]
        profiles = object_profiles(goal.task)
        asked |= {atom_class(goal.task, a, True, profiles, named) for a in set_bits(holds)}
        asked |= {atom_class(goal.task, a, False, profiles, named) for a in set_bits(forbidden)}
    originals = {g.name: g for g in kitchen_goals}
    kinds = set()
    for goal in goals:
        original = originals[goal.name.split(" covering #")[0]]
        (holds, forbidden), (was_held, was_forbidden) = goal.task.goal[0], original.task.goal[0]
        assert holds & was_held == was_held and forbidden & was_forbidden == was_forbidden
        (added,) = set_bits((holds & ~was_held) | (forbidden & ~was_forbidden))
        true = bool(holds >> added & 1)
        assert bool(goal.task.initial_state >> added & 1) != true  # still to be done
        kind = atom_class(goal.task, added, true, object_profiles(goal.task), named)
        assert kind not in asked and kind not in kinds  # a kind no goal asks, each once
        kinds.add(kind)


def test_an_atoms_kind_names_the_objects_every_room_has(kitchen_goals):
    """Two atoms whose arguments look alike differ in kind where an argument is named."""
    from hybrid.general.rooms import atom_class, object_profiles

    task = by_name(kitchen_goals, "boil-water").task
    profiles = object_profiles(task)
    by_profile = {}
    for atom in range(len(task.atoms)):
        plain = atom_class(task, atom, True, profiles)
        by_profile.setdefault(plain, []).append(atom)
    atoms = next(a for a in by_profile.values() if len({task.atoms[x].args for x in a}) > 1)
    first, second = atoms[0], next(x for x in atoms if task.atoms[x].args != task.atoms[atoms[0]].args)
    names = frozenset(task.atoms[first].args) | frozenset(task.atoms[second].args)
    assert atom_class(task, first, True, profiles) == atom_class(task, second, True, profiles)
    assert atom_class(task, first, True, profiles, names) != atom_class(task, second, True, profiles, names)


def test_a_bounded_labelling_stops_searching_and_has_a_key_of_its_own(kitchen_goals, tmp_path):
    from dataclasses import replace

    from hybrid.general.rooms import neighbourhood_key, plan_neighbourhood

    goal = by_name(kitchen_goals, "clean-kitchen")
    assert replace(goal, label_searches=None) == goal
    keys = {neighbourhood_key(replace(goal, label_searches=n), 0, None, 5_000) for n in (None, 1, 2)}
    assert len(keys) == 3
    whole = plan_neighbourhood(goal.task, 0, random.Random(0), None, 5_000)
    bounded = plan_neighbourhood(goal.task, 0, random.Random(0), None, 5_000, searches=1)
    assert 0 < len(bounded) < len(whole)  # the plan from the initial state, fewer successors labelled
    assert plan_neighbourhood(goal.task, 0, random.Random(0), None, 5_000, searches=0) == []


def test_the_relaxed_plans_objects_are_facts_of_every_state(kitchen_goals, tmp_path):
    from hybrid.general.rooms import RELAXED_PLAN, relaxed_plan_objects

    goal = by_name(kitchen_goals, "boil-water")
    task = goal.task
    marked = relaxed_plan_objects(task)
    names = [name for name, _ in task.objects]
    assert "kettle" in {names[o] for o in marked}  # the goal asks the kettle full and hot
    plain, marking = RoomVocabulary.of(task), RoomVocabulary.of(task, relaxed_plan=True)
    assert not plain.relaxed_plan and marking.relaxed_plan and marking.plain() == plain.plain()
    relation = marking.relation_index[RELAXED_PLAN]
    for state in simulator_of(task).random_walk(random.Random(2), 5):
        relations, args = RoomGraphs(task, marking).facts(state)
        assert sorted(args[relations == relation, 0]) == marked
        assert len(relations) == len(RoomGraphs(task, plain).facts(state)[0]) + len(marked)
    train_room_agent([goal], random_states=False, successors=1, out=tmp_path / "a", relaxed_plan=True,
                     **TINY_ROOM_AGENT)  # fmt: skip
    with_torch, with_numpy = RoomPolicy.load(tmp_path / "a"), RoomPolicy.load(tmp_path / "a", frozen=True)
    assert with_numpy.vocabulary.relaxed_plan and with_torch.vocabulary.relaxed_plan
    states = simulator_of(task).random_walk(random.Random(0), 10)
    assert with_numpy.values(task, states) == pytest.approx(with_torch.values(task, states), abs=1e-5)


def test_covering_goals_do_not_depend_on_the_string_hash():
    """The same seed draws the same goals in every process (PYTHONHASHSEED differs between them)."""
    import os
    import subprocess
    import sys

    from tests.conftest import ROOT

    child = (
        "from hybrid.general.rooms import covering_goals, goal_atoms, objective_goals\n"
        "print([(g.name, goal_atoms(g.task)) for g in covering_goals(objective_goals('kitchen'), 0)])"
    )
    outputs = {
        subprocess.run(
            [sys.executable, "-c", child],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "PYTHONHASHSEED": seed},
        ).stdout
        for seed in ("1", "2", "3")
    }
    assert len(outputs) == 1 and "covering #1" in outputs.pop()
