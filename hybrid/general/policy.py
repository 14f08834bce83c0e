"""A trained general policy: the relational network with its vocabulary and options, saved as a run
folder, and the greedy policy it defines on any problem of its domain.

A run folder holds ``config.json`` (the vocabulary, the network's shape, the training options and
what training measured), ``weights.pt`` (the network's ``state_dict``) and ``domain.pddl`` (the
domain it was trained on), so ``hybrid check RUNDIR`` needs nothing else. The greedy policy takes,
in a state, the applicable operator whose successor minimises cost + V(successor) (``choice
"value"``, the R-GNN papers' policy; all successors are one batch for the network), or the largest
Q (``choice "q"``: one forward pass, no successors). :meth:`GeneralPolicy.rollout` runs it from a
state without search: a state seen twice is a cycle, a failure.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hybrid.errors import InputFileError, Location
from hybrid.general.graphs import ProblemGraphs, Vocabulary, batch_graphs, operator_inputs
from hybrid.model.task import Task, set_bits
from hybrid.sim import simulator_of

if TYPE_CHECKING:  # torch is imported where the network computes: a frozen room agent runs without it
    from hybrid.general.network import RelationalNetwork

CONFIG = "config.json"
ENSEMBLE_KIND = "relational-ensemble"  # a run folder of several policies whose values are averaged
WEIGHTS = "weights.pt"
DOMAIN = "domain.pddl"
CHOICES = ("value", "q")
ROUND_RULES = ("fixed", "objects")


def rounds_for(rule: int | str, layers: int, task: Task) -> int:
    """Message-passing rounds on ``task``: ``"fixed"`` the training's ``layers``, ``"objects"`` at
    least one per object (``max(layers, objects)``: in blocksworld whether a block is well placed
    depends on every block below it), or a number."""
    if isinstance(rule, int):
        return rule
    if rule == "objects":
        return max(layers, len(task.objects))
    if rule == "fixed":
        return layers
    raise ValueError(f"unknown rounds rule {rule!r} (known: {', '.join(ROUND_RULES)} or a number)")


def step_cap(task: Task) -> int:
    """The greedy rollout's step limit: 1,000 steps or 10 per object, whichever is larger."""
    return max(1000, 10 * len(task.objects))


def least_cost(task: Task) -> float:
    """The least operator cost of ``task``: a lower bound on the cost to the goal of any state that
    is not a goal state (0 where an operator is free)."""
    costs = task.operator_costs
    return float(costs.min()) if len(costs) else 0.0


def greedy_choice(
    costs: np.ndarray, goal: np.ndarray, values: np.ndarray, floor: float, tie: float = 0.0
) -> int:
    """The greedy step among a state's successors: the index of least cost + V(successor), where a
    successor that reaches the goal (``goal``) is worth its cost alone and is taken whenever no other
    can be cheaper, that is, when its cost is at most every other's cost + ``floor`` (the least cost
    of a state that is not a goal, :func:`least_cost`). The network's V errs by an offset that grows
    with the number of objects (the additive readout's small share per object: V about -3.6 one step
    from the goal at 50 blocks), which comparisons among successors cancel but the exact 0 of the
    goal does not: without the rule the policy steps past the goal into a cycle. Ties go to the
    first index (the task's operator order); with ``tie``, scores within it of the least are ties
    too (float32 rounding: interchangeable objects' successors get the same value up to about 1e-6,
    and which of them rounds lower depends on how the batch was computed)."""
    scores = costs + np.where(goal, 0.0, values)
    if goal.any():
        best_goal = int(np.argmin(np.where(goal, costs, np.inf)))
        others = costs + np.maximum(values, floor)
        if not (~goal).any() or costs[best_goal] <= np.min(others[~goal]) + tie:
            return best_goal
    if tie:
        return int(np.flatnonzero(scores <= scores.min() + tie)[0])
    return int(np.argmin(scores))


def _torch_for_inference():
    """torch, imported now (not at module level: a frozen room agent's answer never needs it) and
    set to one thread: the graphs are small, a second thread only waits (30x slower on two loaded
    cores, measured)."""
    import torch

    torch.set_num_threads(1)
    return torch


@dataclass
class Rollout:
    """A greedy run from a state: the operators applied, whether the goal was reached and, if not,
    why it stopped ("cycle", "dead end" or "step cap")."""

    plan: list[int]
    solved: bool
    stopped: str | None


