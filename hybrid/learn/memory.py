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

from hybrid.learn.generators import Generators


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

    COMPILED = True
except ImportError:  # numba comes with hybrid[learn]; without it the same code runs as Python
    COMPILED = False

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
def _enter_at_top_rows(heaps, positions, priorities, sizes, slots, max_priorities):
    """:func:`_enter_at_top` for every row (one heap a row, ``slots[k]`` its slot), in one call."""
    for k in range(heaps.shape[0]):
        sizes[k] = _enter_at_top(heaps[k], positions[k], priorities[k], sizes[k], slots[k], max_priorities[k])


@njit(cache=True)
def _set_priorities_rows(heaps, positions, priorities, sizes, rows, slots, values, max_priorities):
    """:func:`_set_priorities` for the heaps ``rows`` (one heap a row; ``slots[i]`` and
    ``values[i]`` those of heap ``rows[i]``), in one call."""
    for i in range(rows.shape[0]):
        k = rows[i]
        max_priorities[k] = _set_priorities(
            heaps[k], positions[k], priorities[k], sizes[k], slots[i], values[i], max_priorities[k]
        )


@njit(cache=True)
def _add_rows(columns, slots, states, next_states, actions, used, rewards, terminated):
    """Row k's transition into slot ``slots[k]`` of memory k, every row in one pass (``columns``:
    the memory's, in :attr:`StackedReplay.COLUMNS`' order)."""
    stored_states, stored_next, stored_actions, stored_used, stored_rewards, stored_terminated = columns
    for k in range(slots.shape[0]):
        slot = slots[k]
        for w in range(states.shape[1]):
            stored_states[k, slot, w] = states[k, w]
            stored_next[k, slot, w] = next_states[k, w]
        for g in range(actions.shape[1]):
            stored_actions[k, slot, g] = actions[k, g]
            stored_used[k, slot, g] = used[k, g]
        stored_rewards[k, slot] = rewards[k]
        stored_terminated[k, slot] = terminated[k]


