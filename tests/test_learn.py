"""The learner: replay memories, targets, masking, determinism, resume, a learning threshold."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from hybrid.errors import UsageError
from hybrid.learn import TrainConfig, train
from hybrid.learn.memory import RankBasedReplay, UniformReplay
from hybrid.learn.nets import FactoredQNetwork
from hybrid.learn.targets import GroupIndex, loss_and_priorities, next_state_values, td_errors
from hybrid.model import load_task
from tests.conftest import project_paths

# A corridor of four rooms with a key: the robot must fetch the key in room b, then open the door
# to reach d. Small enough to learn in seconds; the factored groups are (action, room).
CORRIDOR_DOMAIN = """(define (domain corridor)
  (:requirements :typing :negative-preconditions)
  (:types room)
  (:predicates (at ?r - room) (next ?a - room ?b - room) (key-in ?r - room) (has-key) (locked ?r - room))
  (:action go :parameters (?to - room)
    :precondition (and (not (locked ?to)) (exists (?from - room) (and (at ?from) (next ?from ?to))))
    :effect (and (at ?to) (forall (?r - room) (when (not (= ?r ?to)) (not (at ?r))))))
  (:action take :parameters (?r - room) :precondition (and (at ?r) (key-in ?r))
    :effect (and (has-key) (not (key-in ?r))))
  (:action unlock :parameters (?r - room)
    :precondition (and (has-key) (locked ?r) (exists (?from - room) (and (at ?from) (next ?from ?r))))
    :effect (not (locked ?r))))"""
CORRIDOR_PROBLEM = """(define (problem fetch) (:domain corridor)
  (:objects a b c d - room)
  (:init (at a) (key-in b) (locked d)
         (next a b) (next b a) (next b c) (next c b) (next c d) (next d c))
  (:goal (and (at d) (has-key))))"""


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    folder = tmp_path_factory.mktemp("corridor")
    (folder / "domain.pddl").write_text(
        CORRIDOR_DOMAIN.replace(
            ":requirements :typing :negative-preconditions",
            ":requirements :typing :negative-preconditions "
            ":equality :universal-preconditions "
            ":existential-preconditions :conditional-effects",
        )
    )
    (folder / "problem.pddl").write_text(CORRIDOR_PROBLEM)
    return load_task(folder / "domain.pddl", folder / "problem.pddl")


@pytest.fixture(scope="module")
def boil_water_paper():
    return load_task(*project_paths("kitchen", "boil-water-paper"))


# -- prioritized replay -----------------------------------------------------------------------


def _filled(memory, priorities):
    for i, p in enumerate(priorities):
        memory.add(np.zeros(2), np.zeros(2, dtype=np.int64), np.array([True, False]), 0.0, np.zeros(2), False)
        memory.update_priorities(np.array([i]), np.array([p]))
    return memory


def test_per_resort_orders_by_priority_and_heap_holds():
    rng = np.random.default_rng(0)
    priorities = rng.random(200)
    memory = _filled(RankBasedReplay(256, 2, 2, resort_every=10_000), priorities)
    heap = memory.heap
    for i in range(1, len(heap)):  # the max-heap property after arbitrary updates
        assert memory.priority[heap[(i - 1) // 2]] >= memory.priority[heap[i]]
    memory.resort()
    assert [memory.priority[s] for s in memory.heap] == sorted(priorities, reverse=True)
    assert all(memory.position[s] == i for i, s in enumerate(memory.heap))


def _swap_sifted(memory, slot, old):
    """The textbook sift by pairwise swaps, on copies of memory's heap: where the heap puts every
    slot after ``slot``'s priority changed from ``old``."""
    heap, priority = list(memory.heap), memory.priority
    i = heap.index(slot)
    if priority[slot] > old:
        while i > 0 and priority[heap[i]] > priority[heap[(i - 1) // 2]]:
            heap[i], heap[(i - 1) // 2] = heap[(i - 1) // 2], heap[i]
            i = (i - 1) // 2
    else:
        while 2 * i + 1 < len(heap):
            best = 2 * i + 1
            if best + 1 < len(heap) and priority[heap[best + 1]] > priority[heap[best]]:
                best += 1
            if priority[heap[best]] <= priority[heap[i]]:
                break
            heap[i], heap[best] = heap[best], heap[i]
            i = best
    return heap


def test_per_sifts_place_every_slot_where_pairwise_swaps_would():
    rng = np.random.default_rng(3)
    levels = np.array([0.25, 0.5, 1.0, 2.0])  # few levels: ties, where sifts differ most easily
    memory = _filled(RankBasedReplay(128, 2, 2, resort_every=10_000), rng.choice(levels, 100))
    for _ in range(300):
        slot = int(rng.integers(100))
        old = memory.priority[slot]
        value = float(rng.choice(levels))
        memory.priority[slot] = value  # what the reference reads; update_priorities then sees no change
        expected = _swap_sifted(memory, slot, old) if value != old else list(memory.heap)
        memory.priority[slot] = old
        memory.update_priorities(np.array([slot]), np.array([value]))
        assert memory.heap == expected
        assert all(memory.position[s] == i for i, s in enumerate(memory.heap))


def test_per_resorts_every_n_additions():
    memory = RankBasedReplay(64, 2, 2, resort_every=8)
    _filled(memory, np.linspace(0.1, 0.8, 8))  # the 8th addition re-sorts before its own update
    memory.resort()
    assert memory.heap[0] == 7  # highest priority first


def test_new_transitions_enter_at_the_top():
    memory = _filled(RankBasedReplay(64, 2, 2), [0.5, 3.0, 0.2])
    slot = memory.add(
        np.zeros(2), np.zeros(2, dtype=np.int64), np.array([True, False]), 0.0, np.zeros(2), False
    )
    assert memory.heap[0] == slot and memory.priority[slot] == 3.0


def test_per_sampling_frequencies_follow_rank_probabilities():
    """On fixed priorities, each rank is drawn with P(r) = r^-0.7 / sum: a chi-square test at the
    0.1 % level (the stratified draw is exact within each segment)."""
    from scipy.stats import chisquare

    n = 50
    memory = _filled(RankBasedReplay(n, 2, 2, resort_every=10_000), np.arange(n, 0, -1, dtype=float))
    memory.resort()
    rng = np.random.default_rng(1)
    counts = np.zeros(n)
    rank_of = {slot: r for r, slot in enumerate(memory.heap)}
    for _ in range(4_000):
        batch = memory.sample(32, rng)
        for slot in batch.indices:
            counts[rank_of[int(slot)]] += 1
    expected = memory.rank_probabilities() * counts.sum()
    assert chisquare(counts, expected).pvalue > 1e-3
    assert counts[0] > counts[-1] * 5  # the top rank is drawn far more often


def test_per_importance_weights():
    n = 20
    memory = _filled(RankBasedReplay(n, 2, 2), np.arange(n, 0, -1, dtype=float))
    memory.resort()
    batch = memory.sample(20, np.random.default_rng(0), beta=0.5)
    probability = memory.rank_probabilities()
    rank_of = {slot: r for r, slot in enumerate(memory.heap)}
    for slot, weight in zip(batch.indices, batch.weights, strict=True):
        p = probability[rank_of[int(slot)]]
        assert weight == pytest.approx((n * p) ** -0.5 / (n * probability[-1]) ** -0.5, rel=1e-5)
    assert batch.weights.max() <= 1.0


def test_k_heaps_in_one_call_are_each_its_own_rank_heap():
    """RankHeaps (the K-agent memory's PER heaps, one compiled call for all) hold, row by row, what
    each agent's own RankHeap holds after the same additions, updates and re-sorts, and draw the
    same slots and weights."""
    from hybrid.learn.memory import RankHeap, RankHeaps

    rng = np.random.default_rng(0)
    settings = [(0.7, 50), (0.5, 30), (0.7, 50)]
    alone = [RankHeap(64, alpha, every) for alpha, every in settings]
    together = RankHeaps(64, [a for a, _ in settings], [e for _, e in settings])
    for step in range(200):
        slot = step % 64
        together.enter_at_top(slot)
        for heap in alone:
            heap.enter_at_top(slot)
        if step >= 8:
            slots = rng.integers(0, min(step + 1, 64), size=(3, 8))
            values = rng.random((3, 8))
            together.update_priorities(slots, values)
            for heap, row_slots, row_values in zip(alone, slots, values, strict=True):
                heap.update_priorities(row_slots, row_values)
    for k, heap in enumerate(alone):
        assert together.slots[k, : together.heap_size[k]].tolist() == heap.heap
        assert together.max_priority[k] == heap.max_priority
    uniforms = rng.random((3, 16))
    slots, weights = together.draw(uniforms, 64, [0.5, 0.8, 1.0])
    for k, (heap, beta) in enumerate(zip(alone, [0.5, 0.8, 1.0], strict=True)):
        alone_slots, alone_weights = heap.draw(uniforms[k], 64, beta)
        assert np.array_equal(slots[k], alone_slots) and np.array_equal(weights[k], alone_weights)


def test_uniform_replay_wraps_around():
    memory = UniformReplay(3, 1, 1)
    for i in range(5):
        memory.add(np.array([i]), np.array([0]), np.array([True]), float(i), np.array([i]), False)
    assert len(memory) == 3 and sorted(memory.rewards.tolist()) == [2.0, 3.0, 4.0]


# -- targets ----------------------------------------------------------------------------------


def test_local_and_global_targets_by_hand():
    index = GroupIndex.of((3, 2, 2))
    # one transition; its action used the first two groups
    q_next = torch.tensor([[0.1, 0.5, 0.2, 0.9, 0.3, 2.0, 0.0]])
    used = torch.tensor([[True, True, False]])
    local = next_state_values(index, q_next, used, "local")
    assert local.tolist() == [[0.5, pytest.approx(0.9), 2.0]]
    glob = next_state_values(index, q_next, used, "global")
    assert glob[0, :2].tolist() == [pytest.approx(0.9)] * 2  # max over the used groups only (eq. 6)
    q_taken = torch.tensor([[0.2, 0.4, 0.0]])
    errors = td_errors(q_taken, torch.tensor([0.1]), torch.tensor([False]), local, used, 0.9)
    assert errors[0].tolist() == [
        pytest.approx(0.1 + 0.9 * 0.5 - 0.2),
        pytest.approx(0.1 + 0.9 * 0.9 - 0.4),
        0.0,
    ]
    terminal = td_errors(q_taken, torch.tensor([1.0]), torch.tensor([True]), local, used, 0.9)
    assert terminal[0, :2].tolist() == [pytest.approx(0.8), pytest.approx(0.6)]
    loss, priority = loss_and_priorities(errors, used, torch.tensor([1.0]))
    assert loss.item() == pytest.approx(0.35**2 + 0.51**2, rel=1e-5)
    assert priority.item() == pytest.approx((0.35 + 0.51) / 2, rel=1e-5)


def test_mean_target_averages_the_groups_the_next_greedy_action_uses():
    index = GroupIndex.of((3, 2, 2))
    # schema 0 takes no object, schema 1 one, schema 2 two
    schema_groups = torch.tensor([[True, False, False], [True, True, False], [True, True, True]])
    used = torch.tensor([[True, True, True], [True, False, False]])
    q_next = torch.tensor(
        [
            [0.1, 0.5, 0.2, 0.9, 0.3, 2.0, 0.0],  # greedy schema 1: mean of 0.5 and 0.9
            [0.1, 0.2, 0.6, 0.9, 0.3, 2.0, 0.0],  # greedy schema 2: mean of 0.6, 0.9 and 2.0
        ]
    )
    values = next_state_values(index, q_next, used, "mean", schema_groups=schema_groups)
    assert values[0].tolist() == [pytest.approx(0.7)] * 3
    assert values[1].tolist() == [pytest.approx((0.6 + 0.9 + 2.0) / 3)] * 3
    with pytest.raises(ValueError, match="schema_groups"):
        next_state_values(index, q_next, used, "mean")


def test_double_dqn_evaluates_the_online_choice_with_the_source():
    index = GroupIndex.of((2, 2))
    used = torch.tensor([[True, True]])
    online = torch.tensor([[1.0, 0.0, 0.0, 1.0]])
    source = torch.tensor([[0.3, 0.7, 0.6, 0.2]])
    local = next_state_values(index, source, used, "local", online)
    assert local.tolist() == [[pytest.approx(0.3), pytest.approx(0.2)]]


def _four_transitions(n_inputs: int, actions: np.ndarray, used: np.ndarray):
    """A replay batch of four equal transitions (reward 1, not terminal, weight 1)."""
    from hybrid.learn.memory import Batch

    return Batch(
        np.ones((4, n_inputs), np.uint8),
        actions,
        used,
        np.ones(4, np.float32),
        np.zeros((4, n_inputs), np.uint8),
        np.zeros(4, bool),
        np.ones(4, np.float32),
        np.arange(4),
    )


def _engine(task, config: TrainConfig):
    """The one engine with one agent (K = 1), before any step."""
    from hybrid.learn.batched import BatchedTrainer

    return BatchedTrainer(task, [config])


def test_unused_groups_get_no_gradient(boil_water_paper):
    """An update whose actions use only the action group leaves the object groups' head rows alone."""
    engine = _engine(boil_water_paper, TrainConfig())
    agent = engine.agent(0)
    groups = agent.groups
    before = agent.network.head.weight.detach().t().clone()  # a row per output (Dense: a column)
    n = agent.encoder.size
    g = len(groups.sizes)
    used = np.zeros((4, g), dtype=bool)
    used[:, 0] = True
    batch = _four_transitions(n, np.zeros((4, g), np.int64), used)
    engine.update([batch])
    after = engine.agent(0).network.head.weight.detach().t()
    rows = agent.network.group_slices
    assert not torch.equal(before[rows[0]][0], after[rows[0]][0])  # the chosen output moved
    assert torch.equal(before[rows[0]][1:], after[rows[0]][1:])  # the others in its group did not
    for s in rows[1:]:
        assert torch.equal(before[s], after[s])


def test_network_initialisation_follows_the_generator():
    a = FactoredQNetwork(5, (3, 2), 2, 8, torch.Generator().manual_seed(3))
    b = FactoredQNetwork(5, (3, 2), 2, 8, torch.Generator().manual_seed(3))
    c = FactoredQNetwork(5, (3, 2), 2, 8, torch.Generator().manual_seed(4))
    assert all(torch.equal(x, y) for x, y in zip(a.parameters(), b.parameters(), strict=True))
    assert not torch.equal(a.head.weight, c.head.weight)


# -- runs -------------------------------------------------------------------------------------


def test_learns_the_corridor(corridor):
    """A threshold, not a smoke test: the paper's default configuration reaches the goal of a
    5-step task in a test episode within 6,000 iterations, for 3 seeds out of 3."""
    for seed in range(3):
        result = train(corridor, TrainConfig(iterations=6_000, seed=seed, stop="first-optimal"))
        assert result.success, f"seed {seed}"
        assert result.optimal_length == 5


def test_same_seed_same_numbers(corridor, tmp_path):
    config = TrainConfig(
        iterations=1_500,
        seed=7,
        stop="none",
        memory="per",
        estimate="global",
        source="target",
        target_update=200,
    )
    train(corridor, config, out=tmp_path / "a")
    train(corridor, config, out=tmp_path / "b")
    a = (tmp_path / "a" / "metrics.jsonl").read_text()
    b = (tmp_path / "b" / "metrics.jsonl").read_text()
    assert a == b and a.count("\n") > 5
    other = train(corridor, TrainConfig(iterations=1_500, seed=8, stop="none"), out=tmp_path / "c")
    assert other.iterations == 1_500
    assert (tmp_path / "c" / "metrics.jsonl").read_text() != a


def test_resume_equals_an_uninterrupted_run(corridor, tmp_path):
    config = TrainConfig(iterations=3_000, seed=2, stop="none", memory="per", checkpoint_every=1_000)
    full = train(corridor, config, out=tmp_path / "full")
    paused = train(corridor, config, out=tmp_path / "part", pause_at=1_500)
    assert paused.stopped == "paused" and 1_500 <= paused.iterations < 3_000
    assert not (tmp_path / "part" / "result.json").exists()
    resumed = train(corridor, config, out=tmp_path / "part", resume=True)
    assert resumed.iterations == full.iterations == 3_000
    assert (tmp_path / "part" / "metrics.jsonl").read_text() == (
        tmp_path / "full" / "metrics.jsonl"
    ).read_text()
    assert resumed.plan == full.plan


def test_a_run_folder_is_not_overwritten(corridor, tmp_path):
    train(corridor, TrainConfig(iterations=100, stop="none"), out=tmp_path / "run")
    with pytest.raises(UsageError, match="already holds a run"):
        train(corridor, TrainConfig(iterations=100, stop="none"), out=tmp_path / "run")


def test_checkpoint_round_trip(corridor, tmp_path):
    from hybrid.learn.dqn import load_run as _load_run

    result = train(corridor, TrainConfig(iterations=500, seed=0, stop="none"), out=tmp_path / "run")
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)
    assert set(state) == {"network", "layout"}
    _, _, agent, _ = _load_run(tmp_path / "run")
    x = np.ones((1, agent.encoder.size), np.float32)
    assert np.allclose(agent.q_values(x), result.agent.q_values(x))


def test_a_run_stopped_at_the_cap_leaves_one_network(corridor, tmp_path):
    """Plan, result and checkpoint.pt all come from the network of the last test episode, also when
    the cap falls episodes after it: the checkpoint's greedy episode is the run's plan."""
    from hybrid.learn.dqn import load_run
    from hybrid.learn.episodes import greedy_episode

    config = TrainConfig(iterations=1_000, seed=3, stop="none", test_every=4, max_episode_steps=30)
    result = train(corridor, config, out=tmp_path / "run")
    assert result.episodes % config.test_every != 0  # the cap came after the last test
    _, _, agent, env = load_run(tmp_path / "run")
    assert greedy_episode(env, agent).actions == result.plan
    for a, b in zip(agent.network.parameters(), result.agent.network.parameters(), strict=True):
        assert torch.equal(a, b)


def test_registries_agree_with_the_config():
    from hybrid.learn import config, memory, nets
    from hybrid.model import encode

    assert tuple(memory.MEMORIES) == config.MEMORIES
    assert set(encode.GROUP_VALUES) == set(config.GROUP_VALUES)
    assert set(nets.NETWORKS) == set(config.NETWORKS)


def test_config_errors_are_usage_errors():
    with pytest.raises(UsageError, match="unknown net 'drl9'"):
        TrainConfig(net="drl9")
    with pytest.raises(UsageError, match="epsilon must lie in"):
        TrainConfig(epsilon=2.0)


# -- rewards ----------------------------------------------------------------------------------


def test_potential_reward_keeps_the_terminal_optimum():
    """Potential-based shaping changes no optimal policy: the exact optimal value under it equals
    the terminal-only one from every state without goal atoms, and the shortest plan attains it,
    where the paper's intermediate reward prefers a longer plan (make-ramen-paper)."""
    from hybrid.env import HybridEnv
    from hybrid.planning.exact import explore, optimal_values
    from hybrid.registry import plan

    task = load_task(*project_paths("kitchen", "make-ramen-paper"))
    space = explore(task)
    shortest = plan(task, "astar").plan
    values = {r: optimal_values(space, reward=r) for r in ("intermediate", "terminal", "potential")}

    def plan_return(reward):
        env = HybridEnv(task, reward=reward)
        env.reset()
        total, discount = 0.0, 1.0
        for op in shortest:
            total += discount * env.step_operator(op)[1]
            discount *= 0.9
        return total

    start = task.initial_state
    assert values["potential"].state_values[start] == pytest.approx(values["terminal"].state_values[start])
    for state in space.states:  # V' = V - Phi everywhere (Ng et al. 1999)
        if not task.goal_reached(state):
            phi = 0.1 * (state & task.goal_atoms).bit_count()
            assert values["potential"].state_values[state] == pytest.approx(
                values["terminal"].state_values[state] - phi, abs=1e-9
            )
    assert plan_return("potential") == pytest.approx(values["potential"].state_values[start])
    assert plan_return("intermediate") < values["intermediate"].state_values[start] - 0.01


@pytest.mark.slow
def test_boil_water_paper_is_learned_by_the_default_configuration():
    """The paper's best configuration on boiling water at the paper's size: over seeds 0-2, at least
    two runs reach the goal in a greedy test episode within 20,000 iterations, and each such run's
    final greedy policy reaches the goal from at least 15 % of the reachable states (the policy
    check; docs/learning.md gives the distributions over 10 seeds)."""
    from hybrid.learn.check import check_policy

    task = load_task(*project_paths("kitchen", "boil-water-paper"))
    succeeded = 0
    for seed in range(3):
        result = train(task, TrainConfig(iterations=20_000, seed=seed))
        if result.success:
            succeeded += 1
            assert check_policy(task, result.agent).reaches_goal >= 0.15, f"seed {seed}"
    assert succeeded >= 2


@pytest.mark.parametrize("starts", ["random", "reachable"])
def test_exploring_starts_resume_exactly(corridor, tmp_path, starts):
    config = TrainConfig(iterations=2_000, seed=1, stop="none", starts=starts, checkpoint_every=500)
    full = train(corridor, config, out=tmp_path / "full")
    train(corridor, config, out=tmp_path / "part", pause_at=900)
    train(corridor, config, out=tmp_path / "part", resume=True)
    assert (tmp_path / "part" / "metrics.jsonl").read_text() == (
        tmp_path / "full" / "metrics.jsonl"
    ).read_text()
    assert full.iterations == 2_000


def test_reachable_starts_are_the_policy_checks_states(corridor):
    from hybrid.learn.check import PolicyChecker, start_states
    from hybrid.planning.exact import explore

    found = start_states(corridor)
    space = explore(corridor)
    assert not found.sampled and found.dead_ends == 0
    assert sorted(found.states) == sorted(s for s in space.states if space.distances[s])
    assert found.distances == [space.distances[s] for s in found.states]
    assert PolicyChecker(corridor).starts == found.states


def test_sampled_start_states_keep_their_optimal_plans(corridor):
    """Where the task is too large to enumerate, each sampled state comes with the planner's plan
    (demonstrations reuse it instead of planning again): valid from that state, reaching the goal,
    as long as the exact distance."""
    from hybrid.learn.check import start_states
    from hybrid.planning.exact import explore
    from hybrid.sim import simulator_of

    found = start_states(corridor, max_states=2, sample=4, seed=3)
    exact = explore(corridor).distances
    sim = simulator_of(corridor)
    assert found.sampled and found.plans is not None and len(found.plans) == len(found.states) > 0
    for state, steps, distance in zip(found.states, found.plans, found.distances, strict=True):
        assert len(steps) == distance == exact[state]
        for operator in steps:
            assert corridor.operators[operator].applicable(state)
            state = sim.successor(state, operator)
        assert corridor.goal_reached(state)
    assert start_states(corridor).plans is None  # enumerated: exact distances, no plans kept


def test_epsilon_decays_linearly_then_stays():
    from hybrid.learn.schedules import epsilon_at

    constant = TrainConfig(epsilon=0.1)
    assert epsilon_at(constant, 0) == epsilon_at(constant, 10**6) == 0.1
    decaying = TrainConfig(epsilon=0.1, epsilon_start=1.0, epsilon_decay=1_000)
    assert epsilon_at(decaying, 0) == 1.0
    assert epsilon_at(decaying, 500) == pytest.approx(0.55)
    assert epsilon_at(decaying, 1_000) == epsilon_at(decaying, 5_000) == 0.1


def test_beta_rises_linearly_to_the_cap():
    from hybrid.learn.schedules import beta_at

    config = TrainConfig(iterations=1_000, beta_start=0.5, beta_end=1.0)
    assert beta_at(config, 0) == 0.5
    assert beta_at(config, 500) == pytest.approx(0.75)
    assert beta_at(config, 1_000) == beta_at(config, 3_000) == 1.0
    with pytest.raises(UsageError, match="epsilon_start must lie in"):
        TrainConfig(epsilon_start=1.5)


def test_optimal_policy_stop_rule(corridor):
    """hybrid's best options, started everywhere, stop at the optimal-policy rule on the corridor in
    each of three seeds, and the policy check then finds the greedy policy optimal from at least
    95 % of the reachable states (in these runs: 100 % after about 200 iterations)."""
    from hybrid.learn.check import check_policy

    for seed in range(3):
        config = TrainConfig(
            iterations=8_000,
            seed=seed,
            stop="optimal-policy",
            reward="pbr",
            estimate="mean",
            starts="reachable",
            demonstrations=10,
        )
        result = train(corridor, config)
        assert result.stopped == "optimal-policy", f"seed {seed}"
        assert check_policy(corridor, result.agent).optimal >= 0.95, f"seed {seed}"


# -- action choice ------------------------------------------------------------------------------


def test_masks_restrict_greedy_and_random_choices(boil_water_paper):
    from hybrid.env import HybridEnv
    from hybrid.learn.policy import ActionChooser

    env = HybridEnv(boil_water_paper, groups="grounded")
    _, info = env.reset()
    groups = env.groups
    total = sum(groups.sizes)
    slices, start = [], 0
    for size in groups.sizes:
        slices.append(slice(start, start + size))
        start += size
    rng = np.random.default_rng(0)
    applicable = set(np.flatnonzero(info["operator_mask"]).tolist())
    for mask in ("grounded", "applicable"):
        chooser = ActionChooser(groups, tuple(slices), mask)
        allowed = chooser.allowed(info["operator_mask"])
        for trial in range(50):
            q = rng.normal(size=total)
            for action in (chooser.greedy(q, allowed), chooser.random(rng, allowed)):
                operator = groups.decode(action)
                assert operator is not None, (mask, trial)
                if mask == "applicable":
                    assert operator in applicable
    # unmasked, the greedy choice is each group's argmax, grounded or not
    chooser = ActionChooser(groups, tuple(slices), "none")
    q = np.zeros(total)
    q[slices[0].start + 1] = 1.0  # grasp
    q[slices[1].start + 0] = 1.0  # sink: (grasp sink) names no ground operator
    action = chooser.greedy(q, None)
    assert groups.describe(action) == "(grasp sink)" and groups.decode(action) is None


def test_grounded_groups_keep_only_used_values(boil_water_paper):
    from hybrid.model.encode import ActionGroups

    typed, grounded = ActionGroups.of(boil_water_paper), ActionGroups.of(boil_water_paper, values="grounded")
    assert typed.sizes == (13, 8, 8, 2) and grounded.sizes == (5, 3, 2, 1)
    for op in range(len(boil_water_paper.operators)):  # every operator still has its code
        assert grounded.decode(grounded.encode(op)) == op


# -- demonstrations -------------------------------------------------------------------------------


def test_demonstrations_are_optimal_plans_reference_first(corridor):
    from hybrid.learn.agent import Agent
    from hybrid.learn.demos import add_demonstrations, demonstration_plans
    from hybrid.learn.dqn import environment_for
    from hybrid.learn.memory import UniformReplay
    from hybrid.planning.exact import explore
    from hybrid.sim import simulator_of

    space = explore(corridor)
    plans = demonstration_plans(corridor, 4, seed=3)
    assert len(plans) == 4 and plans[0][0] == corridor.initial_state
    assert len({start for start, _ in plans}) == 4
    for start, ops in plans:
        state = start
        for op in ops:
            state = simulator_of(corridor).successor(state, op)
        assert corridor.goal_reached(state) and len(ops) == space.distances[start]
    assert plans == demonstration_plans(corridor, 4, seed=3)

    config = TrainConfig()
    env = environment_for(corridor, config)
    agent = Agent(corridor, env.groups, config, torch.Generator().manual_seed(0))
    memory = UniformReplay(100, agent.encoder.size, len(agent.chooser.sizes))
    assert add_demonstrations(memory, env, agent, plans) == len(memory) == sum(len(p) for _, p in plans)


def test_margin_loss_is_zero_once_the_demonstrated_value_leads_by_the_margin():
    from hybrid.learn.targets import DEMO_MARGIN, GroupIndex, margin_loss

    index = GroupIndex.of((3, 2))
    actions = torch.tensor([[1, 0], [2, 1]])
    used = torch.tensor([[True, True], [True, False]])
    # row 0: group 0 leads by 1.0 > margin, group 1 trails by 0.5; row 1: group 0 leads by 0.3
    q = torch.tensor([[0.0, 1.0, -0.5, 0.0, 0.5], [0.0, 0.1, 0.4, 9.0, 0.0]])
    expected = ((0.5 + DEMO_MARGIN) + (DEMO_MARGIN - 0.3)) / 2  # row 1's group 1 is unused
    assert margin_loss(index, q, actions, used).item() == pytest.approx(expected)
    leading = torch.tensor([[0.0, 2.0, 0.0, 2.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]])
    assert margin_loss(index, leading, actions, used).item() == 0.0


def test_kept_demonstrations_and_the_margin_loss_learn_from_the_planner(boil_water_paper, tmp_path):
    """The paper's configuration with DQfD's two ideas: optimal on boil-water-paper within 2,000
    iterations in each of three seeds (the paper's configuration alone: 3 of 10 within 50K); a
    paused run with them resumes exactly."""
    options = {"demonstrations": 10, "demo_batch": 16, "margin": 1.0}
    for seed in range(3):
        result = train(boil_water_paper, TrainConfig(iterations=2_000, seed=seed, **options))
        assert result.stopped == "first-optimal", f"seed {seed}"
    config = TrainConfig(iterations=1_200, seed=5, stop="none", memory="per", checkpoint_every=400, **options)
    train(boil_water_paper, config, out=tmp_path / "full")
    train(boil_water_paper, config, out=tmp_path / "part", pause_at=600)
    train(boil_water_paper, config, out=tmp_path / "part", resume=True)
    assert (tmp_path / "part" / "metrics.jsonl").read_text() == (
        tmp_path / "full" / "metrics.jsonl"
    ).read_text()


def test_demonstration_options_need_what_they_draw_on():
    with pytest.raises(UsageError, match="demo_batch draws from the demonstrations"):
        TrainConfig(demo_batch=8)
    with pytest.raises(UsageError, match="margin loss acts on the demonstration batch"):
        TrainConfig(demonstrations=5, margin=1.0)
    with pytest.raises(UsageError, match="margin must be at least 0"):
        TrainConfig(demonstrations=5, demo_batch=4, margin=-1.0)


# -- per-schema heads -----------------------------------------------------------------------------


def test_per_schema_heads_map_actions_to_their_schemas_groups():
    from hybrid.learn.network_io import HeadLayout

    layout = HeadLayout.of((3, 4, 2), [1, 0, 2], "per-schema")
    # schema 0 owns one group (its position 1), schema 2 two (positions 1 and 2)
    assert layout.sizes == (3, 4, 4, 2)
    actions = torch.tensor([[2, 3, 1], [0, 2, 0], [1, 0, 0]])
    used = torch.tensor([[True, True, True], [True, True, False], [True, False, False]])
    outputs, out_used = layout.outputs(actions, used)
    assert out_used.tolist() == [
        [True, False, True, True],
        [True, True, False, False],
        [True, False, False, False],
    ]
    assert outputs.tolist() == [[2, 0, 3, 1], [0, 2, 0, 0], [1, 0, 0, 0]]
    shared = HeadLayout.of((3, 4, 2), [1, 0, 2], "shared")
    assert shared.sizes == (3, 4, 2) and shared.outputs(actions, used) == (actions, used)


def test_per_schema_heads_update_only_the_chosen_schemas_values(boil_water_paper):
    """An update on actions of one schema moves that schema's argument values, no other's; the
    greedy choice reads the chosen schema's own values."""
    engine = _engine(boil_water_paper, TrainConfig(heads="per-schema"))
    agent = engine.agent(0)
    groups = agent.groups
    schema = next(a for a, arity in enumerate(groups.schema_arity) if arity >= 1)
    n, g = agent.encoder.size, len(groups.sizes)
    actions = np.zeros((4, g), np.int64)
    actions[:, 0] = schema
    used = np.zeros((4, g), dtype=bool)
    used[:, : 1 + groups.schema_arity[schema]] = True
    before = agent.network.head.weight.detach().t().clone()  # a row per output
    batch = _four_transitions(n, actions, used)
    engine.update([batch])
    after = engine.agent(0).network.head.weight.detach().t()
    own = agent.chooser.slice_of(1, schema)
    assert not torch.equal(before[own][0], after[own][0])
    for other, arity in enumerate(groups.schema_arity):
        if other != schema and arity >= 1:
            assert torch.equal(
                before[agent.chooser.slice_of(1, other)], after[agent.chooser.slice_of(1, other)]
            )
    q = agent.q_one(np.ones(n, np.uint8))
    greedy = agent.chooser.greedy(q, None)
    chosen = int(greedy[0])
    for k in range(1, 1 + groups.schema_arity[chosen]):
        assert greedy[k] == int(np.argmax(q[agent.chooser.slice_of(k, chosen)]))


def test_per_schema_heads_learn_the_corridor(corridor):
    result = train(corridor, TrainConfig(iterations=6_000, seed=0, heads="per-schema"))
    assert result.success and result.optimal


def test_tensor_input_is_the_full_tensor_network_computed_compactly(boil_water_paper):
    """The paper's tensor input: the network keeps only the first-layer columns of reachable atoms
    (the other inputs are 0 in every state). Its weights are the full network's for the same seed,
    its Q values and an Adam step agree with the full network's on the scattered tensor, and the
    full network's other columns never move."""
    from hybrid.learn.agent import Agent
    from hybrid.model.encode import ActionGroups

    groups = ActionGroups.of(boil_water_paper)
    agent = Agent(
        boil_water_paper, groups, TrainConfig(observation="tensor"), torch.Generator().manual_seed(5)
    )
    encoder, compact = agent.encoder, agent.network
    assert encoder.size == len(boil_water_paper.atoms) < encoder.tensor_size == 640  # docs/learning.md
    full = FactoredQNetwork(encoder.tensor_size, agent.heads.sizes, 2, 128, torch.Generator().manual_seed(5))
    columns = torch.from_numpy(encoder.columns)
    assert torch.equal(full._linears[0].weight[columns], compact._linears[0].weight)
    for mine, theirs in list(zip(compact.parameters(), full.parameters(), strict=True))[1:]:
        assert torch.equal(mine, theirs)
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2, size=(32, encoder.size)).astype(np.uint8)
    x_compact = torch.from_numpy(encoder(bits)).float()
    x_full = torch.from_numpy(encoder.tensor(bits)).float()
    assert torch.allclose(compact(x_compact), full(x_full), atol=1e-6)
    targets = torch.from_numpy(rng.normal(size=(32, sum(agent.heads.sizes)))).float()
    before = full._linears[0].weight.detach().clone()
    for network, x in ((compact, x_compact), (full, x_full)):
        optimizer = torch.optim.Adam(network.parameters(), lr=1e-3)
        for _ in range(3):
            optimizer.zero_grad()
            ((network(x) - targets) ** 2).mean().backward()
            optimizer.step()
    assert torch.allclose(full._linears[0].weight[columns], compact._linears[0].weight, atol=1e-6)
    others = torch.ones(encoder.tensor_size, dtype=torch.bool)
    others[columns] = False
    assert torch.equal(full._linears[0].weight[others], before[others])
    with pytest.raises(ValueError, match="no tensor"):
        Agent(boil_water_paper, groups, TrainConfig(), torch.Generator()).encoder.tensor(bits)


def test_heuristic_reward_shapes_by_lmcut_and_keeps_the_terminal_optimum():
    """reward hpbr: Phi(s) = -0.1 LM-cut(s). Each step pays -0.01 + 0.9 Phi(s') - Phi(s) (the goal
    step 1 - 0.01 - Phi(s)); by Ng et al.'s theorem the exact optimal value is the terminal one
    minus Phi, from every state, so the optimal policies are the terminal reward's."""
    from hybrid.env import HybridEnv
    from hybrid.planning.exact import explore, optimal_values
    from hybrid.planning.heuristics import lmcut
    from hybrid.registry import plan

    task = load_task(*project_paths("kitchen", "boil-water-paper"))
    h = lmcut(task)
    env = HybridEnv(task, reward="heuristic")
    env.reset()
    state = task.initial_state
    for op in plan(task, "astar").plan:
        _, reward, terminated, _, _ = env.step_operator(op)
        after = env.state
        phi_before, phi_after = -0.1 * h(state), -0.1 * h(after)
        expected = 1.0 - 0.01 - phi_before if terminated else -0.01 + 0.9 * phi_after - phi_before
        assert reward == pytest.approx(expected)
        assert not terminated or h(after) == 0
        state = after
    space = explore(task)
    shaped = optimal_values(space, reward="heuristic").state_values
    terminal = optimal_values(space, reward="terminal").state_values
    for s in space.states:
        if not task.goal_reached(s):
            assert shaped[s] == pytest.approx(terminal[s] - (-0.1 * h(s)), abs=1e-9)
    assert TrainConfig(reward="hpbr").env_reward == "heuristic"


def test_a_checkpoint_of_an_older_learner_is_refused(corridor, tmp_path):
    """Checkpoints without the weight layout (nn.Linear's, before the one engine) are refused with
    a HybridError that says to train again; a run folder without trainer.pt cannot be resumed."""
    from hybrid.errors import InputFileError
    from hybrid.learn.dqn import load_run

    config = TrainConfig(iterations=100, stop="none")
    train(corridor, config, out=tmp_path / "run")
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)
    torch.save({"network": state["network"]}, tmp_path / "run" / "checkpoint.pt")
    with pytest.raises(InputFileError, match="older learner"):
        load_run(tmp_path / "run")
    (tmp_path / "run" / "trainer.pt").unlink()
    with pytest.raises(InputFileError, match="no checkpoint to resume from"):
        train(corridor, config, out=tmp_path / "run", resume=True)


