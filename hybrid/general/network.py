"""The relational network: object embeddings by message passing, a value per state and a Q value per
ground operator, the same weights for every problem of a domain.

Plain torch on a :class:`~hybrid.general.graphs.GraphBatch`. Every object starts as the zero vector.
Each of ``layers`` rounds (one set of weights, applied again and again, as the R-GNNs of Ståhlberg,
Bonet and Geffner do) sends, for every fact ``r(o1, ..., ok)`` of the state and the goal, the
relation's own MLP of the k embeddings back to each argument, one message per position; an object
takes the elementwise maximum of its messages (``scatter_reduce``), so its input does not grow with
the number of objects, and updates its embedding by a residual MLP of (embedding, messages, the
graph's nullary facts). The readout sums an MLP of the embeddings over each graph's objects: the
state's value ``V`` (the cost to the goal, learned from the planner's distances) comes from that
sum. ``Q`` of a ground operator comes from its schema's own MLP of (its arguments' embeddings, the
graph's sum): the paper's factored output (an action head and object pointers) made relational.
"""

from __future__ import annotations

import torch
from torch import nn

from hybrid.general.graphs import GraphBatch, Vocabulary


def _mlp(inputs: int, hidden: int, outputs: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, outputs))


class RelationalNetwork(nn.Module):
    """V per graph and Q per listed ground operator (see the module docstring)."""

    def __init__(self, vocabulary: Vocabulary, width: int = 32, layers: int = 12):
        super().__init__()
        self.vocabulary = vocabulary
        self.width = width
        self.layers = layers
        self.messages = nn.ModuleList(
            _mlp(arity * width, arity * width, arity * width) if arity > 0 else nn.Identity()
            for _, arity in vocabulary.relations
        )
        self.nullary = nn.Embedding(max(1, len(vocabulary.relations)), width)
        self.update = _mlp(3 * width, 2 * width, width)
        self.readout = _mlp(width, width, width)
        self.value_head = _mlp(2 * width, width, 1)
        self.q_heads = nn.ModuleList(
            _mlp((arity + 2) * width, 2 * width, 1) for _, arity in vocabulary.schemas
        )

    def embed(self, batch: GraphBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """Object embeddings (objects, width) and each graph's summary (graphs, 2 width)."""
        width = self.width
        n = batch.n_objects
        nullary = torch.zeros(batch.n_graphs, width)
        if len(batch.nullary_relation):
            nullary = nullary.index_add(0, batch.nullary_graph, self.nullary(batch.nullary_relation))
        nullary_of_object = nullary[batch.graph_of_object]
        targets = [args.reshape(-1) for args in batch.relation_args if args is not None]
        target = torch.cat(targets) if targets else torch.zeros(0, dtype=torch.long)
        index = target.unsqueeze(1).expand(-1, width)
        h = torch.zeros(n, width)
        for _ in range(self.layers):
            parts = []
            for r, args in enumerate(batch.relation_args):
                if args is None:
                    continue
                arity = args.shape[1]
                x = h[args].reshape(-1, arity * width)
                parts.append(self.messages[r](x).reshape(-1, width))
            incoming = torch.zeros(n, width)
            if parts:
                incoming = incoming.scatter_reduce(
                    0, index, torch.cat(parts), reduce="amax", include_self=False
                )
            h = h + self.update(torch.cat([h, incoming, nullary_of_object], dim=1))
        pooled = torch.zeros(batch.n_graphs, width).index_add(0, batch.graph_of_object, self.readout(h))
        return h, torch.cat([pooled, nullary], dim=1)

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

    def forward(self, batch: GraphBatch) -> torch.Tensor:
        """The value of each graph of the batch."""
        return self.value(self.embed(batch)[1])


def initialise(network: nn.Module, generator: torch.Generator) -> None:
    """Draw every weight from ``generator`` (torch's default scheme, without its global generator):
    linear layers uniform in +-1/sqrt(fan in), embeddings standard normal."""
    with torch.no_grad():
        for module in network.modules():
            if isinstance(module, nn.Linear):
                bound = 1.0 / module.in_features**0.5
                module.weight.uniform_(-bound, bound, generator=generator)
                module.bias.uniform_(-bound, bound, generator=generator)
            elif isinstance(module, nn.Embedding):
                module.weight.normal_(0.0, 1.0, generator=generator)
