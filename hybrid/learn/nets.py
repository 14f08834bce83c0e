"""Factored Q-networks (the paper's DRL1..DRL4): a ReLU trunk and one linear output per action group.

The network maps an observation (one bit per atom, or the paper's tensor, flattened) to one block of
Q values per factored action group: for the kitchen, action, object1, object2 and preposition. It
returns the blocks concatenated; :attr:`FactoredQNetwork.group_slices` says where each begins.
Initialisation draws from an explicit ``torch.Generator``, so a seed fixes the weights.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from itertools import pairwise

import numpy as np
import torch
from torch import nn

from hybrid.learn.config import NETWORKS


class Dense(nn.Module):
    """A fully connected layer, ``x @ weight + bias``, with ``weight`` stored (inputs, outputs).

    nn.Linear stores it (outputs, inputs) and multiplies by its transpose. The batched learner's
    stacks hold each agent's weight (inputs, outputs), so an agent trained alone is multiplied
    by the same matrix layout as one trained in a batch: the BLAS library then runs the same
    kernels for both and the two runs agree bit for bit on CPU. With nn.Linear's layout, that
    held on some x86 CPUs and not on others (a one-row product takes another kernel)."""

    def __init__(self, in_features: int, out_features: int):
        super().__init__()
        self.in_features = in_features
        self.out_features = out_features
        self.weight = nn.Parameter(torch.empty(in_features, out_features))
        self.bias = nn.Parameter(torch.empty(out_features))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return dense(x, self.weight, self.bias)

    def extra_repr(self) -> str:
        return f"in_features={self.in_features}, out_features={self.out_features}"


def dense(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``x @ weight + bias`` for x of any leading shape (a single row included)."""
    if x.dim() == 2:
        return torch.addmm(bias, x, weight)
    lead = x.shape[:-1]
    return torch.addmm(bias, x.reshape(-1, x.shape[-1]), weight).reshape(*lead, weight.shape[1])


class FactoredQNetwork(nn.Module):
    """``hidden_layers`` fully connected ReLU layers of ``width`` units, then a linear head whose
    outputs are the groups' Q values side by side (``group_sizes`` of them)."""

    def __init__(
        self,
        input_size: int,
        group_sizes: tuple[int, ...],
        hidden_layers: int = 2,
        width: int = 128,
        generator: torch.Generator | None = None,
        declared_inputs: int | None = None,
        columns: np.ndarray | None = None,
    ):
        super().__init__()
        if hidden_layers < 1:
            raise ValueError("a factored Q-network needs at least one hidden layer")
        if (declared_inputs is None) != (columns is None) or (
            columns is not None and len(columns) != input_size
        ):
            raise ValueError("a compact input needs its declared size and one column per input")
        self.input_size = input_size
        # a compact input: the network of a ``declared_inputs``-wide input whose other positions
        # are always 0, keeping only the first layer's ``columns`` (see reset_parameters)
        self.declared_inputs = declared_inputs
        self.columns = None if columns is None else np.asarray(columns, dtype=np.int64)
        self.group_sizes = tuple(int(s) for s in group_sizes)
        layers: list[nn.Module] = []
        size = input_size
        for _ in range(hidden_layers):
            layers += [Dense(size, width), nn.ReLU()]
            size = width
        self.trunk = nn.Sequential(*layers)
        self.head = Dense(size, sum(self.group_sizes))
        self._linears = [m for m in self.trunk if isinstance(m, Dense)]
        offsets = [0]
        for s in self.group_sizes:
            offsets.append(offsets[-1] + s)
        self.group_slices = tuple(slice(a, b) for a, b in pairwise(offsets))
        self.reset_parameters(generator)

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """torch's default Linear initialisation, drawn from ``generator`` (drawn in nn.Linear's
        (outputs, inputs) order, so a seed gives the weights it gave nn.Linear layers). With a
        compact input, the first layer is drawn at its declared width (the same draws, so the
        same weights, as the full network's) and only its ``columns`` are kept."""
        first = self._linears[0]
        for module in self.modules():
            if not isinstance(module, Dense):
                continue
            inputs = (
                self.declared_inputs if module is first and self.columns is not None else module.in_features
            )
            drawn = torch.empty(module.out_features, inputs)
            nn.init.kaiming_uniform_(drawn, a=math.sqrt(5), generator=generator)
            if inputs != module.in_features:
                drawn = drawn[:, torch.from_numpy(self.columns)]
            with torch.no_grad():
                module.weight.copy_(drawn.t())
            bound = 1.0 / math.sqrt(inputs)
            nn.init.uniform_(module.bias, -bound, bound, generator=generator)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        # the layers called directly: the same computation as self.head(self.trunk(x)) without
        # the per-module call overhead, which dominates for networks this small
        x = observations
        for layer in self._linears:
            x = torch.relu(dense(x, layer.weight, layer.bias))
        return dense(x, self.head.weight, self.head.bias)

    def groups(self, q: torch.Tensor) -> list[torch.Tensor]:
        """The concatenated output split into its groups."""
        return [q[..., s] for s in self.group_slices]


def build_network(
    name: str,
    input_size: int,
    group_sizes: tuple[int, ...],
    width: int,
    generator: torch.Generator,
    declared_inputs: int | None = None,
    columns: np.ndarray | None = None,
) -> FactoredQNetwork:
    """A network from the registry's name (``drl1``..``drl4``); ``declared_inputs`` and
    ``columns``: a compact input (:class:`FactoredQNetwork`)."""
    return FactoredQNetwork(
        input_size, group_sizes, NETWORKS[name], width, generator, declared_inputs, columns
    )


def flushing_denormals() -> bool:
    """Whether this thread treats float32 denormals as zero now (torch offers no getter)."""
    return bool(torch.tensor([1e-39], dtype=torch.float32).mul(1.0).item() == 0.0)


@contextmanager
def denormals_flushed(on: bool = True) -> Iterator[None]:
    """Within the block, float32 values below 1.2e-38 count as zero (torch.set_flush_denormal);
    the thread's setting is restored afterwards. They arise in Adam's moments of parameters whose
    gradient is zero (weights of atoms that never hold), and x86 computes on them slowly."""
    before = flushing_denormals()
    torch.set_flush_denormal(on)
    try:
        yield
    finally:
        torch.set_flush_denormal(before)
