"""The general policy (hybrid.general): the relational network on problems of different sizes, seeded
training, ``hybrid check RUNDIR --problems`` and a small end-to-end run (train on 3-4 blocks, solve
6 blocks greedily)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from hybrid.cli import main
from hybrid.errors import InputFileError, UsageError
from hybrid.general import GeneralPolicy, evaluate, gbfs_learned, train_general
from hybrid.general.graphs import ProblemGraphs, Vocabulary, batch_graphs, operator_inputs
from hybrid.general.network import RelationalNetwork, initialise
from hybrid.model import load_task
from hybrid.model.task import set_bits
from hybrid.planning.planner import Limits, Status, execute
from hybrid.plans import read_plan
from hybrid.registry import plan
from hybrid.sim import simulator_of
from hybrid.testing.generators import blocksworld_problem, gripper_domain, gripper_problem

FAST = {"steps": 100, "layers": 4, "width": 32, "learning_rate": 5e-3}  # about 2 s of CPU


@pytest.fixture(scope="module")
def trained(blocks, tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("run") / "blocks"
    train_general(blocks / "domain.pddl", sorted(blocks.glob("train-*.pddl")), seed=0, out=run, **FAST)
    return run


def _network(task, seed: int = 0) -> RelationalNetwork:
    network = RelationalNetwork(Vocabulary.of(task), width=16, layers=3)
    initialise(network, torch.Generator().manual_seed(seed))
    return network.eval()


def test_one_network_reads_problems_of_any_size(blocks):
    """Problems of 3 and 6 blocks share the vocabulary and go through one network in one batch; each
    graph's V is what it is alone, and Q comes for every applicable operator."""
    small = load_task(blocks / "domain.pddl", blocks / "train-3-0.pddl")
    large = load_task(blocks / "domain.pddl", blocks / "test6" / "p1.pddl")
    assert Vocabulary.of(small) == Vocabulary.of(large)
    assert (len(small.objects), len(large.objects)) == (3, 6)
    network = _network(small)
    graphs = [ProblemGraphs(task, network.vocabulary) for task in (small, large)]
    with torch.no_grad():
        together = network(batch_graphs([(graphs[0], small.initial_state), (graphs[1], large.initial_state)]))
        alone = [
            network(batch_graphs([(g, t.initial_state)])) for g, t in zip(graphs, (small, large), strict=True)
        ]
        assert together.shape == (2,)
        assert torch.allclose(together, torch.cat(alone), atol=1e-5)
        batch = batch_graphs([(graphs[1], large.initial_state)])
        operators = set_bits(simulator_of(large).applicable_mask(large.initial_state))
        h, summary = network.embed(batch)
        q = network.q(h, summary, *operator_inputs([(graphs[1], operators)], batch.object_offset))
    assert h.shape == (6, 16) and q.shape == (len(operators),) and len(operators) > 0


def test_the_goal_is_an_input(blocks):
    """The same state under another goal is another graph: the value changes."""
    domain = blocks / "domain.pddl"
    task = load_task(domain, blocks / "test6" / "p1.pddl")
    network = _network(task)
    graphs = ProblemGraphs(task, network.vocabulary)
    relations, _ = graphs.facts(task.initial_state)
    names = [network.vocabulary.relations[r][0] for r in relations]
    assert any(name.endswith("@goal") for name in names)
    other = load_task(domain, blocks / "test6" / "p2.pddl")
    with torch.no_grad():
        first = network(batch_graphs([(graphs, task.initial_state)]))
        second = network(batch_graphs([(ProblemGraphs(other, network.vocabulary), task.initial_state)]))
    assert not torch.allclose(first, second)


def test_another_domain_is_refused(trained, tmp_path):
    (tmp_path / "gripper.pddl").write_text(gripper_domain())
    (tmp_path / "g2.pddl").write_text(gripper_problem(2))
    policy = GeneralPolicy.load(trained)
    with pytest.raises(UsageError, match="not of the domain the policy was trained on"):
        evaluate(policy, tmp_path / "gripper.pddl", [tmp_path / "g2.pddl"])


def test_same_seed_same_weights(blocks, tmp_path):
    problems = sorted(blocks.glob("train-3-*.pddl"))
    weights = [
        train_general(
            blocks / "domain.pddl", problems, seed=seed, steps=5, layers=2, width=8
        ).network.state_dict()
        for seed in (7, 7, 8)
    ]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert not all(torch.equal(weights[0][k], weights[2][k]) for k in weights[0])


