"""The simulator: applicable operators and successor states, for one state or a numpy batch.

Pure functions of immutable states. A single state is a Python ``int`` bitmask (see
:mod:`hybrid.model.task`); a batch is a ``(batch, words)`` ``uint64`` array (see
:func:`hybrid.model.encode.pack_states`). :class:`Simulator` holds tables precomputed once per task:

* the applicable mask comes from one lookup per byte of the state: for every byte position and
  value, the set of precondition clauses that byte rules out (atoms required but absent, atoms
  forbidden but present) is known in advance, so no operator is looked at one by one;
* a batch is evaluated with numpy over all clauses at once; conditional effects are padded to the
  largest count per operator.

``task.simulator`` returns the (cached) simulator of a task.
"""

from __future__ import annotations

import random
from collections.abc import Sequence

import numpy as np

from hybrid.model.encode import pack_states, words_for
from hybrid.model.task import Task

_CHUNK = 8


def _subset_or(masks: Sequence[int]) -> list[int]:
    """For every subset u of range(len(masks)) (as a bit pattern), the OR of masks[i] for i in u."""
    table = [0] * (1 << len(masks))
    for u in range(1, len(table)):
        low = u & -u
        table[u] = table[u ^ low] | masks[low.bit_length() - 1]
    return table


def _to_words(value: int, n_words: int) -> list[int]:
    return [(value >> (64 * k)) & 0xFFFFFFFFFFFFFFFF for k in range(n_words)]


