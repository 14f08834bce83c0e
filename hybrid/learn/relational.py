"""The relational Q-network as a plug-in of the one learner: ``hybrid train ... --net relational``.

The network is hybrid.general's (:class:`~hybrid.general.network.RelationalNetwork`: object
embeddings by message passing over the state's atoms and the goal's, a Q value for each ground
operator from its schema's head and its arguments' embeddings). This module is what the DQN engine
(:mod:`hybrid.learn.batched`) needs of it, as the :class:`~hybrid.learn.nets.QNetwork` protocol
says, so that the engine trains it with every option of the flat networks (the rewards, the
estimates, the target network, PER, DQfD's demonstrations) without asking which kind it has:

* input: the environment's atom bits, as the flat networks read them (:class:`StateGraphs` turns a
  batch of bit rows into the network's graphs, equal to hybrid.general's own ``batch_graphs``);
* output: one group, a Q value for every ground operator of the task (:class:`OperatorHeads` maps
  the environment's factored action, which the replay memory keeps, to its operator). With a
  single group the local, global and mean estimates are one and the same: the largest Q over the
  ground operators of s';
* actions: :class:`OperatorChooser` takes the greedy operator (the largest Q among those the mask
  allows) or a uniform one, and gives the environment its factored action. Every output names a
  ground operator, so ``mask="none"`` means ``grounded`` for it (the engine's vectorised unmasked
  choice, which reads the outputs group by group, is for the flat networks only);
* the network is not stackable: the engine trains each run as one module, one agent a batch.

The DQN's Q of an operator is minus the network's ``q`` (which hybrid.general reads as a cost to
the goal, the least one chosen), so the same weights give the same greedy choice in
:class:`~hybrid.general.policy.GeneralPolicy` with ``choice="q"`` (:func:`general_policy`): a
DQN-trained agent runs on any problem of its domain, whatever its number of objects.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from hybrid.errors import UsageError
from hybrid.general.graphs import GraphBatch, ProblemGraphs, Vocabulary, by_arity
from hybrid.general.network import RelationalNetwork, initialise
from hybrid.learn.config import TrainConfig
from hybrid.learn.network_io import HeadLayout, ObservationEncoder
from hybrid.learn.policy import ActionChooser
from hybrid.model.encode import ActionGroups
from hybrid.model.task import Task


def embedding_width(config: TrainConfig) -> int:
    """An object embedding's size: a quarter of ``config.width`` (32 at the default 128). The
    network's MLPs are two to three embeddings wide (a binary relation's message MLP has 2 x 32
    hidden units), and each doubling of the embedding costs about 2.5x the CPU time of an update
    (blocks invert-4, 64 states: 31 ms at 32, 120 ms at 128)."""
    return max(1, config.width // 4)


class StateGraphs:
    """One task's states as the relational network's :class:`GraphBatch`, read from atom bit rows.

    The tables are hybrid.general's :class:`ProblemGraphs` (kept as arrays, not the task);
    :meth:`batch` builds for a (states, atoms) bit matrix what ``batch_graphs`` builds for the same
    states one by one, facts in the same order, in a few array operations."""

    def __init__(self, task: Task, vocabulary: Vocabulary):
        tables = ProblemGraphs(task, vocabulary)
        self.vocabulary = vocabulary
        self.n_objects = tables.n_objects
        self.n_atoms = tables.n_atoms
        self.arities = np.array([arity for _, arity in vocabulary.relations], dtype=np.int64)
        self.atom_relation, self.atom_args = tables.atom_relation, tables.atom_args
        self.goal_atoms = tables.goal_atoms
        self.goal_pending, self.goal_done = tables.goal_pending, tables.goal_done
        self.fixed_relation, self.fixed_args = tables.fixed_relation, tables.fixed_args
        self.operator_schema, self.operator_args = tables.operator_schema, tables.operator_args
        self.n_operators = len(self.operator_schema)

    def batch(self, bits: np.ndarray) -> GraphBatch:
        """The graphs of the states whose atom bits are the rows of ``bits`` (states, atoms)."""
        holds = np.asarray(bits, dtype=bool)
        states = len(holds)
        # each graph's facts as batch_graphs lists them: its true atoms, the goal's atoms, the fixed facts
        atom_graph, atom = np.nonzero(holds)
        goal_graph = np.repeat(np.arange(states), len(self.goal_atoms))
        goal = np.tile(self.goal_atoms, states)
        goal_relation = np.where(
            holds[goal_graph, goal], np.tile(self.goal_done, states), np.tile(self.goal_pending, states)
        )
        fixed_graph = np.repeat(np.arange(states), len(self.fixed_relation))
        relation = np.concatenate(
            [self.atom_relation[atom], goal_relation, np.tile(self.fixed_relation, states)]
        )
        args = np.concatenate(
            [self.atom_args[atom], self.atom_args[goal], np.tile(self.fixed_args, (states, 1))]
        )
        graph = np.concatenate([atom_graph, goal_graph, fixed_graph])
        kind = np.concatenate(
            [np.zeros(len(atom), np.int64), np.ones(len(goal), np.int64), np.full(len(fixed_graph), 2)]
        )
        within = np.concatenate(
            [
                atom,
                np.tile(np.arange(len(self.goal_atoms)), states),
                np.tile(np.arange(len(self.fixed_relation)), states),
            ]
        )
        order = np.lexsort((within, kind, graph, relation))  # by relation, then as listed
        relation, graph = relation[order], graph[order]
        args = args[order]
        args = np.where(args >= 0, args + (graph * self.n_objects)[:, None], -1)
        bounds = np.searchsorted(relation, np.arange(len(self.arities) + 1))
        relation_args: list[torch.Tensor | None] = []
        nullary = []
        for r, arity in enumerate(self.arities.tolist()):
            lo, hi = bounds[r], bounds[r + 1]
            if hi > lo and arity == 0:
                nullary.append((np.full(hi - lo, r, dtype=np.int64), graph[lo:hi]))
            relation_args.append(
                torch.from_numpy(np.ascontiguousarray(args[lo:hi, :arity])) if hi > lo and arity else None
            )
        empty = np.zeros(0, dtype=np.int64)
        arity_args, arity_segments = by_arity(relation_args, self.vocabulary)
        return GraphBatch(
            n_graphs=states,
            n_objects=states * self.n_objects,
            graph_of_object=torch.from_numpy(np.repeat(np.arange(states), self.n_objects)),
            object_offset=np.arange(states, dtype=np.int64) * self.n_objects,
            relation_args=relation_args,
            nullary_relation=torch.from_numpy(np.concatenate([r for r, _ in nullary] or [empty])),
            nullary_graph=torch.from_numpy(np.concatenate([g for _, g in nullary] or [empty])),
            arity_args=arity_args,
            arity_segments=arity_segments,
        )

    def operators(self, states: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Every ground operator of each of ``states`` graphs: (graph, schema, argument objects)."""
        graph = np.repeat(np.arange(states), self.n_operators)
        offsets = (graph * self.n_objects)[:, None]
        args = np.tile(self.operator_args, (states, 1))
        args = np.where(args >= 0, args + offsets, -1)
        return (
            torch.from_numpy(graph),
            torch.from_numpy(np.tile(self.operator_schema, states)),
            torch.from_numpy(args),
        )


