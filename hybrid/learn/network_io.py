"""What a Q-network reads and gives: its input encoding (:class:`ObservationEncoder`, the
environment's observation bits -> the network's input) and its output groups (:class:`HeadLayout`,
the Q values of each factored group and which groups an action uses).

Every network plug-in of :data:`hybrid.learn.nets.NETWORKS` has one of each, the flat networks of
:mod:`hybrid.learn.nets` and the relational one of :mod:`hybrid.learn.relational` alike; this
module lies below both, so neither imports the other for them.
"""

from __future__ import annotations

import numpy as np
import torch

from hybrid.model.encode import TensorView
from hybrid.model.task import Task


class ObservationEncoder:
    """What the network sees: the environment's one bit per reachable atom, for both inputs.

    ``tensor`` is the paper's predicate x object x object tensor (Fig. 9), flattened. Only the
    positions of reachable atoms (``columns``) are ever 1; the others are 0 in every state, so
    their first-layer weights never act on the output and never get a gradient. A fully connected
    network on the tensor therefore computes what one on the atom bits computes with those
    columns' weights, and that is how it is computed here (``size`` inputs instead of
    ``tensor_size``, 8,000 against 544 in a VEIL-500 kitchen). What the tensor input changes is the
    first layer's initialisation: it is drawn as for the full tensor (bound 1/sqrt(tensor_size)
    instead of 1/sqrt(atoms), :class:`~hybrid.learn.nets.FactoredQNetwork`), from the same draws
    as the full network's. The results equal the full network's up to float rounding (the sums run
    over the same non-zero terms in another order); :meth:`tensor` gives the full input."""

    def __init__(self, task: Task, kind: str):
        self.kind = kind
        n_atoms = len(task.atoms)
        self.size = n_atoms  # the network's inputs
        if kind == "tensor":
            view = TensorView.of(task)
            self.columns = np.asarray(view.flat_index, dtype=np.int64)
            self.shape = view.shape
            self.tensor_size = int(np.prod(view.shape))
        else:
            self.columns = None
            self.shape = (n_atoms,)
            self.tensor_size = None

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation, dtype=np.uint8)

    def tensor(self, observation: np.ndarray) -> np.ndarray:
        """The paper's flattened tensor of an observation (the ``tensor`` input in full)."""
        if self.columns is None:
            raise ValueError("the atoms input has no tensor")
        observation = np.asarray(observation, dtype=np.uint8)
        out = np.zeros((*observation.shape[:-1], self.tensor_size), dtype=np.uint8)
        out[..., self.columns] = observation
        return out


class HeadLayout:
    """Which output groups the network has, and which an action uses.

    shared (the paper's): the action groups themselves. per-schema: the action group, then for each
    schema one group per parameter position, as large as that position's action group; an action
    of schema A uses the action group and A's own groups."""

    def __init__(
        self,
        sizes: tuple[int, ...],
        positions: list[int],
        used_by_schema: torch.Tensor | None,
        schema_groups: torch.Tensor | None = None,
    ):
        self.sizes = sizes
        self.positions = torch.tensor(positions)  # output group -> action group it stands for
        self.used_by_schema = used_by_schema  # (schemas, output groups); None: shared
        # (schemas, output groups): the output groups an action of each schema uses
        self.schema_groups = used_by_schema if schema_groups is None else schema_groups

    @classmethod
    def of(cls, sizes: tuple[int, ...], arity: tuple[int, ...] | list[int], kind: str) -> HeadLayout:
        if kind == "shared":
            arities = torch.tensor([int(arity[a]) if a < len(arity) else 0 for a in range(sizes[0])])
            groups = torch.arange(len(sizes)).unsqueeze(0) <= arities.unsqueeze(1)
            return cls(sizes, list(range(len(sizes))), None, groups)
        out_sizes, positions, owners = [sizes[0]], [0], [-1]
        for schema in range(sizes[0]):
            for k in range(1, 1 + int(arity[schema]) if schema < len(arity) else 1):
                out_sizes.append(sizes[k])
                positions.append(k)
                owners.append(schema)
        owner = torch.tensor(owners)
        used = (owner.unsqueeze(0) == torch.arange(sizes[0]).unsqueeze(1)) | (owner == -1).unsqueeze(0)
        return cls(tuple(out_sizes), positions, used)

    def schema_slices(self, slices: tuple[slice, ...]) -> list[list[slice]] | None:
        """For each schema, the output slice of each action group it uses (per-schema only)."""
        if self.used_by_schema is None:
            return None
        out = []
        for row in self.used_by_schema.tolist():
            own = [slices[g] for g, u in enumerate(row) if u]  # the action group first, then positions 1..
            out.append(own + [slices[0]] * (len(self.positions) - len(own)))
        return out

    @property
    def outputs_are_actions(self) -> bool:
        """Whether :meth:`outputs` hands the action groups back as they are (the shared heads)."""
        return self.used_by_schema is None

    def outputs(self, actions: torch.Tensor, used: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Action-group vectors and their used groups -> output-group indices and used groups."""
        if self.used_by_schema is None:
            return actions, used
        out_used = self.used_by_schema[actions[:, 0]]
        return actions[:, self.positions] * out_used, out_used