class GeneralPolicy:
    """The relational network of one domain and what it was trained with (see the module docstring)."""

    def __init__(
        self,
        network: RelationalNetwork,
        domain_text: str,
        config: dict | None = None,
        choice: str = "value",
        rounds: int | str = "fixed",
        tie: float = 0.0,
    ):
        self.network = network
        self.vocabulary = network.vocabulary
        self.domain_text = domain_text
        self.config = dict(config or {})
        self.choice = choice
        self.rounds = rounds
        """message-passing rounds on a problem: a rule of :func:`rounds_for` or a number"""
        self.tie = tie
        """the greedy step's tie margin (:func:`greedy_choice`)"""
        self._graphs: dict[int, ProblemGraphs] = {}

    # -- files ----------------------------------------------------------------------------------
    def save(self, run_dir: str | Path) -> Path:
        import torch

        folder = Path(run_dir)
        folder.mkdir(parents=True, exist_ok=True)
        data = {
            "kind": "relational",
            "vocabulary": self.vocabulary.to_dict(),
            "width": self.network.width,
            "layers": self.network.layers,
            "readout": self.network.readout_kind,
            "nullary_to_objects": self.network.nullary_to_objects,
            "choice": self.choice,
            "rounds": self.rounds,
            **self.config,
        }
        (folder / CONFIG).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        torch.save(self.network.state_dict(), folder / WEIGHTS)
        (folder / DOMAIN).write_text(self.domain_text, encoding="utf-8")
        return folder

    @classmethod
    def load(cls, run_dir: str | Path) -> GeneralPolicy:
        import torch

        from hybrid.general.network import RelationalNetwork

        folder = Path(run_dir)
        config_path = folder / CONFIG
        data, domain_text = read_run_folder(folder)
        if data.get("kind") == ENSEMBLE_KIND and cls is GeneralPolicy:
            return PolicyEnsemble.load(folder)
        if data.get("kind") != "relational":
            raise InputFileError(
                f"{folder} holds a run of another kind (not --policy relational)",
                location=Location(str(config_path)),
                hint="hybrid check RUNDIR --problems takes the run folders of `hybrid train --policy relational`",
            )
        vocabulary = Vocabulary.from_dict(data["vocabulary"])
        network = RelationalNetwork(
            vocabulary,
            width=int(data["width"]),
            layers=int(data["layers"]),
            readout=data.get("readout", "mlp"),
            nullary_to_objects=bool(data.get("nullary_to_objects", True)),
        )
        try:
            network.load_state_dict(
                network.upgrade_state_dict(torch.load(folder / WEIGHTS, weights_only=True))
            )
        except (OSError, RuntimeError) as exc:
            raise InputFileError(
                f"cannot read the network's weights: {exc}", location=Location(str(folder / WEIGHTS))
            ) from None
        config = {
            k: v
            for k, v in data.items()
            if k
            not in (
                "kind",
                "vocabulary",
                "width",
                "layers",
                "readout",
                "nullary_to_objects",
                "choice",
                "rounds",
            )
        }
        return cls(
            network,
            domain_text,
            config,
            choice=data.get("choice", "value"),
            rounds=data.get("rounds", "fixed"),
        )

    # -- the network on a task ------------------------------------------------------------------
    def graphs(self, task: Task, where: str = "the policy") -> ProblemGraphs:
        """The task's tables for the network (kept for the task while it lives)."""
        found = self._graphs.get(id(task))
        if found is None or found.task is not task:
            self.vocabulary.check(task, where)
            found = self._graphs[id(task)] = ProblemGraphs(task, self.vocabulary)
        return found

    def share_graphs(self, graphs: list[ProblemGraphs]) -> None:
        """Use these tables for their tasks (built elsewhere: the Bellman term's unlabelled problems,
        whose files, which a domain's static facts are read from, may be gone by then)."""
        for found in graphs:
            self._graphs[id(found.task)] = found

    def values(self, task: Task, states: list[int]) -> np.ndarray:
        """The network's estimate of the cost to the goal from each state."""
        torch = _torch_for_inference()
        with torch.inference_mode():
            self.network.eval()
            graphs = self.graphs(task)
            rounds = rounds_for(self.rounds, self.network.layers, task)
            return self.network(batch_graphs([(graphs, s) for s in states]), rounds).numpy()

    def successor_values(self, task: Task, state: int, successors: list[int]) -> np.ndarray:
        """:meth:`values` of ``successors``, states one operator away from ``state`` (the greedy
        step's batch; a policy that can reuse the state's own computation does)."""
        return self.values(task, successors)

    def q_values(self, task: Task, state: int, operators: list[int]) -> np.ndarray:
        """The network's Q (estimated cost to the goal after applying the operator) of each operator."""
        torch = _torch_for_inference()
        with torch.inference_mode():
            self.network.eval()
            graphs = self.graphs(task)
            batch = batch_graphs([(graphs, state)])
            h, summary = self.network.embed(batch, rounds_for(self.rounds, self.network.layers, task))
            return self.network.q(
                h, summary, *operator_inputs([(graphs, operators)], batch.object_offset)
            ).numpy()

    def choose(self, task: Task, state: int, operators: list[int] | None = None) -> int | None:
        """The greedy operator in ``state`` (None: none applies). Ties go to the operator listed
        first (the task's operator order), so the choice is deterministic."""
        sim = simulator_of(task)
        ops = set_bits(sim.applicable_mask(state)) if operators is None else operators
        if not ops:
            return None
        if self.choice == "q":
            return ops[int(np.argmin(self.q_values(task, state, ops)))]
        successors = [sim.successor(state, op) for op in ops]
        goal = np.array([task.goal_reached(s) for s in successors])
        values = self.successor_values(task, state, successors)
        return ops[greedy_choice(task.operator_costs[ops], goal, values, least_cost(task), self.tie)]

    def rollout(self, task: Task, start: int | None = None, cap: int | None = None) -> Rollout:
        """The greedy policy from ``start`` (default: the initial state), no search."""
        sim = simulator_of(task)
        state = task.initial_state if start is None else start
        cap = step_cap(task) if cap is None else cap
        seen = {state}
        plan: list[int] = []
        while not task.goal_reached(state):
            if len(plan) >= cap:
                return Rollout(plan, False, "step cap")
            op = self.choose(task, state)
            if op is None:
                return Rollout(plan, False, "dead end")
            plan.append(op)
            state = sim.successor(state, op)
            if state in seen:
                return Rollout(plan, False, "cycle")
            seen.add(state)
        return Rollout(plan, True, None)


