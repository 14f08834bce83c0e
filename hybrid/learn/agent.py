"""The factored DQN agent: a Q-network over one task's observations and action groups.

:class:`Agent` is the narrow interface the training loop, the policy check and ``hybrid act``
share: ``q_values`` (a batch of observations -> Q values), ``act`` (epsilon-greedy), ``update``
(one gradient step on a replay batch, returning the new priorities) and ``sync_target``. Its
network is a plug-in from :data:`hybrid.learn.nets.NETWORKS` (a :class:`~hybrid.learn.nets.QNetwork`:
its input encoding, its output groups and how actions are read from them); the agent never asks
which kind it has.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from hybrid.learn.config import TrainConfig
from hybrid.learn.memory import Batch
from hybrid.learn.nets import build_network
from hybrid.learn.targets import (
    GroupIndex,
    agents_next_state_values,
    loss_and_priorities,
    margin_loss,
    td_errors,
)
from hybrid.model.encode import ActionGroups
from hybrid.model.task import Task


class Agent:
    """Network, optional target network, optimizer and action choice for one task."""

    def __init__(self, task: Task, groups: ActionGroups, config: TrainConfig, generator: torch.Generator):
        self.config = config
        self.groups = groups
        self.network = build_network(task, groups, config, generator)
        self.encoder = self.network.encoder
        self.heads = self.network.heads
        self.target = copy.deepcopy(self.network) if config.source == "target" else None
        if self.target is not None:
            self.target.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=config.learning_rate, fused=True)
        self.index = GroupIndex.of(self.heads.sizes)
        self.chooser = self.network.chooser(groups, config.mask)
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
            values = agents_next_state_values(
                self.index, q_next, used, [config.estimate], [config.double], online, self.heads.schema_groups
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
