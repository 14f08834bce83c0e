"""Training one general policy over a set of problems: the supervised V* recipe of the R-GNN papers.

Labels first (:func:`labelled_states`): each training problem is loaded with hybrid's own loader
and its reachable state space enumerated (:func:`hybrid.planning.exact.explore`), and every state
gets the planner's optimal cost to the goal (``cost_distances``); each applicable operator gets
cost + V*(successor), the label of its Q. A state with no path to the goal is labelled one more than
the problem's largest finite distance. A problem whose space is larger than ``max_states`` is
sampled instead: random walks from its initial state, each state labelled by A* (LM-cut) within a
small limit (those it cannot solve are left out; their operators get no Q labels).

Then the network (:mod:`hybrid.general.network`) is fitted (:func:`fit`, the public entry for any
labelled states) by Adam on minibatches of labelled
states drawn from all problems: mean squared error of V against V* plus ``q_weight`` times that of
Q against its labels (a Bellman-consistency term with the exact successor values), and, with
``edge_weight``, each state's step also holds one successor drawn at random, V's error on it, and
``edge_weight`` times the error of V(state) - V(successor) against V*(state) - V*(successor): the
differences the greedy policy compares, fitted directly. With
``curriculum`` the steps are split into stages by problem size, the smallest problems first, each
stage adding the next size. With ``unlabelled`` problems and ``bellman_weight``, each step also fits V
of a few states a walk of the network visits on those problems to min over their operators of cost +
V(successor) (:class:`BellmanStates`): larger states than the labelled ones, without labels. The
walks wait until the network has trained on the labels a while and take at most a share of a CPU
budget (:class:`RefreshSchedule`). With validation problems or weight averaging the run keeps other
weights than the last step's (:mod:`hybrid.general.selection`).
Everything random is drawn from generators made from ``seed`` and torch runs on one thread, so the
same seed gives the same weights on CPU (``budget_s``, a cap on the process's CPU seconds, stops at
a step that depends on the machine's speed).
"""

from __future__ import annotations

import copy
import math
import random
import tempfile
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from hybrid.errors import SearchLimitError, UsageError, read_text
from hybrid.general.graphs import ProblemGraphs, Vocabulary, batch_graphs, operator_inputs
from hybrid.general.network import READOUTS, RelationalNetwork, initialise
from hybrid.general.policy import CHOICES, ROUND_RULES, GeneralPolicy, greedy_choice, least_cost
from hybrid.general.selection import Validation, WeightAverage
from hybrid.model import load_task
from hybrid.model.task import Task, set_bits
from hybrid.planning.exact import explore
from hybrid.planning.planner import Limits, Status
from hybrid.sim import simulator_of

LOSSES = ("mse", "l1")
TRAIN_ROUNDS = ("fixed", "random")
BELLMAN_WALKS = ("greedy", "unvisited")
BELLMAN_TARGETS = ("frozen", "self")
BELLMAN_KEEPS = ("solved", "all")
LR_DECAYS = ("none", "linear", "cosine")


# named sets of training options, ``hybrid train ... --recipe NAME``; a flag or ``--option`` given
# beside a recipe overrides its value
RECIPES: dict[str, dict] = {
    # the Bellman term with the options measured with it (docs/general.md, "The Bellman term"): 16
    # rounds, the additive readout, the V loss alone, nullary facts read by the readout only; it needs
    # unlabelled problems (``unlabelled`` or ``unlabelled_sizes``, 2-5x the largest labelled size)
    "bellman": {
        "layers": 16,
        "readout": "additive",
        "q_weight": 0.0,
        "nullary_to_objects": False,
        "bellman_weight": 1.0,
    },
}


