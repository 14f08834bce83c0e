"""The relational network: object embeddings by message passing, a value per state and a Q value per
ground operator, the same weights for every problem of a domain.

Plain torch on a :class:`~hybrid.general.graphs.GraphBatch`. Every object starts as the zero vector.
Each of ``layers`` rounds (one set of weights, applied again and again, as the R-GNNs of Ståhlberg,
Bonet and Geffner do) sends, for every fact ``r(o1, ..., ok)`` of the state and the goal, the
relation's own MLP of the k embeddings back to each argument, one message per position; an object
takes the elementwise maximum of its messages (``scatter_reduce``), so its input does not grow with
the number of objects, and updates its embedding by a residual MLP of (embedding, messages, the
graph's nullary facts, unless ``nullary_to_objects`` is off: then they reach V through the readout
alone, so that a nullary fact such as ``handempty`` does not shift every object's share of an
additive V, by an amount that grows with the number of objects). The readout sums an MLP of the embeddings over each graph's objects: the
state's value ``V`` (the cost to the goal, learned from the planner's distances) comes from that
sum, by an MLP (readout ``"mlp"``) or linearly (``"additive"``: V is then a sum of one share per
object, which keeps its scale on problems with many more objects than training had). ``Q`` of a ground operator comes from its schema's own MLP of (its arguments' embeddings, the
graph's sum): the paper's factored output (an action head and object pointers) made relational.

The relations' MLPs are kept stacked, one block of weights per arity (:class:`RelationMLPs`), and a
round gathers the embeddings of all facts of one arity at once, runs each relation's two matrix
products on its rows (``torch.addmm``, bias added in the product) and sends all messages by one
``scatter_reduce``; the update's first layer is split so that its nullary part is computed once.
:meth:`RelationalNetwork.embed_reference` computes the same embeddings the plain way, one MLP call
per relation, as the network was first written; a test holds the two equal.
"""

from __future__ import annotations

import torch
from torch import nn

from hybrid.general.graphs import GraphBatch, Vocabulary

READOUTS = ("mlp", "additive")


def _mlp(inputs: int, hidden: int, outputs: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, outputs))