# The numbers the code before the one-learner refactor (issue 23) gave on this machine's CPU for
# `hybrid train kitchen boil-water-paper --iterations 3000 --seed 0` and for a run through the
# options' paths (PBR, Double DQN, the applicable mask, random starts, epsilon decay): the
# iterations, episodes, first success, final plan and a digest of every record but the Q values.
# Any change to the arithmetic or the random draws of either engine changes them.
PINNED_RUNS = {
    "paper-default-3000": (
        {"iterations": 3000, "seed": 0},
        (
            3000,
            8,
            None,
            None,
            ["(move_to stove)", "(move_to kettle)", "(turn_sink_knob)"],
            "b0ad079ea26e53a0",
        ),
    ),
    "pbr-double-applicable-random": (
        {
            "iterations": 1500,
            "stop": "none",
            "reward": "pbr",
            "double": True,
            "mask": "applicable",
            "starts": "random",
            "seed": 2,
            "epsilon_start": 1.0,
            "epsilon_decay": 500,
        },
        (
            1500,
            145,
            300,
            None,
            ["(move_to stove)", "(turn_stove_fire2)", "(move_to kettle)", "(move_to stove)"],
            "25fc1b381f7e5604",
        ),
    ),
}


@pytest.mark.parametrize("name", list(PINNED_RUNS))
def test_runs_give_the_pinned_numbers(boil_water_paper, name):
    import hashlib
    import json

    from hybrid.learn.runs import MemoryLog

    options, expected = PINNED_RUNS[name]
    log = MemoryLog()
    result = train(boil_water_paper, TrainConfig(**options), log=log)
    plain = [{k: v for k, v in record.items() if k != "values"} for record in log.records]
    digest = hashlib.sha256(json.dumps(plain).encode()).hexdigest()[:16]
    got = (
        result.iterations,
        result.episodes,
        result.first_success_iteration,
        result.first_optimal_iteration,
        result.plan,
        digest,
    )
    assert got == expected