@dataclass(frozen=True)
class GeneralOptions:
    """How a general policy is trained (the keys ``train_general`` takes besides the seed)."""

    width: int = 32
    """embedding size of an object"""
    layers: int = 12
    """message-passing rounds (one set of weights, applied this many times)"""
    steps: int = 3000
    """gradient steps (Adam), over all curriculum stages together"""
    readout: str = field(default="mlp", metadata={"choices": READOUTS})
    """how V comes from the summed object embeddings: "mlp" or "additive" (linear: one share per object)"""
    nullary_to_objects: bool = True
    """whether every object's update reads the graph's nullary facts (blocksworld's handempty);
    False: only V's readout does, so their effect on V does not grow with the number of objects"""
    batch_size: int = 32
    """labelled states per step"""
    learning_rate: float = 1e-3
    lr_decay: str = field(default="none", metadata={"choices": LR_DECAYS})
    """how Adam's rate falls over the run's last part: "none" (``learning_rate`` throughout),
    "linear" or "cosine" from ``learning_rate`` at ``lr_decay_start`` to 0 at the last step
    (:func:`learning_rate_at`)"""
    lr_decay_start: float = 0.0
    """with ``lr_decay``: the share of the training after which the rate begins to fall (of
    ``steps``, or of the CPU budget where that ends the run first)"""
    q_weight: float = 1.0
    """weight of the Q loss beside the V loss (0: value only)"""
    edge_weight: float = 0.0
    """weight of the edge loss: each state goes into the step with one successor drawn at random,
    and V(state) - V(successor) is fitted to V*(state) - V*(successor) (0: off; enumerated problems)"""
    rank_weight: float = 0.0
    """weight of the ranking loss: each state goes into the step with its best successor (least
    cost + V*) and one worse successor drawn at random, and the worse one's cost + V must exceed
    the best one's by their labels' gap, at most 1 (a hinge: what the greedy policy needs; 0: off)"""
    loss: str = field(default="mse", metadata={"choices": LOSSES})
    """the error of V (and Q, edges) against the labels: "mse" (squared) or "l1" (absolute)"""
    train_rounds: str = field(default="fixed", metadata={"choices": TRAIN_ROUNDS})
    """"fixed": every step runs ``layers`` rounds; "random": each step draws its number of rounds
    uniformly in [layers / 2, 2 layers] (the run's generator), so embeddings hold under more rounds"""
    test_rounds: str = field(default="fixed", metadata={"choices": ROUND_RULES})
    """the policy's rounds on a problem: "fixed" (``layers``) or "objects" (max(layers, objects))"""
    max_states: int = 20_000
    """a training problem with more reachable states is sampled, not enumerated"""
    samples: int = 500
    """states sampled (random walks, A* labels) from such a problem"""
    sample_limit_nodes: int = 5_000
    """A*'s expansions for one sampled state's label: a count, not seconds, so that the same seed
    labels the same states on a loaded machine as on an idle one"""
    curriculum: bool = False
    """train on the smallest problems first, adding the next size stage by stage"""
    bellman_weight: float = 0.0
    """weight of the Bellman-consistency term on the unlabelled problems' states (``train_general``'s
    ``unlabelled``): V(s) is fitted to min over s's operators of cost + V(successor), the successors'
    values as ``bellman_target`` says, a goal successor 0 (0: off)"""
    bellman_batch: int = 8
    """unlabelled states per step for the Bellman term"""
    bellman_refresh: int = 250
    """steps between refreshes of the unlabelled states: each refresh walks the network being trained
    from every unlabelled problem's initial state (``bellman_walk``) and keeps the states it visits"""
    bellman_start: float = 0.2
    """the share of training on the labelled loss alone before the first refresh: of the CPU budget
    left after labelling when there is a budget, else of ``steps`` (an untrained network's walks are
    long and reach no goal; 0: the first refresh at step 0)"""
    bellman_share: float = 0.25
    """with a CPU budget, the most of training's CPU time the refreshes' walks take together: a
    refresh stops walking where it would pass that share, and its walk still going goes on at the next
    refresh (1: no cap but the budget's end); without a budget every walk runs to its end, so the same
    seed gives the same weights"""
    bellman_walk: str = field(default="unvisited", metadata={"choices": BELLMAN_WALKS})
    """how a refresh walks: "greedy" (the policy's rollout, which ends at its first cycle) or
    "unvisited" (the least cost + V successor not yet visited, so the walk goes on past the policy's
    cycles to the goal, a dead end or 10 steps per object)"""
    bellman_keep: str = field(default="solved", metadata={"choices": BELLMAN_KEEPS})
    """which walks' states the Bellman term reads: "solved" (only those of walks that reached the
    goal, each state's target capped by the walk's own cost from it to the goal, an upper bound on
    its true cost: no state is left where V can climb without a goal behind it) or "all" """
    bellman_target: str = field(default="self", metadata={"choices": BELLMAN_TARGETS})
    """the successors' values in the Bellman target: "self" (the network being trained, without
    gradient: a backup every step) or "frozen" (a copy of the network taken at each refresh, DQN's
    target network: one backup a refresh, too few to carry the goal's 0 back at 250 steps a refresh)"""
    choice: str = field(default="value", metadata={"choices": CHOICES})
    """the greedy policy: "value" (the successor of least cost + V) or "q" (the operator of least Q)"""
    validation_every: int = 500
    """with validation problems (``train_general``'s ``validation``): steps between two validations
    of the greedy policy on them (:mod:`hybrid.general.selection`)"""
    validation_start: float = 0.5
    """with validation problems: the share of ``steps`` trained before the first validation (one more
    runs after the last step; the best snapshot is kept)"""
    average_start: float = 1.0
    """the share of ``steps`` after which the weights are averaged (:class:`WeightAverage`): the run
    ends with the mean of the weights after every ``average_every`` steps from there (1: off)"""
    average_every: int = 50
    """with ``average_start`` < 1: steps between two weights that join the mean"""

    def __post_init__(self) -> None:
        for name in (
            "width", "layers", "steps", "batch_size", "max_states", "samples", "sample_limit_nodes",
            "bellman_batch", "bellman_refresh", "validation_every", "average_every",
        ):  # fmt: skip
            if getattr(self, name) < 1:
                raise UsageError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.learning_rate <= 0:
            raise UsageError(f"learning_rate must be positive, got {self.learning_rate}")
        for name in ("q_weight", "edge_weight", "rank_weight", "bellman_weight"):
            if getattr(self, name) < 0:
                raise UsageError(f"{name} must not be negative, got {getattr(self, name)}")
        if not 0 <= self.bellman_start < 1:
            raise UsageError(f"bellman_start must be in [0, 1), got {self.bellman_start}")
        if not 0 <= self.average_start <= 1:
            raise UsageError(f"average_start must be in [0, 1] (1: off), got {self.average_start}")
        if not 0 <= self.lr_decay_start < 1:
            raise UsageError(f"lr_decay_start must be in [0, 1), got {self.lr_decay_start}")
        if not 0 <= self.validation_start < 1:
            raise UsageError(f"validation_start must be in [0, 1), got {self.validation_start}")
        if not 0 < self.bellman_share <= 1:
            raise UsageError(f"bellman_share must be in (0, 1], got {self.bellman_share}")
        for name, known in (
            ("loss", LOSSES), ("train_rounds", TRAIN_ROUNDS), ("test_rounds", ROUND_RULES),
            ("bellman_walk", BELLMAN_WALKS), ("bellman_target", BELLMAN_TARGETS),
            ("bellman_keep", BELLMAN_KEEPS), ("lr_decay", LR_DECAYS),
        ):  # fmt: skip
            if getattr(self, name) not in known:
                raise UsageError(
                    f"unknown {name} {getattr(self, name)!r}", hint=f"choose {' or '.join(known)}"
                )
        if self.readout not in READOUTS:
            raise UsageError(f"unknown readout {self.readout!r}", hint=f"choose {' or '.join(READOUTS)}")
        if self.choice not in CHOICES:
            raise UsageError(f"unknown choice {self.choice!r}", hint=f"choose {' or '.join(CHOICES)}")

    @classmethod
    def from_options(cls, options: dict) -> GeneralOptions:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise UsageError(
                f"unknown option {', '.join(unknown)} for train_general",
                hint=f"known: {', '.join(sorted(known))}",
            )
        return cls(**options)


