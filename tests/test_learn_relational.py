"""The relational network as a plug-in of the one learner (``--net relational``, hybrid.learn.relational):
its graphs equal hybrid.general's, its output maps to the environment's factored actions, it learns a
small blocks problem to the optimal policy with the DQN, the same seed gives the same numbers, and
the same weights run through hybrid.general's greedy policy on a problem with more objects."""

from __future__ import annotations

import dataclasses
import json
import random

import numpy as np
import pytest
import torch

from hybrid.cli import main
from hybrid.errors import UsageError
from hybrid.general.graphs import ProblemGraphs, Vocabulary, batch_graphs
from hybrid.learn.config import TrainConfig
from hybrid.learn.dqn import environment_for, train
from hybrid.learn.nets import build_network, stackable
from hybrid.learn.relational import OperatorHeads, StateGraphs, general_policy
from hybrid.learn.runs import MemoryLog
from hybrid.model import load_task
from hybrid.model.encode import ActionGroups, state_to_vector
from hybrid.sim import simulator_of
from tests.conftest import DOMAINS

# hybrid's preset with the relational network (every output is a ground operator: a mask is needed)
RELATIONAL = {"net": "relational", "mask": "applicable"}


def _task(domain: str, problem: str):
    return load_task(DOMAINS / domain / "domain.pddl", DOMAINS / domain / "problems" / f"{problem}.pddl")


def _same(a, b) -> bool:
    if isinstance(a, torch.Tensor):
        return torch.equal(a, b)
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


@pytest.mark.parametrize(
    ("domain", "problem"),
    [("blocksworld", "invert-4"), ("kitchen", "make-ramen-paper"), ("gripper", "balls-4")],
)
def test_state_graphs_of_bit_rows_are_batch_graphs(domain, problem):
    """A batch of atom bit rows gives, field by field, the GraphBatch hybrid.general builds from the
    same states one by one (kitchen: static facts and nullary goal facts; gripper: types)."""
    task = _task(domain, problem)
    vocabulary = Vocabulary.of(task)
    walker, sim = random.Random(1), simulator_of(task)
    states = [sim.random_walk(walker, walker.randint(0, 15))[-1] for _ in range(30)]
    expected = batch_graphs([(ProblemGraphs(task, vocabulary), s) for s in states])
    bits = np.stack([state_to_vector(s, len(task.atoms)) for s in states])
    built = StateGraphs(task, vocabulary).batch(bits)
    for field in dataclasses.fields(expected):
        assert _same(getattr(built, field.name), getattr(expected, field.name)), field.name


@pytest.mark.parametrize("values", ["grounded", "typed"])
def test_operator_heads_read_each_factored_action_as_its_operator(values):
    task = _task("kitchen", "make-ramen-paper")
    groups = ActionGroups.of(task, values)
    heads = OperatorHeads(groups)
    actions = np.stack([groups.encode(op) for op in range(len(task.operators))])
    used = groups.operator_codes >= 0
    out, out_used = heads.outputs(torch.from_numpy(actions), torch.from_numpy(used))
    assert out[:, 0].tolist() == list(range(len(task.operators))) and bool(out_used.all())
    assert heads.sizes == (len(task.operators),)
    nothing = actions[:1].copy()
    nothing[0, 1:] = [max(0, s - 1) for s in groups.sizes[1:]]  # a combination no operator has
    if groups.decode(nothing[0]) is None:
        with pytest.raises(ValueError, match="names no ground operator"):
            heads.operators(nothing, np.ones_like(nothing, dtype=bool))


def test_the_relational_network_is_a_plug_in_the_engine_trains_unstacked():
    task = _task("blocksworld", "tower-3")
    config = TrainConfig(**RELATIONAL)
    env = environment_for(task, config)
    network = build_network(task, env.groups, config, torch.Generator().manual_seed(0))
    q = network(torch.zeros((3, network.encoder.size)))
    assert q.shape == (3, len(task.operators)) and not stackable("relational")
    chooser = network.chooser(env.groups, "applicable")
    mask = np.zeros(len(task.operators), dtype=bool)
    mask[[2, 5]] = True
    values = np.arange(len(task.operators), dtype=np.float32)
    assert env.groups.decode(chooser.greedy(values, chooser.allowed(mask))) == 5
    rng = np.random.default_rng(0)
    assert {env.groups.decode(chooser.random(rng, chooser.allowed(mask))) for _ in range(20)} == {2, 5}