def test_curriculum_trains_the_smallest_problems_first(blocks):
    problems = sorted(blocks.glob("train-*.pddl"))
    policy = train_general(
        blocks / "domain.pddl", problems, seed=0, steps=5, layers=2, width=8, curriculum=True
    )
    assert policy.config["training"]["steps"] == 5 and policy.config["options"]["curriculum"]
    with pytest.raises(UsageError, match="unknown option"):
        train_general(blocks / "domain.pddl", problems, curriculums=True)


def test_a_run_folder_loads_back_the_same_policy(blocks, trained):
    policy = GeneralPolicy.load(trained)
    assert {p.name for p in trained.iterdir()} == {"config.json", "weights.pt", "domain.pddl"}
    task = load_task(trained / "domain.pddl", blocks / "test6" / "p3.pddl")
    again = GeneralPolicy.load(trained)
    assert policy.values(task, [task.initial_state]) == pytest.approx(
        again.values(task, [task.initial_state])
    )
    assert policy.config["training"]["steps"] == FAST["steps"]
    with pytest.raises(InputFileError, match="not a general policy's run folder"):
        GeneralPolicy.load(blocks)


def test_trained_on_3_4_blocks_solves_6_blocks_greedily(blocks, trained):
    """The end-to-end run: 100 steps on six problems of 3-4 blocks; the greedy policy, no search,
    solves at least 4 of 5 random 6-block problems, each plan replaying to the goal."""
    policy = GeneralPolicy.load(trained)
    result = evaluate(policy, trained / "domain.pddl", [blocks / "test6"], satisficing_limit_s=0)
    assert result["coverage"] >= 0.8
    for row in result["problems"]:
        if row["solved"]:
            task = load_task(trained / "domain.pddl", row["problem"])
            rollout = policy.rollout(task)
            assert task.goal_reached(execute(task, rollout.plan)[-1])
            assert row["length"] >= row["optimal_length"]
    assert result["mean_length_ratio"] >= 1.0
    assert all(row["policy_check"] is None for row in result["problems"])
    checked = evaluate(
        policy, trained / "domain.pddl", [blocks / "test6" / "p0.pddl"], policy_check_starts=10
    )
    shares = checked["problems"][0]["policy_check"]
    assert shares["states"] == 10 and 0 <= shares["optimal"] <= shares["reaches_goal"] <= 1


def test_hybrid_check_problems_json(blocks, trained, tmp_path, capsys):
    plans = tmp_path / "plans"
    code = main(["check", str(trained), "--problems", str(blocks / "test6"), "--json", "--plans", str(plans)])
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"problems", "coverage", "mean_length_ratio", "mean_satisficing_ratio"}
    rows = data["problems"]
    assert len(rows) == 5
    assert {"problem", "solved", "length", "optimal_length", "plan_file"} <= set(rows[0])
    assert data["coverage"] == sum(r["solved"] for r in rows) / 5
    assert code == (0 if data["coverage"] == 1 else 15)
    for row in rows:
        assert row["optimal_length"] is not None  # six blocks: A* proves the optimum within the limit
        if not row["solved"]:
            assert row["plan_file"] is None and row["length"] is None
            continue
        task = load_task(trained / "domain.pddl", row["problem"])
        steps = read_plan(row["plan_file"], task)
        assert len(steps) == row["length"]
        assert task.goal_reached(execute(task, [s.operator for s in steps])[-1])
    ratios = [r["length"] / r["optimal_length"] for r in rows if r["solved"] and r["optimal_length"]]
    assert data["mean_length_ratio"] == pytest.approx(sum(ratios) / len(ratios))
    assert data["mean_satisficing_ratio"] is None  # every optimum known


def test_the_commands_refuse_bad_input(blocks, trained, capsys):
    assert main(["check", str(blocks), "--problems", str(blocks / "test6")]) == InputFileError.exit_code
    assert (
        main(["train", str(blocks / "domain.pddl"), "--problems", str(blocks / "test6")])
        == UsageError.exit_code
    )
    assert "--policy relational" in capsys.readouterr().err
    assert main(["check", str(trained), "--problems", str(blocks / "none")]) == UsageError.exit_code
    for command in ("check", "act"):  # a general policy's run folder where a DQN run is expected
        assert main([command, str(trained)]) == UsageError.exit_code
        assert f"hybrid check {trained} --problems" in capsys.readouterr().err