@dataclass
class LabelledState:
    """One training state: its problem, V* and, when known, the Q labels of its applicable operators
    and their successor states (in the operators' order)."""

    problem: int
    state: int
    value: float
    operators: list[int]
    q_labels: list[float] | None
    successors: list[int] | None = None


def _enumerated(task: Task, problem: int, space) -> list[LabelledState]:
    distances = space.cost_distances
    finite = [d for d in distances.values() if d is not None]
    dead_end = float(max(finite, default=0) + 1)
    value = {s: (float(d) if d is not None else dead_end) for s, d in distances.items()}
    costs = task.operator_costs
    successors: dict[int, list[tuple[int, int]]] = {}
    for src, op, dst in space.edges:
        successors.setdefault(src, []).append((op, dst))
    out = []
    for i, state in enumerate(space.states):
        edges = successors.get(i, [])
        q = [
            float(costs[op]) + (0.0 if dst in space.goal_states else value[space.states[dst]])
            for op, dst in edges
        ]
        after = [space.states[dst] for _, dst in edges]
        out.append(LabelledState(problem, state, value[state], [op for op, _ in edges], q, after))
    return out


def _sampled(
    task: Task, problem: int, options: GeneralOptions, rng: random.Random, bar=None
) -> list[LabelledState]:
    """Sampled states of a problem too large to enumerate, each labelled by an A* search (the slow
    part of training on a large problem: ``bar``, the labelling's bar, says how far it is): hybrid's
    A* on the compiled core, its set-up built once for the problem
    (:class:`~hybrid.planning.compiled.TaskPlanner`; the Python A* where numba is missing), the
    same optimal costs as the Python A* at 10-40x less CPU a state (visitall, logistics, elevators;
    docs/general.md)."""
    from hybrid.planning.compiled import TaskPlanner

    sim = simulator_of(task)
    planner = TaskPlanner(task)
    limits = Limits(nodes=options.sample_limit_nodes, seconds=None)
    out, seen = [], set()
    walk = max(5, 2 * len(task.objects))
    attempts = 0
    while len(out) < options.samples and attempts < 4 * options.samples:
        attempts += 1
        state = sim.random_walk(rng, rng.randrange(walk + 1))[-1]
        if state in seen:
            continue
        seen.add(state)
        result = planner.plan(start=state, limits=limits)
        if result.status is Status.SOLVED:
            ops = set_bits(sim.applicable_mask(state))
            out.append(LabelledState(problem, state, float(result.cost), ops, None))
            if bar is not None:
                bar.set_postfix_str(f"{task.name}: {len(out)}/{options.samples} sampled states labelled")
    return out


def labelled_states(
    tasks: list[Task], options: GeneralOptions, rng: random.Random, progress: bool = False
) -> list[LabelledState]:
    """Every training problem's states with their labels (see the module docstring)."""
    out: list[LabelledState] = []
    bar = tqdm(tasks, desc="labelling", unit="problem", disable=not progress)
    for i, task in enumerate(bar):
        try:
            space = explore(task, max_states=options.max_states)
        except SearchLimitError:
            out += _sampled(task, i, options, rng, bar if progress else None)
        else:
            out += _enumerated(task, i, space)
    return out


def load_problems(domain: Path, problems: list[Path]) -> list[Task]:
    """The training problems, each loaded with hybrid's loader; all of one domain."""
    tasks = [load_task(domain, problem) for problem in problems]
    vocabulary = Vocabulary.of(tasks[0])
    for problem, task in zip(problems, tasks, strict=True):
        vocabulary.check(task, str(problem))
    return tasks


def _stages(tasks: list[Task], samples: list[LabelledState], curriculum: bool) -> list[np.ndarray]:
    """The sample indices of each stage: one stage of everything, or one per problem size."""
    everything = np.arange(len(samples))
    if not curriculum:
        return [everything]
    size = np.array([len(tasks[s.problem].objects) for s in samples])
    return [everything[size <= limit] for limit in sorted(set(size.tolist()))]


