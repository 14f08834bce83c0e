"""The relational network's forward pass in numpy: a trained general policy's value without torch.

A run folder of a room agent (:mod:`hybrid.general.rooms`) keeps, beside torch's ``weights.pt``,
the same weights as plain arrays in ``weights.npz`` (:func:`save_arrays`). :class:`FrozenNetwork`
reads them and computes what :meth:`hybrid.general.network.RelationalNetwork.forward` computes,
V per state, from the facts :class:`~hybrid.general.graphs.ProblemGraphs` gives (the same tables,
so the states' graphs are built in one place): every object starts at zero; each round each
relation's two-layer MLP of its facts' argument embeddings sends one message per argument
position, an object takes the elementwise maximum of its messages (zero without any), and updates
its embedding by the residual MLP of (embedding, messages, the graph's nullary facts, or zeros
where ``nullary_to_objects`` is off); V comes from
the sum of the readout MLP over the graph's objects and the nullary sum ("mlp" or "additive"
readout). The numbers equal torch's within float32 rounding (a test holds them within 1e-5).

What for: the greedy answer of a cached agent (``hybrid run --general``) is a few dozen forward
passes on small graphs, where numpy's per-call cost is below torch's, and the weights read without
torch's unpickler. This module itself imports numpy only; training stays in torch.
"""

from __future__ import annotations

import contextlib
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybrid.general.graphs import Vocabulary, gathered_facts

ARRAYS = "weights.npz"


def save_arrays(state_dict: dict, folder: Path) -> Path:
    """Write a network's ``state_dict`` (torch tensors) as ``weights.npz`` in ``folder``."""
    path = Path(folder) / ARRAYS
    np.savez(path, **{name: tensor.detach().cpu().numpy() for name, tensor in state_dict.items()})
    return path


@functools.cache
def _blas_controller():
    """threadpoolctl's view of the BLAS libraries loaded (None without threadpoolctl), found once."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:
        return None
    return ThreadpoolController()


def blas_threads(count: int | None) -> contextlib.AbstractContextManager:
    """A context in which numpy's BLAS computes on ``count`` threads (None: the library's own
    choice, a thread per core). The forward pass's products are small (tens of rows by 32-64
    columns), and OpenBLAS's threads wait on each other: on the 2 shared cores a greedy step of a
    69-object VEIL-500 room took 13x the CPU with two threads (0.50 s against 0.037 s, measured).
    A no-op without threadpoolctl."""
    controller = _blas_controller() if count is not None else None
    return contextlib.nullcontext() if controller is None else controller.limit(limits=count, user_api="blas")


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


def receiving(target: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The messages each object receives (``target``: each message's object), grouped by how many:
    per count k, the objects receiving k and a (objects, k) table of their messages' rows, so that a
    round takes each object's maximum by one gather per group (``np.maximum.reduceat`` over rows
    sorted by object was 2.7x slower on a VEIL-500 room's step, measured)."""
    order = np.argsort(target, kind="stable")
    receivers, starts, counts = np.unique(target[order], return_index=True, return_counts=True)
    groups = []
    # the distinct counts by bincount: np.unique without return_* imports numpy.ma on first use
    for count in np.flatnonzero(np.bincount(counts)).tolist():
        which = np.flatnonzero(counts == count)
        groups.append((receivers[which], order[starts[which][:, None] + np.arange(count)]))
    return groups