def test_hybrid_train_relational_writes_a_run_folder(blocks, tmp_path, capsys):
    run = tmp_path / "run"
    code = main([
        "train", str(blocks / "domain.pddl"), "--problems", *map(str, sorted(blocks.glob("train-3-*.pddl"))),
        "--policy", "relational", "--steps", "3", "--layers", "2", "--out", str(run), "--json",
    ])  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["training"]["steps"] == 3 and data["options"]["layers"] == 2
    assert GeneralPolicy.load(run).network.layers == 2


def test_gbfs_learned_plans_replay(blocks, trained):
    task = load_task(trained / "domain.pddl", blocks / "test6" / "p3.pddl")
    result = plan(task, "gbfs-learned", Limits(nodes=10_000, seconds=60), model=trained)
    assert result.status is Status.SOLVED and not result.optimal
    assert task.goal_reached(execute(task, result.plan)[-1])
    assert gbfs_learned(task, Limits(), model=GeneralPolicy.load(trained)).plan == result.plan
    with pytest.raises(UsageError, match="--model RUNDIR"):
        plan(task, "gbfs-learned")


@pytest.mark.slow
def test_trained_on_3_5_blocks_solves_every_6_block_problem(blocks, tmp_path):
    """Longer (300 steps, 8 rounds, about 12 s of CPU): four problems each of 3, 4 and 5 blocks;
    every random 6-block problem solved."""
    for n in (3, 4, 5):
        for seed in range(4):
            (tmp_path / f"train-{n}-{seed}.pddl").write_text(blocksworld_problem(n, seed=100 + seed))
    problems = sorted(tmp_path.glob("train-*.pddl"))
    policy = train_general(blocks / "domain.pddl", problems, seed=0, steps=300, layers=8)
    result = evaluate(policy, blocks / "domain.pddl", [blocks / "test6"], satisficing_limit_s=0)
    assert result["coverage"] == 1.0


def test_a_rollout_limit_stops_the_greedy_policy_by_cpu_time(blocks, trained, tmp_path):
    """limited_rollout: within its CPU seconds the rollout of the policy, past them "limit"."""
    from hybrid.general.evaluation import limited_rollout

    policy = GeneralPolicy.load(trained)
    (tmp_path / "big.pddl").write_text(blocksworld_problem(60, seed=5))
    big = load_task(blocks / "domain.pddl", tmp_path / "big.pddl")
    stopped = limited_rollout(policy, big, limit_s=0.01)
    assert (stopped.plan, stopped.solved, stopped.stopped) == ([], False, "limit")
    small = load_task(blocks / "domain.pddl", blocks / "test6" / "p0.pddl")
    assert limited_rollout(policy, small, limit_s=60.0).plan == policy.rollout(small).plan


def test_a_goal_successor_is_taken_whatever_the_network_values_the_others(blocks):
    """The network's V may sit below 0 near the goal (at 50 blocks the additive readout's share per
    object summed to about -3.6 one step from the goal): the exact 0 of a goal successor must still
    win, else the policy steps past the goal into a cycle. An untrained network whose V is pushed
    to -10 everywhere takes the goal from every state one step before it."""
    task = load_task(blocks / "domain.pddl", blocks / "test6" / "p0.pddl")
    network = RelationalNetwork(Vocabulary.of(task), width=16, layers=3, readout="additive")
    initialise(network, torch.Generator().manual_seed(0))
    with torch.no_grad():
        network.value_head.bias.fill_(-10.0)
    policy = GeneralPolicy(network.eval(), "")
    sim = simulator_of(task)
    result = plan(task, "astar", Limits(nodes=None, seconds=30))
    state, before_goal = task.initial_state, []
    for op in result.plan:
        before_goal.append(state)
        state = sim.successor(state, op)
    last = before_goal[-1]  # the plan's last state before the goal
    op = policy.choose(task, last)
    assert task.goal_reached(sim.successor(last, op))
    ops = set_bits(sim.applicable_mask(last))
    others = [o for o in ops if not task.goal_reached(sim.successor(last, o))]
    assert others and policy.values(task, [sim.successor(last, o) for o in others]).max() < -1