def train_general(
    domain: Path,
    problems: list[Path],
    *,
    seed: int = 0,
    budget_s: float | None = None,
    out: Path | None = None,
    progress: bool = False,
    unlabelled: list[Path] | None = None,
    unlabelled_sizes: list[int] | None = None,
    unlabelled_count: int = 6,
    validation: list[Path] | None = None,
    **options,
) -> GeneralPolicy:
    """Train one relational policy for ``domain`` on ``problems`` (see the module docstring); with
    ``out``, write the run folder there. ``unlabelled``: problems of the domain whose states the
    Bellman term reads, never labelled; ``unlabelled_sizes``: more such problems, ``unlabelled_count``
    of each size drawn by the domain's generator (:func:`generated_unlabelled`, seeded by ``seed``;
    kept in the run folder's ``unlabelled/``). With either, ``bellman_weight`` is 1 unless given;
    a ``bellman_weight`` > 0 without them is refused. ``validation``: problems of the domain on which
    the greedy policy chooses the snapshot the run keeps (:mod:`hybrid.general.selection`), never
    labelled or trained on. ``options``: the fields of :class:`GeneralOptions`."""
    unlabelled = [Path(p) for p in unlabelled or []]
    unlabelled_sizes = list(unlabelled_sizes or [])
    if (unlabelled or unlabelled_sizes) and "bellman_weight" not in options:
        options = {**options, "bellman_weight": 1.0}
    settings = GeneralOptions.from_options(options)
    if budget_s is not None and budget_s <= 0:
        raise UsageError(f"the budget must be positive, got {budget_s} s")
    if bool(unlabelled or unlabelled_sizes) != bool(settings.bellman_weight):
        raise UsageError(
            "the Bellman term needs both bellman_weight > 0 and unlabelled problems",
            hint="give --unlabelled P.pddl ... | DIR or --unlabelled-sizes N,N,... (bellman_weight "
            "is then 1 unless given), or neither",
        )
    torch.set_num_threads(1)
    began_cpu, began_wall = time.process_time(), time.perf_counter()
    domain, problems = Path(domain), [Path(p) for p in problems]
    tasks = load_problems(domain, problems)
    vocabulary = Vocabulary.of(tasks[0])
    bellman = None
    if unlabelled or unlabelled_sizes:
        with tempfile.TemporaryDirectory() as scratch:  # the generated problems, without ``out``
            folder = (Path(scratch) if out is None else Path(out)) / "unlabelled"
            generated = generated_unlabelled(
                tasks[0].domain_name, unlabelled_sizes, unlabelled_count, seed, folder
            )
            unlabelled_tasks = [load_task(domain, problem) for problem in unlabelled + generated]
            for problem, task in zip(unlabelled + generated, unlabelled_tasks, strict=True):
                vocabulary.check(task, str(problem))
            # inside the folder's life: a domain with static predicates (childsnack, visitall,
            # logistics) reads their facts from the problem file again
            bellman = BellmanStates([ProblemGraphs(task, vocabulary) for task in unlabelled_tasks])
    validating = None
    if validation:
        validation = [Path(p) for p in validation]
        validation_tasks = [load_task(domain, problem) for problem in validation]
        for problem, task in zip(validation, validation_tasks, strict=True):
            vocabulary.check(task, str(problem))
        validating = Validation(
            [ProblemGraphs(task, vocabulary) for task in validation_tasks],
            settings.validation_every, settings.validation_start, settings.steps,
            settings.choice, settings.test_rounds,
        )  # fmt: skip
    rng = random.Random(seed)
    generator = torch.Generator().manual_seed(seed)
    draws = np.random.default_rng(seed)
    samples = labelled_states(tasks, settings, rng, progress)
    if not samples:
        raise UsageError("no labelled training states: every sampled state was beyond A*'s limit",
                         hint="train on smaller problems or raise sample_limit_nodes")  # fmt: skip
    graphs = [ProblemGraphs(task, vocabulary) for task in tasks]
    labelling_s = time.process_time() - began_cpu
    network = network_for(vocabulary, settings, generator)
    fitted = fit(
        network, graphs, samples, settings, draws, _stages(tasks, samples, settings.curriculum),
        budget_s=budget_s, began_cpu=began_cpu, progress=progress, bellman=bellman,
        validation=validating,
    )  # fmt: skip
    step, losses, stopped = fitted.steps, fitted.losses, fitted.stopped
    report = {
        "seed": seed,
        "options": asdict(settings),
        "budget_s": budget_s,
        "training": {
            "problems": [str(p) for p in problems],
            "objects": [len(t.objects) for t in tasks],
            "labelled_states": len(samples),
            "unlabelled": [str(p) for p in unlabelled],
            "unlabelled_sizes": unlabelled_sizes,
            "unlabelled_count": unlabelled_count if unlabelled_sizes else 0,
            "unlabelled_states": len(bellman.states) if bellman else 0,
            **fitted.refreshes,
            "validation": [str(p) for p in validation or []],
            **fitted.validation,
            **fitted.averaged,
            "steps": step,
            "stopped": stopped,
            "final_loss": mean_loss(losses[-50:]),
            "first_loss": mean_loss(losses[:50]),
            "diverged": diverged(losses),
            "labelling_cpu_s": round(labelling_s, 3),
            "cpu_s": round(time.process_time() - began_cpu, 3),
            "wall_s": round(time.perf_counter() - began_wall, 3),
        },
    }
    policy = GeneralPolicy(
        network, read_text(domain, "domain"), report, choice=settings.choice, rounds=settings.test_rounds
    )
    if out is not None:
        policy.save(out)
    return policy


