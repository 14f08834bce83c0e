"""The learner's compiled and written-out passes against the torch and numpy operations they stand in
for, bit for bit (signs of zero too): the loss's gradient against autograd's, the loss pass and the
next-state values against targets.py's torch functions, rank-based PER's compiled draw against
rank_draws, the epsilon schedule on arrays against epsilon_at, the agents' generators drawn in one
call against their own rng.random() calls. The engine's runs equal to the code
before rest on these (and on tests/test_batched.py and the pinned runs of tests/test_learn.py)."""

import numpy as np
import pytest
import torch

from hybrid.learn import memory
from hybrid.learn.config import TrainConfig
from hybrid.learn.generators import Generators
from hybrid.learn.schedules import epsilon, epsilon_at
from hybrid.learn.targets import (
    GroupIndex,
    agents_next_state_values,
    compiled_loss_rows,
    compiled_next_state_values,
    loss_and_priorities,
    loss_gradient,
    mean_absolute_errors,
    td_errors,
)

# (agents, rows a batch, group sizes): a power of two and other batch sizes, 1 to 7 groups
SHAPES = [
    (40, 32, (8, 6, 4, 2)),
    (1, 32, (4, 9)),
    (3, 30, (6, 6, 6, 2, 3)),
    (2, 7, (3,)),
    (2, 5, (1, 3, 4, 5, 6, 7, 8)),
]


def same_bits(a: torch.Tensor, b: torch.Tensor) -> bool:
    return torch.equal(a, b) and torch.equal(torch.signbit(a), torch.signbit(b))


def batches(seed: int, trials: int = 12):
    """Random batches of every shape: Q over s and s' (K, 2 x rows, total), actions, used groups
    (the first always), weights, rewards, ends and next-state values, at scales from 1e-6 to 100."""
    generator = torch.Generator().manual_seed(seed)
    for agents, size, sizes in SHAPES:
        index = GroupIndex.of(sizes)
        for _ in range(trials):
            scale = 10.0 ** torch.randint(-6, 3, (1,), generator=generator).item()
            q = torch.randn(agents, 2 * size, index.total, generator=generator) * scale
            actions = torch.stack(
                [torch.randint(0, s, (agents, size), generator=generator) for s in sizes], 2
            )
            used = torch.rand(agents, size, len(sizes), generator=generator) < 0.6
            used[..., 0] = True
            yield {
                "index": index,
                "sizes": sizes,
                "q": q,
                "actions": actions,
                "used": used,
                "weights": torch.rand(agents, size, generator=generator),
                "rewards": torch.randn(agents, size, generator=generator),
                "terminated": torch.rand(agents, size, generator=generator) < 0.2,
                "values": torch.randn(agents * size, len(sizes), generator=generator) * scale,
            }


def test_the_written_out_loss_gradient_is_autograds():
    for b in batches(0):
        agents, size = b["actions"].shape[:2]
        rows, index = agents * size, b["index"]
        q = b["q"][:, :size].reshape(rows, -1).clone().requires_grad_()
        actions, used = b["actions"].reshape(rows, -1), b["used"].reshape(rows, -1)
        rewards, terminated = b["rewards"].reshape(rows), b["terminated"].reshape(rows)
        errors = td_errors(index.taken(q, actions), rewards, terminated, b["values"], used, 0.99)
        loss, _ = loss_and_priorities(errors, used, b["weights"], agents)
        (expected,) = torch.autograd.grad(loss, q)
        with torch.no_grad():
            errors = td_errors(index.taken(q.detach(), actions), rewards, terminated, b["values"], used, 0.99)
            assert same_bits(loss_gradient(index, errors, used, b["weights"], actions, agents), expected)


@pytest.mark.skipif(compiled_loss_rows is None, reason="numba is not installed")
def test_the_compiled_loss_pass_is_the_torch_functions():
    for b in batches(1):
        agents, size = b["actions"].shape[:2]
        rows, index = agents * size, b["index"]
        q = b["q"][:, :size]  # a view, as the engine's
        actions, used = b["actions"].reshape(rows, -1), b["used"].reshape(rows, -1)
        errors = td_errors(
            index.taken(q.reshape(rows, -1), actions),
            b["rewards"].reshape(rows),
            b["terminated"].reshape(rows),
            b["values"],
            used,
            0.99,
        )
        priorities = np.empty(rows, np.float32)
        gradient = np.empty(tuple(q.shape), np.float32)
        compiled_loss_rows(
            q.numpy(),
            b["actions"].numpy(),
            index.offsets.numpy(),
            b["used"].numpy(),
            b["rewards"].numpy(),
            b["terminated"].numpy(),
            b["values"].numpy(),
            b["weights"].numpy(),
            np.float32(0.99),
            priorities,
            gradient,
        )
        assert same_bits(torch.from_numpy(priorities), mean_absolute_errors(errors, used))
        expected = loss_gradient(index, errors, used, b["weights"], actions, agents).reshape(q.shape)
        assert same_bits(torch.from_numpy(gradient), expected)