def test_greedy_choice_weighs_a_goal_against_cheaper_steps():
    """A goal successor is taken when no other successor can be cheaper (its cost at most every
    other's cost + the least cost of a state that is not a goal); otherwise least cost + V decides."""
    import numpy as np

    from hybrid.general.policy import greedy_choice

    goal = np.array([True, False])
    assert greedy_choice(np.array([1.0, 1.0]), goal, np.array([0.0, -5.0]), 1.0) == 0
    # the goal costs 5, the other step 1 and at least 1 more: 2 < 5 and its V (2) says 3 < 5
    assert greedy_choice(np.array([5.0, 1.0]), goal, np.array([0.0, 2.0]), 1.0) == 1
    # the goal costs 5, the other step at least 2 but V says 9: the goal
    assert greedy_choice(np.array([5.0, 1.0]), goal, np.array([0.0, 9.0]), 1.0) == 0
    # no goal among the successors: least cost + V, ties to the first
    assert greedy_choice(np.array([1.0, 1.0, 1.0]), np.zeros(3, bool), np.array([2.0, 1.0, 1.0]), 1.0) == 1


def test_generated_unlabelled_problems_of_a_domain_with_static_facts(tmp_path):
    """--unlabelled-sizes without a run folder on visitall, whose grid is static: the Bellman term's
    graphs are built while the generated problems' files still exist (their static facts are read
    from them)."""
    from hybrid.general.generators import domain_file, write_problems

    problems = write_problems("visitall", 2, 1, seed=1, out=tmp_path / "train")
    policy = train_general(
        domain_file("visitall"), problems, steps=2, width=8, layers=2,
        unlabelled_sizes=[3], unlabelled_count=1, bellman_refresh=1, bellman_keep="all",
    )  # fmt: skip
    assert policy.config["training"]["unlabelled_states"] >= 1


def test_a_walk_stopped_by_a_refresh_deadline_goes_on_at_the_next_refresh(blocks):
    """A Bellman refresh whose CPU deadline has passed walks nothing and keeps what it had; a walk a
    deadline stopped goes on from where it stopped, to the states a whole walk visits; the next
    refresh walks that problem first, and without a deadline every walk ends."""
    from hybrid.general.train import BellmanStates, GeneralOptions

    task = load_task(blocks / "domain.pddl", blocks / "test6" / "p0.pddl")
    settings = GeneralOptions(bellman_weight=1.0, bellman_keep="all")
    network = _network(task)
    graphs = [ProblemGraphs(task, network.vocabulary), ProblemGraphs(task, network.vocabulary)]
    late = BellmanStates(graphs)
    assert late.refresh(network, settings, deadline_cpu=0.0) is False and late.states == []
    walked = BellmanStates(graphs)
    assert walked.refresh(network, settings) is True
    whole = [state for problem, state in walked.states if problem == 0]
    assert len(whole) > 1 and [s for p, s in walked.states if p == 1] == whole
    stopped, costs, cut = late._walk(task, "unvisited", deadline_cpu=0.0)
    assert cut and stopped == [task.initial_state] and costs == []
    resumed, costs, cut = late._walk(task, "unvisited", None, (stopped, costs))
    assert not cut and resumed[: len(whole)] == whole and len(costs) == len(resumed) - 1
    late._going, late._first = {1: ([task.initial_state], [])}, 1  # as a deadline leaves problem 1
    assert late.refresh(network, settings) is True and late.states == walked.states and late._first == 0


def test_the_first_refresh_waits_for_a_share_of_the_steps(tmp_path):
    """Without a budget the first Bellman refresh comes after bellman_start of the steps (here 0.5
    of 6: at step 3), then every bellman_refresh steps; bellman_start 0 refreshes at step 0; the
    shares are checked."""
    from hybrid.general.generators import domain_file, write_problems

    problems = write_problems("gripper", 2, 1, seed=1, out=tmp_path / "train")
    big = write_problems("gripper", 4, 1, seed=2, out=tmp_path / "big")

    def refreshes(**options) -> dict:
        policy = train_general(
            domain_file("gripper"), problems, steps=6, width=8, layers=2, unlabelled=big,
            bellman_refresh=2, bellman_keep="all", **options,
        )  # fmt: skip
        return {k: policy.config["training"][k] for k in ("refreshes", "first_refresh_step")}

    assert refreshes(bellman_start=0.5) == {"refreshes": 2, "first_refresh_step": 3}
    assert refreshes(bellman_start=0.0) == {"refreshes": 3, "first_refresh_step": 0}
    with pytest.raises(UsageError, match=r"bellman_start must be in \[0, 1\), got 1.0"):
        refreshes(bellman_start=1.0)
    with pytest.raises(UsageError, match=r"bellman_share must be in \(0, 1\], got 0.0"):
        refreshes(bellman_share=0.0)


