"""The relational network's fast path (hybrid.general.network): the stacked relation MLPs give the
embeddings of the plain per-relation computation, on batches mixing problems of different sizes,
with types and nullary facts; a state_dict of the per-relation layout loads into the stacked one."""

from __future__ import annotations

import random

import pytest
import torch

from hybrid.errors import UsageError
from hybrid.general.graphs import ProblemGraphs, Vocabulary, batch_graphs
from hybrid.general.network import RelationalNetwork, initialise
from hybrid.model import load_task
from hybrid.sim import simulator_of
from hybrid.testing.generators import blocksworld_domain, blocksworld_problem, gripper_domain, gripper_problem


def _tasks(tmp_path, domain_text, problems):
    (tmp_path / "domain.pddl").write_text(domain_text)
    tasks = []
    for i, text in enumerate(problems):
        (tmp_path / f"p{i}.pddl").write_text(text)
        tasks.append(load_task(tmp_path / "domain.pddl", tmp_path / f"p{i}.pddl"))
    return tasks


def _states(task, count: int, seed: int) -> list[int]:
    sim, rng = simulator_of(task), random.Random(seed)
    return [sim.random_walk(rng, rng.randrange(12))[-1] for _ in range(count)]


@pytest.mark.parametrize("domain", ["blocksworld", "gripper"])
def test_the_fast_path_computes_the_reference_embeddings(tmp_path, domain):
    if domain == "blocksworld":
        tasks = _tasks(tmp_path, blocksworld_domain(), [blocksworld_problem(n, seed=n) for n in (3, 7)])
    else:
        tasks = _tasks(tmp_path, gripper_domain(), [gripper_problem(n) for n in (2, 5)])
    vocabulary = Vocabulary.of(tasks[0])
    network = RelationalNetwork(vocabulary, width=16, layers=5)
    initialise(network, torch.Generator().manual_seed(3))
    items = [(ProblemGraphs(task, vocabulary), s) for task in tasks for s in _states(task, 4, seed=1)]
    batch = batch_graphs(items)
    fast_h, fast_summary = network.embed(batch)
    reference_h, reference_summary = network.embed_reference(batch)
    assert torch.allclose(fast_h, reference_h, atol=1e-5)
    assert torch.allclose(fast_summary, reference_summary, atol=1e-4)
    # and the gradients agree, so training takes the fast path to the same weights
    fast_grads = torch.autograd.grad(
        network.value(fast_summary).sum(), list(network.parameters()), allow_unused=True
    )
    reference = network.value(network.embed_reference(batch)[1]).sum()
    reference_grads = torch.autograd.grad(reference, list(network.parameters()), allow_unused=True)
    for fast, slow in zip(fast_grads, reference_grads, strict=True):
        assert (fast is None) == (slow is None)
        if fast is not None:
            assert torch.allclose(fast, slow, atol=1e-4)


def test_a_per_relation_state_dict_loads_into_the_stacked_network(tmp_path):
    """Run folders written before the stacking (``messages.R.0.weight`` per relation) still load."""
    (task,) = _tasks(tmp_path, blocksworld_domain(), [blocksworld_problem(4, seed=0)])
    vocabulary = Vocabulary.of(task)
    network = RelationalNetwork(vocabulary, width=8, layers=3)
    initialise(network, torch.Generator().manual_seed(0))
    old = {k: v for k, v in network.state_dict().items() if not k.startswith("messages.")}
    for r, (arity, row) in network.relation_row.items():
        layers = network.messages[str(arity)].layers_of(row)
        old[f"messages.{r}.0.bias"], old[f"messages.{r}.0.weight"] = layers[0], layers[1].t()
        old[f"messages.{r}.2.bias"], old[f"messages.{r}.2.weight"] = layers[2], layers[3].t()
    again = RelationalNetwork(vocabulary, width=8, layers=3)
    again.load_state_dict(again.upgrade_state_dict(old))
    batch = batch_graphs([(ProblemGraphs(task, vocabulary), s) for s in _states(task, 3, seed=0)])
    with torch.inference_mode():
        assert torch.equal(network(batch), again(batch))


