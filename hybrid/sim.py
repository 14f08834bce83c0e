"""The simulator: applicable operators and successor states, for one state or a numpy batch.

Pure functions of immutable states. A single state is a Python ``int`` bitmask (see
:mod:`hybrid.model.task`); a batch is a ``(batch, words)`` ``uint64`` array (see
:func:`hybrid.model.encode.pack_states`). :class:`Simulator` holds tables precomputed once per task,
and its memory grows linearly with the task's (see :meth:`Simulator.memory_footprint`):

* one state, small tasks: the applicable mask comes from one lookup per byte of the state: for
  every byte position and value, the set of precondition clauses that byte rules out (atoms
  required but absent, atoms forbidden but present) is known in advance. Those tables take
  32 bits per (atom, clause) (twice: Python ints for one state, numpy words for batches), so they
  are built only up to ``TABLE_ATOMS`` atoms and ``TABLE_BYTES`` bytes;
* one state, larger tasks: every clause watches one atom it requires (the one the fewest clauses
  require); only the clauses watched by the state's true atoms (and those requiring nothing) are
  tested, so the work follows the state's atoms and their clauses, not atoms x operators;
* a batch, small tasks: the byte tables as numpy words, one gather per (state, byte);
* a batch, larger tasks: the same watch lists, vectorised: the (state, clause) candidates and then
  their literals are gathered from flat index arrays, so work and memory are proportional to the
  candidates' literals. Conditional effects are flat arrays too, indexed by operator.

On a task with derived predicates (``task.axioms``) every successor, one state or a batch, has its
derived atoms evaluated again (:meth:`hybrid.model.task.Task.derive`) after the operator's effects;
a task without axioms takes the paths above unchanged (the derived step is bound only where it is
needed, so it costs an axiom-free successor nothing).

``simulator_of(task)`` returns a task's simulator, built once per task object and kept in this
module's one cache, keyed by the task object's identity and emptied of a task's entry when the task
is garbage-collected (the simulator refers to its task weakly, so the cache does not keep it alive).
"""

from __future__ import annotations

import random
import sys
import weakref
from collections.abc import Iterator, Sequence

import numpy as np

from hybrid.model.encode import pack_states, packed_to_vectors, unpack_states, words_for
from hybrid.model.task import Task, memory_footprint, set_bits

_CHUNK = 8
TABLE_ATOMS = 512  # byte tables only up to this many atoms (beyond, the watch lists are faster)
TABLE_BYTES = 32 << 20  # and only while they take at most this much memory
_PADDED_EFFECTS = 8  # batches evaluate all conditional effects of an operator at once up to this many


def _subset_or(masks: Sequence[int]) -> list[int]:
    """For every subset u of range(len(masks)) (as a bit pattern), the OR of masks[i] for i in u."""
    table = [0] * (1 << len(masks))
    for u in range(1, len(table)):
        low = u & -u
        table[u] = table[u ^ low] | masks[low.bit_length() - 1]
    return table


def _words(values, n_words: int) -> np.ndarray:
    """Non-negative Python ints as rows of ``n_words`` little-endian uint64 words."""
    raw = b"".join(v.to_bytes(8 * n_words, "little") for v in values)
    return np.frombuffer(raw, dtype=np.uint64).reshape(-1, n_words).copy()