class PolicyEnsemble(GeneralPolicy):
    """Several general policies of one domain (the same recipe under other seeds, say) acting as
    one: every value and Q is the mean of the members' (:meth:`values`, :meth:`successor_values`,
    :meth:`q_values`), so the greedy step, the rollout and gbfs-learned read the mean. A seed's
    network errs where another's need not (docs/general.md: three blocks seeds alone 59, 59 and 50
    of 60 problems, their mean 59), at K times the training and the evaluation.

    Saved as a run folder whose ``config.json`` has ``kind`` "relational-ensemble" and the members'
    folder names (``member-0``...), each a whole run folder of its own beside it;
    :meth:`GeneralPolicy.load` reads either kind."""

    def __init__(self, members: list[GeneralPolicy], config: dict | None = None):
        if not members:
            raise ValueError("an ensemble needs at least one policy")
        first = members[0]
        for member in members[1:]:
            if member.vocabulary.to_dict() != first.vocabulary.to_dict():
                raise InputFileError(
                    "the ensemble's policies read different vocabularies (another domain, or other "
                    "training problems' predicates): their values cannot be averaged",
                    hint="ensemble runs trained on the same domain and problems",
                )
        super().__init__(first.network, first.domain_text, config, first.choice, first.rounds, first.tie)
        self.members = list(members)

    def save(self, run_dir: str | Path, members_saved: bool = False) -> Path:
        """The ensemble's run folder; ``members_saved``: the members' folders (``member-I``) are
        there already (training wrote them), so only the ensemble's config is written."""
        folder = Path(run_dir)
        folder.mkdir(parents=True, exist_ok=True)
        names = [f"member-{i}" for i in range(len(self.members))]
        if not members_saved:
            for name, member in zip(names, self.members, strict=True):
                member.save(folder / name)
        data = {"kind": ENSEMBLE_KIND, "members": names, **self.config}
        (folder / CONFIG).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        (folder / DOMAIN).write_text(self.domain_text, encoding="utf-8")
        return folder

    @classmethod
    def load(cls, run_dir: str | Path) -> PolicyEnsemble:
        folder = Path(run_dir)
        data, _ = read_run_folder(folder)
        names = data.get("members")
        if data.get("kind") != ENSEMBLE_KIND or not isinstance(names, list) or not names:
            raise InputFileError(
                f"{folder} is not an ensemble of general policies (no members listed)",
                location=Location(str(folder / CONFIG)),
                hint="give a folder written by `hybrid train ... --policy relational --ensemble K --out DIR`",
            )
        members = [GeneralPolicy.load(folder / str(name)) for name in names]
        config = {k: v for k, v in data.items() if k not in ("kind", "members")}
        return cls(members, config)

    def graphs(self, task: Task, where: str = "the policy") -> ProblemGraphs:
        found = super().graphs(task, where)
        for member in self.members:  # one set of tables for all (they read one vocabulary)
            member.share_graphs([found])
        return found

    def share_graphs(self, graphs: list[ProblemGraphs]) -> None:
        super().share_graphs(graphs)
        for member in self.members:
            member.share_graphs(graphs)

    def values(self, task: Task, states: list[int]) -> np.ndarray:
        self.graphs(task)
        return np.mean([member.values(task, states) for member in self.members], axis=0)

    def successor_values(self, task: Task, state: int, successors: list[int]) -> np.ndarray:
        self.graphs(task)
        return np.mean([member.successor_values(task, state, successors) for member in self.members], axis=0)

    def q_values(self, task: Task, state: int, operators: list[int]) -> np.ndarray:
        self.graphs(task)
        return np.mean([member.q_values(task, state, operators) for member in self.members], axis=0)


def read_run_folder(
    run_dir: str | Path,
    what: str = "a general policy's run folder",
    hint: str = "give a folder written by `hybrid train DOMAIN --problems ... --policy relational --out DIR`",
) -> tuple[dict, str]:
    """A general policy's config.json and domain text, read without building its network."""
    folder = Path(run_dir)
    try:
        data = json.loads((folder / CONFIG).read_text(encoding="utf-8"))
        domain_text = (folder / DOMAIN).read_text(encoding="utf-8")
    except (OSError, json.JSONDecodeError) as exc:
        raise InputFileError(
            f"{folder} is not {what} ({exc})", location=Location(str(folder)), hint=hint
        ) from None
    return data, domain_text