def test_the_additive_readout_is_saved_and_loaded(tmp_path):
    """readout "additive" (V linear in the summed embeddings) goes into the run folder and back."""
    from hybrid.general import GeneralPolicy, train_general

    (tmp_path / "domain.pddl").write_text(blocksworld_domain())
    (tmp_path / "p.pddl").write_text(blocksworld_problem(3, seed=0))
    run = tmp_path / "run"
    policy = train_general(
        tmp_path / "domain.pddl",
        [tmp_path / "p.pddl"],
        steps=3,
        layers=2,
        width=8,
        readout="additive",
        out=run,
    )
    assert isinstance(policy.network.value_head, torch.nn.Linear)
    again = GeneralPolicy.load(run)
    assert again.network.readout_kind == "additive"
    task = load_task(tmp_path / "domain.pddl", tmp_path / "p.pddl")
    assert again.values(task, [task.initial_state]) == pytest.approx(
        policy.values(task, [task.initial_state])
    )
    with pytest.raises(UsageError, match="unknown readout"):
        train_general(tmp_path / "domain.pddl", [tmp_path / "p.pddl"], steps=1, readout="mean")


def test_the_edge_loss_is_seeded_and_changes_training(tmp_path):
    """edge_weight > 0 draws each state's successor from the run's seeded generator: the same seed
    gives the same weights, and the term changes them."""
    from hybrid.general import train_general

    (tmp_path / "domain.pddl").write_text(blocksworld_domain())
    (tmp_path / "p.pddl").write_text(blocksworld_problem(3, seed=1))

    def weights(edge_weight: float) -> dict:
        policy = train_general(
            tmp_path / "domain.pddl",
            [tmp_path / "p.pddl"],
            steps=4,
            layers=2,
            width=8,
            edge_weight=edge_weight,
        )
        return policy.network.state_dict()

    first, again, without = weights(2.0), weights(2.0), weights(0.0)
    assert all(torch.equal(first[k], again[k]) for k in first)
    assert not all(torch.equal(first[k], without[k]) for k in first)
    with pytest.raises(UsageError, match="edge_weight must not be negative"):
        train_general(tmp_path / "domain.pddl", [tmp_path / "p.pddl"], steps=1, edge_weight=-1.0)


def test_rounds_other_than_layers_run_both_paths_alike(tmp_path):
    """embed(batch, rounds) runs that many rounds, on the fast path as on the reference one."""
    tasks = _tasks(tmp_path, blocksworld_domain(), [blocksworld_problem(n, seed=n) for n in (3, 6)])
    vocabulary = Vocabulary.of(tasks[0])
    network = RelationalNetwork(vocabulary, width=8, layers=3)
    initialise(network, torch.Generator().manual_seed(1))
    batch = batch_graphs([(ProblemGraphs(t, vocabulary), s) for t in tasks for s in _states(t, 3, seed=2)])
    with torch.inference_mode():
        seven, _ = network.embed(batch, rounds=7)
        assert torch.allclose(seven, network.embed_reference(batch, rounds=7)[0], atol=1e-5)
        assert not torch.allclose(seven, network.embed(batch)[0])
        network.layers = 7
        assert torch.equal(seven, network.embed(batch)[0])