def test_networks_are_plug_ins(boil_water_paper, monkeypatch):
    """Every registered network builds from (task, groups, config, generator) into what the
    QNetwork protocol names; the agent takes whatever the registry's builder gives and trains it."""
    from hybrid.learn import nets
    from hybrid.learn.agent import Agent
    from hybrid.learn.dqn import environment_for

    env = environment_for(boil_water_paper, TrainConfig())
    for name in nets.NETWORKS:
        network = nets.build_network(
            boil_water_paper, env.groups, TrainConfig(net=name), torch.Generator().manual_seed(0)
        )
        for attribute in ("encoder", "heads", "group_slices", "stackable", "chooser"):
            assert hasattr(network, attribute), (name, attribute)
        q = network(torch.zeros((2, network.encoder.size)))
        assert q.shape == (2, sum(network.heads.sizes)) == (2, network.group_slices[-1].stop)
    built = []

    def spy(*args):
        built.append(nets.FlatQNetwork(*args, hidden_layers=1))
        return built[-1]

    monkeypatch.setitem(nets.NETWORKS, "drl2", spy)
    result = train(boil_water_paper, TrainConfig(iterations=200, stop="none"))
    assert built == [result.agent.network] and len(result.agent.network.layers()) == 2
    assert isinstance(result.agent, Agent) and result.iterations == 200


