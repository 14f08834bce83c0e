"""Q-networks as plug-ins: the :class:`QNetwork` protocol and the :data:`NETWORKS` registry.

A network plug-in is what the agent needs of its network and nothing more (:class:`QNetwork`): its
input encoding (:class:`ObservationEncoder`: observation bits -> the network's input), its output
groups (:class:`HeadLayout`: the Q values of each factored group, and which groups an action
uses), how a greedy or random action is read from its output under a mask (``chooser``), and the
module itself (a batch of inputs -> Q values). ``NETWORKS`` maps the names users type to builders
``(task, groups, config, generator) -> QNetwork``; :func:`build_network` is the agent's one call.

Today's plug-ins are the paper's flat factored networks, DRL1..DRL4 (:class:`FlatQNetwork`): a ReLU
trunk and one linear output per action group, mapping an observation (one bit per atom, or the
paper's tensor, flattened) to one block of Q values per factored action group (for the kitchen:
action, object1, object2, preposition), the blocks concatenated; ``group_slices`` says where each
begins. Initialisation draws from an explicit ``torch.Generator``, so a seed fixes the weights.
The K-agent engine stacks the layers of flat networks (``stackable``); a relational network
(issue 25) is the next plug-in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial
from itertools import pairwise
from typing import Protocol

import numpy as np
import torch
from torch import nn

from hybrid.learn import config as names
from hybrid.learn.config import TrainConfig
from hybrid.learn.network_io import HeadLayout, ObservationEncoder
from hybrid.learn.policy import ActionChooser
from hybrid.model.encode import ActionGroups
from hybrid.model.task import Task


class QNetwork(Protocol):
    """What the agent needs of its network (a plug-in of :data:`NETWORKS`)."""

    encoder: ObservationEncoder
    """Observation bits -> the network's input (``encoder.size`` values)."""
    heads: HeadLayout
    """The output groups (the Q values of each factored group) and which an action uses."""
    group_slices: tuple[slice, ...]
    """Where each output group lies in an output row."""
    stackable: bool
    """Whether the K-agent engine can stack K of them (flat layers: :meth:`FlatQNetwork.layers`)."""

    def __call__(self, inputs: torch.Tensor) -> torch.Tensor:
        """(batch, inputs) float -> (batch, outputs) Q values."""
        ...

    def chooser(self, groups: ActionGroups, mask: str) -> ActionChooser:
        """Greedy and random actions from this network's output rows, under ``mask``."""
        ...

    def parameters(self) -> Iterator[nn.Parameter]: ...
    def state_dict(self) -> dict: ...
    def load_state_dict(self, state: dict): ...
    def requires_grad_(self, requires_grad: bool = True): ...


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


class FlatQNetwork(FactoredQNetwork):
    """The paper's DRL1..DRL4 as a plug-in: a :class:`FactoredQNetwork` of ``config.width`` units a
    layer over ``config.observation``'s input, with ``config.heads``' output groups."""

    stackable = True

    def __init__(
        self,
        task: Task,
        groups: ActionGroups,
        config: TrainConfig,
        generator: torch.Generator,
        hidden_layers: int,
    ):
        encoder = ObservationEncoder(task, config.observation)
        sizes = tuple(max(1, s) for s in groups.sizes)
        heads = HeadLayout.of(sizes, groups.schema_arity, config.heads)
        super().__init__(
            encoder.size,
            heads.sizes,
            hidden_layers,
            config.width,
            generator,
            encoder.tensor_size,
            encoder.columns,
        )
        self.encoder = encoder
        self.heads = heads

    def chooser(self, groups: ActionGroups, mask: str) -> ActionChooser:
        slices = self.group_slices
        per_schema = self.heads.schema_slices(slices)
        return ActionChooser(
            groups, slices if per_schema is None else (slices[0],), mask, head_slices=per_schema
        )

    def layers(self) -> list[Dense]:
        """The layers in order, the output layer last (what the K-agent engine stacks)."""
        return [*self._linears, self.head]


def relational_network(
    task: Task, groups: ActionGroups, config: TrainConfig, generator: torch.Generator
) -> QNetwork:
    """hybrid.general's relational network as a plug-in (:mod:`hybrid.learn.relational`), with
    hybrid.learn.config's number of message-passing rounds."""
    from hybrid.learn.relational import RelationalQNetwork

    return RelationalQNetwork(task, groups, config, generator, rounds=names.NETWORKS["relational"])


# name -> builder (task, groups, config, generator) -> QNetwork; the names are hybrid.learn.config's
NETWORKS: dict[str, Callable[..., QNetwork]] = {
    **{
        name: partial(FlatQNetwork, hidden_layers=layers)
        for name, layers in names.NETWORKS.items()
        if name != "relational"
    },
    "relational": relational_network,
}


def build_network(
    task: Task, groups: ActionGroups, config: TrainConfig, generator: torch.Generator
) -> QNetwork:
    """``config.net``'s network for a task's action groups, initialised from ``generator``."""
    return NETWORKS[config.net](task, groups, config, generator)


class Workspace:
    """Tensors that a computation repeated every iteration writes into again (``out=``), by name
    and shape, instead of new ones each time. A new tensor of a few megabytes is fresh memory
    from the operating system more often than not (the C allocator hands freed large blocks back),
    and touching it costs a page fault per 4 KB: a K = 40 DRL4 update's activations and gradients
    took about a third as much system CPU as its products took user CPU. The products and sums
    written into a workspace are the same kernels on the same operands, so the same floats."""

    def __init__(self) -> None:
        self.tensors: dict[tuple, torch.Tensor] = {}

    def get(self, name: tuple, shape: tuple[int, ...], like: torch.Tensor) -> torch.Tensor:
        """The tensor kept as ``name``, of ``shape`` and ``like``'s dtype and device (a new one
        when it has another shape: a batch whose agents left)."""
        tensor = self.tensors.get(name)
        if tensor is None or tensor.shape != shape:
            tensor = self.tensors[name] = torch.empty(shape, dtype=like.dtype, device=like.device)
        return tensor


def stacked_forward(
    params: list[torch.Tensor],
    x: torch.Tensor,
    inputs: list[torch.Tensor] | None = None,
    workspace: Workspace | None = None,
) -> torch.Tensor:
    """K flat networks at once on (K, rows, inputs), each agent's layers as FactoredQNetwork.forward
    computes them (``params``: weight (K, in, out), bias (K, out), weight, bias, ..., the output
    layer last). ``inputs``: a list that gets each layer's input (the ReLU's output for every
    layer but the first), what the batched engine's written-out backward pass reads.
    ``workspace``: each layer's output is written into its tensor there (valid until the next
    call with the same workspace), not into a new one."""
    last = len(params) // 2 - 1
    for i in range(last + 1):
        if inputs is not None:
            inputs.append(x)
        weight = params[2 * i]
        out = None
        if workspace is not None:
            out = workspace.get(("forward", i), (*x.shape[:2], weight.shape[2]), x)
        x = torch.baddbmm(params[2 * i + 1].unsqueeze(1), x, weight, out=out)
        if i < last:
            x = x.relu_()  # in place: the product's output is this call's own tensor
    return x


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


def stackable(name: str) -> bool:
    """Whether the K-agent engine stacks the layers of ``name``'s networks (otherwise each such
    run trains its own network as it is, one agent a batch)."""
    builder = NETWORKS[name]
    return bool(getattr(getattr(builder, "func", builder), "stackable", False))
