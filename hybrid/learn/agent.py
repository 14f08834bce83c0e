"""The factored DQN agent: a Q-network over one task's observations and action groups.

:class:`Agent` is the narrow interface the training loop, the policy check and ``hybrid act``
share: ``q_values`` (a batch of observations -> Q values), ``act`` (epsilon-greedy), ``update``
(one gradient step on a replay batch, returning the new priorities) and ``sync_target``.
:class:`ObservationEncoder` says what the network sees: the environment's one bit per atom, for
the paper's tensor input (predicate x object x object, flattened) too, computed compactly.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from hybrid.learn.config import TrainConfig
from hybrid.learn.nets import build_network
from hybrid.learn.policy import ActionChooser
from hybrid.learn.replay import Batch
from hybrid.learn.targets import GroupIndex, loss_and_priorities, margin_loss, next_state_values, td_errors
from hybrid.model.encode import ActionGroups, TensorView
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

    def outputs(self, actions: torch.Tensor, used: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Action-group vectors and their used groups -> output-group indices and used groups."""
        if self.used_by_schema is None:
            return actions, used
        out_used = self.used_by_schema[actions[:, 0]]
        return actions[:, self.positions] * out_used, out_used


class Agent:
    """Network, optional target network, optimizer and action choice for one task."""

    def __init__(self, task: Task, groups: ActionGroups, config: TrainConfig, generator: torch.Generator):
        self.config = config
        self.groups = groups
        self.encoder = ObservationEncoder(task, config.observation)
        sizes = tuple(max(1, s) for s in groups.sizes)
        self.heads = HeadLayout.of(sizes, groups.schema_arity, config.heads)
        self.network = build_network(
            config.net,
            self.encoder.size,
            self.heads.sizes,
            config.width,
            generator,
            self.encoder.tensor_size,
            self.encoder.columns,
        )
        self.target = copy.deepcopy(self.network) if config.source == "target" else None
        if self.target is not None:
            self.target.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=config.learning_rate, fused=True)
        self.index = GroupIndex.of(self.heads.sizes)
        slices = self.network.group_slices
        per_schema = self.heads.schema_slices(slices)
        self.chooser = ActionChooser(
            groups, slices if per_schema is None else (slices[0],), config.mask, head_slices=per_schema
        )
        self._one = torch.zeros((1, self.encoder.size), dtype=torch.float32)

    # -- acting ------------------------------------------------------------------------------
    @torch.no_grad()
    def q_values(self, inputs: np.ndarray) -> np.ndarray:
        """Q values for a batch of encoded inputs: (batch, total)."""
        return self.network(torch.from_numpy(np.asarray(inputs, dtype=np.float32))).numpy()

    @torch.no_grad()
    def q_one(self, encoded: np.ndarray) -> np.ndarray:
        self._one[0] = torch.from_numpy(encoded)
        return self.network(self._one)[0].numpy()

    def act(
        self,
        encoded: np.ndarray,
        operator_mask: np.ndarray | None,
        rng: np.random.Generator,
        epsilon: float,
    ) -> np.ndarray:
        """Epsilon-greedy: a random action with probability epsilon, else the greedy one."""
        allowed = self.chooser.allowed(operator_mask)
        if epsilon > 0 and rng.random() < epsilon:
            return self.chooser.random(rng, allowed)
        return self.chooser.greedy(self.q_one(encoded), allowed)

    # -- learning ----------------------------------------------------------------------------
    def update(self, batch: Batch, demonstrated: Batch | None = None) -> np.ndarray:
        """One gradient step on a batch; returns each transition's new priority (eq. 10).

        ``demonstrated``: demonstration transitions learnt from in the same step (their TD errors
        beside the batch's, and DQfD's margin loss with weight ``config.margin``); the priorities
        returned are the batch's alone."""
        config = self.config
        extra = 0
        if demonstrated is not None:
            extra = len(demonstrated.rewards)
            batch = batch.joined(demonstrated)
        size = len(batch.rewards)
        both = torch.from_numpy(np.concatenate((batch.observations, batch.next_observations))).float()
        actions, used = self.heads.outputs(torch.from_numpy(batch.actions), torch.from_numpy(batch.used))
        if self.target is None:  # s and s' in one pass; s' is read without gradient
            q_both = self.network(both)
            q, q_next = q_both[:size], q_both[size:].detach()
            online = q_next if config.double else None
        else:
            q = self.network(both[:size])
            with torch.no_grad():
                q_next = self.target(both[size:])
                online = self.network(both[size:]) if config.double else None
        q_taken = self.index.taken(q, actions)
        with torch.no_grad():
            values = next_state_values(
                self.index, q_next, used, config.estimate, online, self.heads.schema_groups
            )
        errors = td_errors(
            q_taken,
            torch.from_numpy(batch.rewards),
            torch.from_numpy(batch.terminated),
            values,
            used,
            config.gamma,
        )
        loss, priorities = loss_and_priorities(errors, used, torch.from_numpy(batch.weights))
        if extra and config.margin:
            loss = loss + config.margin * margin_loss(self.index, q[-extra:], actions[-extra:], used[-extra:])
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return priorities[: size - extra].numpy()

    def sync_target(self) -> None:
        if self.target is not None:
            self.target.load_state_dict(self.network.state_dict())

    # -- persistence -------------------------------------------------------------------------
    def state_dict(self) -> dict:
        out = {
            "network": self.network.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "layout": WEIGHT_LAYOUT,
        }
        if self.target is not None:
            out["target"] = self.target.state_dict()
        return out

    def load_state_dict(self, state: dict) -> None:
        if state.get("layout") != WEIGHT_LAYOUT:
            state = _from_linear_layout(state)
        self.network.load_state_dict(state["network"])
        if "optimizer" in state:
            self.optimizer.load_state_dict(state["optimizer"])
        if self.target is not None:
            self.target.load_state_dict(state.get("target", state["network"]))


# Checkpoints name the layout of their weights; those without it (written before hybrid's layers
# stored their weights (inputs, outputs)) hold nn.Linear's (outputs, inputs), and are transposed
# on loading, Adam's moments with them.
WEIGHT_LAYOUT = "inputs-outputs"


def _from_linear_layout(state: dict) -> dict:
    def weights(tensors: dict) -> dict:
        return {k: v.t().contiguous() if k.endswith(".weight") else v for k, v in tensors.items()}

    out = dict(state)
    for name in ("network", "target"):
        if name in out:
            out[name] = weights(out[name])
    if "optimizer" in out:
        optimizer = dict(out["optimizer"])
        optimizer["state"] = {
            index: {
                k: v.t().contiguous() if torch.is_tensor(v) and v.dim() == 2 else v
                for k, v in moments.items()
            }
            for index, moments in optimizer["state"].items()
        }
        out["optimizer"] = optimizer
    return out