def test_a_network_the_engine_does_not_stack_trains_as_it_is(boil_water_paper, monkeypatch):
    """A plug-in that is not stackable (a relational network, say) is trained by the same engine as
    one module (one agent a batch), and gives what the stacked flat network gives."""
    from hybrid.learn import nets
    from hybrid.learn.batched import batch_key
    from hybrid.learn.runs import MemoryLog

    config = TrainConfig(iterations=300, stop="none", test_every=1, source="target", target_update=50)
    stacked_log = MemoryLog()
    stacked = train(boil_water_paper, config, log=stacked_log)

    class Unstacked(nets.FlatQNetwork):
        stackable = False

    monkeypatch.setitem(nets.NETWORKS, "drl2", lambda *args: Unstacked(*args, hidden_layers=2))
    assert batch_key(config) != batch_key(dataclasses.replace(config, seed=1))
    log = MemoryLog()
    result = train(boil_water_paper, config, log=log)
    assert isinstance(result.agent.network, Unstacked)
    assert log.records == stacked_log.records and result.plan == stacked.plan
    for a, b in zip(result.agent.network.parameters(), stacked.agent.network.parameters(), strict=True):
        assert torch.equal(a, b)


def test_each_agents_next_state_values_are_its_own():
    """The rows of K agents with their own estimates and Double DQN settings get exactly the
    values next_state_values gives each agent's batch alone (one agent is K = 1)."""
    from hybrid.learn.targets import agents_next_state_values

    index = GroupIndex.of((3, 2, 2))
    generator = torch.Generator().manual_seed(0)
    size, settings = 5, [("local", False), ("global", True), ("global", False), ("local", True)]
    q_next = torch.randn(size * len(settings), 7, generator=generator)
    online = torch.randn(size * len(settings), 7, generator=generator)
    used = torch.rand(size * len(settings), 3, generator=generator) > 0.3
    used[:, 0] = True
    values = agents_next_state_values(
        index, q_next, used, [e for e, _ in settings], [d for _, d in settings], online
    )
    for k, (estimate, double) in enumerate(settings):
        rows = slice(k * size, (k + 1) * size)
        alone = next_state_values(index, q_next[rows], used[rows], estimate, online[rows] if double else None)
        assert torch.equal(values[rows], alone)
        one = agents_next_state_values(index, q_next[rows], used[rows], [estimate], [double], online[rows])
        assert torch.equal(one, alone)
