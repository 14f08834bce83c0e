"""Replay memories for the learners: uniform (UER) and rank-based prioritized replay (PER).

Both hold transitions in preallocated numpy arrays (a ring of ``capacity`` slots) and hand the
learner a :class:`Batch`. The rank-based memory follows Schaul et al. (2016) as Zamani et al.
(2018) use it:

* a transition's priority is its TD error (the learner passes the mean over the groups its action
  used, the paper's eq. 10); its rank is its place in a binary max-heap of priorities, which stands
  in for the sorted order and is re-sorted exactly every ``resort_every`` (1,000) additions;
* rank r is drawn with probability P(r) = r^-alpha / sum_k k^-alpha (alpha 0.7), stratified: the
  batch's k draws come one from each of k segments of equal probability mass; within a segment
  the draw follows P exactly (inverse CDF);
* importance weights (N P)^-beta are divided by the largest possible weight, that of rank N;
* new transitions enter at the top of the heap with the largest priority seen so far; sampled
  transitions get their new priorities right after the update (:meth:`update_priorities`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np


class Batch(NamedTuple):
    """A sampled batch. ``actions`` holds each group's value (0 where unused), ``used`` which groups
    the action used, ``weights`` the importance weights (ones for uniform replay)."""

    observations: np.ndarray
    actions: np.ndarray
    used: np.ndarray
    rewards: np.ndarray
    next_observations: np.ndarray
    terminated: np.ndarray
    weights: np.ndarray
    indices: np.ndarray

    def joined(self, other: Batch) -> Batch:
        """This batch's rows, then ``other``'s."""
        return Batch(*(np.concatenate((mine, theirs)) for mine, theirs in zip(self, other, strict=True)))


def uniform_slots(rng: np.random.Generator, size: int, batch_size: int) -> np.ndarray:
    """Uniform replay's draw: ``batch_size`` slots of a memory holding ``size``, with replacement."""
    return rng.integers(0, size, size=batch_size)