@pytest.mark.parametrize(
    "option",
    [{"train_rounds": "random"}, {"rank_weight": 1.0}, {"loss": "l1"}],
    ids=["random-rounds", "ranking", "l1"],
)
def test_each_loss_option_is_seeded_and_changes_training(tmp_path, option):
    """Random rounds per step, the ranking hinge (its successors drawn from the run's generator) and
    the L1 error: the same seed gives the same weights, and each option changes them."""
    from hybrid.general import train_general

    (tmp_path / "domain.pddl").write_text(blocksworld_domain())
    (tmp_path / "p.pddl").write_text(blocksworld_problem(3, seed=1))

    def weights(**options) -> dict:
        policy = train_general(
            tmp_path / "domain.pddl", [tmp_path / "p.pddl"], steps=4, layers=2, width=8, **options
        )
        return policy.network.state_dict()

    first, again, without = weights(**option), weights(**option), weights()
    assert all(torch.equal(first[k], again[k]) for k in first)
    assert not all(torch.equal(first[k], without[k]) for k in first)


def test_the_rounds_rule_is_saved_and_scales_with_the_objects(tmp_path):
    """test_rounds "objects" is kept in the run folder; on a problem with more objects than the
    training's rounds, the policy's values are the network's at one round per object."""
    from hybrid.general import GeneralPolicy, train_general
    from hybrid.general.policy import rounds_for

    (tmp_path / "domain.pddl").write_text(blocksworld_domain())
    (tmp_path / "p.pddl").write_text(blocksworld_problem(3, seed=0))
    (tmp_path / "big.pddl").write_text(blocksworld_problem(9, seed=0))
    run = tmp_path / "run"
    train_general(
        tmp_path / "domain.pddl", [tmp_path / "p.pddl"], steps=2, layers=2, width=8,
        test_rounds="objects", out=run,
    )  # fmt: skip
    policy = GeneralPolicy.load(run)
    assert policy.rounds == "objects"
    big = load_task(tmp_path / "domain.pddl", tmp_path / "big.pddl")
    assert rounds_for(policy.rounds, 2, big) == 9 and rounds_for("fixed", 2, big) == 2
    batch = batch_graphs([(ProblemGraphs(big, policy.vocabulary), big.initial_state)])
    with torch.inference_mode():
        expected = policy.network(batch, rounds=9).numpy()
    assert policy.values(big, [big.initial_state]) == pytest.approx(expected)
    with pytest.raises(UsageError, match="unknown test_rounds"):
        train_general(tmp_path / "domain.pddl", [tmp_path / "p.pddl"], steps=1, test_rounds="many")


def test_nullary_facts_can_reach_the_readout_only(tmp_path):
    """nullary_to_objects False: the object embeddings do not read the nullary facts (handempty), both
    paths alike, and the option goes into the run folder and back."""
    from hybrid.general import GeneralPolicy, train_general

    (task,) = _tasks(tmp_path, blocksworld_domain(), [blocksworld_problem(4, seed=2)])
    vocabulary = Vocabulary.of(task)
    batch = batch_graphs([(ProblemGraphs(task, vocabulary), s) for s in _states(task, 4, seed=3)])
    for to_objects in (True, False):
        network = RelationalNetwork(vocabulary, width=8, layers=3, nullary_to_objects=to_objects)
        initialise(network, torch.Generator().manual_seed(0))
        with torch.inference_mode():
            h, _ = network.embed(batch)
            assert torch.allclose(h, network.embed_reference(batch)[0], atol=1e-5)
            without = batch_graphs([(ProblemGraphs(task, vocabulary), s) for s in _states(task, 4, seed=3)])
            without.nullary_relation = without.nullary_relation[:0]
            without.nullary_graph = without.nullary_graph[:0]
            assert torch.allclose(network.embed(without)[0], h) is not to_objects
    run = tmp_path / "run"
    train_general(
        tmp_path / "domain.pddl", [tmp_path / "p0.pddl"], steps=2, layers=2, width=8,
        nullary_to_objects=False, out=run,
    )  # fmt: skip
    assert GeneralPolicy.load(run).network.nullary_to_objects is False


