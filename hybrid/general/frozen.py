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

from pathlib import Path

import numpy as np

from hybrid.general.graphs import Vocabulary, gathered_facts

ARRAYS = "weights.npz"


def save_arrays(state_dict: dict, folder: Path) -> Path:
    """Write a network's ``state_dict`` (torch tensors) as ``weights.npz`` in ``folder``."""
    path = Path(folder) / ARRAYS
    np.savez(path, **{name: tensor.detach().cpu().numpy() for name, tensor in state_dict.items()})
    return path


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
    for count in np.unique(counts):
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
        width = self.width
        sizes, relation, arg, owner = gathered_facts(items)
        n = int(sizes.sum())
        graph_of_object = np.repeat(np.arange(len(items)), sizes)
        arity_of = np.array([a for _, a in self.relations], dtype=np.int64)[relation]
        nullary = np.zeros((len(items), width), dtype=np.float32)
        zero = arity_of == 0
        if zero.any():
            np.add.at(nullary, owner[zero], self.nullary[relation[zero]])
        # per relation present: its stack's weights and its facts' argument rows
        bounds = np.searchsorted(relation, np.arange(len(self.relations) + 1))
        blocks = []
        for r, (_, arity) in enumerate(self.relations):
            lo, hi = bounds[r], bounds[r + 1]
            if hi > lo and arity > 0:
                stack, row = self.stacks[arity], self.relation_row[r][1]
                blocks.append((arity, arg[lo:hi, :arity], tuple(part[row] for part in stack)))
        if blocks:  # each object's messages, found once for every round
            by_in_degree = receiving(np.concatenate([a.reshape(-1) for _, a, _ in blocks]))
        to_objects = nullary[graph_of_object] * np.float32(self.nullary_to_objects)
        constant = to_objects @ self.update_nullary + self.update_bias
        out_weight, out_bias = self.update_out
        h = np.zeros((n, width), dtype=np.float32)
        for _ in range(self.layers if rounds is None else rounds):
            incoming = np.zeros((n, width), dtype=np.float32)
            if blocks:
                parts = []
                for arity, fact_args, (first, first_bias, second, second_bias) in blocks:
                    x = h[fact_args].reshape(-1, arity * width)
                    hidden = _relu(x @ first + first_bias)
                    parts.append((hidden @ second + second_bias).reshape(-1, width))
                messages = np.concatenate(parts)
                for receivers, rows in by_in_degree:
                    incoming[receivers] = messages[rows].max(axis=1)
            hidden = _relu(constant + np.concatenate([h, incoming], axis=1) @ self.update_recurrent)
            h = h + hidden @ out_weight + out_bias
        first, first_bias, second, second_bias = self.readout
        pooled = np.zeros((len(items), width), dtype=np.float32)
        np.add.at(pooled, graph_of_object, _relu(h @ first + first_bias) @ second + second_bias)
        summary = np.concatenate([pooled, nullary], axis=1)
        if self.readout_kind == "mlp":
            first, first_bias, second, second_bias = self.value_head
            return (_relu(summary @ first + first_bias) @ second + second_bias)[:, 0]
        weight, bias = self.value_head
        return (summary @ weight + bias)[:, 0]
