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


@njit(cache=True)
def _enter_at_top_rows(heaps, positions, priorities, sizes, slot, max_priorities):
    """:func:`_enter_at_top` for every row (one heap a row), in one call."""
    for k in range(heaps.shape[0]):
        sizes[k] = _enter_at_top(heaps[k], positions[k], priorities[k], sizes[k], slot, max_priorities[k])


@njit(cache=True)
def _set_priorities_rows(heaps, positions, priorities, sizes, slots, values, max_priorities):
    """:func:`_set_priorities` for every row (one heap a row, its own slots and values), in one call."""
    for k in range(heaps.shape[0]):
        max_priorities[k] = _set_priorities(
            heaps[k], positions[k], priorities[k], sizes[k], slots[k], values[k], max_priorities[k]
        )


class RankHeaps:
    """K rank-based PER heaps over the slots of one ring of ``capacity`` (the K-agent memory,
    :class:`StackedReplay`): each row is what a :class:`RankHeap` holds, and every heap operation
    runs over all K rows in one compiled call (the same sifts, row by row, so each heap is what its
    own RankHeap would be)."""

    def __init__(self, capacity: int, alphas: Sequence[float], resort_every: Sequence[int]):
        k = len(alphas)
        self.capacity = capacity
        self.alphas = np.asarray(alphas, dtype=np.float64)
        self.resort_every = np.asarray(resort_every, dtype=np.int64)
        self.priority = np.zeros((k, capacity), dtype=np.float64)
        self.slots = np.zeros((k, capacity), dtype=np.int64)
        self.position = np.full((k, capacity), -1, dtype=np.int64)
        self.heap_size = np.zeros(k, dtype=np.int64)
        self.max_priority = np.ones(k, dtype=np.float64)
        self.additions = 0
        self._ranks = {float(alpha): _rank_weights(capacity, float(alpha)) for alpha in set(alphas)}

    def __len__(self) -> int:
        return len(self.alphas)

    def enter_at_top(self, slot: int) -> None:
        """:meth:`RankHeap.enter_at_top` for every heap."""
        _enter_at_top_rows(self.slots, self.position, self.priority, self.heap_size, slot, self.max_priority)
        self.additions += 1
        for k in np.flatnonzero(self.additions % self.resort_every == 0):
            live = self.slots[k, : self.heap_size[k]]
            live[:] = live[np.argsort(-self.priority[k, live], kind="stable")]
            self.position[k, live] = np.arange(self.heap_size[k])

    def update_priorities(self, slots: np.ndarray, priorities: np.ndarray) -> None:
        """Each heap's new priorities of its (K, batch) ``slots``."""
        _set_priorities_rows(
            self.slots,
            self.position,
            self.priority,
            self.heap_size,
            np.ascontiguousarray(slots, dtype=np.int64),
            np.ascontiguousarray(priorities, dtype=np.float64),
            self.max_priority,
        )

    def draw(self, uniforms: np.ndarray, n: int, betas: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Each heap's stratified draw (:func:`rank_draws`): (K, batch) slots and weights."""
        ranks, weights = np.empty(uniforms.shape, dtype=np.int64), np.empty(uniforms.shape, dtype=np.float32)
        for alpha, (rank_weight, cdf) in self._ranks.items():
            rows = np.flatnonzero(self.alphas == alpha)
            ranks[rows], weights[rows] = rank_draws(
                rank_weight, cdf, uniforms[rows], n, [betas[i] for i in rows]
            )
        return np.take_along_axis(self.slots, ranks, axis=1), weights

    def keep(self, rows: np.ndarray) -> None:
        for name in ("alphas", "resort_every", "priority", "slots", "position", "heap_size", "max_priority"):
            setattr(self, name, getattr(self, name)[rows])


def _rank_weights(capacity: int, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """r^-alpha for ranks 1..capacity, and its running sum."""
    rank_weight = np.arange(1, capacity + 1, dtype=np.float64) ** -alpha
    return rank_weight, np.cumsum(rank_weight)


def rank_draws(
    rank_weight: np.ndarray, cdf: np.ndarray, uniforms: np.ndarray, n: int, betas: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Rank-based PER's draw for memories of ``n`` transitions that share one alpha (its
    ``rank_weight`` and ``cdf``; see the module docstring): ``uniforms`` (K, batch) holds each
    memory's own numbers in [0, 1) (its ``rng.random(batch)``); returns the (K, batch) ranks
    (0: the highest priority) and float32 importance weights (each memory's ``beta``)."""
    size = uniforms.shape[1]
    total = cdf[n - 1]
    targets = (np.arange(size) + uniforms) * (total / size)  # one draw in each stratum
    ranks = np.minimum(np.searchsorted(cdf[:n], targets, side="right"), n - 1)
    scaled = n * (rank_weight[ranks] / total)  # N P(rank)
    floor = n * rank_weight[n - 1] / total  # rank n has the largest weight
    exponents = -np.asarray(betas, dtype=np.float64)[:, None]  # each memory's own beta
    weights = (scaled**exponents / floor**exponents).astype(np.float32)
    return ranks, weights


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
        self._rank_weight, self._cdf = _rank_weights(capacity, alpha)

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
    """Rank-based PER's draw for K memories of ``n`` transitions each (:func:`rank_draws`, heaps
    that share alpha in one search): the (K, batch) slots and float32 importance weights."""
    k, size = uniforms.shape
    slots = np.empty((k, size), dtype=np.int64)
    weights = np.empty((k, size), dtype=np.float32)
    by_alpha: dict[float, list[int]] = {}
    for row, heap in enumerate(heaps):
        by_alpha.setdefault(heap.alpha, []).append(row)
    for rows in by_alpha.values():
        first = heaps[rows[0]]
        ranks, weights[rows] = rank_draws(
            first._rank_weight, first._cdf, uniforms[rows], n, [betas[i] for i in rows]
        )
        for row, row_ranks in zip(rows, ranks, strict=True):
            slots[row] = heaps[row].slots[row_ranks]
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
    each step, and for each agent either uniform replay (``prioritized[k]`` None) or rank-based PER
    (``prioritized[k]``: its alpha and resort_every; the PER agents' heaps are :class:`RankHeaps`
    over the same ring). Each agent draws what its own :class:`UniformReplay` or
    :class:`RankBasedReplay` would draw with its generator."""

    def __init__(
        self, capacity: int, words: int, n_groups: int, prioritized: Sequence[tuple[float, int] | None]
    ):
        k = len(prioritized)
        self.capacity = capacity
        self.per_rows = np.array([i for i, p in enumerate(prioritized) if p is not None], dtype=np.int64)
        per = [p for p in prioritized if p is not None]
        self.heaps = RankHeaps(capacity, [a for a, _ in per], [r for _, r in per]) if per else None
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
        if self.heaps is not None:
            self.heaps.enter_at_top(slot)
        return slot

    def draw(
        self, rngs: Sequence[np.random.Generator], batch_size: int, betas: Sequence[float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each agent's batch: (K, batch) slots and float32 importance weights (ones for UER)."""
        n, k = self.size, len(rngs)
        indices = np.empty((k, batch_size), dtype=np.int64)
        weights = np.ones((k, batch_size), dtype=np.float32)
        per = set(self.per_rows.tolist())
        for i in range(k):
            if i not in per:
                indices[i] = uniform_slots(rngs[i], n, batch_size)
        if self.heaps is not None:
            rows = self.per_rows
            uniforms = np.stack([rngs[i].random(batch_size) for i in rows])
            indices[rows], weights[rows] = self.heaps.draw(uniforms, n, [betas[i] for i in rows])
        return indices, weights

    def gather(self, indices: np.ndarray) -> tuple[np.ndarray, ...]:
        """The drawn transitions, (K, batch, ...) each: packed states, packed next states, actions
        (int64), used groups, rewards, terminated."""
        k, drawn = indices.shape
        flat = (np.arange(k)[:, None] * self.capacity + indices).reshape(-1)  # (agent, slot) in one number

        def take(column: np.ndarray) -> np.ndarray:
            rows = column.reshape(k * self.capacity, *column.shape[2:]).take(flat, axis=0)
            return rows.reshape(k, drawn, *column.shape[2:])

        return (
            take(self.states),
            take(self.next_states),
            take(self.actions).astype(np.int64),
            take(self.used),
            take(self.rewards),
            take(self.terminated),
        )

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """The PER agents' new priorities of the slots they drew (UER agents keep none)."""
        if self.heaps is not None:
            self.heaps.update_priorities(indices[self.per_rows], priorities[self.per_rows])

    def keep(self, rows: Sequence[int]) -> None:
        """Keep only the memories of agents ``rows`` (the others have left)."""
        keep = np.asarray(rows, dtype=np.int64)
        for name in ("states", "next_states", "actions", "used", "rewards", "terminated"):
            setattr(self, name, getattr(self, name)[keep])
        if self.heaps is not None:
            place = {int(old): new for new, old in enumerate(rows)}
            kept = [h for h, row in enumerate(self.per_rows.tolist()) if row in place]  # heap rows
            self.heaps.keep(np.asarray(kept, dtype=np.int64))
            self.per_rows = np.array([place[int(self.per_rows[h])] for h in kept], dtype=np.int64)
            if not kept:
                self.heaps = None


# name -> memory class (the CLI's --memory choices)
MEMORIES: dict[str, type[UniformReplay]] = {"uer": UniformReplay, "per": RankBasedReplay}