@pytest.mark.parametrize(
    "walk, target, keep",
    [("unvisited", "frozen", "all"), ("greedy", "self", "all"), ("unvisited", "self", "solved")],
)
def test_the_bellman_term_reads_unlabelled_states_seeded(tmp_path, walk, target, keep):
    """bellman_weight with unlabelled problems: the same seed gives the same weights, the term changes
    them, the run reports the unlabelled states the greedy policy visited (none a goal state), and a
    weight without problems (or problems with a weight of 0) is refused; problems without a weight
    train with weight 1."""
    from hybrid.general import train_general

    domain = tmp_path / "domain.pddl"
    domain.write_text(blocksworld_domain())
    (tmp_path / "p.pddl").write_text(blocksworld_problem(3, seed=1))
    size, seed = (7, 2) if keep == "all" else (2, 1)  # this seed's walk reaches the goal
    (tmp_path / "big.pddl").write_text(blocksworld_problem(size, seed=seed))

    def train(**options):
        return train_general(domain, [tmp_path / "p.pddl"], steps=4, layers=2, width=8, **options)

    bellman = {"unlabelled": [tmp_path / "big.pddl"], "bellman_weight": 1.0, "bellman_refresh": 2}
    bellman |= {"bellman_walk": walk, "bellman_target": target, "bellman_keep": keep}
    first, again, without = train(**bellman), train(**bellman), train()
    weights = first.network.state_dict()
    assert all(torch.equal(weights[k], again.network.state_dict()[k]) for k in weights)
    assert not all(torch.equal(weights[k], without.network.state_dict()[k]) for k in weights)
    training = first.config["training"]
    assert training["unlabelled"] == [str(tmp_path / "big.pddl")] and training["unlabelled_states"] >= 1
    with pytest.raises(UsageError, match="needs both bellman_weight > 0 and unlabelled problems"):
        train(bellman_weight=1.0)
    with pytest.raises(UsageError, match="needs both"):
        train(unlabelled=[tmp_path / "big.pddl"], bellman_weight=0.0)
    implied = train(**{k: v for k, v in bellman.items() if k != "bellman_weight"}).network.state_dict()
    assert all(torch.equal(weights[k], implied[k]) for k in weights)
    with pytest.raises(UsageError, match="unknown bellman_walk 'random'"):
        train(**{**bellman, "bellman_walk": "random"})


def test_the_bellman_target_is_the_least_cost_plus_successor_value(tmp_path):
    """BellmanStates.loss fits V(s) to min over s's operators of cost + V(successor) (0 at a goal
    successor), the values the greedy policy compares, the successors' from the target network
    frozen at the refresh."""
    import numpy as np

    from hybrid.general.policy import GeneralPolicy
    from hybrid.general.train import BellmanStates, GeneralOptions
    from hybrid.model.task import set_bits

    (tmp_path / "domain.pddl").write_text(blocksworld_domain())
    (tmp_path / "p.pddl").write_text(blocksworld_problem(5, seed=3))
    task = load_task(tmp_path / "domain.pddl", tmp_path / "p.pddl")
    vocabulary = Vocabulary.of(task)
    network = RelationalNetwork(vocabulary, width=8, layers=3)
    initialise(network, torch.Generator().manual_seed(4))
    states = BellmanStates([ProblemGraphs(task, vocabulary)])
    states.refresh(network, GeneralOptions(bellman_target="frozen", bellman_keep="all"))
    assert states.states and all(not task.goal_reached(s) for _, s in states.states)
    frozen = states.target.state_dict()  # the target: a copy of the network at the refresh, no gradient
    assert states.target is not network and not any(p.requires_grad for p in states.target.parameters())
    assert all(torch.equal(frozen[k], v) for k, v in network.state_dict().items())
    greedy = BellmanStates([ProblemGraphs(task, vocabulary)])  # the rollout: it ends at its first cycle
    greedy.refresh(network, GeneralOptions(bellman_walk="greedy", bellman_keep="all"))
    assert len(set(states.states)) == len(states.states) > len(greedy.states)
    state = states.states[0][1]
    states.states = [(0, state)]
    policy = GeneralPolicy(network, "")
    sim = simulator_of(task)
    successors = [sim.successor(state, op) for op in set_bits(sim.applicable_mask(state))]
    values = np.where([task.goal_reached(s) for s in successors], 0.0, policy.values(task, successors))
    target = float(np.min(1.0 + values))
    predicted = float(policy.values(task, [state])[0])
    loss = states.loss(network, 1, np.random.default_rng(0), None, "l1")
    assert loss.item() == pytest.approx(abs(predicted - target), abs=1e-5)