class UniformReplay:
    """Uniform experience replay (UER): every stored transition equally likely, with replacement."""

    prioritized = False

    def __init__(self, capacity: int, observation_size: int, n_groups: int):
        if capacity < 1:
            raise ValueError("replay capacity must be at least 1")
        self.capacity = capacity
        self.observations = np.zeros((capacity, observation_size), dtype=np.uint8)
        self.next_observations = np.zeros((capacity, observation_size), dtype=np.uint8)
        self.actions = np.zeros((capacity, n_groups), dtype=np.int64)
        self.used = np.zeros((capacity, n_groups), dtype=bool)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=bool)
        self.size = 0
        self.next_slot = 0

    def __len__(self) -> int:
        return self.size

    def add(self, observation, action, used, reward: float, next_observation, terminated: bool) -> int:
        """Store a transition in the oldest slot; returns the slot."""
        slot = self.next_slot
        self.observations[slot] = observation
        self.next_observations[slot] = next_observation
        self.actions[slot] = action
        self.used[slot] = used
        self.rewards[slot] = reward
        self.terminated[slot] = terminated
        self.next_slot = (slot + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return slot

    def _batch(self, indices: np.ndarray, weights: np.ndarray) -> Batch:
        return Batch(
            self.observations[indices],
            self.actions[indices],
            self.used[indices],
            self.rewards[indices],
            self.next_observations[indices],
            self.terminated[indices],
            weights,
            indices,
        )

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float = 1.0) -> Batch:
        indices = uniform_slots(rng, self.size, batch_size)
        return self._batch(indices, np.ones(batch_size, dtype=np.float32))

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Uniform replay keeps no priorities."""

    def state_dict(self) -> dict:
        names = ("observations", "next_observations", "actions", "used", "rewards", "terminated")
        out = {name: getattr(self, name)[: self.size].copy() for name in names}
        out.update(size=self.size, next_slot=self.next_slot)
        return out

    def load_state_dict(self, state: dict) -> None:
        size = int(state["size"])
        for name in ("observations", "next_observations", "actions", "used", "rewards", "terminated"):
            getattr(self, name)[:size] = state[name]
        self.size, self.next_slot = size, int(state["next_slot"])


try:
    from numba import njit
except ImportError:  # numba comes with hybrid[learn]; without it the same code runs as Python

    def njit(*args, **kwargs):
        return args[0] if args and callable(args[0]) else (lambda function: function)


# The heap's sifts, compiled (numba): heap[position] = slot, position[slot] = its place (-1: not in
# the heap), priority[slot] = its priority. They move a hole rather than swapping pairs: the slot
# being sifted is written once, at the end; every other slot lands where the pairwise swaps would
# have put it.
@njit(cache=True)
def _sift_up(heap, position, priority, i, to_top):
    slot = heap[i]
    value = priority[slot]
    while i > 0:
        parent = (i - 1) >> 1
        above = heap[parent]
        if value > priority[above] or (to_top and value >= priority[above]):
            heap[i] = above
            position[above] = i
            i = parent
        else:
            break
    heap[i] = slot
    position[slot] = i


@njit(cache=True)
def _sift_down(heap, position, priority, i, n):
    slot = heap[i]
    value = priority[slot]
    while True:
        left = 2 * i + 1
        if left >= n:
            break
        best = left
        right = left + 1
        if right < n and priority[heap[right]] > priority[heap[left]]:
            best = right
        below = heap[best]
        if priority[below] > value:
            heap[i] = below
            position[below] = i
            i = best
        else:
            break
    heap[i] = slot
    position[slot] = i


@njit(cache=True)
def _enter_at_top(heap, position, priority, n, slot, max_priority):
    """``slot`` enters (or re-enters) with ``max_priority`` and rises to the top; the new size."""
    priority[slot] = max_priority
    if position[slot] < 0:
        position[slot] = n
        heap[n] = slot
        n += 1
    _sift_up(heap, position, priority, position[slot], True)
    return n


@njit(cache=True)
def _set_priorities(heap, position, priority, n, slots, values, max_priority):
    """New priorities, one after another, each sifted to its place; the new largest priority."""
    for k in range(slots.shape[0]):
        slot = slots[k]
        value = values[k]
        old = priority[slot]
        priority[slot] = value
        if value > max_priority:
            max_priority = value
        if value > old:
            _sift_up(heap, position, priority, position[slot], False)
        elif value < old:
            _sift_down(heap, position, priority, position[slot], n)
    return max_priority


class RankHeap:
    """Rank-based PER's priorities and binary max-heap over the slots of a ring of ``capacity``
    (the transitions live elsewhere: in :class:`RankBasedReplay`, or side by side for K agents in
    :class:`StackedReplay`). :meth:`draw` is its sampling; :func:`prioritized_draws` draws for
    several heaps at once."""

    def __init__(self, capacity: int, alpha: float = 0.7, resort_every: int = 1_000):
        self.capacity = capacity
        self.alpha = alpha
        self.resort_every = resort_every
        self.priority = np.zeros(capacity, dtype=np.float64)
        self.slots = np.zeros(capacity, dtype=np.int64)  # slots[position] = slot; [0] the highest
        self.heap_size = 0
        self.position = np.full(capacity, -1, dtype=np.int64)  # slot -> position in the heap
        self.max_priority = 1.0
        self.additions = 0
        rank_weight = np.arange(1, capacity + 1, dtype=np.float64) ** -alpha
        self._rank_weight = rank_weight
        self._cdf = np.cumsum(rank_weight)

    @property
    def heap(self) -> list[int]:
        """The slots in heap order, highest priority first (a copy)."""
        return self.slots[: self.heap_size].tolist()

    def resort(self) -> None:
        """Sort the heap by priority (a sorted array is a valid heap): ranks become exact. A stable
        sort, so equal priorities keep their order."""
        live = self.slots[: self.heap_size]
        live[:] = live[np.argsort(-self.priority[live], kind="stable")]
        self.position[live] = np.arange(self.heap_size)

    def enter_at_top(self, slot: int) -> None:
        """A transition just stored in ``slot`` enters the heap with the largest priority seen;
        every ``resort_every`` additions the heap is re-sorted."""
        self.heap_size = int(
            _enter_at_top(self.slots, self.position, self.priority, self.heap_size, slot, self.max_priority)
        )
        self.additions += 1
        if self.additions % self.resort_every == 0:
            self.resort()

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        self.max_priority = float(
            _set_priorities(
                self.slots,
                self.position,
                self.priority,
                self.heap_size,
                np.asarray(indices, dtype=np.int64),
                np.asarray(priorities, dtype=np.float64),
                self.max_priority,
            )
        )

    def rank_probabilities(self, n: int) -> np.ndarray:
        """P(rank) for ranks 1..n (n: the memory's size)."""
        return self._rank_weight[:n] / self._cdf[n - 1]

    def draw(self, uniforms: np.ndarray, n: int, beta: float) -> tuple[np.ndarray, np.ndarray]:
        """This heap's stratified draw from a memory of ``n`` transitions (``uniforms``: one
        number in [0, 1) per batch row): the slots and their importance weights."""
        slots, weights = prioritized_draws([self], uniforms[None, :], n, [beta])
        return slots[0], weights[0]

    def heap_state(self) -> dict:
        return {
            "heap": self.slots[: self.heap_size].copy(),
            "max_priority": self.max_priority,
            "additions": self.additions,
        }

    def load_heap_state(self, state: dict) -> None:
        order = np.asarray(state["heap"], dtype=np.int64)
        self.heap_size = len(order)
        self.slots[: self.heap_size] = order
        self.position[:] = -1
        self.position[order] = np.arange(self.heap_size)
        self.max_priority = float(state["max_priority"])
        self.additions = int(state["additions"])


def prioritized_draws(
    heaps: Sequence[RankHeap], uniforms: np.ndarray, n: int, betas: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Rank-based PER's draw for K memories of ``n`` transitions each (see the module docstring):
    ``uniforms`` (K, batch) holds each memory's own numbers in [0, 1) (its ``rng.random(batch)``);
    returns the (K, batch) slots and float32 importance weights (each memory's ``beta``). Heaps
    that share alpha share the rank distribution, so their ranks are one search."""
    k, size = uniforms.shape
    slots = np.empty((k, size), dtype=np.int64)
    weights = np.empty((k, size), dtype=np.float32)
    by_alpha: dict[float, list[int]] = {}
    for row, heap in enumerate(heaps):
        by_alpha.setdefault(heap.alpha, []).append(row)
    for rows in by_alpha.values():
        first = heaps[rows[0]]
        cdf, rank_weight = first._cdf, first._rank_weight
        total = cdf[n - 1]
        targets = (np.arange(size) + uniforms[rows]) * (total / size)  # one draw in each stratum
        ranks = np.minimum(np.searchsorted(cdf[:n], targets, side="right"), n - 1)
        scaled = n * (rank_weight[ranks] / total)  # N P(rank)
        floor = n * rank_weight[n - 1] / total  # rank n has the largest weight
        for row, row_ranks, row_scaled in zip(rows, ranks, scaled, strict=True):
            beta = betas[row]
            w = row_scaled**-beta
            w /= floor**-beta
            slots[row] = heaps[row].slots[row_ranks]
            weights[row] = w.astype(np.float32)
    return slots, weights


class RankBasedReplay(UniformReplay, RankHeap):
    """Rank-based prioritized replay (PER); see the module docstring."""

    prioritized = True

    def __init__(
        self,
        capacity: int,
        observation_size: int,
        n_groups: int,
        alpha: float = 0.7,
        resort_every: int = 1_000,
    ):
        UniformReplay.__init__(self, capacity, observation_size, n_groups)
        RankHeap.__init__(self, capacity, alpha, resort_every)

    def add(self, observation, action, used, reward: float, next_observation, terminated: bool) -> int:
        slot = super().add(observation, action, used, reward, next_observation, terminated)
        self.enter_at_top(slot)
        return slot

    def rank_probabilities(self, n: int | None = None) -> np.ndarray:
        """P(rank) for ranks 1..n (n: the memory's size)."""
        return RankHeap.rank_probabilities(self, self.size if n is None else n)

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float = 1.0) -> Batch:
        slots, weights = self.draw(rng.random(batch_size), self.size, beta)
        return self._batch(slots, weights)

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        RankHeap.update_priorities(self, indices, priorities)

    def state_dict(self) -> dict:
        out = super().state_dict()
        out.update(priority=self.priority[: self.size].copy(), **self.heap_state())
        return out

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.priority[:] = 0.0
        self.priority[: self.size] = state["priority"]
        self.load_heap_state(state)


class StackedReplay:
    """K agents' ring memories side by side, for the K-agent engine (hybrid.learn.batched): states
    packed into 64-bit words (so that K large memories fit), one slot written for every agent at
    each step, and for each agent either uniform replay (``heaps[k]`` None) or rank-based PER (its
    :class:`RankHeap` over the same ring). Each agent draws what its own :class:`UniformReplay` or
    :class:`RankBasedReplay` would draw with its generator."""

    def __init__(self, capacity: int, words: int, n_groups: int, heaps: Sequence[RankHeap | None]):
        k = len(heaps)
        self.capacity = capacity
        self.heaps = list(heaps)
        self.states = np.zeros((k, capacity, words), dtype=np.uint64)
        self.next_states = np.zeros((k, capacity, words), dtype=np.uint64)
        self.actions = np.zeros((k, capacity, n_groups), dtype=np.int32)
        self.used = np.zeros((k, capacity, n_groups), dtype=bool)
        self.rewards = np.zeros((k, capacity), dtype=np.float32)
        self.terminated = np.zeros((k, capacity), dtype=bool)
        self.size = 0
        self.next_slot = 0

    def __len__(self) -> int:
        return self.size

    def add(self, states, actions, used, rewards, next_states, terminated) -> int:
        """One transition per agent (rows in the agents' order) into the oldest slot; the slot."""
        slot = self.next_slot
        self.states[:, slot] = states
        self.next_states[:, slot] = next_states
        self.actions[:, slot] = actions
        self.used[:, slot] = used
        self.rewards[:, slot] = rewards
        self.terminated[:, slot] = terminated
        self.next_slot = (slot + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        for heap in self.heaps:
            if heap is not None:
                heap.enter_at_top(slot)
        return slot

    def draw(
        self, rngs: Sequence[np.random.Generator], batch_size: int, betas: Sequence[float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each agent's batch: (K, batch) slots and float32 importance weights (ones for UER)."""
        n, k = self.size, len(self.heaps)
        indices = np.empty((k, batch_size), dtype=np.int64)
        weights = np.ones((k, batch_size), dtype=np.float32)
        prioritized = [i for i, heap in enumerate(self.heaps) if heap is not None]
        for i, heap in enumerate(self.heaps):
            if heap is None:
                indices[i] = uniform_slots(rngs[i], n, batch_size)
        if prioritized:
            uniforms = np.stack([rngs[i].random(batch_size) for i in prioritized])
            slots, drawn = prioritized_draws(
                [self.heaps[i] for i in prioritized], uniforms, n, [betas[i] for i in prioritized]
            )
            indices[prioritized], weights[prioritized] = slots, drawn
        return indices, weights

    def gather(self, indices: np.ndarray) -> tuple[np.ndarray, ...]:
        """The drawn transitions, (K, batch, ...) each: packed states, packed next states, actions
        (int64), used groups, rewards, terminated."""
        rows = np.arange(len(indices))[:, None]
        return (
            self.states[rows, indices],
            self.next_states[rows, indices],
            self.actions[rows, indices].astype(np.int64),
            self.used[rows, indices],
            self.rewards[rows, indices],
            self.terminated[rows, indices],
        )

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """The PER agents' new priorities of the slots they drew (UER agents keep none)."""
        for heap, agent_indices, agent_priorities in zip(self.heaps, indices, priorities, strict=True):
            if heap is not None:
                heap.update_priorities(agent_indices, agent_priorities)

    def keep(self, rows: Sequence[int]) -> None:
        """Keep only the memories of agents ``rows`` (the others have left)."""
        keep = np.asarray(rows, dtype=np.int64)
        for name in ("states", "next_states", "actions", "used", "rewards", "terminated"):
            setattr(self, name, getattr(self, name)[keep])
        self.heaps = [self.heaps[i] for i in rows]


# name -> memory class (the CLI's --memory choices)
MEMORIES: dict[str, type[UniformReplay]] = {"uer": UniformReplay, "per": RankBasedReplay}