def _ranges(starts: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated ``range(start, start + length)`` for each pair, and the pair each item came from."""
    total = int(lengths.sum())
    owner = np.repeat(np.arange(len(lengths)), lengths)
    if not total:
        return np.zeros(0, dtype=np.int64), owner
    offsets = np.cumsum(lengths) - lengths
    return np.arange(total) - np.repeat(offsets - starts, lengths), owner


def _flat(lists: Sequence[Sequence[int]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lists as one flat array with each list's start and length (a CSR layout)."""
    lengths = np.array([len(x) for x in lists], dtype=np.int64)
    starts = np.cumsum(lengths) - lengths
    flat = np.fromiter((v for x in lists for v in x), dtype=np.int64, count=int(lengths.sum()))
    return flat, starts, lengths


# the random-walk start states of the policy check and of the room agents' rollouts
WALKS_PER_STATE = 20  # a sample of N start states stops after 20 N random walks at the latest
LONGEST_WALK = 50  # each walk from the initial state takes 0..50 random applicable steps


def walk_ends(
    task: Task, walker: random.Random, walks: int, seen: set[int] | None = None
) -> Iterator[tuple[int, int]]:
    """The random-walk start states: ``walks`` walks from ``task``'s initial state, each of
    ``walker.randint(0, LONGEST_WALK)`` uniformly drawn applicable steps; yields (the walk, counted
    from 1, and the state it ends in) for each end not seen before (``seen``, updated) and not a
    goal state. The caller stops consuming once it holds enough (at most ``WALKS_PER_STATE`` walks
    a state asked for): the policy check's sample and the room agents' rollout starts."""
    sim = simulator_of(task)
    seen = set() if seen is None else seen
    for walk in range(1, walks + 1):
        state = sim.random_walk(walker, walker.randint(0, LONGEST_WALK))[-1]
        if state in seen or task.goal_reached(state):
            continue
        seen.add(state)
        yield walk, state


class Simulator:
    """Fast applicable masks and successors for one task (see the module docstring)."""

    def __init__(self, task: Task):
        self._task = weakref.ref(task)
        self.initial_state = task.initial_state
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
        self._entry_true = tuple(pos for pos, _, _ in entries)
        self._entry_false = tuple(neg for _, neg, _ in entries)

        # per atom: the entries that require it / forbid it (index lists: linear memory)
        required: list[list[int]] = [[] for _ in range(self.n_atoms)]
        forbidden: list[list[int]] = [[] for _ in range(self.n_atoms)]
        literals: list[list[int]] = []  # per entry: atom for "must hold", ~atom for "must not"
        for e, (pos, neg, _) in enumerate(entries):
            pos_atoms, neg_atoms = set_bits(pos), set_bits(neg)
            for a in pos_atoms:
                required[a].append(e)
            for a in neg_atoms:
                forbidden[a].append(e)
            literals.append(pos_atoms + [~a for a in neg_atoms])

        # the watch lists: each entry under its least shared required atom
        watched: list[list[int]] = [[] for _ in range(self.n_atoms)]
        unwatched: list[int] = []  # entries that require no atom
        for e, (pos, _, _) in enumerate(entries):
            atoms = set_bits(pos)
            if atoms:
                watched[min(atoms, key=lambda a: (len(required[a]), -a))].append(e)
            else:
                unwatched.append(e)
        self._watched = tuple(tuple(w) for w in watched)
        self._unwatched = tuple(unwatched)

        self._tables = self._byte_tables(required, forbidden)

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
        if self._tables is not None:  # the byte tables as (chunk, byte value, entry word) words
            entry_words = (self.n_entries + 63) // 64
            raw = b"".join(v.to_bytes(8 * entry_words, "little") for _, table in self._tables for v in table)
            self._table_words = np.frombuffer(raw, dtype=np.uint64).reshape(
                len(self._tables), 1 << _CHUNK, entry_words
            )
            self._table_bytes = np.array([start // _CHUNK for start, _ in self._tables], dtype=np.int64)
        self.entry_operator_array = np.array(self.entry_operator, dtype=np.int64)
        self._watch_flat, self._watch_start, self._watch_length = _flat(watched)
        self._unwatched_array = np.array(unwatched, dtype=np.int64)
        flat, self._literal_start, self._literal_length = _flat(literals)
        self._literal_atom = np.where(flat >= 0, flat, ~flat)
        self._literal_positive = flat >= 0
        self.add_words = _words((op.add for op in ops), w)
        self.delete_words = _words((op.delete for op in ops), w)
        effects = [(i, e) for i, op in enumerate(ops) for e in op.conditional]
        self.conditional_width = max((len(op.conditional) for op in ops), default=0)
        counts = np.array([len(op.conditional) for op in ops], dtype=np.int64)
        self._cond_start = np.cumsum(counts) - counts
        self._cond_count = counts

        self.cond_true = _words((e.condition_true for _, e in effects), w)
        self.cond_false = _words((e.condition_false for _, e in effects), w)
        self.cond_add = _words((e.add for _, e in effects), w)
        self.cond_delete = _words((e.delete for _, e in effects), w)
        # the same effects padded to (operator, effect slot, word) when operators have few of them:
        # a batch then evaluates every slot at once (a padding slot never fires)
        self._cond_padded = None
        if 0 < self.conditional_width <= _PADDED_EFFECTS:
            slot = np.arange(len(effects)) - np.repeat(self._cond_start, counts)
            owner = np.repeat(np.arange(self.n_operators), counts)
            # (operator, [true, false, add, delete], slot, word); a padding slot requires and forbids
            # every bit, so it never fires
            padded = np.zeros((self.n_operators, 4, self.conditional_width, w), dtype=np.uint64)
            padded[:, :2] = np.iinfo(np.uint64).max
            for part, table in enumerate((self.cond_true, self.cond_false, self.cond_add, self.cond_delete)):
                padded[owner, part, slot] = table
            self._cond_padded = padded
        self.initial_packed = pack_states([task.initial_state], w)[0]
        self._goal_words = [(_words((pos,), w)[0], _words((neg,), w)[0]) for pos, neg in task.goal]
        self.derives = bool(task.axioms or task.derived_atoms)
        if self.derives:  # every successor's derived atoms are evaluated again
            self._derive = task.axiom_evaluator  # not task.derive: that would hold the task
            self.successor = self._successor_deriving
            self.successor_batch = self._successor_batch_deriving

    def __reduce__(self):
        """Pickled as its task: unpickling gives that task's simulator again (the tables are
        rebuilt; a batched trainer's checkpoint holds environments with simulators)."""
        return simulator_of, (self.task,)

    @property
    def task(self) -> Task:
        """The task this simulator was built for (held weakly: the simulator does not keep it alive)."""
        task = self._task()
        if task is None:
            raise ReferenceError("the simulator's task no longer exists (keep a reference to the task)")
        return task

    def _byte_tables(self, required, forbidden):
        """The byte lookup tables, or None above TABLE_ATOMS atoms or TABLE_BYTES bytes."""
        if self.n_atoms > TABLE_ATOMS:
            return None
        chunks = [
            start
            for start in range(0, self.n_atoms, _CHUNK)
            if any(required[a] or forbidden[a] for a in range(start, min(start + _CHUNK, self.n_atoms)))
        ]
        if len(chunks) * (1 << _CHUNK) * (self.n_entries // 4 + 64) > TABLE_BYTES:
            return None  # 2 x 32 bits per (atom, clause): Python ints and numpy words
        tables = []
        for start in chunks:
            req, forb = [], []
            for a in range(start, start + _CHUNK):
                mask_r = mask_f = 0
                if a < self.n_atoms:
                    for e in required[a]:
                        mask_r |= 1 << e
                    for e in forbidden[a]:
                        mask_f |= 1 << e
                req.append(mask_r)
                forb.append(mask_f)
            blocked_if_set = _subset_or(forb)
            blocked_if_unset = _subset_or(req)
            full = (1 << _CHUNK) - 1
            tables.append(
                (start, tuple(blocked_if_set[v] | blocked_if_unset[full ^ v] for v in range(1 << _CHUNK)))
            )
        return tuple(tables)

    def memory_footprint(self) -> int:
        """Bytes held by the simulator beyond the task itself (what it shares with the task, such
        as the operators' masks, is not counted again)."""
        seen: set[int] = set()
        memory_footprint(self.task, seen)
        seen.add(id(self.task))
        return sys.getsizeof(self) + sum(memory_footprint(v, seen) for v in vars(self).values())

    # -- one state ----------------------------------------------------------------------------
    def applicable_mask(self, state: int) -> int:
        """Bit i set when operator i is applicable in ``state``."""
        if self._tables is None:
            return self._watched_mask(state)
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

    def _watched_mask(self, state: int) -> int:
        """The applicable mask from the watch lists: test only the clauses the state's atoms watch."""
        watched, entry_true, entry_false, entry_operator = (
            self._watched,
            self._entry_true,
            self._entry_false,
            self.entry_operator,
        )
        mask = 0
        for e in self._unwatched:
            if not state & entry_false[e]:
                mask |= 1 << entry_operator[e]
        remaining = state
        while remaining:
            low = remaining & -remaining
            remaining ^= low
            for e in watched[low.bit_length() - 1]:
                pos = entry_true[e]
                if state & pos == pos and not state & entry_false[e]:
                    mask |= 1 << entry_operator[e]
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

    def _successor_deriving(self, state: int, operator: int) -> int:
        """:meth:`successor` on a task with axioms: the effects, then the derived atoms again."""
        return self._derive(Simulator.successor(self, state, operator))

    def random_walk(self, rng: random.Random, steps: int, state: int | None = None) -> list[int]:
        """States visited by choosing uniformly among applicable operators (stops at dead ends)."""
        state = self.initial_state if state is None else state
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
        states = np.ascontiguousarray(states, dtype=np.uint64).reshape(-1, self.n_words)
        if self._tables is not None:
            return self._table_batch(states)
        return self._watched_batch(states)

    def _table_batch(self, states: np.ndarray) -> np.ndarray:
        """The byte tables over a batch: one gather per (state, byte), an OR over the bytes."""
        n = len(states)
        if not len(self._tables):  # no operator reads any atom
            blocked = np.zeros((n, self._table_words.shape[2] if self._tables else 0), dtype=np.uint64)
            ok = np.ones((n, self.n_entries), dtype=bool)
        else:
            values = states.view(np.uint8)[:, self._table_bytes]
            chunks = np.arange(len(self._tables))[None, :]
            blocked = np.bitwise_or.reduce(self._table_words[chunks, values], axis=1)
            ok = ~np.unpackbits(
                blocked.view(np.uint8), axis=1, bitorder="little", count=self.n_entries
            ).astype(bool)
        if self.n_entries == self.n_operators:
            return ok
        out = ok[:, : self.n_operators].copy()
        extra = self.entry_operator_array[self.n_operators :]
        if len(extra) <= 64:  # a few operators with several clauses: one OR per extra clause
            for column, operator in enumerate(extra.tolist(), start=self.n_operators):
                out[:, operator] |= ok[:, column]
        else:
            np.logical_or.at(out.T, extra, ok[:, self.n_operators :].T)
        return out

    def _watched_batch(self, states: np.ndarray) -> np.ndarray:
        """The watch lists over a batch: gather (state, clause) candidates, then their literals."""
        out = np.zeros((len(states), self.n_operators), dtype=bool)
        if not len(states):
            return out
        values = packed_to_vectors(states, self.n_atoms, dtype=bool)
        rows, atoms = np.divmod(np.flatnonzero(values), self.n_atoms)
        positions, pair = _ranges(self._watch_start[atoms], self._watch_length[atoms])
        cand_rows = rows[pair]
        cand_entries = self._watch_flat[positions]
        if len(self._unwatched_array):
            cand_rows = np.concatenate(
                [cand_rows, np.repeat(np.arange(len(states)), len(self._unwatched_array))]
            )
            cand_entries = np.concatenate([cand_entries, np.tile(self._unwatched_array, len(states))])
        literal, candidate = _ranges(self._literal_start[cand_entries], self._literal_length[cand_entries])
        holds = values[cand_rows[candidate], self._literal_atom[literal]] == self._literal_positive[literal]
        failed = np.bincount(candidate[~holds], minlength=len(cand_entries))
        ok = failed == 0
        out[cand_rows[ok], self.entry_operator_array[cand_entries[ok]]] = True
        return out

    def successor_batch(self, states: np.ndarray, operators: np.ndarray) -> np.ndarray:
        """Successors of a batch: row b is ``operators[b]`` applied to ``states[b]``."""
        states = np.asarray(states, dtype=np.uint64).reshape(-1, self.n_words)
        operators = np.asarray(operators, dtype=np.int64)
        if self.n_words == 1 and self.conditional_width <= _PADDED_EFFECTS:
            return self._successor_one_word(states[:, 0], operators)[:, None]
        add = self.add_words[operators]
        delete = self.delete_words[operators]
        if self._cond_padded is not None:
            effects = self._cond_padded[operators]
            cond_true, cond_false, cond_add, cond_delete = (
                effects[:, 0],
                effects[:, 1],
                effects[:, 2],
                effects[:, 3],
            )
            s = states[:, None, :]
            fire = (((s & cond_true) == cond_true).all(-1) & ((s & cond_false) == 0).all(-1))[:, :, None]
            add = add | np.bitwise_or.reduce(np.where(fire, cond_add, 0), axis=1)
            delete = delete | np.bitwise_or.reduce(np.where(fire, cond_delete, 0), axis=1)
        elif self.conditional_width:
            effect, row = _ranges(self._cond_start[operators], self._cond_count[operators])
            if len(effect):
                s = states[row]
                cond_true = self.cond_true[effect]
                fire = ((s & cond_true) == cond_true).all(-1) & ((s & self.cond_false[effect]) == 0).all(-1)
                np.bitwise_or.at(add, row[fire], self.cond_add[effect[fire]])
                np.bitwise_or.at(delete, row[fire], self.cond_delete[effect[fire]])
        return (states & ~delete) | add

    def _successor_batch_deriving(self, states: np.ndarray, operators: np.ndarray) -> np.ndarray:
        """:meth:`successor_batch` on a task with axioms: the effects as a batch, then each row's
        derived atoms by the one evaluator (:meth:`hybrid.model.task.Task.derive`)."""
        after = Simulator.successor_batch(self, states, operators)
        derive = self._derive
        return pack_states([derive(state) for state in unpack_states(after)], self.n_words)

    def _successor_one_word(self, states: np.ndarray, operators: np.ndarray) -> np.ndarray:
        """successor_batch for states of one word, as 1-D arrays (no reductions over a word axis)."""
        add = self.add_words[operators, 0]
        delete = self.delete_words[operators, 0]
        if self._cond_padded is not None:
            effects = self._cond_padded[operators, :, :, 0]  # (batch, part, slot)
            s = states[:, None]
            cond_true = effects[:, 0]
            fire = ((s & cond_true) == cond_true) & ((s & effects[:, 1]) == 0)
            for slot in range(self.conditional_width):
                fired = fire[:, slot]
                add = add | np.where(fired, effects[:, 2, slot], 0)
                delete = delete | np.where(fired, effects[:, 3, slot], 0)
        return (states & ~delete) | add

    def goal_reached_batch(self, states: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.uint64).reshape(-1, self.n_words)
        if self.n_words == 1:
            one = states[:, 0]
            result = np.zeros(len(states), dtype=bool)
            for p, n in self._goal_words:
                result |= ((one & p[0]) == p[0]) & ((one & n[0]) == 0)
            return result
        result = np.zeros(len(states), dtype=bool)
        for p, n in self._goal_words:
            result |= ((states & p) == p).all(-1) & ((states & n) == 0).all(-1)
        return result


def _nth_set_bit(mask: int, n: int) -> int:
    for _ in range(n):
        mask &= mask - 1
    return (mask & -mask).bit_length() - 1


# id(task) -> its simulator, while the task lives (see simulator_of): the module's one cache
_SIMULATORS: dict[int, Simulator] = {}


def simulator_of(task: Task) -> Simulator:
    """The task's simulator, built on first use and kept while the task object lives (its tables
    take time to build). The task itself knows nothing of simulators: the cache is keyed by the
    task object's identity (hashing a task would hash all of it) and a finalizer drops the entry
    when the task is collected."""
    key = id(task)
    simulator = _SIMULATORS.get(key)
    if simulator is None or simulator._task() is not task:
        simulator = Simulator(task)
        _SIMULATORS[key] = simulator
        weakref.finalize(task, _SIMULATORS.pop, key, None)
    return simulator


def applicable_mask(task: Task, state: int) -> int:
    """Bit i set when operator i of ``task`` is applicable in ``state``."""
    return simulator_of(task).applicable_mask(state)


def successor(task: Task, state: int, operator: int) -> int:
    """The state after applying operator ``operator`` of ``task`` in ``state``."""
    return simulator_of(task).successor(state, operator)