@njit(cache=True)
def _gather_unpacked(columns, indices, n_atoms, bits, actions, used, rewards, terminated):
    """The drawn transitions of every row (``indices`` (rows, batch) slots of each row's memory;
    ``columns`` the memory's, in :attr:`StackedReplay.COLUMNS`' order): each state's atoms as 0/1
    floats, ``bits[k, j]`` the state of draw j and ``bits[k, batch + j]`` its next state (bit i of
    word w is atom 64 w + i, as packed_to_vectors reads them); the other columns (rows, batch, ...)
    as they are stored (actions as int64)."""
    states, next_states, stored_actions, stored_used, stored_rewards, stored_terminated = columns
    drawn = indices.shape[1]
    for k in range(indices.shape[0]):
        for j in range(drawn):
            slot = indices[k, j]
            for w in range(states.shape[2]):
                state, following = states[k, slot, w], next_states[k, slot, w]
                for b in range(min(64, n_atoms - 64 * w)):
                    bits[k, j, 64 * w + b] = (state >> np.uint64(b)) & np.uint64(1)
                    bits[k, drawn + j, 64 * w + b] = (following >> np.uint64(b)) & np.uint64(1)
            for g in range(stored_actions.shape[2]):
                actions[k, j, g] = stored_actions[k, slot, g]
                used[k, j, g] = stored_used[k, slot, g]
            rewards[k, j] = stored_rewards[k, slot]
            terminated[k, j] = stored_terminated[k, slot]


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
        self.additions = np.zeros(k, dtype=np.int64)  # each heap's own count (heaps start apart)
        self._ranks = {float(alpha): _rank_weights(capacity, float(alpha)) for alpha in set(alphas)}

    def __len__(self) -> int:
        return len(self.alphas)

    def enter_at_top(self, slot: int | np.ndarray) -> None:
        """:meth:`RankHeap.enter_at_top` for every heap: one slot for all, or one per heap."""
        slots = np.asarray(slot, dtype=np.int64)
        if slots.shape != self.heap_size.shape:  # (numpy's broadcast_to costs more than the heaps' work)
            slots = np.broadcast_to(slots, self.heap_size.shape)
        _enter_at_top_rows(
            self.slots,
            self.position,
            self.priority,
            self.heap_size,
            np.ascontiguousarray(slots),
            self.max_priority,
        )
        self.additions += 1
        for k in (self.additions % self.resort_every == 0).nonzero()[0]:
            live = self.slots[k, : self.heap_size[k]]
            live[:] = live[np.argsort(-self.priority[k, live], kind="stable")]
            self.position[k, live] = np.arange(self.heap_size[k])

    def update_priorities(
        self, slots: np.ndarray, priorities: np.ndarray, rows: np.ndarray | None = None
    ) -> None:
        """The new priorities of the (heaps, batch) ``slots`` of heaps ``rows`` (default all)."""
        _set_priorities_rows(
            self.slots,
            self.position,
            self.priority,
            self.heap_size,
            np.arange(len(self.alphas)) if rows is None else np.asarray(rows, dtype=np.int64),
            np.ascontiguousarray(slots, dtype=np.int64),
            np.ascontiguousarray(priorities, dtype=np.float64),
            self.max_priority,
        )

    def draw(
        self,
        uniforms: np.ndarray,
        n: int | np.ndarray,
        betas: Sequence[float],
        rows: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The stratified draws (:func:`rank_draws`) of the heaps ``rows`` (default all), from
        memories of ``n`` transitions (one number, or one per drawing heap): (heaps, batch) slots
        and weights."""
        rows = np.arange(len(self.alphas)) if rows is None else np.asarray(rows, dtype=np.int64)
        sizes = np.asarray(n, dtype=np.int64)
        if sizes.shape != rows.shape:
            sizes = np.broadcast_to(sizes, rows.shape)
        alphas = self.alphas[rows]
        if COMPILED:  # the search, the weights and the slots in one compiled pass per alpha
            slots = np.empty(uniforms.shape, dtype=np.int64)
            weights = np.empty(uniforms.shape, dtype=np.float32)
            betas = np.asarray(betas, dtype=np.float64)
            for alpha, (rank_weight, cdf) in self._ranks.items():
                mine = (alphas == alpha).nonzero()[0]
                if len(mine) == len(rows):
                    _rank_draws_rows(
                        rank_weight, cdf, uniforms, sizes, betas, self.slots, rows, slots, weights
                    )
                elif len(mine):
                    out_slots, out_weights = slots[mine], weights[mine]
                    _rank_draws_rows(
                        rank_weight,
                        cdf,
                        np.ascontiguousarray(uniforms[mine]),
                        np.ascontiguousarray(sizes[mine]),
                        betas[mine],
                        self.slots,
                        rows[mine],
                        out_slots,
                        out_weights,
                    )
                    slots[mine], weights[mine] = out_slots, out_weights
            return slots, weights
        ranks, weights = np.empty(uniforms.shape, dtype=np.int64), np.empty(uniforms.shape, dtype=np.float32)
        for alpha, (rank_weight, cdf) in self._ranks.items():
            mine = np.flatnonzero(alphas == alpha)
            if len(mine):
                ranks[mine], weights[mine] = rank_draws(
                    rank_weight, cdf, uniforms[mine], sizes[mine], [betas[i] for i in mine]
                )
        return self.slots[rows[:, None], ranks], weights  # (no copy of the whole rows)

    def keep(self, rows: np.ndarray) -> None:
        names = (
            "alphas",
            "resort_every",
            "priority",
            "slots",
            "position",
            "heap_size",
            "max_priority",
            "additions",
        )
        for name in names:
            setattr(self, name, getattr(self, name)[rows])

    def clear(self, row: int) -> None:
        """Heap ``row`` empty, as a new RankHeap is (a run joining the batch in that row)."""
        self.priority[row] = 0.0
        self.position[row] = -1
        self.heap_size[row] = 0
        self.max_priority[row] = 1.0
        self.additions[row] = 0


def _rank_weights(capacity: int, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """r^-alpha for ranks 1..capacity, and its running sum."""
    rank_weight = np.arange(1, capacity + 1, dtype=np.float64) ** -alpha
    return rank_weight, np.cumsum(rank_weight)


@njit(cache=True)
def _rank_draws_rows(rank_weight, cdf, uniforms, sizes, betas, heaps, rows, slots, weights):
    """:func:`rank_draws` and the drawn ranks' slots for the heaps ``rows`` (one alpha's; row r's
    memory holds ``sizes[r]`` transitions, its exponent ``betas[r]``, its numbers ``uniforms[r]``),
    in one compiled pass: the same float64 operations in the same order, the rank search the
    first cdf entry above the target (numpy's side="right"); writes ``slots`` and float32
    ``weights`` (rows, batch)."""
    size = uniforms.shape[1]
    for r in range(uniforms.shape[0]):
        n = sizes[r]
        total = cdf[n - 1]
        stratum = total / size
        exponent = -betas[r]
        floor = (n * rank_weight[n - 1] / total) ** exponent  # rank n has the largest weight
        for j in range(size):
            target = (j + uniforms[r, j]) * stratum
            low, high = 0, cdf.shape[0]
            while low < high:
                middle = (low + high) >> 1
                if cdf[middle] > target:
                    high = middle
                else:
                    low = middle + 1
            rank = min(low, n - 1)
            weights[r, j] = np.float32((n * (rank_weight[rank] / total)) ** exponent / floor)
            slots[r, j] = heaps[rows[r], rank]


def rank_draws(
    rank_weight: np.ndarray,
    cdf: np.ndarray,
    uniforms: np.ndarray,
    n: int | np.ndarray,
    betas: Sequence[float],
) -> tuple[np.ndarray, np.ndarray]:
    """Rank-based PER's draw for memories of ``n`` transitions (one number, or one per memory)
    that share one alpha (its ``rank_weight`` and ``cdf``; see the module docstring): ``uniforms``
    (K, batch) holds each memory's own numbers in [0, 1) (its ``rng.random(batch)``); returns the
    (K, batch) ranks (0: the highest priority) and float32 importance weights (each memory's
    ``beta``). The search runs over the whole cdf: every target lies below ``cdf[n - 1]``, so it
    finds what a search of ``cdf[:n]`` finds."""
    size = uniforms.shape[1]
    n = np.broadcast_to(np.asarray(n, dtype=np.int64), uniforms.shape[:1])[:, None]
    total = cdf[n - 1]
    targets = (np.arange(size) + uniforms) * (total / size)  # one draw in each stratum
    ranks = np.minimum(np.searchsorted(cdf, targets.reshape(-1), side="right").reshape(targets.shape), n - 1)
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
    packed into 64-bit words (so that K large memories fit), one transition written for every agent
    at each step (each memory its own size and next slot, since a run may join the batch later
    than the others: :meth:`clear`), and for each agent either uniform replay (``prioritized[k]``
    None) or rank-based PER (``prioritized[k]``: its alpha and resort_every; the PER agents' heaps
    are :class:`RankHeaps` over the same slots). Each agent draws what its own
    :class:`UniformReplay` or :class:`RankBasedReplay` would draw with its generator."""

    COLUMNS = ("states", "next_states", "actions", "used", "rewards", "terminated")

    def __init__(
        self, capacity: int, words: int, n_groups: int, prioritized: Sequence[tuple[float, int] | None]
    ):
        k = len(prioritized)
        self.capacity = capacity
        self.prioritized = np.array([p is not None for p in prioritized])
        self.per_rows = np.flatnonzero(self.prioritized)
        per = [p for p in prioritized if p is not None]
        self.heaps = RankHeaps(capacity, [a for a, _ in per], [r for _, r in per]) if per else None
        self.states = np.zeros((k, capacity, words), dtype=np.uint64)
        self.next_states = np.zeros((k, capacity, words), dtype=np.uint64)
        self.actions = np.zeros((k, capacity, n_groups), dtype=np.int32)
        self.used = np.zeros((k, capacity, n_groups), dtype=bool)
        self.rewards = np.zeros((k, capacity), dtype=np.float32)
        self.terminated = np.zeros((k, capacity), dtype=bool)
        self.sizes = np.zeros(k, dtype=np.int64)  # each memory's transitions
        self.next_slots = np.zeros(k, dtype=np.int64)  # each memory's oldest slot

    def _compiled_columns(self) -> tuple[np.ndarray, ...]:
        """The columns as the compiled passes take them, in :attr:`COLUMNS`' order."""
        return tuple(getattr(self, name) for name in self.COLUMNS)

    def add(self, states, actions, used, rewards, next_states, terminated) -> np.ndarray:
        """One transition per agent (rows in the agents' order), each into its memory's oldest
        slot; the slots."""
        slots = self.next_slots
        if COMPILED:
            _add_rows(
                self._compiled_columns(), slots, states, next_states, actions, used, rewards, terminated
            )
        else:
            agents = np.arange(len(slots))
            for name, column in zip(
                self.COLUMNS, (states, next_states, actions, used, rewards, terminated), strict=True
            ):
                getattr(self, name)[agents, slots] = column
        if self.heaps is not None:
            self.heaps.enter_at_top(slots[self.per_rows])
        self.next_slots = (slots + 1) % self.capacity
        self.sizes = np.minimum(self.sizes + 1, self.capacity)
        return slots

    def draw(
        self,
        rngs: Sequence[np.random.Generator] | Generators,
        batch_size: int,
        betas: Sequence[float],
        rows: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The batches of agents ``rows`` (default all; ``rngs`` and ``betas`` theirs, in that
        order; :class:`~hybrid.learn.generators.Generators` draw PER's uniforms in one call):
        (rows, batch) slots and float32 importance weights (ones for UER)."""
        rows = np.arange(len(self.sizes)) if rows is None else np.asarray(rows, dtype=np.int64)
        sizes = self.sizes[rows]
        indices = np.empty((len(rows), batch_size), dtype=np.int64)
        weights = np.ones((len(rows), batch_size), dtype=np.float32)
        per = self.prioritized[rows]
        for i in (~per).nonzero()[0]:
            indices[i] = uniform_slots(rngs[i], sizes[i], batch_size)
        if self.heaps is not None and per.any():
            mine = per.nonzero()[0]
            uniforms = np.empty((len(mine), batch_size))  # each memory's own rng.random(batch_size)
            if isinstance(rngs, Generators):
                rngs.uniforms(uniforms, mine)
            else:
                for j, i in enumerate(mine):
                    rngs[i].random(out=uniforms[j])
            betas = np.asarray(betas, dtype=np.float64)
            drawn = self.heaps.draw(uniforms, sizes[mine], betas[mine], self._heap_rows(rows[mine]))
            if len(mine) == len(rows):  # every row draws from its heap
                return drawn
            indices[mine], weights[mine] = drawn
        return indices, weights

    def gather(self, indices: np.ndarray, rows: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """The drawn transitions of agents ``rows`` (default all), (rows, batch, ...) each: packed
        states, packed next states, actions (int64), used groups, rewards, terminated."""
        k, drawn = indices.shape
        agents = np.arange(k) if rows is None else np.asarray(rows, dtype=np.int64)
        flat = (agents[:, None] * self.capacity + indices).reshape(-1)  # (agent, slot) in one number
        total = len(self.sizes) * self.capacity

        def take(column: np.ndarray) -> np.ndarray:
            rows = column.reshape(total, *column.shape[2:]).take(flat, axis=0)
            return rows.reshape(k, drawn, *column.shape[2:])

        return (
            take(self.states),
            take(self.next_states),
            take(self.actions).astype(np.int64),
            take(self.used),
            take(self.rewards),
            take(self.terminated),
        )

    def gather_unpacked(
        self, indices: np.ndarray, n_atoms: int, bits: np.ndarray
    ) -> tuple[np.ndarray, ...] | None:
        """:meth:`gather` for every agent with the states' atoms unpacked, in one compiled pass:
        ``bits`` (agents, 2 x batch, n_atoms) float32 gets each drawn state's 0/1 atoms, the
        states first and then their next states; the actions (int64), used groups, rewards and
        terminated (agents, batch, ...). None without numba (use :meth:`gather`)."""
        if not COMPILED:
            return None
        k, drawn = indices.shape
        actions = np.empty((k, drawn, self.actions.shape[2]), dtype=np.int64)
        used = np.empty((k, drawn, self.used.shape[2]), dtype=bool)
        rewards = np.empty((k, drawn), dtype=np.float32)
        terminated = np.empty((k, drawn), dtype=bool)
        _gather_unpacked(
            self._compiled_columns(),
            np.ascontiguousarray(indices, dtype=np.int64),
            n_atoms,
            bits,
            actions,
            used,
            rewards,
            terminated,
        )
        return actions, used, rewards, terminated

    def update_priorities(
        self, indices: np.ndarray, priorities: np.ndarray, rows: np.ndarray | None = None
    ) -> None:
        """The new priorities of the slots that agents ``rows`` (default all) drew; UER agents keep none."""
        if self.heaps is None:
            return
        rows = np.arange(len(self.sizes)) if rows is None else np.asarray(rows, dtype=np.int64)
        per = self.prioritized[rows].nonzero()[0]
        if not len(per):
            return
        if len(per) == len(rows):
            self.heaps.update_priorities(indices, priorities, self._heap_rows(rows))
        else:
            self.heaps.update_priorities(indices[per], priorities[per], self._heap_rows(rows[per]))

    def _heap_rows(self, rows: np.ndarray) -> np.ndarray:
        """The PER memories ``rows``' places among the heaps (the rows themselves when every memory is PER)."""
        if len(self.per_rows) == len(self.prioritized):
            return rows
        return np.searchsorted(self.per_rows, rows)

    def clear(self, row: int, prioritized: tuple[float, int] | None) -> None:
        """Memory ``row`` empty, for a run joining the batch in that row, with its own replay
        (``prioritized``: its PER alpha and resort_every, None for UER)."""
        self.sizes[row] = 0
        self.next_slots[row] = 0
        was = bool(self.prioritized[row])
        if was != (prioritized is not None):
            raise ValueError("a joining run takes the row of a run with the same kind of replay")
        if prioritized is not None:
            heap = int(np.searchsorted(self.per_rows, row))
            self.heaps.clear(heap)
            self.heaps.alphas[heap], self.heaps.resort_every[heap] = prioritized
            alpha = float(prioritized[0])
            if alpha not in self.heaps._ranks:
                self.heaps._ranks[alpha] = _rank_weights(self.capacity, alpha)

    def keep(self, rows: Sequence[int]) -> None:
        """Keep only the memories of agents ``rows`` (the others have left)."""
        keep = np.asarray(rows, dtype=np.int64)
        for name in (*self.COLUMNS, "sizes", "next_slots"):
            setattr(self, name, getattr(self, name)[keep])
        if self.heaps is not None:
            kept_rows = keep[self.prioritized[keep]]
            self.heaps.keep(np.searchsorted(self.per_rows, kept_rows))
        self.prioritized = self.prioritized[keep]
        self.per_rows = np.flatnonzero(self.prioritized)
        if self.heaps is not None and not len(self.per_rows):
            self.heaps = None


# name -> memory class (the CLI's --memory choices)
MEMORIES: dict[str, type[UniformReplay]] = {"uer": UniformReplay, "per": RankBasedReplay}