@pytest.mark.skipif(compiled_next_state_values is None, reason="numba is not installed")
def test_the_compiled_next_state_values_are_the_torch_functions():
    generator = torch.Generator().manual_seed(2)
    for trial, b in enumerate(batches(2)):
        agents, size = b["actions"].shape[:2]
        rows, index = agents * size, b["index"]
        q_next = b["q"][:, size:]
        if trial % 3 == 0:  # ties, +0 and -0 among them
            q_next = q_next.round()
        if trial % 10 == 1:
            q_next[0, 0, 0] = float("nan")
        estimates = [
            "global" if torch.rand(1, generator=generator).item() < 0.5 else "local" for _ in range(agents)
        ]
        expected = agents_next_state_values(
            index, q_next.reshape(rows, -1), b["used"].reshape(rows, -1), estimates, [False] * agents
        )
        values = np.empty((rows, len(b["sizes"])), np.float32)
        compiled_next_state_values(
            q_next.numpy(),
            index.offsets.numpy(),
            np.array(b["sizes"]),
            b["used"].numpy(),
            np.array([e == "global" for e in estimates]),
            values,
        )
        got = torch.from_numpy(values)
        assert same_bits(torch.nan_to_num(got, nan=7.5), torch.nan_to_num(expected, nan=7.5))


@pytest.mark.skipif(not memory.COMPILED, reason="numba is not installed")
def test_the_compiled_rank_draw_is_rank_draws(monkeypatch):
    rng = np.random.default_rng(3)
    for _ in range(60):
        capacity = int(rng.integers(40, 3000))
        k = int(rng.integers(1, 12))
        heaps = memory.RankHeaps(capacity, [float(rng.choice([0.7, 0.5, 0.6])) for _ in range(k)], [1000] * k)
        heaps.slots[:] = rng.integers(0, capacity, size=heaps.slots.shape)
        rows = np.sort(rng.choice(k, size=int(rng.integers(1, k + 1)), replace=False))
        sizes = rng.integers(1, capacity + 1, size=len(rows))
        uniforms, betas = rng.random((len(rows), 32)), list(rng.random(len(rows)))
        slots, weights = heaps.draw(uniforms, sizes, betas, rows)
        monkeypatch.setattr(memory, "COMPILED", False)
        expected_slots, expected_weights = heaps.draw(uniforms, sizes, betas, rows)
        monkeypatch.setattr(memory, "COMPILED", True)
        assert np.array_equal(slots, expected_slots)
        assert weights.dtype == expected_weights.dtype and np.array_equal(weights, expected_weights)


def test_the_epsilon_schedule_on_arrays_is_epsilon_at():
    configs = [
        TrainConfig(),
        TrainConfig(epsilon_start=1.0, epsilon_decay=500),
        TrainConfig(epsilon_start=0.7, epsilon_decay=333, epsilon=0.05),
    ]
    iterations = np.arange(1200)
    for config in configs:
        start = np.nan if config.epsilon_start is None else config.epsilon_start
        rates = epsilon(
            np.full(1200, config.epsilon),
            np.full(1200, start),
            np.full(1200, config.epsilon_decay),
            iterations,
        )
        assert rates.tolist() == [epsilon_at(config, int(i)) for i in iterations]
    assert epsilon_at(configs[1], 250) == 1.0 + (0.1 - 1.0) * 250 / 500


@pytest.mark.parametrize("agents", [40, 3])  # compiled, and one call each below COMPILED_FROM
def test_generators_draw_what_their_own_calls_draw(agents):
    """Epsilon draws and PER's uniforms of K generators in one call: the numbers of each one's own
    rng.random() calls, and each generator left where those calls leave it (integers drawn between)."""
    import pickle

    together = Generators([np.random.default_rng(seed) for seed in range(agents)])
    alone = [np.random.default_rng(seed) for seed in range(agents)]
    assert (together._states is not None) == (agents >= Generators.COMPILED_FROM)
    rates = np.where(np.arange(agents) % 5 == 0, 0.0, 0.3)  # a rate of 0 draws nothing
    for step in range(6):
        explore = together.below(rates)
        assert explore.tolist() == [
            rate > 0 and rng.random() < rate for rng, rate in zip(alone, rates.tolist(), strict=True)
        ]
        which = np.arange(agents)[::2] if step % 2 else np.arange(agents)
        uniforms = np.empty((len(which), 32))
        (together.subset(which) if step % 2 else together).uniforms(uniforms, np.arange(len(which)))
        assert np.array_equal(uniforms, np.stack([alone[i].random(32) for i in which.tolist()]))
        for i in range(agents):  # another kind of draw between, on either side
            assert together[i].integers(7) == alone[i].integers(7)
        if step == 2:  # a pickled copy draws on as its generators do
            together = pickle.loads(pickle.dumps(together))
    assert [g.random() for g in together.rngs] == [g.random() for g in alone]