class Simulator:
    """Fast applicable masks and successors for one task (see the module docstring)."""

    def __init__(self, task: Task):
        self.task = task
        ops = task.operators
        self.n_operators = len(ops)
        self.n_atoms = len(task.atoms)
        self.n_words = words_for(task)
        # Clause entries: entry i < n_operators is operator i's first clause; further clauses follow.
        entries: list[tuple[int, int, int]] = [
            (op.preconditions[0][0], op.preconditions[0][1], i) for i, op in enumerate(ops)
        ]
        for i, op in enumerate(ops):
            entries.extend((pos, neg, i) for pos, neg in op.preconditions[1:])
        self.entry_operator = tuple(op for _, _, op in entries)
        self.n_entries = len(entries)
        self._all_entries = (1 << self.n_entries) - 1
        self._operator_bits = (1 << self.n_operators) - 1

        required = [0] * self.n_atoms
        forbidden = [0] * self.n_atoms
        for e, (pos, neg, _) in enumerate(entries):
            bit = 1 << e
            for masks, mask in ((required, pos), (forbidden, neg)):
                while mask:
                    low = mask & -mask
                    masks[low.bit_length() - 1] |= bit
                    mask ^= low
        tables = []
        for start in range(0, self.n_atoms, _CHUNK):
            req = required[start : start + _CHUNK]
            forb = forbidden[start : start + _CHUNK]
            if not any(req) and not any(forb):
                continue
            req += [0] * (_CHUNK - len(req))
            forb += [0] * (_CHUNK - len(forb))
            blocked_if_set = _subset_or(forb)
            blocked_if_unset = _subset_or(req)
            full = (1 << _CHUNK) - 1
            tables.append(
                (start, tuple(blocked_if_set[v] | blocked_if_unset[full ^ v] for v in range(1 << _CHUNK)))
            )
        self._tables = tuple(tables)

        self._add = tuple(op.add for op in ops)
        self._keep = tuple(~op.delete for op in ops)
        # Conditional effects whose condition is one atom that must hold ("when (in ?x) ...", the
        # common case) are looked up by that atom's bit among the state's bits; the rest are tested.
        single: list[tuple[int, dict[int, tuple[int, int]]]] = []
        general: list[tuple[tuple[int, int, int, int], ...]] = []
        for op in ops:
            by_bit: dict[int, tuple[int, int]] = {}
            rest = []
            for e in op.conditional:
                if (
                    e.condition_false == 0
                    and e.condition_true
                    and e.condition_true & (e.condition_true - 1) == 0
                ):
                    add, delete = by_bit.get(e.condition_true, (0, 0))
                    by_bit[e.condition_true] = (add | e.add, delete | e.delete)
                else:
                    rest.append((e.condition_true, e.condition_false, e.add, e.delete))
            single.append((sum(by_bit), by_bit))
            general.append(tuple(rest))
        self._single = tuple(single)
        self._conditional = tuple(general)
        self._has_conditional = tuple(bool(op.conditional) for op in ops)

        # numpy views for batches
        w = self.n_words
        self.entry_true = np.array([_to_words(p, w) for p, _, _ in entries], dtype=np.uint64).reshape(-1, w)
        self.entry_false = np.array([_to_words(n, w) for _, n, _ in entries], dtype=np.uint64).reshape(-1, w)
        self.add_words = np.array([_to_words(op.add, w) for op in ops], dtype=np.uint64).reshape(-1, w)
        self.delete_words = np.array([_to_words(op.delete, w) for op in ops], dtype=np.uint64).reshape(-1, w)
        width = max((len(op.conditional) for op in ops), default=0)
        self.conditional_width = width
        shape = (len(ops), width, w)
        self.cond_true = np.zeros(shape, dtype=np.uint64)
        self.cond_false = np.zeros(shape, dtype=np.uint64)
        self.cond_add = np.zeros(shape, dtype=np.uint64)
        self.cond_delete = np.zeros(shape, dtype=np.uint64)
        self.cond_used = np.zeros((len(ops), width), dtype=bool)
        for i, op in enumerate(ops):
            for k, e in enumerate(op.conditional):
                self.cond_true[i, k] = _to_words(e.condition_true, w)
                self.cond_false[i, k] = _to_words(e.condition_false, w)
                self.cond_add[i, k] = _to_words(e.add, w)
                self.cond_delete[i, k] = _to_words(e.delete, w)
                self.cond_used[i, k] = True
        self.initial_packed = pack_states([task.initial_state], w)[0]

    # -- one state ----------------------------------------------------------------------------
    def applicable_mask(self, state: int) -> int:
        """Bit i set when operator i is applicable in ``state``."""
        blocked = 0
        for start, table in self._tables:
            blocked |= table[(state >> start) & 0xFF]
        open_entries = self._all_entries & ~blocked
        mask = open_entries & self._operator_bits
        extra = open_entries >> self.n_operators
        if extra:
            index = self.n_operators
            while extra:
                if extra & 1:
                    mask |= 1 << self.entry_operator[index]
                extra >>= 1
                index += 1
        return mask

    def applicable(self, state: int) -> tuple[int, ...]:
        """Indices of the operators applicable in ``state``, in operator order."""
        mask = self.applicable_mask(state)
        out = []
        while mask:
            low = mask & -mask
            out.append(low.bit_length() - 1)
            mask ^= low
        return tuple(out)

    def successor(self, state: int, operator: int) -> int:
        """The state after applying ``operator`` (which must be applicable) in ``state``."""
        if not self._has_conditional[operator]:
            return (state & self._keep[operator]) | self._add[operator]
        add = self._add[operator]
        keep = self._keep[operator]
        single_mask, by_bit = self._single[operator]
        fired = state & single_mask
        while fired:
            low = fired & -fired
            fired ^= low
            cond_add, cond_delete = by_bit[low]
            add |= cond_add
            keep &= ~cond_delete
        for cond_true, cond_false, cond_add, cond_delete in self._conditional[operator]:
            if state & cond_true == cond_true and not state & cond_false:
                add |= cond_add
                keep &= ~cond_delete
        return (state & keep) | add

    def random_walk(self, rng: random.Random, steps: int, state: int | None = None) -> list[int]:
        """States visited by choosing uniformly among applicable operators (stops at dead ends)."""
        state = self.task.initial_state if state is None else state
        visited = [state]
        for _ in range(steps):
            mask = self.applicable_mask(state)
            if not mask:
                break
            state = self.successor(state, _nth_set_bit(mask, rng.randrange(mask.bit_count())))
            visited.append(state)
        return visited

    # -- batches ------------------------------------------------------------------------------
    def applicable_batch(self, states: np.ndarray) -> np.ndarray:
        """A (batch, words) uint64 array -> a (batch, n_operators) bool array."""
        states = np.asarray(states, dtype=np.uint64)
        s = states[:, None, :]
        ok = ((s & self.entry_true[None]) == self.entry_true[None]).all(-1)
        ok &= ((s & self.entry_false[None]) == 0).all(-1)
        if self.n_entries == self.n_operators:
            return ok
        out = ok[:, : self.n_operators].copy()
        for entry in range(self.n_operators, self.n_entries):
            out[:, self.entry_operator[entry]] |= ok[:, entry]
        return out

    def successor_batch(self, states: np.ndarray, operators: np.ndarray) -> np.ndarray:
        """Successors of a batch: row b is ``operators[b]`` applied to ``states[b]``."""
        states = np.asarray(states, dtype=np.uint64)
        operators = np.asarray(operators, dtype=np.int64)
        add = self.add_words[operators]
        delete = self.delete_words[operators]
        if self.conditional_width:
            s = states[:, None, :]
            cond_true = self.cond_true[operators]
            fire = ((s & cond_true) == cond_true).all(-1)
            fire &= ((s & self.cond_false[operators]) == 0).all(-1)
            fire &= self.cond_used[operators]
            zero = np.uint64(0)
            add = add | np.bitwise_or.reduce(
                np.where(fire[..., None], self.cond_add[operators], zero), axis=1
            )
            delete = delete | np.bitwise_or.reduce(
                np.where(fire[..., None], self.cond_delete[operators], zero), axis=1
            )
        return (states & ~delete) | add

    def goal_reached_batch(self, states: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.uint64)
        result = np.zeros(len(states), dtype=bool)
        for pos, neg in self.task.goal:
            p = np.array(_to_words(pos, self.n_words), dtype=np.uint64)
            n = np.array(_to_words(neg, self.n_words), dtype=np.uint64)
            result |= ((states & p) == p).all(-1) & ((states & n) == 0).all(-1)
        return result


def _nth_set_bit(mask: int, n: int) -> int:
    for _ in range(n):
        mask &= mask - 1
    return (mask & -mask).bit_length() - 1


def applicable_mask(task: Task, state: int) -> int:
    """Bit i set when operator i of ``task`` is applicable in ``state``."""
    return task.simulator.applicable_mask(state)


def successor(task: Task, state: int, operator: int) -> int:
    """The state after applying operator ``operator`` of ``task`` in ``state``."""
    return task.simulator.successor(state, operator)