@pytest.mark.slow
def test_big_unlabelled_problems_leave_training_most_of_the_budget(tmp_path):
    """The recipe on 2-ball labels with a 30-ball unlabelled problem and 8 s of CPU: an untrained
    network's walk there took most of such a budget (before the refresh schedule: 1 step, no state
    kept). Now the first refresh waits, the refreshes take at most their share of the CPU (plus a
    walk step), the walk goes on across refreshes to its end, and its states are kept."""
    from hybrid.general.generators import domain_file, write_problems
    from hybrid.general.train import RECIPES

    problems = write_problems("gripper", 2, 2, seed=1, out=tmp_path / "train")
    policy = train_general(
        domain_file("gripper"), problems, steps=10**6, budget_s=8.0, unlabelled_sizes=[30],
        unlabelled_count=1, **{**RECIPES["bellman"], "bellman_refresh": 20},
    )  # fmt: skip
    training = policy.config["training"]
    assert training["first_refresh_step"] > 0 and training["refreshes"] >= 2
    assert training["refresh_cpu_s"] <= 0.25 * training["cpu_s"] + 0.5
    assert training["steps"] >= 40 and training["unlabelled_states"] > 0


def test_an_ensemble_acts_on_its_members_mean_value(blocks, trained, tmp_path, capsys):
    """`hybrid train --ensemble 2`: members of seeds S and S + 1 in OUT/member-I, the ensemble's V
    (greedy step, gbfs-learned) the mean of theirs, its folder read back by GeneralPolicy.load and
    hybrid check; a factored run refuses --ensemble, a DQN command the ensemble's folder."""
    from hybrid.general import PolicyEnsemble

    run = tmp_path / "ens"
    problems = [str(p) for p in sorted(blocks.glob("train-*.pddl"))]
    fast = ["--steps", "30", "--layers", "3", "--learning-rate", "0.005"]
    code = main(["train", str(blocks / "domain.pddl"), "--problems", *problems, "--policy", "relational",
                 *fast, "--ensemble", "2", "--seed", "4", "--out", str(run), "--json"])  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["ensemble"] == 2 and data["seeds"] == [4, 5]
    assert [m["seed"] for m in data["members"]] == [4, 5]
    ensemble = GeneralPolicy.load(run)
    assert isinstance(ensemble, PolicyEnsemble) and len(ensemble.members) == 2
    members = [GeneralPolicy.load(run / f"member-{i}") for i in range(2)]
    task = load_task(blocks / "domain.pddl", blocks / "test6" / "p1.pddl")
    sim = simulator_of(task)
    states = [task.initial_state] + [
        sim.successor(task.initial_state, op) for op in set_bits(sim.applicable_mask(task.initial_state))
    ]
    mean = (members[0].values(task, states) + members[1].values(task, states)) / 2
    assert ensemble.values(task, states) == pytest.approx(mean, abs=1e-6)
    assert members[0].values(task, states) != pytest.approx(mean, abs=1e-6)  # the members differ
    saved = PolicyEnsemble(members, {"seeds": [4, 5]}).save(tmp_path / "again")
    assert GeneralPolicy.load(saved).values(task, states) == pytest.approx(mean, abs=1e-6)
    result = gbfs_learned(task, Limits(nodes=2_000, seconds=60), model=run)
    assert result.status is Status.SOLVED and task.goal_reached(execute(task, result.plan)[-1])
    assert main(["check", str(run), "--problems", str(blocks / "test6"), "--json"]) in (0, 15)
    assert len(json.loads(capsys.readouterr().out)["problems"]) == 5
    assert main(["check", str(run)]) == UsageError.exit_code
    assert main(["train", str(blocks / "domain.pddl"), "--problems", *problems, "--policy", "relational",
                 "--ensemble", "0"]) == UsageError.exit_code  # fmt: skip
    assert main(["train", "blocksworld", "sussman", "--ensemble", "2"]) == UsageError.exit_code
    assert "--ensemble" in capsys.readouterr().err
    (tmp_path / "gripper.pddl").write_text(gripper_domain())
    (tmp_path / "g2.pddl").write_text(gripper_problem(2))
    other = train_general(tmp_path / "gripper.pddl", [tmp_path / "g2.pddl"], seed=0, steps=2, layers=2)
    with pytest.raises(InputFileError, match="different vocabularies"):
        PolicyEnsemble([members[0], other])


def test_a_dqn_command_refuses_a_folder_that_is_no_run(tmp_path, capsys):
    (tmp_path / "config.json").write_text('{"a": 1}')
    assert main(["check", str(tmp_path)]) == InputFileError.exit_code
    assert "is not the config of a run" in capsys.readouterr().err