def generated_unlabelled(
    domain_name: str, sizes: list[int], count: int, seed: int, folder: Path
) -> list[Path]:
    """``count`` problems of each size drawn by the domain's generator
    (:mod:`hybrid.general.generators`, seed ``1000 * seed + size``), written under ``folder``
    (``size-N/``): the unlabelled problems of ``--unlabelled-sizes``. A domain without a generator
    is refused, naming those that have one."""
    from hybrid.general.generators import check_size, write_problems

    if not sizes:
        return []
    if count < 1:
        raise UsageError(f"the unlabelled count must be at least 1, got {count}")
    for size in sizes:
        check_size(domain_name, size)
    return [
        path
        for size in sizes
        for path in write_problems(domain_name, size, count, 1000 * seed + size, folder / f"size-{size}")
    ]


def network_for(vocabulary, settings: GeneralOptions, generator: torch.Generator) -> RelationalNetwork:
    """A fresh relational network of ``settings``' shape for ``vocabulary`` (a domain's or a room's),
    its weights initialised from ``generator``: the one place a trainer builds its network."""
    network = RelationalNetwork(
        vocabulary,
        width=settings.width,
        layers=settings.layers,
        readout=settings.readout,
        nullary_to_objects=settings.nullary_to_objects,
    )
    initialise(network, generator)
    return network


DIVERGED_FACTOR = 100.0  # a final loss this many times the first steps' (or not finite): diverged


def diverged(losses: list[float]) -> bool:
    """Whether a fit's losses say it diverged: the mean of its last 50 not finite, or more than
    :data:`DIVERGED_FACTOR` times the mean of its first 50 (at least 1)."""
    if not losses:
        return False
    first, last = float(np.mean(losses[:50])), float(np.mean(losses[-50:]))
    return not math.isfinite(last) or last > DIVERGED_FACTOR * max(first, 1.0)


def mean_loss(losses: list[float]) -> float | None:
    """The mean of ``losses`` to 6 places; None where there are none or it is not finite (JSON
    has no NaN; :func:`diverged` says why)."""
    mean = float(np.mean(losses)) if losses else math.nan
    return round(mean, 6) if math.isfinite(mean) else None