@pytest.mark.skipif(not memory.COMPILED, reason="numba is not installed")
def test_random_actions_drawn_together_are_each_choosers_own():
    """The unmasked random actions of K generators in one compiled call (numpy's bounded integers:
    sizes of 1 draw nothing, sizes near 2**32 reject often): each agent's ActionChooser.random with
    its own generator, the same numbers and each generator left where those calls leave it."""
    from hybrid.learn.policy import ActionChooser

    agents = 12
    for sizes, arity in (((5, 1, 3, 7), (3, 0, 1, 2, 3)), ((2, 4_000_000_001, 3_000_000_000), (2, 1))):
        chooser_sizes, chooser_arity = np.array(sizes, dtype=np.int64), np.array(arity, dtype=np.int64)
        together = Generators([np.random.default_rng(seed) for seed in range(agents)])
        alone = [np.random.default_rng(seed) for seed in range(agents)]
        chooser = ActionChooser.__new__(ActionChooser)  # the random choice reads only these
        chooser.sizes, chooser.arity, chooser.n_groups, chooser.mask = (
            chooser_sizes,
            chooser_arity,
            len(sizes),
            "none",
        )
        for step in range(300):
            rows = np.arange(agents)[step % 3 :: 2]
            out = np.zeros((agents, len(sizes)), dtype=np.int64)
            assert together.random_actions(rows, chooser_sizes, chooser_arity, out)
            for i in range(agents):
                expected = chooser.random(alone[i], None) if i in rows else np.zeros(len(sizes), np.int64)
                assert out[i].tolist() == expected.tolist()
        assert [g.random() for g in together.rngs] == [g.random() for g in alone]
    few = Generators([np.random.default_rng(0)])  # below COMPILED_FROM: the caller draws
    assert not few.random_actions(np.arange(1), np.array([3]), np.array([0]), np.zeros((1, 1), np.int64))


def test_the_compiled_greedy_choice_is_numpys():
    """The unmasked greedy choice over shared heads, compiled row by row, against numpy's argmax
    over the padded groups: ties (the first), NaN (the first), -inf, an empty group."""
    from hybrid.learn.policy import compiled_greedy_unmasked_rows, greedy_unmasked

    if compiled_greedy_unmasked_rows is None:
        pytest.skip("numba is not installed")
    rng = np.random.default_rng(5)
    for sizes in ((4, 6, 3, 2), (3, 0, 5), (1, 2), (7,)):
        index = GroupIndex.of(sizes)
        padded = index.padded.numpy()
        arity = rng.integers(0, len(sizes), size=max(sizes[0], 1))
        for _ in range(40):
            q = rng.choice([-1.0, 0.0, 0.5, 2.0, -np.inf, np.nan], size=(30, index.total)).astype(np.float32)
            q[:10] = rng.standard_normal((10, index.total))
            rows = np.flatnonzero(rng.random(30) < 0.7)
            out = np.zeros((30, len(sizes)), dtype=np.int64)
            compiled_greedy_unmasked_rows(q, rows, padded, index.total, arity, out)
            expected = np.zeros_like(out)
            expected[rows] = greedy_unmasked(q[rows], padded, arity)
            assert np.array_equal(out, expected)


@pytest.mark.skipif(not memory.COMPILED, reason="numba is not installed")
def test_the_stacked_memorys_compiled_add_and_gather_are_numpys(monkeypatch):
    """StackedReplay.add in one compiled pass writes what numpy's indexed writes write, and
    gather_unpacked gives gather's columns with the states' atoms unpacked as packed_to_vectors
    unpacks them (states of two words), the states first, then the next states."""
    from hybrid.model.encode import packed_to_vectors

    rng = np.random.default_rng(2)
    agents, capacity, words, groups, atoms = 5, 40, 2, 3, 100
    both = [memory.StackedReplay(capacity, words, groups, [(0.7, 1000), None] * 2 + [None]) for _ in range(2)]
    for _ in range(70):
        columns = (
            rng.integers(0, 2**63, (agents, words)).astype(np.uint64),
            rng.integers(0, 9, (agents, groups)),
            rng.random((agents, groups)) < 0.5,
            rng.standard_normal(agents),  # float64, stored as float32
            rng.integers(0, 2**63, (agents, words)).astype(np.uint64),
            rng.random(agents) < 0.3,
        )
        both[0].add(*columns)
        monkeypatch.setattr(memory, "COMPILED", False)
        both[1].add(*columns)
        monkeypatch.setattr(memory, "COMPILED", True)
    for name in (*memory.StackedReplay.COLUMNS, "sizes", "next_slots"):
        assert np.array_equal(getattr(both[0], name), getattr(both[1], name)), name
    indices = rng.integers(0, capacity, (agents, 32))
    states, next_states, *rest = both[0].gather(indices)
    bits = np.full((agents, 64, atoms), 7.0, dtype=np.float32)
    got = both[0].gather_unpacked(indices, atoms, bits)
    packed = np.concatenate((states, next_states), axis=1).reshape(agents * 64, words)
    assert np.array_equal(bits, packed_to_vectors(packed, atoms).reshape(agents, 64, atoms))
    for a, b in zip(got, rest, strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
