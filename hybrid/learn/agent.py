"""The factored DQN agent: a Q-network over one task's observations and action groups.

:class:`Agent` is what acting needs, and what the test episodes, the policy check and ``hybrid
act`` share: ``q_values`` (a batch of observations -> Q values) and ``act`` (epsilon-greedy). Its
network is a plug-in from :data:`hybrid.learn.nets.NETWORKS` (a :class:`~hybrid.learn.nets.QNetwork`:
its input encoding, its output groups and how actions are read from them); the agent never asks
which kind it has. Learning is the engine's (:mod:`hybrid.learn.batched`): it trains K agents'
weights at once and copies an agent's into its network for its test episodes and its result.
"""

from __future__ import annotations

import numpy as np
import torch

from hybrid.errors import InputFileError
from hybrid.learn.config import TrainConfig
from hybrid.learn.nets import build_network
from hybrid.learn.targets import GroupIndex
from hybrid.model.encode import ActionGroups
from hybrid.model.task import Task

# what a checkpoint.pt says its weights are laid out as; one without it is refused
WEIGHT_LAYOUT = "inputs-outputs"


class Agent:
    """A Q-network and its action choice for one task."""

    def __init__(self, task: Task, groups: ActionGroups, config: TrainConfig, generator: torch.Generator):
        self.config = config
        self.groups = groups
        self.network = build_network(task, groups, config, generator)
        self.encoder = self.network.encoder
        self.heads = self.network.heads
        self.index = GroupIndex.of(self.heads.sizes)
        self.chooser = self.network.chooser(groups, config.mask)
        self._one = torch.zeros((1, self.encoder.size), dtype=torch.float32)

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

    # -- persistence (checkpoint.pt) ---------------------------------------------------------
    def state_dict(self) -> dict:
        return {"network": self.network.state_dict(), "layout": WEIGHT_LAYOUT}

    def load_state_dict(self, state: dict) -> None:
        if state.get("layout") != WEIGHT_LAYOUT:
            raise InputFileError(
                "this checkpoint.pt was written by an older learner (nn.Linear's weight layout), "
                "which this one does not load",
                hint="train the run again with this version of hybrid",
            )
        self.network.load_state_dict(state["network"])