def test_a_bellman_target_is_never_below_zero(tmp_path):
    """A network whose values lie far below zero (as a diverging run's did) gets targets of 0, not
    cost + V(successor): no cost to go is negative, so the term pulls V back up to 0."""
    import numpy as np

    from hybrid.general.policy import GeneralPolicy
    from hybrid.general.train import BellmanStates, GeneralOptions

    (tmp_path / "domain.pddl").write_text(blocksworld_domain())
    (tmp_path / "p.pddl").write_text(blocksworld_problem(5, seed=3))
    task = load_task(tmp_path / "domain.pddl", tmp_path / "p.pddl")
    vocabulary = Vocabulary.of(task)
    network = RelationalNetwork(vocabulary, width=8, layers=3, readout="mlp")
    initialise(network, torch.Generator().manual_seed(4))
    with torch.no_grad():
        network.value_head[-1].bias -= 1000.0
    states = BellmanStates([ProblemGraphs(task, vocabulary)])
    states.refresh(network, GeneralOptions(bellman_keep="all"))
    assert states.states
    states.states, states.bounds = states.states[:1], [float("inf")]
    predicted = float(GeneralPolicy(network, "").values(task, [states.states[0][1]])[0])
    assert predicted < -900
    loss = states.loss(network, 1, np.random.default_rng(0), None, "l1")
    assert loss.item() == pytest.approx(abs(predicted), rel=1e-6)


def test_a_fit_whose_loss_grows_a_hundredfold_is_called_diverged():
    from hybrid.general.train import diverged

    assert not diverged([]) and not diverged([50.0] * 60 + [0.5] * 50)
    assert diverged([50.0] * 60 + [1e22] * 50) and diverged([2.0] * 60 + [float("nan")] * 50)
    assert not diverged([0.001] * 60 + [90.0] * 50)  # against a first loss of at least 1
    assert diverged([0.001] * 60 + [101.0] * 50)


def test_a_solved_walk_caps_each_target_by_its_own_cost_to_the_goal(tmp_path):
    """bellman_keep "solved": only the states of walks that reached the goal, each with the walk's
    cost from it to the goal (falling by one a step in blocksworld), and the target is capped there."""
    import numpy as np

    from hybrid.general.train import BellmanStates, GeneralOptions

    (tmp_path / "domain.pddl").write_text(blocksworld_domain())
    (tmp_path / "p.pddl").write_text(blocksworld_problem(3, seed=2))
    task = load_task(tmp_path / "domain.pddl", tmp_path / "p.pddl")
    vocabulary = Vocabulary.of(task)
    network = RelationalNetwork(vocabulary, width=8, layers=3)
    initialise(network, torch.Generator().manual_seed(4))
    states = BellmanStates([ProblemGraphs(task, vocabulary)])
    states.refresh(network, GeneralOptions())
    assert states.states, "the walk of this seed reaches the goal"
    assert states.bounds == [float(b) for b in range(len(states.states), 0, -1)]
    states.states, states.bounds = states.states[:1], [0.5]  # a cap below every successor's target
    predicted = states._policy.values(task, [states.states[0][1]])[0]
    loss = states.loss(network, 1, np.random.default_rng(0), None, "l1")
    assert loss.item() == pytest.approx(abs(predicted - 0.5), abs=1e-5)