def test_no_mask_is_a_choice_among_all_ground_operators():
    task = _task("blocksworld", "tower-3")
    records = []
    for mask in ("none", "grounded"):
        log = MemoryLog()
        train(
            task,
            TrainConfig(**{**RELATIONAL, "mask": mask}, iterations=30, stop="none", test_every=1),
            log=log,
        )
        records.append(log.records)
    assert records[0] == records[1] and records[0]


def test_options_that_do_not_apply_to_it_are_refused():
    task = _task("blocksworld", "tower-3")
    with pytest.raises(UsageError, match="observation tensor"):
        train(task, TrainConfig(net="relational", mask="grounded", observation="tensor", iterations=10))
    with pytest.raises(UsageError, match="heads per-schema"):
        train(task, TrainConfig(net="relational", mask="grounded", heads="per-schema", iterations=10))


@pytest.mark.parametrize(
    "options",
    [
        {"memory": "per", "source": "target", "target_update": 20, "double": True, "estimate": "global"},
        {"reward": "otr", "estimate": "mean", "mask": "grounded", "groups": "typed"},
        {"demonstrations": 3, "demo_batch": 4, "margin": 1.0, "starts": "random"},
    ],
    ids=["per-target-double-global", "otr-mean-grounded-typed", "dqfd"],
)
def test_every_option_of_the_learner_trains_it_and_the_same_seed_gives_the_same_numbers(options):
    task = _task("blocksworld", "tower-3")
    config = TrainConfig(**{**RELATIONAL, **options}, iterations=40, stop="none", test_every=1)
    runs = []
    for _ in range(2):
        log = MemoryLog()
        runs.append((train(task, config, log=log), log.records))
    (first, first_log), (second, second_log) = runs
    assert first.iterations == 40 and first_log == second_log and first_log
    for a, b in zip(first.agent.network.parameters(), second.agent.network.parameters(), strict=True):
        assert torch.equal(a, b)


@pytest.fixture(scope="module")
def trained_tower(tmp_path_factory):
    """`hybrid train blocksworld tower-3 --net relational` (the hybrid preset, whose mask is
    applicable; seed 0): about 5 s of CPU."""
    folder = tmp_path_factory.mktemp("relational") / "tower-3"
    code = main(
        [
            *("train", "blocksworld", "tower-3", "--net", "relational"),
            *("--out", str(folder), "--json"),
        ]
    )
    return code, folder


def test_it_learns_tower_3_to_the_optimal_policy(trained_tower, capsys):
    code, folder = trained_tower
    capsys.readouterr()
    assert code == 0
    result = json.loads((folder / "result.json").read_text())
    assert result["stopped"] == "optimal-policy" and result["optimal"]
    assert main(["check", str(folder), "--json"]) == 0  # the policy check passes: exit 0
    checked = json.loads(capsys.readouterr().out)
    assert checked["verdict"]["optimal"] and checked["policy_check"]["optimal"] == 1.0
    assert len(checked["plan"]) == 4


def test_the_same_weights_run_through_the_general_policy_on_more_objects(trained_tower):
    """The DQN-trained weights, loaded into the network of a four-block problem (another object
    count, another goal), choose there what hybrid.general's greedy policy (choice "q") chooses in
    every state of its rollout; on the training problem that rollout is the agent's plan."""
    from hybrid.learn.dqn import load_run

    _, folder = trained_tower
    task, config, agent, _ = load_run(folder)
    domain_text = (DOMAINS / "blocksworld" / "domain.pddl").read_text()
    policy = general_policy(agent.network, domain_text)
    rollout = policy.rollout(task)
    assert rollout.solved and len(rollout.plan) == 4

    other = _task("blocksworld", "invert-4")
    assert len(other.objects) != len(task.objects)
    other_env = environment_for(other, config)
    network = build_network(other, other_env.groups, config, torch.Generator().manual_seed(1))
    network.load_state_dict(agent.network.state_dict())  # the same weights, whatever the objects
    chooser = network.chooser(other_env.groups, config.mask)
    sim = simulator_of(other)
    rollout = policy.rollout(other, cap=30)
    assert rollout.plan
    state = other.initial_state
    for operator in rollout.plan:
        mask = state_to_vector(sim.applicable_mask(state), len(other.operators)).astype(bool)
        with torch.no_grad():
            q = network(torch.from_numpy(state_to_vector(state, len(other.atoms))).float()[None])[0].numpy()
        assert other_env.groups.decode(chooser.greedy(q, chooser.allowed(mask))) == operator
        state = sim.successor(state, operator)