class BellmanStates:
    """The unlabelled problems' states for the Bellman-consistency term (``bellman_weight``): the
    states a walk of the network being trained visits from each problem's initial state
    (:meth:`refresh`, every ``bellman_refresh`` steps; ``bellman_walk``), none labelled;
    :meth:`loss` fits V of a drawn few to min over their operators of cost + V(successor), the
    successors' values from the network itself without gradient (``bellman_target`` "self") or
    from a copy of it frozen at the last refresh ("frozen", a target network as DQN's) and a goal
    successor's 0. So training reads states larger than the labelled problems' (the unsupervised
    recipe of Ståhlberg, Bonet and Geffner, KR 2022, on states the policy reaches)."""

    def __init__(self, graphs: list[ProblemGraphs]):
        self.graphs = graphs
        self.states: list[tuple[int, int]] = []  # (problem, state), goal states left out
        self.bounds: list[float] = []  # each state's cost to the goal along its walk (inf: none)
        self.target: RelationalNetwork | None = None
        self._policy: GeneralPolicy | None = None
        # per problem, the (states, bounds) its last finished walk gave
        self._kept: list[tuple[list[int], list[float]]] = [([], []) for _ in graphs]
        # per problem, a walk a deadline stopped: (its states, its steps' costs), taken up again
        self._going: dict[int, tuple[list[int], list[float]]] = {}
        self._first = 0  # the problem the next refresh walks first (the one a deadline stopped)

    def refresh(
        self, network: RelationalNetwork, settings: GeneralOptions, deadline_cpu: float | None = None
    ) -> bool:
        """Walk the unlabelled problems again (see the class docstring); whether every walk ended.
        A walk still going when the process's CPU time passes ``deadline_cpu`` stops there and goes
        on from where it stopped at the next refresh, which walks that problem first; a problem whose
        walk has not ended (or that the deadline left unwalked) keeps the states of its last walk that
        did."""
        if self._policy is None or self._policy.network is not network:
            self._policy = GeneralPolicy(network, "", choice="value", rounds=settings.test_rounds)
            self._policy.share_graphs(self.graphs)
        count = len(self.graphs)
        ended = True
        for problem in [(self._first + k) % count for k in range(count)]:
            if deadline_cpu is not None and time.process_time() > deadline_cpu:
                self._first, ended = problem, False
                break
            task = self.graphs[problem].task
            walked, costs, stopped = self._walk(
                task, settings.bellman_walk, deadline_cpu, self._going.pop(problem, None)
            )
            if stopped:
                self._going[problem] = (walked, costs)
                self._first, ended = problem, False
                break
            self._kept[problem] = self._kept_states(task, walked, costs, settings.bellman_keep)
        else:
            self._first = 0
        self.states = [(p, state) for p, (states, _) in enumerate(self._kept) for state in states]
        self.bounds = [bound for _, bounds in self._kept for bound in bounds]
        self.target = network if settings.bellman_target == "self" else copy.deepcopy(network)
        if self.target is not network:
            self.target.eval().requires_grad_(False)
        network.train()
        return ended

    @staticmethod
    def _kept_states(
        task: Task, walked: list[int], costs: list[float], keep: str
    ) -> tuple[list[int], list[float]]:
        """The states of an ended walk the term reads (``bellman_keep``), goal states left out, and
        each one's cost to the goal along the walk (inf where the walk did not reach it)."""
        reached = task.goal_reached(walked[-1])
        if keep == "solved" and not reached:
            return [], []
        if reached:  # each state's cost to the goal along the walk
            to_goal = np.append(np.cumsum(np.asarray(costs)[::-1])[::-1], 0.0)
        else:
            to_goal = np.full(len(walked), np.inf)
        kept: dict[int, float] = {}  # a greedy rollout's last state may repeat an earlier one: the first kept
        for state, bound in zip(walked, to_goal, strict=True):
            kept.setdefault(state, float(bound))
        states = [state for state in kept if not task.goal_reached(state)]
        return states, [kept[state] for state in states]

    def _walk(
        self,
        task: Task,
        walk: str,
        deadline_cpu: float | None = None,
        going: tuple[list[int], list[float]] | None = None,
    ) -> tuple[list[int], list[float], bool]:
        """One refresh's walk from ``task``'s initial state (see ``bellman_walk``), or from the end of
        ``going`` (a walk stopped before): its states, the cost of each step (one fewer) and whether
        ``deadline_cpu`` (process CPU seconds) stopped it before its end ("unvisited" only)."""
        sim = simulator_of(task)
        state = task.initial_state
        cap = 10 * len(task.objects)
        costs = task.operator_costs
        if walk == "greedy":
            visited = [state]
            plan = self._policy.rollout(task, cap=cap).plan  # ends at its first cycle
            for op in plan:
                state = sim.successor(state, op)
                visited.append(state)
            return visited, [float(costs[op]) for op in plan], False
        visited, steps = going if going is not None else ([state], [])
        state, seen = visited[-1], set(visited)
        while len(visited) <= cap and not task.goal_reached(state):
            if deadline_cpu is not None and time.process_time() > deadline_cpu:
                return visited, steps, True
            ops = set_bits(sim.applicable_mask(state))
            fresh = [(op, after) for op in ops if (after := sim.successor(state, op)) not in seen]
            if not fresh:
                break
            goal = np.array([task.goal_reached(after) for _, after in fresh])
            values = self._policy.values(task, [after for _, after in fresh])
            chosen = greedy_choice(costs[[op for op, _ in fresh]], goal, values, least_cost(task))
            op, state = fresh[chosen]
            visited.append(state)
            steps.append(float(costs[op]))
            seen.add(state)
        return visited, steps, False

    def loss(
        self, network: RelationalNetwork, count: int, draws: np.random.Generator,
        rounds: int | None, error: str,
    ) -> torch.Tensor | None:  # fmt: skip
        """The Bellman error of ``count`` states drawn by ``draws`` (None: no state to draw)."""
        if not self.states or self.target is None:
            return None
        rows = draws.choice(len(self.states), size=min(count, len(self.states)), replace=False)
        picked = [self.states[i] for i in rows]
        successors, owners, costs, reached = [], [], [], []
        for row, (problem, state) in enumerate(picked):
            graphs = self.graphs[problem]
            task, sim = graphs.task, simulator_of(graphs.task)
            for op in set_bits(sim.applicable_mask(state)):
                after = sim.successor(state, op)
                successors.append((graphs, after))
                owners.append(row)
                costs.append(float(task.operator_costs[op]))
                reached.append(task.goal_reached(after))
        if not successors:
            return None
        with torch.no_grad():
            values = self.target(batch_graphs(successors), rounds)  # the same network with "self"
        totals = torch.tensor(costs) + torch.where(torch.tensor(reached), 0.0, values)
        bounds = torch.tensor([self.bounds[i] for i in rows], dtype=torch.float32)
        targets = bounds.scatter_reduce(0, torch.tensor(owners), totals, reduce="amin")
        # No cost to go is negative (operators cost at least 0). Where a successor's V fell below
        # minus its cost the target would follow it down and pull the next states' targets after
        # it: a run of 4,600 steps on blocksworld ended at V about -1e10 and a loss of 1e22 that
        # way. Clamped at 0, the targets lie between 0 and the walk's bound (it acts in healthy runs
        # too: seed 1 of that recipe ended at loss 0.19 with it, 1.02 without, other weights).
        targets = targets.clamp(min=0.0)
        has = torch.isfinite(targets)  # a dead end (no operator) has no target
        if not bool(has.any()):
            return None
        predicted = network(batch_graphs([(self.graphs[p], s) for p, s in picked]), rounds)
        return _error(predicted[has], targets[has], error)


@dataclass
class Fitted:
    """What :func:`fit` did: its steps, each step's loss, why it stopped ("steps" or "budget"), the
    Bellman term's refreshes (:class:`RefreshSchedule`'s figures; empty without the term) and the
    validations (:meth:`Validation.report`; empty without validation problems) and the weight
    average's (:meth:`WeightAverage.report`; empty without it)."""

    steps: int
    losses: list[float]
    stopped: str
    refreshes: dict = field(default_factory=dict)
    validation: dict = field(default_factory=dict)
    averaged: dict = field(default_factory=dict)