class RelationMLPs(nn.Module):
    """The two-layer MLPs (size -> size -> size, ReLU) of all relations of one arity, stacked:
    ``first``/``second`` are (relations, size in, size out), ``first_bias``/``second_bias``
    (relations, size)."""

    def __init__(self, count: int, size: int):
        super().__init__()
        self.first = nn.Parameter(torch.zeros(count, size, size))
        self.first_bias = nn.Parameter(torch.zeros(count, size))
        self.second = nn.Parameter(torch.zeros(count, size, size))
        self.second_bias = nn.Parameter(torch.zeros(count, size))

    def layers_of(self, row: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Relation ``row``'s (first bias, first weight, second bias, second weight)."""
        return self.first_bias[row], self.first[row], self.second_bias[row], self.second[row]

    def one(self, row: int, x: torch.Tensor) -> torch.Tensor:
        """Relation ``row``'s MLP on ``x`` (facts, size): the reference path."""
        hidden = torch.relu(x @ self.first[row] + self.first_bias[row])
        return hidden @ self.second[row] + self.second_bias[row]


class RelationalNetwork(nn.Module):
    """V per graph and Q per listed ground operator (see the module docstring)."""

    def __init__(
        self,
        vocabulary: Vocabulary,
        width: int = 32,
        layers: int = 12,
        readout: str = "mlp",
        nullary_to_objects: bool = True,
    ):
        super().__init__()
        if readout not in READOUTS:
            raise ValueError(f"unknown readout {readout!r} (known: {', '.join(READOUTS)})")
        self.vocabulary = vocabulary
        self.width = width
        self.layers = layers
        self.readout_kind = readout
        # False: the nullary facts reach V through the readout only, not every object's update
        self.nullary_to_objects = nullary_to_objects
        arities = sorted({arity for _, arity in vocabulary.relations if arity > 0})
        # relation id -> (its arity, its row in that arity's stack)
        self.relation_row: dict[int, tuple[int, int]] = {}
        for arity in arities:
            of_arity = [r for r, (_, a) in enumerate(vocabulary.relations) if a == arity]
            self.relation_row.update({r: (arity, row) for row, r in enumerate(of_arity)})
        self.messages = nn.ModuleDict(
            {
                str(arity): RelationMLPs(sum(a == arity for _, a in vocabulary.relations), arity * width)
                for arity in arities
            }
        )
        self.nullary = nn.Embedding(max(1, len(vocabulary.relations)), width)
        self.update = _mlp(3 * width, 2 * width, width)
        self.readout = _mlp(width, width, width)
        # "mlp": V an MLP of the summary; "additive": V linear in it, so each object adds its own share
        self.value_head = _mlp(2 * width, width, 1) if readout == "mlp" else nn.Linear(2 * width, 1)
        self.q_heads = nn.ModuleList(
            _mlp((arity + 2) * width, 2 * width, 1) for _, arity in vocabulary.schemas
        )

    def _nullary(self, batch: GraphBatch) -> torch.Tensor:
        """Each graph's sum of its nullary facts' embeddings (graphs, width): the summary's part."""
        nullary = torch.zeros(batch.n_graphs, self.width)
        if len(batch.nullary_relation):
            nullary = nullary.index_add(0, batch.nullary_graph, self.nullary(batch.nullary_relation))
        return nullary

    def _summary(self, batch: GraphBatch, h: torch.Tensor, nullary: torch.Tensor) -> torch.Tensor:
        pooled = torch.zeros(batch.n_graphs, self.width).index_add(0, batch.graph_of_object, self.readout(h))
        return torch.cat([pooled, nullary], dim=1)

    def embed(self, batch: GraphBatch, rounds: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Object embeddings (objects, width) and each graph's summary (graphs, 2 width), after
        ``rounds`` rounds of message passing (default: ``layers``)."""
        width, n = self.width, batch.n_objects
        nullary = self._nullary(batch)
        # the update's first layer, split: its nullary part and bias are the same every round
        first, last = self.update[0], self.update[2]
        to_objects = nullary if self.nullary_to_objects else torch.zeros_like(nullary)
        constant = torch.addmm(
            first.bias, to_objects[batch.graph_of_object], first.weight[:, 2 * width :].t()
        )
        recurrent = first.weight[:, : 2 * width].t()
        blocks = []  # per arity: its facts' arguments and each relation's (layers, first row, end row)
        for arity, args in batch.arity_args.items():
            stack = self.messages[str(arity)]
            segments = [
                (stack.layers_of(self.relation_row[r][1]), start, end)
                for r, start, end in batch.arity_segments[arity]
            ]
            blocks.append((arity, args, segments))
        if blocks:
            target = torch.cat([args.reshape(-1) for _, args, _ in blocks])
            index = target.unsqueeze(1).expand(-1, width)
        h = torch.zeros(n, width)
        for _ in range(self.layers if rounds is None else rounds):
            incoming = torch.zeros(n, width)
            if blocks:
                parts = []
                for arity, args, segments in blocks:
                    x = h[args].reshape(-1, arity * width)
                    for (first_bias, first_weight, second_bias, second_weight), start, end in segments:
                        hidden = torch.relu(torch.addmm(first_bias, x[start:end], first_weight))
                        parts.append(torch.addmm(second_bias, hidden, second_weight).reshape(-1, width))
                incoming = incoming.scatter_reduce(
                    0, index, torch.cat(parts), reduce="amax", include_self=False
                )
            hidden = torch.relu(torch.addmm(constant, torch.cat([h, incoming], dim=1), recurrent))
            h = h + last(hidden)
        return h, self._summary(batch, h, nullary)

    def embed_reference(
        self, batch: GraphBatch, rounds: int | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """What :meth:`embed` computes, the plain way: one MLP call per relation and round."""
        width, n = self.width, batch.n_objects
        nullary = self._nullary(batch)
        nullary_of_object = nullary[batch.graph_of_object] * float(self.nullary_to_objects)
        targets = [args.reshape(-1) for args in batch.relation_args if args is not None]
        target = torch.cat(targets) if targets else torch.zeros(0, dtype=torch.long)
        index = target.unsqueeze(1).expand(-1, width)
        h = torch.zeros(n, width)
        for _ in range(self.layers if rounds is None else rounds):
            parts = []
            for r, args in enumerate(batch.relation_args):
                if args is None:
                    continue
                arity, row = self.relation_row[r]
                x = h[args].reshape(-1, arity * width)
                parts.append(self.messages[str(arity)].one(row, x).reshape(-1, width))
            incoming = torch.zeros(n, width)
            if parts:
                incoming = incoming.scatter_reduce(
                    0, index, torch.cat(parts), reduce="amax", include_self=False
                )
            h = h + self.update(torch.cat([h, incoming, nullary_of_object], dim=1))
        return h, self._summary(batch, h, nullary)

    def value(self, summary: torch.Tensor) -> torch.Tensor:
        return self.value_head(summary).squeeze(1)

    def q(
        self,
        h: torch.Tensor,
        summary: torch.Tensor,
        operator_graph: torch.Tensor,
        operator_schema: torch.Tensor,
        operator_args: torch.Tensor,
    ) -> torch.Tensor:
        """Q of each listed operator (its graph, schema and argument object indices)."""
        out = torch.zeros(len(operator_graph))
        for s, (_, arity) in enumerate(self.vocabulary.schemas):
            rows = torch.nonzero(operator_schema == s).squeeze(1)
            if not len(rows):
                continue
            parts = [summary[operator_graph[rows]]]
            if arity:
                parts.insert(0, h[operator_args[rows, :arity]].reshape(len(rows), arity * self.width))
            out = out.index_copy(0, rows, self.q_heads[s](torch.cat(parts, dim=1)).squeeze(1))
        return out

    def forward(self, batch: GraphBatch, rounds: int | None = None) -> torch.Tensor:
        """The value of each graph of the batch (``rounds``: as :meth:`embed` takes it)."""
        return self.value(self.embed(batch, rounds)[1])

    def upgrade_state_dict(self, state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """A ``state_dict`` saved before the relations' MLPs were stacked (``messages.R.0.weight``,
        one linear layer each, per relation R), in the stacked layout; a current one unchanged."""
        if not any(key.startswith("messages.") and len(key.split(".")) == 4 for key in state):
            return state
        out = {k: v for k, v in state.items() if not k.startswith("messages.")}
        for arity_name in self.messages:
            rows = sorted((row, r) for r, (a, row) in self.relation_row.items() if a == int(arity_name))
            for name, layer in (("first", 0), ("second", 2)):
                out[f"messages.{arity_name}.{name}"] = torch.stack(
                    [state[f"messages.{r}.{layer}.weight"].t() for _, r in rows]
                )
                out[f"messages.{arity_name}.{name}_bias"] = torch.stack(
                    [state[f"messages.{r}.{layer}.bias"] for _, r in rows]
                )
        return out


def initialise(network: nn.Module, generator: torch.Generator) -> None:
    """Draw every weight from ``generator`` (torch's default scheme, without its global generator):
    linear layers uniform in +-1/sqrt(fan in), embeddings standard normal. A stack of relation MLPs
    draws each relation's layers in the vocabulary's order, as separate linear layers would."""
    with torch.no_grad():
        if isinstance(network, RelationalNetwork):
            for r in range(len(network.vocabulary.relations)):
                if r not in network.relation_row:
                    continue
                arity, row = network.relation_row[r]
                stack = network.messages[str(arity)]
                for weight, bias in ((stack.first, stack.first_bias), (stack.second, stack.second_bias)):
                    size = weight.shape[1]
                    bound = 1.0 / size**0.5
                    drawn = torch.empty(weight.shape[2], size).uniform_(-bound, bound, generator=generator)
                    weight[row] = drawn.t()
                    bias[row].uniform_(-bound, bound, generator=generator)
        for module in network.modules():
            if isinstance(module, nn.Linear):
                bound = 1.0 / module.in_features**0.5
                module.weight.uniform_(-bound, bound, generator=generator)
                module.bias.uniform_(-bound, bound, generator=generator)
            elif isinstance(module, nn.Embedding):
                module.weight.normal_(0.0, 1.0, generator=generator)