def test_a_paused_run_resumes_to_the_numbers_of_an_uninterrupted_one(tmp_path):
    """The engine pickles the relational network with the rest of the run (its checkpoint) and goes
    on from it exactly."""
    task = _task("blocksworld", "tower-3")
    config = TrainConfig(
        **RELATIONAL,
        iterations=60,
        stop="none",
        memory="per",
        source="target",
        target_update=10,
        max_episode_steps=15,
        test_every=1,
    )
    full = train(task, config, out=tmp_path / "full")
    paused = train(task, config, out=tmp_path / "part", pause_at=25)
    assert paused.stopped == "paused" and 25 <= paused.iterations < 60
    resumed = train(task, config, out=tmp_path / "part", resume=True)
    assert resumed.iterations == full.iterations == 60
    metrics = [(tmp_path / name / "metrics.jsonl").read_text() for name in ("full", "part")]
    assert metrics[0] == metrics[1] and metrics[0].count("\n") > 3
    for a, b in zip(full.agent.network.parameters(), resumed.agent.network.parameters(), strict=True):
        assert torch.equal(a, b)


@pytest.mark.slow
def test_a_dqn_trained_relational_agent_solves_unseen_blocks_problems(tmp_path):
    """Trained by the DQN on invert-4 alone (one goal, four blocks; the hybrid preset, seed 0: about
    10 s of CPU), the greedy policy of the same weights solves generated problems of three and five
    blocks with other goals (hybrid.general's check, no search)."""
    from hybrid.general import evaluate
    from hybrid.general.generators import domain_file, write_problems

    result = train(_task("blocksworld", "invert-4"), TrainConfig.preset(**RELATIONAL))
    assert result.stopped == "optimal-policy"
    domain = domain_file("blocksworld")
    policy = general_policy(result.agent.network, domain.read_text())
    for size in (3, 5):
        problems = write_problems("blocksworld", size, 5, 100, tmp_path / str(size))
        checked = evaluate(policy, domain, problems, optimal_limit_s=10.0, satisficing_limit_s=0.0)
        assert checked["coverage"] == 1.0, (size, checked["problems"])


def test_hybrid_act_labels_each_step_by_its_operator(trained_tower, capsys):
    code, folder = trained_tower
    capsys.readouterr()
    assert code == 0
    assert main(["act", str(folder), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["success"] and shown["steps"]
    for step in shown["steps"]:
        (value,) = step["q_by_group"]
        assert value["group"] == "operator" and value["value"] == step["action"] and step["q"] == [value["q"]]
    assert main(["act", str(folder)]) == 0
    assert "operator=" in capsys.readouterr().out


def test_the_views_bars_and_the_checks_scores_are_one_per_operator(trained_tower):
    from hybrid.learn.dqn import load_run

    _, folder = trained_tower
    task, _, agent, env = load_run(folder)
    observation, info = env.reset()
    q = agent.q_one(agent.encoder(observation))
    action = agent.act(agent.encoder(observation), info["operator_mask"], None, 0.0)
    (bars,) = agent.chooser.group_bars(q, action)
    assert len(bars["labels"]) == len(task.operators) == len(bars["values"])
    assert bars["chosen"] == env.groups.decode(action)
    scores = agent.chooser.operator_scores(q)
    assert set(scores) == set(range(len(task.operators))) and all(len(v) == 1 for v in scores.values())