class FrozenNetwork:
    """V of states from a run folder's arrays (see the module docstring).

    ``relations``: the vocabulary's (name, arity) in order; ``width``, ``layers``, ``readout``,
    ``nullary_to_objects``: the network's shape as its config.json says."""

    def __init__(
        self,
        arrays: dict[str, np.ndarray],
        relations: list[tuple[str, int]],
        width: int,
        layers: int,
        readout: str = "mlp",
        nullary_to_objects: bool = True,
    ):
        self.width, self.layers, self.readout_kind = width, layers, readout
        self.blas_threads: int | None = 1
        """numpy's BLAS threads while this network computes (None: the library's default)"""
        self.keep_traces = True
        """values_near keeps its states' embeddings, round by round, for the next call whose parent
        is one of them (a greedy rollout's next step: its parent's own forward pass not run again)"""
        self._traces: tuple | None = None  # (graphs, rounds, state -> index, per-round rows, nullary)
        self.nullary_to_objects = nullary_to_objects
        self.vocabulary: Vocabulary | None = None
        """the vocabulary a policy reads the network with (set by the policy that loads it)"""
        self.relations = [(name, int(arity)) for name, arity in relations]
        # relation id -> (its arity, its row in that arity's stack), as the torch network numbers them
        self.relation_row: dict[int, tuple[int, int]] = {}
        for arity in sorted({a for _, a in self.relations if a > 0}):
            of_arity = [r for r, (_, a) in enumerate(self.relations) if a == arity]
            self.relation_row.update({r: (arity, row) for row, r in enumerate(of_arity)})
        self.stacks = {
            arity: tuple(
                arrays[f"messages.{arity}.{part}"]
                for part in ("first", "first_bias", "second", "second_bias")
            )
            for arity in {a for a, _ in self.relation_row.values()}
        }
        self.nullary = arrays["nullary.weight"]
        update_first = arrays["update.0.weight"]  # (2 width, 3 width): [embedding, messages, nullary]
        self.update_recurrent = update_first[:, : 2 * width].T.copy()
        self.update_nullary = update_first[:, 2 * width :].T.copy()
        self.update_bias = arrays["update.0.bias"]
        self.update_out = (arrays["update.2.weight"].T.copy(), arrays["update.2.bias"])
        self.readout = (
            arrays["readout.0.weight"].T.copy(),
            arrays["readout.0.bias"],
            arrays["readout.2.weight"].T.copy(),
            arrays["readout.2.bias"],
        )
        if readout == "mlp":
            self.value_head = (
                arrays["value_head.0.weight"].T.copy(),
                arrays["value_head.0.bias"],
                arrays["value_head.2.weight"].T.copy(),
                arrays["value_head.2.bias"],
            )
        else:
            self.value_head = (arrays["value_head.weight"].T.copy(), arrays["value_head.bias"])

    @classmethod
    def load(cls, run_dir: str | Path, config: dict) -> FrozenNetwork:
        """The network of a run folder (its ``weights.npz``; ``config``: its config.json)."""
        with np.load(Path(run_dir) / ARRAYS) as data:
            arrays = {name: data[name].astype(np.float32) for name in data.files}
        return cls(
            arrays,
            [tuple(r) for r in config["vocabulary"]["relations"]],
            int(config["width"]),
            int(config["layers"]),
            config.get("readout", "mlp"),
            bool(config.get("nullary_to_objects", True)),
        )

    @classmethod
    def of(cls, network) -> FrozenNetwork:
        """The numpy copy of a torch :class:`~hybrid.general.network.RelationalNetwork` (its
        weights now: a network trained further afterwards is not followed)."""
        arrays = {
            name: tensor.detach().cpu().numpy().astype(np.float32)
            for name, tensor in network.state_dict().items()
        }
        frozen = cls(
            arrays,
            list(network.vocabulary.relations),
            network.width,
            network.layers,
            network.readout_kind,
            network.nullary_to_objects,
        )
        frozen.vocabulary = network.vocabulary
        return frozen

    def values(self, items: list, rounds: int | None = None) -> np.ndarray:
        """V of each (ProblemGraphs, state) of ``items`` (float32), after ``rounds`` rounds
        (default: the training's ``layers``)."""
        with blas_threads(self.blas_threads):
            return self._value(*self._forward(items, rounds))

    def values_near(self, graphs, parent: int, states: list[int], rounds: int | None = None) -> np.ndarray:
        """V of ``states`` of one task (``graphs``: its ProblemGraphs), each a few atoms away from
        ``parent`` (its successors, say), as :meth:`values` computes them, with only the
        embeddings that can differ from the parent's computed again: the parent's embeddings are
        computed once, round by round, and in a state an object's embedding after round r differs
        from the parent's only where a fact within r - 1 facts of it differs (the state's own
        facts: atoms, goal facts, and the nullary facts, which reach every object). So round r
        takes the objects that are arguments of a changed atom (r = 1) and, after that, every
        argument of a fact that has an argument taken in the round before; the other objects
        keep the parent's rows, and so do their readout rows. The same operations on the same
        numbers: equal to :meth:`values` within float32 rounding (a test holds them within 1e-5;
        a greedy step on a 69-object VEIL-500 room computes about a tenth of the rows)."""
        if not states:
            return np.zeros(0, dtype=np.float32)
        with blas_threads(self.blas_threads):
            return self._values_near(graphs, parent, states, self.layers if rounds is None else rounds)

    def _values_near(self, graphs, parent: int, states: list[int], rounds: int) -> np.ndarray:
        count, n_states = graphs.n_objects, len(states)
        n = count * n_states
        trace = self._kept_trace(graphs, parent, rounds)  # the parent's embeddings, round by round
        if trace is None:
            trace = []
            _, parent_nullary = self._forward([(graphs, parent)], rounds, trace)
        else:
            trace, parent_nullary = trace
        items = [(graphs, state) for state in states]
        batch = self._batch(items)
        kept = [np.zeros((n, self.width), dtype=np.float32)] if self.keep_traces else None
        # round 1's objects: the arguments of the atoms that differ from the parent's
        dirty = np.zeros(n, dtype=bool)
        for k, state in enumerate(states):
            changed = graphs.atom_args[graphs.true_atoms(parent ^ state)]
            dirty[changed[changed >= 0] + k * count] = True
        if self.nullary_to_objects:  # a nullary fact changed: every object of that state reads it
            moved = np.flatnonzero((batch.nullary != parent_nullary[0]).any(axis=1))
            dirty.reshape(n_states, count)[moved] = True
        arg = batch.arg
        valid = arg >= 0
        safe = np.where(valid, arg, 0)
        h = np.zeros((n, self.width), dtype=np.float32)
        for r in range(1, rounds + 1):
            if r > 1:  # every argument of a fact with an argument taken in the round before
                touched = (dirty[safe] & valid).any(axis=1)
                spread = arg[touched]
                dirty[spread[spread >= 0]] = True
            after = np.tile(trace[r], (n_states, 1))
            rows = np.flatnonzero(dirty)
            if rows.size:
                active = (dirty[safe] & valid).any(axis=1)  # the facts that send to them
                blocks = self._blocks(batch, active)
                target = np.concatenate([a.reshape(-1) for _, a, _ in blocks]) if blocks else None
                keep = dirty[target] if blocks else None  # the messages to the objects taken
                groups = receiving(target[keep]) if blocks else []
                incoming = self._incoming(h, blocks, groups, n, keep)
                constant = self._constant(batch.graph_of_object[rows], batch.nullary)
                after[rows] = self._update(h[rows], incoming[rows], constant)
            h = after
            if kept is not None:
                kept.append(h)
        if kept is not None:
            self._traces = (graphs, rounds, {s: k for k, s in enumerate(states)}, kept, batch.nullary)
        readout = np.tile(self._readout_rows(trace[-1]), (n_states, 1))
        rows = np.flatnonzero(dirty)
        readout[rows] = self._readout_rows(h[rows])
        return self._value(self._pooled(readout, batch, n_states), batch.nullary)

    def _kept_trace(self, graphs, parent: int, rounds: int) -> tuple[list, np.ndarray] | None:
        """``parent``'s embeddings round by round and its nullary sum, as the last
        :meth:`values_near` call computed them (``parent`` one of its states, on ``graphs``, with
        as many rounds), else None."""
        kept = self._traces
        if kept is None or kept[0] is not graphs or kept[1] != rounds or parent not in kept[2]:
            return None
        k, count = kept[2][parent], graphs.n_objects
        return [rows[k * count : (k + 1) * count] for rows in kept[3]], kept[4][k : k + 1]

    # -- the forward pass's parts (one place for values and values_near) --------------------------
    def _batch(self, items: list) -> _Batch:
        """The facts of ``items`` and what every round reads of them."""
        sizes, relation, arg, owner = gathered_facts(items)
        graph_of_object = np.repeat(np.arange(len(items)), sizes)
        arity_of = np.array([a for _, a in self.relations], dtype=np.int64)[relation]
        nullary = np.zeros((len(items), self.width), dtype=np.float32)
        zero = arity_of == 0
        if zero.any():
            np.add.at(nullary, owner[zero], self.nullary[relation[zero]])
        bounds = np.searchsorted(relation, np.arange(len(self.relations) + 1))
        return _Batch(int(sizes.sum()), graph_of_object, arg, nullary, bounds)

    def _blocks(self, batch: _Batch, facts: np.ndarray | None = None) -> list:
        """Per relation with facts (of ``facts``, a mask over the batch's facts; None: all): its
        arity, its facts' argument rows and its MLP's weights."""
        bounds = batch.bounds
        present = np.flatnonzero(bounds[1:] > bounds[:-1])
        if facts is not None:  # the relations with a fact of the mask
            taken = np.concatenate([[0], np.cumsum(facts)])
            present = present[taken[bounds[present + 1]] > taken[bounds[present]]]
        blocks = []
        for r in present.tolist():
            arity = self.relations[r][1]
            if arity == 0:
                continue
            lo, hi = bounds[r], bounds[r + 1]
            args = batch.arg[lo:hi, :arity] if facts is None else batch.arg[lo:hi, :arity][facts[lo:hi]]
            stack, row = self.stacks[arity], self.relation_row[r][1]
            blocks.append((arity, args, tuple(part[row] for part in stack)))
        return blocks

    def _messages(self, h: np.ndarray, blocks: list) -> np.ndarray:
        """Every fact's message to each of its arguments, block by block (rows: fact by fact)."""
        parts = []
        for arity, fact_args, (first, first_bias, second, second_bias) in blocks:
            x = h[fact_args].reshape(-1, arity * self.width)
            hidden = _relu(x @ first + first_bias)
            parts.append((hidden @ second + second_bias).reshape(-1, self.width))
        return np.concatenate(parts)

    def _incoming(
        self, h: np.ndarray, blocks: list, groups: list, n: int, keep: np.ndarray | None = None
    ) -> np.ndarray:
        """Each object's maximum message (zero without any) from the facts of ``blocks``:
        ``groups`` is :func:`receiving` of the blocks' arguments, or of those ``keep`` masks."""
        incoming = np.zeros((n, self.width), dtype=np.float32)
        if blocks:
            messages = self._messages(h, blocks)
            if keep is not None:
                messages = messages[keep]
            for receivers, rows in groups:
                incoming[receivers] = messages[rows].max(axis=1)
        return incoming

    def _constant(self, graph: np.ndarray, nullary: np.ndarray) -> np.ndarray:
        """The update's first layer's nullary part and bias for objects of the graphs ``graph``
        (the same every round)."""
        to_objects = nullary[graph] * np.float32(self.nullary_to_objects)
        return to_objects @ self.update_nullary + self.update_bias

    def _update(self, h: np.ndarray, incoming: np.ndarray, constant: np.ndarray) -> np.ndarray:
        """The residual update of the rows ``h`` (``constant``: theirs of :meth:`_constant`)."""
        hidden = _relu(constant + np.concatenate([h, incoming], axis=1) @ self.update_recurrent)
        out_weight, out_bias = self.update_out
        return h + hidden @ out_weight + out_bias

    def _forward(self, items: list, rounds: int | None, trace: list | None = None):
        """Every object's embedding after the rounds, the readout's sums and the nullary sums
        (``trace``: a list given receives the embeddings before the first round and after each)."""
        batch = self._batch(items)
        blocks = self._blocks(batch)
        groups = receiving(np.concatenate([a.reshape(-1) for _, a, _ in blocks])) if blocks else []
        constant = self._constant(batch.graph_of_object, batch.nullary)
        h = np.zeros((batch.objects, self.width), dtype=np.float32)
        if trace is not None:
            trace.append(h)
        for _ in range(self.layers if rounds is None else rounds):
            h = self._update(h, self._incoming(h, blocks, groups, batch.objects), constant)
            if trace is not None:
                trace.append(h)
        return self._pooled(self._readout_rows(h), batch, len(items)), batch.nullary

    def _readout_rows(self, h: np.ndarray) -> np.ndarray:
        first, first_bias, second, second_bias = self.readout
        return _relu(h @ first + first_bias) @ second + second_bias

    def _pooled(self, rows: np.ndarray, batch: _Batch, graphs: int) -> np.ndarray:
        pooled = np.zeros((graphs, self.width), dtype=np.float32)
        np.add.at(pooled, batch.graph_of_object, rows)
        return pooled

    def _value(self, pooled: np.ndarray, nullary: np.ndarray) -> np.ndarray:
        summary = np.concatenate([pooled, nullary], axis=1)
        if self.readout_kind == "mlp":
            first, first_bias, second, second_bias = self.value_head
            return (_relu(summary @ first + first_bias) @ second + second_bias)[:, 0]
        weight, bias = self.value_head
        return (summary @ weight + bias)[:, 0]


@dataclass(frozen=True)
class _Batch:
    """The facts of a batch of states as the rounds read them: the object count, each object's
    graph, every fact's arguments (-1 past its arity; facts sorted by relation), each graph's
    nullary sum, and where each relation's facts begin (``bounds[r]``: relation r's first fact)."""

    objects: int
    graph_of_object: np.ndarray
    arg: np.ndarray
    nullary: np.ndarray
    bounds: np.ndarray