class RefreshSchedule:
    """When :func:`fit` refreshes the Bellman term's walks and until when a refresh may walk.

    The first refresh waits until ``bellman_start`` of the training has gone to the labelled loss
    alone (of the CPU budget left when fitting began, else of the steps), so the first walks are a
    trained network's; then one every ``bellman_refresh`` steps. With a budget each refresh stops
    walking at the budget's end, and where the refreshes' CPU time would pass ``bellman_share`` of
    the time fitting has taken, so training keeps most of the budget: with R spent in refreshes after
    E seconds of fitting, a refresh may take (share E - R) / (1 - share)."""

    def __init__(
        self, settings: GeneralOptions, budget_s: float | None, began_cpu: float, fitting_began: float
    ):
        self.every, self.share = settings.bellman_refresh, settings.bellman_share
        self.fitting_began = fitting_began
        self.budget_end = None if budget_s is None else began_cpu + budget_s
        if self.budget_end is None:
            self.first_step, self.first_cpu = math.ceil(settings.bellman_start * settings.steps), None
        else:
            left = max(0.0, self.budget_end - fitting_began)
            self.first_step, self.first_cpu = None, fitting_began + settings.bellman_start * left
        self.next_step: int | None = None
        self.count, self.ended, self.cpu_s, self.first_at = 0, 0, 0.0, None

    def due(self, step: int) -> bool:
        """Whether a refresh is due before ``step``."""
        if self.next_step is not None:
            return step >= self.next_step
        if self.first_cpu is not None:
            return time.process_time() >= self.first_cpu
        return step >= self.first_step

    def refresh(
        self, bellman: BellmanStates, network: RelationalNetwork, settings: GeneralOptions, step: int
    ) -> None:
        """Refresh ``bellman``'s walks at ``step`` under the deadline above."""
        began = time.process_time()
        deadline = None
        if self.budget_end is not None:
            allowed = math.inf
            if self.share < 1:
                allowed = (self.share * (began - self.fitting_began) - self.cpu_s) / (1 - self.share)
            deadline = min(self.budget_end, began + max(0.0, allowed))
        self.ended += bellman.refresh(network, settings, deadline)
        self.cpu_s += time.process_time() - began
        self.count += 1
        self.first_at = step if self.first_at is None else self.first_at
        self.next_step = step + self.every

    def report(self) -> dict:
        """The refreshes' figures for the run's training report."""
        return {
            "refreshes": self.count,
            "refreshes_ended": self.ended,
            "first_refresh_step": self.first_at,
            "refresh_cpu_s": round(self.cpu_s, 3),
        }