class OperatorHeads(HeadLayout):
    """One output group, a Q value per ground operator; a factored action uses it through its
    operator (:meth:`outputs`)."""

    def __init__(self, groups: ActionGroups):
        n_operators = len(groups.operator_codes)
        super().__init__(
            (n_operators,), [0], None, schema_groups=torch.ones((n_operators, 1), dtype=torch.bool)
        )
        # a factored action's operator: its used groups' values as one mixed-radix key, looked up
        self.radix = np.array([max(1, s) for s in groups.sizes], dtype=np.int64)
        keys = self._keys(np.maximum(groups.operator_codes, 0), groups.operator_codes >= 0)
        self.order = np.argsort(keys, kind="stable")
        self.sorted_keys = keys[self.order]

    def _keys(self, actions: np.ndarray, used: np.ndarray) -> np.ndarray:
        return np.ravel_multi_index(tuple(np.where(used, actions, 0).T), self.radix)

    def operators(self, actions: np.ndarray, used: np.ndarray) -> np.ndarray:
        """The ground operator of each factored action (rows of ``actions`` and their used groups)."""
        keys = self._keys(actions, used)
        place = np.searchsorted(self.sorted_keys, keys).clip(max=len(self.sorted_keys) - 1)
        if not np.array_equal(self.sorted_keys[place], keys):
            raise ValueError("an action that names no ground operator has no Q value here")
        return self.order[place]

    @property
    def outputs_are_actions(self) -> bool:  # one output group: the operator, not the action groups
        return False

    def outputs(self, actions: torch.Tensor, used: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        operators = self.operators(actions.numpy(), used.numpy())
        return torch.from_numpy(operators).unsqueeze(1), torch.ones((len(operators), 1), dtype=torch.bool)


class OperatorChooser(ActionChooser):
    """The greedy and random choices over ground operators: the largest Q among those the mask
    allows, or one of them uniformly; the environment gets the operator's factored action."""

    def __init__(self, groups: ActionGroups, mask: str):
        # every output names a ground operator, so no mask means a choice among all of them
        super().__init__(
            groups, (slice(0, len(groups.operator_codes)),), "grounded" if mask == "none" else mask
        )

    def greedy(self, q: np.ndarray, allowed: np.ndarray | None) -> np.ndarray:
        if allowed is None or not len(allowed):  # nothing applicable: the best of all (a wasted step)
            allowed = self._all
        return self.groups.encode(int(allowed[int(np.argmax(q[allowed]))]))

    def random(self, rng: np.random.Generator, allowed: np.ndarray | None) -> np.ndarray:
        if allowed is None or not len(allowed):
            allowed = self._all
        return self.groups.encode(int(allowed[rng.integers(len(allowed))]))

    def slice_of(self, group: int, schema: int) -> slice:
        raise UsageError(
            "the relational network has one Q value per ground operator, not one per action group, "
            "which is what is read here",
            hint="read its values by operator (chosen_values, operator_scores, group_bars)",
        )

    def _name(self, operator: int) -> str:
        return self.groups.describe(self.groups.encode(operator))

    def chosen_values(self, q: np.ndarray, action: np.ndarray) -> list[tuple[str, str | None, float]]:
        operator = self.groups.decode(action)
        if operator is None:
            return []
        return [("operator", self._name(operator), float(q[operator]))]

    def operator_scores(self, q: np.ndarray) -> dict[int, tuple[float, ...]]:
        return {op: (float(q[op]),) for op in range(len(self.codes))}

    def group_bars(self, q: np.ndarray, action: np.ndarray) -> list[dict]:
        operator = self.groups.decode(action)
        return [
            {
                "group": "operator",
                "labels": [self._name(op) for op in range(len(self.codes))],
                "values": [round(float(v), 5) for v in q[: len(self.codes)]],
                "chosen": operator,
                "used": True,
            }
        ]

    def operator_value(self, q: np.ndarray, action: np.ndarray) -> float:
        """The Q value of the ground operator that ``action`` names."""
        operator = self.groups.decode(action)
        if operator is None:
            raise ValueError("the action names no ground operator")
        return float(q[operator])


class RelationalQNetwork(nn.Module):
    """hybrid.general's relational network as a :class:`~hybrid.learn.nets.QNetwork` (see the module
    docstring): ``rounds`` message-passing rounds over ``embedding_width(config)``-wide objects,
    initialised from ``generator``."""

    stackable = False

    def __init__(
        self,
        task: Task,
        groups: ActionGroups,
        config: TrainConfig,
        generator: torch.Generator,
        rounds: int,
    ):
        super().__init__()
        if config.observation != "atoms":
            raise UsageError(
                "the relational network reads the state's atoms as a graph; --observation tensor is the flat networks'",
                hint="leave --observation out with --net relational",
            )
        if config.heads != "shared":
            raise UsageError(
                "the relational network has one Q value per ground operator; --heads per-schema is the flat networks'",
                hint="leave --heads out with --net relational",
            )
        vocabulary = Vocabulary.of(task)
        self.graphs = StateGraphs(task, vocabulary)
        self.relational = RelationalNetwork(vocabulary, width=embedding_width(config), layers=rounds)
        initialise(self.relational, generator)
        self.encoder = ObservationEncoder(task, "atoms")
        self.heads = OperatorHeads(groups)
        self.group_slices = (slice(0, self.graphs.n_operators),)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """(states, atoms) bits -> (states, ground operators) Q values."""
        bits = inputs.detach().cpu().numpy() > 0.5
        states = len(bits)
        batch = self.graphs.batch(bits)
        h, summary = self.relational.embed(batch)
        q = self.relational.q(h, summary, *self.graphs.operators(states))
        return -q.reshape(states, self.graphs.n_operators)

    def chooser(self, groups: ActionGroups, mask: str) -> OperatorChooser:
        return OperatorChooser(groups, mask)


def general_policy(network: RelationalQNetwork, domain_text: str, config: dict | None = None):
    """The same weights as hybrid.general's greedy policy (``choice="q"``: the operator of least
    network q, which is the DQN's largest Q), for any problem of the domain."""
    from hybrid.general.policy import GeneralPolicy

    return GeneralPolicy(network.relational, domain_text, config, choice="q")