def fit(
    network: RelationalNetwork,
    graphs: list[ProblemGraphs],
    samples: list[LabelledState],
    settings: GeneralOptions,
    draws: np.random.Generator,
    stages: list[np.ndarray] | None = None,
    *,
    budget_s: float | None = None,
    began_cpu: float | None = None,
    progress: bool = False,
    bellman: BellmanStates | None = None,
    validation: Validation | None = None,
) -> Fitted:
    """Fit ``network`` to labelled states (``samples[i].problem`` indexes ``graphs``): Adam with
    ``settings``' rate, ``settings.steps`` minibatches of ``settings.batch_size`` states drawn by
    ``draws`` from each stage in turn (``stages``: sample indices, default one stage of all), the
    loss of :func:`_loss` with ``settings``' weights, error and rounds. ``budget_s`` caps this
    process's CPU seconds counted from ``began_cpu`` (default: now). With ``bellman`` and
    ``settings.bellman_weight``, each step adds the Bellman term on its unlabelled states
    (:class:`BellmanStates`, refreshed every ``settings.bellman_refresh`` steps). With
    ``validation``, the greedy policy is validated as it says and the network ends with the best
    snapshot's weights; with ``settings.average_start`` < 1 it ends with the mean of its weights
    from there on (:class:`WeightAverage`), which a validation then judges. The public entry for any
    labelled states (the general recipe's, a room agent's plan neighbourhoods)."""
    began_cpu = time.process_time() if began_cpu is None else began_cpu
    stages = [np.arange(len(samples))] if stages is None else stages
    optimizer = torch.optim.Adam(network.parameters(), lr=settings.learning_rate)
    per_stage = [
        settings.steps // len(stages) + (i < settings.steps % len(stages)) for i in range(len(stages))
    ]
    step, losses, stopped = 0, [], "steps"
    schedule = None
    if bellman is not None and settings.bellman_weight:
        schedule = RefreshSchedule(settings, budget_s, began_cpu, time.process_time())
    averaging = None
    if settings.average_start < 1:
        averaging = WeightAverage(settings.average_every, settings.average_start, settings.steps)
    bar = tqdm(total=settings.steps, desc="training", unit="step", disable=not progress)
    network.train()
    for pool, count in zip(stages, per_stage, strict=True):
        for _ in range(count):
            if budget_s is not None and time.process_time() - began_cpu > budget_s:
                stopped = "budget"
                break
            if validation is not None and validation.due(step):
                _validate(validation, network, step, averaging)
            chosen = [
                samples[i]
                for i in draws.choice(pool, size=min(settings.batch_size, len(pool)), replace=False)
            ]
            rounds = None
            if settings.train_rounds == "random":
                rounds = int(draws.integers(max(1, settings.layers // 2), 2 * settings.layers + 1))
            loss = _loss(
                network, graphs, chosen, settings.q_weight, settings.edge_weight, draws,
                rounds=rounds, error=settings.loss, rank_weight=settings.rank_weight,
            )  # fmt: skip
            if schedule is not None:
                if schedule.due(step):
                    schedule.refresh(bellman, network, settings, step)
                consistency = bellman.loss(network, settings.bellman_batch, draws, rounds, settings.loss)
                if consistency is not None:
                    loss = loss + settings.bellman_weight * consistency
            if settings.lr_decay != "none":
                progress = step / settings.steps
                if budget_s is not None:
                    progress = max(progress, (time.process_time() - began_cpu) / budget_s)
                for group in optimizer.param_groups:
                    group["lr"] = learning_rate_at(settings, progress)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
            step += 1
            if averaging is not None and averaging.due(step):
                averaging.add(network, step)
            bar.update(1)
        if stopped == "budget":
            break
    bar.close()
    if averaging is not None and averaging.weights() is not None:
        network.load_state_dict(averaging.weights())
    if validation is not None:
        validation.finish(network, step)
    return Fitted(
        step,
        losses,
        stopped,
        schedule.report() if schedule is not None else {},
        validation.report() if validation is not None else {},
        averaging.report() if averaging is not None else {},
    )


def learning_rate_at(settings: GeneralOptions, progress: float) -> float:
    """Adam's rate at ``progress`` (the share of the training done, 0 to 1) under
    ``settings.lr_decay``: ``learning_rate`` until ``lr_decay_start``, then falling to 0 at the end,
    in a line ("linear") or half a cosine ("cosine", the schedule of Loshchilov and Hutter 2017
    without restarts), so that the last steps move the weights little: one run's greedy policy on
    large problems swings from snapshot to snapshot at a constant rate (docs/general.md)."""
    start = settings.lr_decay_start
    if settings.lr_decay == "none" or progress <= start:
        return settings.learning_rate
    share = min(1.0, (progress - start) / (1.0 - start))
    if settings.lr_decay == "linear":
        return settings.learning_rate * (1.0 - share)
    return settings.learning_rate * 0.5 * (1.0 + math.cos(math.pi * share))


def _validate(validation: Validation, network, step: int, averaging: WeightAverage | None) -> None:
    """A validation of the weights the run would keep if it ended now: the mean so far once
    averaging has begun (the training's own weights put back after), else the network's."""
    mean = averaging.weights() if averaging is not None else None
    if mean is None:
        validation.run(network, step)
        return
    live = copy.deepcopy(network.state_dict())
    network.load_state_dict(mean)
    try:
        validation.run(network, step)
    finally:
        network.load_state_dict(live)


def _error(predicted: torch.Tensor, target: torch.Tensor, error: str) -> torch.Tensor:
    """The mean error of ``predicted`` against ``target``: squared ("mse") or absolute ("l1")."""
    difference = predicted - target
    return torch.mean(difference**2) if error == "mse" else torch.mean(difference.abs())


def _loss(
    network: RelationalNetwork,
    graphs: list[ProblemGraphs],
    chosen: list[LabelledState],
    q_weight: float,
    edge_weight: float = 0.0,
    draws: np.random.Generator | None = None,
    *,
    rounds: int | None = None,
    error: str = "mse",
    rank_weight: float = 0.0,
):
    """V's error, plus ``q_weight`` times Q's, ``edge_weight`` times the edges' and ``rank_weight``
    times the ranking hinge (``draws`` picks the successors of the edges and of the ranking; the
    edges' successors' V errors join V's); ``rounds``: the network's rounds (default its layers)."""
    states = [(graphs[s.problem], s.state) for s in chosen]
    targets = [s.value for s in chosen]
    edges = []  # (row of the state, row of its successor in the batch)
    pairs = []  # (row of the best successor, row of a worse one, their cost, their label gap, at most 1)
    if draws is not None and (edge_weight or rank_weight):
        for row, s in enumerate(chosen):
            if not (s.successors and s.q_labels):
                continue
            costs = graphs[s.problem].task.operator_costs
            if edge_weight:
                pick = int(draws.integers(len(s.successors)))
                successor_value = s.q_labels[pick] - costs[s.operators[pick]]
                edges.append((row, len(states)))
                states.append((graphs[s.problem], s.successors[pick]))
                targets.append(float(successor_value))
            if rank_weight:
                labels = np.asarray(s.q_labels)
                best = int(np.argmin(labels))
                worse = np.flatnonzero(labels > labels[best])
                if not len(worse):
                    continue
                other = int(worse[draws.integers(len(worse))])
                pairs.append(
                    (len(states), len(states) + 1, float(costs[s.operators[best]]),
                     float(costs[s.operators[other]]), min(1.0, float(labels[other] - labels[best])))
                )  # fmt: skip
                states += [(graphs[s.problem], s.successors[best]), (graphs[s.problem], s.successors[other])]
    batch = batch_graphs(states)
    h, summary = network.embed(batch, rounds)
    values = network.value(summary)
    regressed = len(targets)
    target = torch.tensor(targets, dtype=torch.float32)
    loss = _error(values[:regressed], target, error)
    if edges:
        parent, child = (torch.tensor(side) for side in zip(*edges, strict=True))
        difference = (values[parent] - values[child]) - (target[parent] - target[child])
        loss = loss + edge_weight * _error(difference, torch.zeros_like(difference), error)
    if pairs:
        best, other, best_cost, other_cost, gap = (torch.tensor(side) for side in zip(*pairs, strict=True))
        margin = (other_cost + values[other]) - (best_cost + values[best])
        loss = loss + rank_weight * torch.mean(torch.relu(gap.float() - margin))
    with_q = [(g, s) for g, s in enumerate(chosen) if s.q_labels and s.operators]
    if q_weight and with_q:
        inputs = operator_inputs(
            [(graphs[s.problem], s.operators) for _, s in with_q], batch.object_offset[[g for g, _ in with_q]]
        )
        q = network.q(h, summary, *_regraph(inputs, [g for g, _ in with_q]))
        q_target = torch.tensor([v for _, s in with_q for v in s.q_labels], dtype=torch.float32)
        loss = loss + q_weight * _error(q, q_target, error)
    return loss


def _regraph(inputs, graph_ids: list[int]):
    """operator_inputs numbers graphs 0.. in the order given: map them back to the batch's graphs."""
    graph, schema, args = inputs
    return torch.tensor(graph_ids, dtype=torch.long)[graph], schema, args
