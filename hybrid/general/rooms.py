"""Goal-conditioned room agents: one relational agent for every objective of a room (issue 25, item 4).

A room is a problem's objects and initial state; an objective is a goal set on it. The general
network (:mod:`hybrid.general.network`) already reads the goal as input (``p@goal`` / ``p@done``
relations), so one set of weights can serve every objective of a room and rooms it never saw. This
module adds what rooms need beside the domain-wide recipe of :mod:`hybrid.general.train`:

* **negative goal literals** ("the tap turned off again", "the fridge shut"): the kitchen's and
  VEIL-500's goals have them, the general graphs leave them out. :class:`RoomVocabulary` adds two
  relations per predicate, ``p@goal-not`` (the goal asks the atom to be false and it holds) and
  ``p@done-not`` (asked false and false); :class:`RoomGraphs` writes those facts and
  :class:`RoomPolicy` is a :class:`~hybrid.general.policy.GeneralPolicy` that reads them, keeps
  the values and choices it computed per task, saves its weights as numpy arrays too and, loaded
  ``frozen``, computes values by :mod:`hybrid.general.frozen`'s numpy forward pass without importing
  torch (the trainer and torch are imported only where a room agent trains);
* **training on goals, not files** (:func:`train_room_agent`): a list of :class:`RoomGoal` (a task
  with its goal set, e.g. by :func:`objective_goals` from a domain's ``objectives.toml``), labelled
  by the general recipe (:func:`hybrid.general.train.labelled_states`: every state of a small space,
  else random walks labelled by A*) and by :func:`plan_neighbourhood`: the states along A*'s optimal
  plan from the room's initial state and their successors (all, or the plan's next state, the step
  back and a few drawn), each labelled by A* (its plan's states too), so that the greedy choice at
  each step of the way is trained, with the Q labels of the labelled successors (the ranking and
  edge losses' pairs). A room whose space is far too large for random walks to be labelled
  (VEIL-500: 40-69 objects) is trained on the neighbourhoods alone (``random_states=False``); each
  goal's neighbourhood can be kept in a label cache (:func:`neighbourhood_labels`);
* **an objective in another room** (:func:`goal_in_room`): the objective's goal atoms set on the
  other room's task, refused when the room lacks one of their objects;
* **the greedy check per goal** (:func:`check_goals`): the rollout from each room's initial state
  (no search) against A*'s optimum, grouped by objective (:func:`objective_summary`);
* **the cached general agent of a domain** (:func:`general_agent`): trained once on all of the
  domain's objectives and kept under the cache directory, keyed by the SHA-256 of the domain and
  the objectives' problems, goals and training options.

On floor 4 with the rest of :mod:`hybrid.general`: the policy check on sampled start states
(:func:`hybrid.pipeline.check_room_agent`, which samples them with :mod:`hybrid.validate`, floors
up) is called by ``hybrid check RUNDIR`` and the benchmark.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hybrid.errors import UsageError, read_text
from hybrid.general.frozen import ARRAYS, FrozenNetwork, save_arrays
from hybrid.general.graphs import ProblemGraphs, Vocabulary
from hybrid.general.policy import GeneralPolicy, rounds_for
from hybrid.general.policy import read_run_folder as read_policy_folder
from hybrid.model.task import Task, set_bits
from hybrid.objectives import Objective, goal_masks, load_objectives, task_for_objective, with_goal
from hybrid.planning.compiled import run_astar
from hybrid.planning.planner import Limits, Status
from hybrid.sim import WALKS_PER_STATE, simulator_of, walk_ends

if TYPE_CHECKING:  # torch and the trainer are imported where a room agent trains: a frozen one runs without
    from hybrid.general.train import LabelledState

FORMAT = "hybrid-room-agent-1"
OPTIMAL_LIMIT_NODES = 20_000
"""A*'s expansions for a goal's optimal cost in the check"""
NEGATIVE_MARKS = ("goal-not", "done-not")
RELAXED_PLAN = "@relaxed-plan"
"""the relation of the objects of the initial state's relaxed plan (no predicate's relation begins with @)"""
TIE = 1e-4
"""A room agent's greedy tie margin (:func:`~hybrid.general.policy.greedy_choice`): successors
whose cost + V are this close are ties, taken in the task's operator order, so the choice between
interchangeable objects (two stove knobs, two fridge doors) does not depend on float32 rounding,
which differs with numpy's BLAS threads and with :meth:`FrozenNetwork.values_near` (without it,
5 of 8 VEIL-500 test pairs' greedy plans changed, 3 of them by the BLAS threads alone)."""
LABELS = "plan-neighbourhood-2"
"""the plan neighbourhood's labelling (2: successors settled by their bounds), in its cache key"""


# -- negative goal literals as relations ----------------------------------------------------------
@dataclass(frozen=True)
class RoomVocabulary(Vocabulary):
    """The general vocabulary and, per predicate ``p``, ``p@goal-not`` and ``p@done-not``."""

    @classmethod
    def of(cls, task: Task, relaxed_plan: bool = False) -> RoomVocabulary:
        """The task's domain's vocabulary; ``relaxed_plan``: also the unary relation
        ``@relaxed-plan`` (:func:`relaxed_plan_objects`)."""
        base = Vocabulary.of(task)
        negative = tuple(
            (f"{name}@{mark}", len(parameter_types))
            for name, parameter_types in task.predicates
            for mark in NEGATIVE_MARKS
        )
        marked = ((RELAXED_PLAN, 1),) if relaxed_plan else ()
        return cls(base.domain, base.relations + negative + marked, base.schemas)

    @property
    def relaxed_plan(self) -> bool:
        """Whether the vocabulary has the ``@relaxed-plan`` relation."""
        return any(name == RELAXED_PLAN for name, _ in self.relations)

    def plain(self) -> Vocabulary:
        """The general vocabulary under this one (without the negative goal relations and
        ``@relaxed-plan``)."""
        marks = tuple(f"@{mark}" for mark in NEGATIVE_MARKS)
        kept = tuple(r for r in self.relations if not r[0].endswith(marks) and r[0] != RELAXED_PLAN)
        return Vocabulary(self.domain, kept, self.schemas)

    def check(self, task: Task, where: str) -> None:
        """Refuse a task of another domain: :meth:`Vocabulary.check` on the general part (the
        negative relations follow from the predicates, which that part already compares)."""
        self.plain().check(task, where)


def relaxed_plan_objects(task: Task) -> list[int]:
    """The objects the operators of h_FF's relaxed plan from the task's initial state name
    (:class:`~hybrid.planning.relaxed_plan.RelaxedPlanHeuristic`; object indices in the task's
    order, none for a relaxed dead end): what the room offers the goal, once per task.

    What for: a goal's atoms name what is to be done, not what it is done with. VEIL-500's
    ``(state mug_1 icecream)`` names the substance ``icecream``, and no fact of any state links it
    to the item ``icecream_1`` the scoop comes from (``add_scoop`` needs a spoon with scoops,
    ``scoop`` an item with scoops left), so the network's messages never carry the goal to the ice
    cream and moving to it looks no better than moving to the fridge. The relaxed plan names it
    (``scoop spoon_1 icecream_1``)."""
    from hybrid.planning.relaxed_plan import RelaxedPlanHeuristic

    found = RelaxedPlanHeuristic(task).relaxed_plan(task.initial_state)
    if found is None:
        return []
    index = {name: i for i, (name, _) in enumerate(task.objects)}
    return sorted({index[name] for op in found[0] for name in task.operators[op].args})


class RoomGraphs(ProblemGraphs):
    """A task's tables with its negative goal literals: each is a ``p@goal-not`` fact while the
    atom holds and a ``p@done-not`` fact once it does not; with a vocabulary that has
    ``@relaxed-plan``, each object of :func:`relaxed_plan_objects` is such a fact of every state."""

    def __init__(self, task: Task, vocabulary: Vocabulary):
        super().__init__(task, vocabulary)
        relation = vocabulary.relation_index
        if isinstance(vocabulary, RoomVocabulary) and vocabulary.relaxed_plan:
            marked = relaxed_plan_objects(task)
            rows = np.full((len(marked), self.fixed_args.shape[1]), -1, dtype=np.int64)
            rows[:, 0] = marked
            self.fixed_relation = np.concatenate(
                [self.fixed_relation, np.full(len(marked), relation[RELAXED_PLAN], dtype=np.int64)]
            )
            self.fixed_args = np.concatenate([self.fixed_args, rows])
        forbidden = 0
        for _, must_not in task.goal:
            forbidden |= must_not
        self.avoid_atoms = np.array(set_bits(forbidden), dtype=np.int64)
        predicates = [task.atoms[a].predicate for a in self.avoid_atoms]
        self.avoid_pending = np.array([relation[f"{p}@goal-not"] for p in predicates], dtype=np.int64)
        self.avoid_done = np.array([relation[f"{p}@done-not"] for p in predicates], dtype=np.int64)

    def facts(self, state: int) -> tuple[np.ndarray, np.ndarray]:
        relations, args = super().facts(state)
        if not len(self.avoid_atoms):
            return relations, args
        holds = np.array([state >> int(a) & 1 for a in self.avoid_atoms], dtype=bool)
        extra = np.where(holds, self.avoid_pending, self.avoid_done)
        return np.concatenate([relations, extra]), np.concatenate([args, self.atom_args[self.avoid_atoms]])


class RoomPolicy(GeneralPolicy):
    """A general policy on :class:`RoomGraphs` (saved and loaded as a general policy's run folder,
    its config marked ``"room_agent"``, with the weights also as numpy arrays: ``weights.npz``).

    A room agent is asked about the same states again and again (the greedy check from the initial
    state, the policy check's rollouts that join the same path), so it keeps per task the values
    it computed and the choices it made: the network is not trained any more once it is a policy.
    With ``frozen`` (a :class:`~hybrid.general.frozen.FrozenNetwork`) the values come from numpy;
    loaded frozen, the frozen network is the policy's network and torch is never imported."""

    def __init__(self, *args, frozen: FrozenNetwork | None = None, tie: float = TIE, **kwargs):
        super().__init__(*args, tie=tie, **kwargs)
        self.frozen = frozen
        self.incremental = True
        """frozen: a greedy step's successors by ``values_near`` (False: each computed whole, as
        :meth:`values` does; the same values within float32 rounding)"""
        self._known: dict[int, tuple[Task, dict[int, float], dict[int, int | None]]] = {}

    def graphs(self, task: Task, where: str = "the room agent") -> ProblemGraphs:
        found = self._graphs.get(id(task))
        if found is None or found.task is not task:
            self.vocabulary.check(task, where)
            found = self._graphs[id(task)] = RoomGraphs(task, self.vocabulary)
        return found

    def _memory(self, task: Task) -> tuple[dict[int, float], dict[int, int | None]]:
        """The values and choices known on ``task`` (kept while the task lives)."""
        found = self._known.get(id(task))
        if found is None or found[0] is not task:
            found = self._known[id(task)] = (task, {}, {})
        return found[1], found[2]

    def values(self, task: Task, states: list[int]) -> np.ndarray:
        return self._values(task, states)

    def successor_values(self, task: Task, state: int, successors: list[int]) -> np.ndarray:
        """Frozen: by :meth:`~hybrid.general.frozen.FrozenNetwork.values_near`, which computes
        again only the embeddings a step can change (equal within float32 rounding)."""
        return self._values(task, successors, near=state if self.incremental else None)

    def _values(self, task: Task, states: list[int], near: int | None = None) -> np.ndarray:
        known, _ = self._memory(task)
        missing = [s for s in dict.fromkeys(states) if s not in known]
        if missing:
            if self.frozen is not None:
                graphs = self.graphs(task)
                rounds = rounds_for(self.rounds, self.network.layers, task)
                if near is None:
                    computed = self.frozen.values([(graphs, s) for s in missing], rounds)
                else:
                    computed = self.frozen.values_near(graphs, near, missing, rounds)
            else:
                computed = super().values(task, missing)
            known.update(zip(missing, (float(v) for v in computed), strict=True))
        return np.array([known[s] for s in states], dtype=np.float64)

    def choose(self, task: Task, state: int, operators: list[int] | None = None) -> int | None:
        if operators is not None:
            return super().choose(task, state, operators)
        _, choices = self._memory(task)
        if state not in choices:
            choices[state] = super().choose(task, state)
        return choices[state]

    def save(self, run_dir: str | Path) -> Path:
        if self.network is self.frozen:
            raise UsageError(
                "a room agent loaded on numpy alone has no torch weights to save",
                hint="load it with RoomPolicy.load(RUNDIR) (frozen=False) to save it elsewhere",
            )
        folder = super().save(run_dir)
        save_arrays(self.network.state_dict(), folder)
        return folder

    @classmethod
    def load(cls, run_dir: str | Path, frozen: bool = False) -> RoomPolicy:
        """The room agent of a run folder; ``frozen``: its values from ``weights.npz`` by numpy,
        without torch where the folder has the arrays and the policy chooses by value (a Q choice
        needs the torch network's Q head)."""
        if frozen:
            data, domain_text = read_run_folder(run_dir)
            if data.get("choice", "value") == "value" and (Path(run_dir) / ARRAYS).is_file():
                return cls.load_frozen(run_dir, data, domain_text)
        policy = super().load(run_dir)
        check_room_agent_config(policy.config, run_dir)
        plain = policy.vocabulary
        policy.vocabulary = RoomVocabulary(plain.domain, plain.relations, plain.schemas)
        policy.network.vocabulary = policy.vocabulary
        if frozen:
            if not (Path(run_dir) / ARRAYS).is_file():  # a folder saved before the arrays were kept
                save_arrays(policy.network.state_dict(), Path(run_dir))
            config, _ = read_run_folder(run_dir)
            policy.frozen = FrozenNetwork.load(run_dir, config)
        return policy  # type: ignore[return-value]

    @classmethod
    def load_frozen(cls, run_dir: str | Path, data: dict, domain_text: str) -> RoomPolicy:
        """The room agent of a run folder on numpy alone (``data``: its config.json)."""
        config = {k: v for k, v in data.items() if k not in NETWORK_KEYS}
        check_room_agent_config(config, run_dir)
        plain = Vocabulary.from_dict(data["vocabulary"])
        network = FrozenNetwork.load(run_dir, data)
        network.vocabulary = RoomVocabulary(plain.domain, plain.relations, plain.schemas)
        return cls(network, domain_text, config, choice="value", rounds=data.get("rounds", "fixed"),
                   frozen=network)  # fmt: skip


NETWORK_KEYS = ("kind", "vocabulary", "width", "layers", "readout", "nullary_to_objects", "choice", "rounds")
"""config.json's keys that describe the network (the rest is the run's own config)"""


def read_run_folder(run_dir: str | Path) -> tuple[dict, str]:
    """A room agent's config.json and domain text, read without building its network."""
    return read_policy_folder(
        run_dir,
        "a room agent's run folder",
        "give a folder written by train_room_agent (hybrid run --general, bench.bench_rooms)",
    )


def check_room_agent_config(config: dict, run_dir: str | Path) -> None:
    """Refuse a run folder that holds a general policy but not a room agent."""
    if config.get("room_agent") != FORMAT:
        raise UsageError(
            f"{run_dir} holds a general policy, not a room agent ({FORMAT})",
            hint="give a folder written by train_room_agent (hybrid run --general, bench.bench_rooms)",
        )


# -- goals -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RoomGoal:
    """One objective in one room: the room's task with the objective's goal."""

    name: str  # unique among a training set, e.g. "boil-water" or "kitchen3 Boiling Water #2"
    objective: str
    room: str
    task: Task
    label_searches: int | None = None
    """the most A* searches its plan neighbourhood's labels may take (None: no bound); a state
    left once they are spent is not labelled, so one goal cannot stall a labelling run"""


def objective_goals(domain: str = "kitchen") -> list[RoomGoal]:
    """Every objective of a domain's objectives.toml, in its own problem."""
    from hybrid.domains import find_domain

    objectives = load_objectives(find_domain(domain))
    if not objectives:
        raise UsageError(f"domain {domain!r} has no objectives", hint="add an objectives.toml to its folder")
    return [RoomGoal(o.name, o.name, o.problem, task_for_objective(o)) for o in objectives.values()]


def goal_atoms(task: Task) -> list[str]:
    """The task's goal as atoms, ``(not ...)`` for a negative literal (the first alternative)."""
    holds, forbidden = task.goal[0]
    return [*task.describe(holds), *(f"(not {atom})" for atom in task.describe(forbidden))]


def goal_in_room(objective_task: Task, room: Task, label: str = "objective") -> Task:
    """The room's task with the goal of ``objective_task`` (the same atoms by name)."""
    return with_goal(room, *goal_masks(room, goal_atoms(objective_task), label))


def hindsight_goals(
    goals: Sequence[RoomGoal], per_room: int, seed: int, walk_steps: int = 30, max_atoms: int = 3
) -> list[RoomGoal]:
    """Goals beyond ``goals``, in their rooms (hindsight relabelling: a state a walk reached, read
    as a goal; Andrychowicz et al. 2017): per room, ``per_room`` walks of ``walk_steps`` from its
    initial state, each step an operator schema drawn uniformly among those applicable, then one of
    its operators (a uniform draw over operators is mostly moves), and as the goal 1 to
    ``max_atoms`` atoms drawn among those the walk changed, of the predicates ``goals`` ask: made
    true, or made false where ``goals`` ask that predicate false somewhere. A goal's atoms can
    combine predicates and objects no goal of ``goals`` asked together (an item in another
    container, say). Named ``"<room> hindsight #k"``, objective ``"hindsight"``; the same seed
    draws the same goals."""
    if per_room < 0 or walk_steps < 1 or max_atoms < 1:
        raise UsageError(
            f"hindsight goals need per_room >= 0, walk_steps >= 1, max_atoms >= 1; got {per_room}, {walk_steps}, {max_atoms}"
        )
    asked_true: set[str] = set()
    asked_false: set[str] = set()
    rooms: dict[str, Task] = {}
    for goal in sorted(goals, key=lambda g: g.name):
        rooms.setdefault(goal.room, goal.task)
        holds, forbidden = goal.task.goal[0]
        asked_true |= {goal.task.atoms[i].predicate for i in set_bits(holds)}
        asked_false |= {goal.task.atoms[i].predicate for i in set_bits(forbidden)}
    out: list[RoomGoal] = []
    for room, task in sorted(rooms.items()):
        sim, rng = simulator_of(task), random.Random(f"{seed}:hindsight:{room}")
        fluent = ~task.derived_atoms
        may_hold = sum(1 << i for i, atom in enumerate(task.atoms) if atom.predicate in asked_true) & fluent
        may_drop = sum(1 << i for i, atom in enumerate(task.atoms) if atom.predicate in asked_false) & fluent
        by_schema: dict[str, list[int]] = {}
        for index, op in enumerate(task.operators):
            by_schema.setdefault(op.schema, []).append(index)
        drawn: set[tuple[int, int]] = set()
        for _ in range(per_room * 20):  # a walk that changed nothing asked is drawn again
            if len(drawn) == per_room:
                break
            state = task.initial_state
            for _ in range(walk_steps):
                mask = sim.applicable_mask(state)
                if not mask:
                    break
                schemas = sorted({task.operators[i].schema for i in set_bits(mask)})
                chosen = rng.choice(schemas)
                state = sim.successor(state, rng.choice([i for i in by_schema[chosen] if mask >> i & 1]))
            changed = [(i, True) for i in set_bits(state & ~task.initial_state & may_hold)]
            changed += [(i, False) for i in set_bits(task.initial_state & ~state & may_drop)]
            if not changed:
                continue
            picked = rng.sample(changed, rng.randint(1, min(max_atoms, len(changed))))
            masks = (sum(1 << i for i, true in picked if true), sum(1 << i for i, true in picked if not true))
            if masks in drawn:
                continue
            drawn.add(masks)
            out.append(
                RoomGoal(f"{room} hindsight #{len(drawn)}", "hindsight", room, with_goal(task, *masks))
            )
    return out


def substituted_goals(goals: Sequence[RoomGoal], seed: int) -> list[RoomGoal]:
    """One goal more for each of ``goals``: one of its atoms, drawn, with one argument swapped for
    another object of the room such that the room's task has that atom (an atom of the same
    predicate, the same other arguments: ``(in icecream_1 fridge)`` -> ``(in mug_1 fridge)``),
    asked as the original asks it (true, or false) and not already so in the initial state. So an
    objective's goal atoms reach objects its own goals never named. Named ``"<goal> swapped"``,
    objective ``"substituted"``; a goal with no such atom gives none. Whether the new goal can be
    reached is left to the labelling's A*. The same seed draws the same goals."""
    out: list[RoomGoal] = []
    for goal in goals:
        task, rng = goal.task, random.Random(f"{seed}:substituted:{goal.name}")
        holds, forbidden = task.goal[0]
        index = task.atom_index
        choices = []
        for bit, true in [(i, True) for i in set_bits(holds)] + [(i, False) for i in set_bits(forbidden)]:
            atom = task.atoms[bit]
            for position in range(len(atom.args)):
                for other in task.atoms:
                    if (
                        other.predicate == atom.predicate
                        and other.args[:position] + other.args[position + 1 :]
                        == atom.args[:position] + atom.args[position + 1 :]
                        and other.args[position] != atom.args[position]
                        and not task.derived_atoms >> index[other] & 1
                        and bool(task.initial_state >> index[other] & 1) != true
                        and not (holds | forbidden) >> index[other] & 1
                    ):
                        choices.append((bit, true, index[other]))
        if not choices:
            continue
        bit, true, swapped = rng.choice(choices)
        new_holds = holds & ~(1 << bit) | ((1 << swapped) if true else 0)
        new_forbidden = forbidden & ~(1 << bit) | (0 if true else (1 << swapped))
        name = f"{goal.name} swapped"
        out.append(RoomGoal(name, "substituted", goal.room, with_goal(task, new_holds, new_forbidden)))
    return out


def object_profiles(task: Task) -> dict[str, frozenset[str]]:
    """What the network can tell an object by, beside the state: its types (``type:t`` up the
    hierarchy) and the static facts it is in (a unary one by its predicate, another by predicate
    and position, ``supports/1``). Objects of one profile look alike to the network's first round."""
    from hybrid.general.graphs import ROOT_TYPE, static_facts

    types, profile = dict(task.types), {name: set() for name, _ in task.objects}
    for name, own in task.objects:
        current: str | None = own
        while current is not None and current != ROOT_TYPE:
            profile[name].add(f"type:{current}")
            current = types.get(current)
    for predicate, args in static_facts(task):
        for position, name in enumerate(args):
            profile[name].add(predicate if len(args) == 1 else f"{predicate}/{position}")
    return {name: frozenset(kinds) for name, kinds in profile.items()}


def atom_class(
    task: Task,
    atom: int,
    true: bool,
    profiles: dict[str, frozenset[str]],
    named: frozenset[str] = frozenset(),
) -> tuple:
    """A goal atom's class: its predicate, whether it is asked true, and its arguments' profiles,
    an argument of ``named`` (say, the domain's constants) by its name instead."""
    found = task.atoms[atom]
    return (
        found.predicate,
        true,
        tuple(("name", name) if name in named else ("profile", profiles[name]) for name in found.args),
    )


def shared_objects(goals: Sequence[RoomGoal]) -> frozenset[str]:
    """The objects every room of ``goals`` has: the domain's constants (VEIL-500's substances,
    ``water`` and ``chips`` alike to the network's first round, but not alike as goals)."""
    names = [frozenset(name for name, _ in goal.task.objects) for goal in goals]
    return frozenset.intersection(*names) if names else frozenset()


def covering_goals(goals: Sequence[RoomGoal], seed: int, per_class: int = 1) -> list[RoomGoal]:
    """Goals that ask the kinds of atoms ``goals`` never ask, in their rooms: for every class of
    atom (:func:`atom_class`: predicate, true or false, the arguments' :func:`object_profiles`, an
    object every room has by its name: :func:`shared_objects`) of
    the predicates ``goals`` ask, with those polarities, that a room of ``goals`` has (an atom of the
    task not derived and not already so in the initial state) and no goal of ``goals`` asks,
    ``per_class`` goals: a goal of ``goals`` in such a room, drawn, with one such atom, drawn among
    those whose first argument the goal does not name, asked beside its own. So the network's
    ``p@goal`` relations meet every kind of object a room offers them (VEIL-500's training goals
    ask ``in`` only of living-room objects, a test goal asks ``(in mug_1 fridge)``), in goals like
    the corpus's. Named ``"<goal> covering #k"``, objective ``"covering"``; whether a goal can be
    reached is left to the labelling's A*. The same seed draws the same goals."""
    if per_class < 0:
        raise UsageError(f"per_class must be at least 0, got {per_class}")
    ordered = sorted(goals, key=lambda g: g.name)
    profiles = {goal.room: object_profiles(goal.task) for goal in ordered}
    named = shared_objects(ordered)
    asked, polarities = set(), set()
    for goal in ordered:
        holds, forbidden = goal.task.goal[0]
        for bits, true in ((holds, True), (forbidden, False)):
            for atom in set_bits(bits):
                asked.add(atom_class(goal.task, atom, true, profiles[goal.room], named))
                polarities.add((goal.task.atoms[atom].predicate, true))
    offered: dict[tuple, list[tuple[RoomGoal, int]]] = {}  # class -> (a goal of a room, its atom)
    rooms = {goal.room: goal for goal in ordered}  # a room's task (its initial state, its atoms)
    for room, first in sorted(rooms.items()):
        task = first.task
        for atom, found in enumerate(task.atoms):
            if task.derived_atoms >> atom & 1:
                continue
            true = not task.initial_state >> atom & 1
            if (found.predicate, true) not in polarities:
                continue
            kind = atom_class(task, atom, true, profiles[room], named)
            if kind not in asked:
                offered.setdefault(kind, []).append((first, atom))
    by_room: dict[str, list[RoomGoal]] = {}
    for goal in ordered:
        by_room.setdefault(goal.room, []).append(goal)
    rng, out = random.Random(f"{seed}:covering"), []

    def canonical(kind: tuple) -> tuple:  # frozensets' order follows the string hash: sort their members
        return (
            kind[0],
            kind[1],
            tuple((how, tuple(sorted(x)) if how == "profile" else (x,)) for how, x in kind[2]),
        )

    for kind in sorted(offered, key=canonical):
        for _ in range(per_class):
            room_goal, atom = rng.choice(offered[kind])
            candidates = []
            for goal in by_room[room_goal.room]:
                holds, forbidden = goal.task.goal[0]
                in_goal = {name for bit in set_bits(holds | forbidden) for name in goal.task.atoms[bit].args}
                if goal.task.atoms[atom].args[:1] and goal.task.atoms[atom].args[0] in in_goal:
                    continue
                candidates.append(goal)
            if not candidates:
                continue
            goal = rng.choice(candidates)
            holds, forbidden = goal.task.goal[0]
            true = kind[1]
            task = with_goal(
                goal.task, holds | (1 << atom if true else 0), forbidden | (0 if true else 1 << atom)
            )
            name = f"{goal.name} covering #{len(out) + 1}"
            out.append(RoomGoal(name, "covering", goal.room, task))
    return out


# -- labels ----------------------------------------------------------------------------------------
class NeighbourhoodLabeller:
    """Optimal costs of a room's states and of their successors, for one task.

    A state asked for is labelled by hybrid's A* within ``limit_nodes`` expansions (the compiled
    core where it runs), and so is every state on the plan A* returns; the plan's operators from
    each of those states are kept (:attr:`rest`). A successor of a labelled state is settled
    without a search where its bounds meet (``bounds``): below, its parent's cost less the step's
    and LM-cut (admissible; infinite: a dead end) on the task's relevance projection, built once;
    above, the cost of one step into a state already labelled, or of the rest of the parent's plan
    run from it. Else A* labels it. A state A* cannot settle within the limit is left out; one it
    proves a dead end gets one more than the largest cost seen. :meth:`labelled` gives each state
    with its label and, for a state whose successors were labelled, their Q labels (cost + V*) and
    the successors themselves (the edges and ranking pairs of :func:`hybrid.general.train._loss`)."""

    def __init__(
        self, task: Task, limit_nodes: int = 5_000, bounds: bool = True, searches: int | None = None
    ):
        from hybrid.planning.heuristics import RelaxedTask
        from hybrid.planning.relevance import relevant_projection

        self.searches_left = searches
        """A* searches left to this labeller (None: no bound); once none are, a state the bounds
        do not settle is left unlabelled"""
        self.task = task
        self.sim = simulator_of(task)
        self.costs = task.operator_costs
        self.limit_nodes = limit_nodes
        self.value: dict[int, float] = {}
        self.dead: set[int] = set()
        self.rest: dict[int, list[int]] = {}
        """a labelled state's optimal plan (A*'s, from it or from a state before it on that plan)"""
        self.edges: dict[int, list[tuple[int, int]]] = {}
        self.relevant = relevant_projection(task)  # the same optimal costs from every state (relevance.py)
        self.relaxed = RelaxedTask(self.relevant.task) if bounds else None

    def settled(self, state: int, lowest: float, plans: list[list[int]]) -> bool:
        """Label ``state`` by its bounds where they meet (``lowest``: a lower bound already known;
        ``plans``: operator sequences, each run from ``state`` for an upper bound), keeping the
        plan of the upper bound in :attr:`rest`."""
        task, sim, costs, value = self.task, self.sim, self.costs, self.value
        upper, best = float("inf"), None
        for op in sim.applicable(state):
            after = sim.successor(state, op)
            if after in value and float(costs[op]) + value[after] < upper:
                upper, best = float(costs[op]) + value[after], [op, *self.rest.get(after, [])]
        for plan in plans:
            current, cost = state, 0.0
            for op in plan:
                if not task.operators[op].applicable(current):
                    break
                current, cost = sim.successor(current, op), cost + float(costs[op])
            else:
                if task.goal_reached(current) and cost < upper:
                    upper, best = cost, list(plan)
        if upper > lowest + 1e-9:  # the bounds do not meet yet: LM-cut for a better lower bound
            lower = self.relaxed.lmcut(state & self.relevant.relevant_atoms)
            if lower == float("inf"):
                self.dead.add(state)
                return True
            lowest = max(lowest, lower)
        if upper <= lowest + 1e-9:
            value[state] = upper
            self.rest[state] = best
            return True
        return False

    def label_step(self, state: int, op: int, child: int) -> None:
        """Label ``child``, reached from the labelled ``state`` by ``op``: by its bounds (its
        plans: the rest of ``state``'s plan, and that plan without ``op``), else by A*."""
        if child in self.value or child in self.dead:
            return
        if self.task.goal_reached(child):
            self.value[child] = 0.0
            self.rest[child] = []
            return
        rest = self.rest[state]
        plans = [rest] + ([rest[: rest.index(op)] + rest[rest.index(op) + 1 :]] if op in rest else [])
        if self.relaxed is None or not self.settled(child, self.value[state] - float(self.costs[op]), plans):
            self.solve(child)

    def solve(self, state: int) -> list[int] | None:
        """Label ``state`` and the states of A*'s plan from it; the plan's states (None: not settled
        within the limit; empty: a dead end)."""
        task, value = self.task, self.value
        if task.goal_reached(state):
            value.setdefault(state, 0.0)
            self.rest.setdefault(state, [])
            return [state]
        if self.searches_left is not None:  # a count, not seconds, for the same reason as the limit
            if self.searches_left <= 0:
                return None
            self.searches_left -= 1
        # a node count, not seconds: under load a time limit drops labels, and the same seed
        # would no longer give the same training set
        result = run_astar(task, Limits(nodes=self.limit_nodes, seconds=None), start=state)
        if result.status is Status.UNSOLVABLE:
            self.dead.add(state)
            return []
        if result.status is not Status.SOLVED or not result.optimal:
            return None
        remaining, current, states = float(result.cost), state, [state]
        for k, op in enumerate(result.plan):
            value.setdefault(current, remaining)
            self.rest.setdefault(current, list(result.plan[k:]))
            remaining -= float(self.costs[op])
            current = self.sim.successor(current, op)
            states.append(current)
        value.setdefault(current, 0.0)
        self.rest.setdefault(current, [])
        return states

    def label_successors(
        self, state: int, kept: set[int], rng: random.Random, successors: int | None = None
    ) -> None:
        """Label the successors of ``state`` (labelled already, its plan in :attr:`rest`): all of
        them, or those in ``kept`` and ``successors`` more drawn by ``rng``."""
        sim = self.sim
        around = [(op, sim.successor(state, op)) for op in sim.applicable(state)]
        if successors is not None and successors < len(around):
            fixed = [edge for edge in around if edge[1] in kept]
            others = [edge for edge in around if edge[1] not in kept]
            drawn = rng.sample(others, min(successors, len(others)))
            around = sorted(fixed + drawn)
        self.edges[state] = around
        for op, child in around:
            self.label_step(state, op, child)

    def labelled(self, problem: int) -> list[LabelledState]:
        """Every labelled state as a training state of ``problem`` (dead ends: one more than the
        largest cost seen)."""
        from hybrid.general.train import LabelledState

        value, dead = self.value, self.dead
        dead_end = max(value.values(), default=0.0) + 1.0
        out = []
        for state, label in value.items():
            around = [
                (op, child) for op, child in self.edges.get(state, []) if child in value or child in dead
            ]
            if around:
                q = [float(self.costs[op]) + value.get(child, dead_end) for op, child in around]
                ops, after = [op for op, _ in around], [child for _, child in around]
                out.append(LabelledState(problem, state, label, ops, q, after))
            else:
                out.append(LabelledState(problem, state, label, [], None))
        out += [LabelledState(problem, state, dead_end, [], None) for state in dead]
        return out


def plan_neighbourhood(
    task: Task,
    problem: int,
    rng: random.Random,
    successors: int | None = None,
    limit_nodes: int = 5_000,
    bounds: bool = True,
    searches: int | None = None,
) -> list[LabelledState]:
    """The states along A*'s optimal plan from the initial state and their successors (all, or
    the plan's next state, the previous plan state and ``successors`` more drawn per plan state),
    labelled by a :class:`NeighbourhoodLabeller` (A* within ``limit_nodes`` expansions, successors
    settled by their bounds where they meet with ``bounds``, the default: the label is then the
    optimal cost A* would give, tested), at most ``searches`` A* searches in all (None: no bound).
    A plan state gets the Q labels (cost + V*) of its labelled
    successors' operators, and those successors: all of its applicable operators where every
    successor was labelled."""
    labeller = NeighbourhoodLabeller(task, limit_nodes, bounds, searches)
    path = labeller.solve(task.initial_state)
    if not path:
        return []
    for i, state in enumerate(path[:-1]):
        # the plan's next step and the step back to the previous plan state always, the rest
        # drawn: the choices the greedy policy must rank at this state
        kept = {path[i + 1], path[i - 1] if i else path[i + 1]}
        labeller.label_successors(state, kept, rng, successors)
    return labeller.labelled(problem)


def visited_neighbourhood(
    task: Task,
    problem: int,
    paths: list[list[int]],
    rng: random.Random,
    successors: int | None = None,
    limit_nodes: int = 5_000,
    known: set[int] | frozenset[int] = frozenset(),
) -> list[LabelledState]:
    """The states a policy visited (``paths``: each rollout's states in order) from its first bad
    decision on, and their successors, labelled as :func:`plan_neighbourhood` labels the plan's.
    Each visited state is labelled by A* (its plan's states too) until the first step whose cost
    plus the next state's exceeds the state's own (the first step off the optimum); from that
    state on, the successors of each visited state are labelled too (by their bounds with the
    visited state's plan, else by A*): all, or with ``successors`` a number, the optimal plan's
    next state, the state the policy went to and that many more drawn. A rollout without a bad
    decision adds the values of its states alone. A visited state in ``known`` (its successors
    labelled already, e.g. a plan state of :func:`plan_neighbourhood`), a goal state or one A* does
    not settle within ``limit_nodes`` expansions gets no successors labelled. The labels on the
    states the agent itself reaches: DAgger's aggregation (Ross, Gordon and Bagnell 2011) with the
    planner as the expert."""
    labeller = NeighbourhoodLabeller(task, limit_nodes)
    sim, costs, value, rest = labeller.sim, labeller.costs, labeller.value, labeller.rest
    for states in paths:
        if states[0] not in value and states[0] not in labeller.dead:
            labeller.solve(states[0])
        wrong = False
        for k, state in enumerate(states):
            if task.goal_reached(state) or state not in value:
                break  # a dead end, or a state A* did not settle: the rest of the path is not labelled
            after = states[k + 1] if k + 1 < len(states) else None
            if after is not None and not wrong:
                op = min((o for o in sim.applicable(state) if sim.successor(state, o) == after),
                         key=lambda o: costs[o])  # fmt: skip
                labeller.label_step(state, op, after)
                wrong = after not in value or float(costs[op]) + value[after] > value[state] + 1e-9
            if not wrong or state in known or state in labeller.edges:
                continue
            kept = {sim.successor(state, rest[state][0])} if rest[state] else set()
            if after is not None:
                kept.add(after)
            labeller.label_successors(state, kept, rng, successors)
    return labeller.labelled(problem)


def rollout_paths(
    policy: GeneralPolicy, task: Task, starts: int = 0, seed: int = 0, longest: int = 40
) -> list[list[int]]:
    """The states of the greedy rollouts of ``policy`` on ``task``: from its initial state and from
    ``starts`` start states drawn by seeded random walks (0 to 50 steps, as
    :func:`hybrid.validate.start_states` draws the policy check's; goal states not drawn), each
    rollout cut after ``longest`` steps (a failing one usually cycles sooner)."""
    sim = simulator_of(task)
    walker = random.Random(f"rollout-starts:{seed}")
    begin = [task.initial_state]
    for _, state in walk_ends(task, walker, WALKS_PER_STATE * starts, seen={task.initial_state}):
        begin.append(state)
        if len(begin) > starts:
            break
    paths = []
    for start in begin:
        rollout = policy.rollout(task, start=start, cap=longest)
        states = [start]
        for op in rollout.plan:
            states.append(sim.successor(states[-1], op))
        paths.append(states)
    return paths


def neighbourhood_key(goal: RoomGoal, seed: int, successors: int | None, limit_nodes: int) -> str:
    """SHA-256 of what a goal's plan-neighbourhood labels depend on: its room's initial state, its
    goal and the labelling's settings."""
    task = goal.task
    parts = [FORMAT, LABELS, goal.room, *task.describe(task.initial_state), "|", *goal_atoms(task)]
    parts += [str(seed), str(successors), str(limit_nodes)]
    if goal.label_searches is not None:  # a bounded labelling is another one (unbounded: the key as before)
        parts.append(f"searches={goal.label_searches}")
    return hashlib.sha256("\n".join(parts).encode("utf-8")).hexdigest()


def neighbourhood_labels(
    goal: RoomGoal,
    problem: int,
    seed: int,
    successors: int | None,
    limit_nodes: int,
    cache: Path | None = None,
) -> list[LabelledState]:
    """:func:`plan_neighbourhood` of one goal, its draws seeded by ``seed`` and the goal's name
    (so a goal's labels do not depend on the goals labelled before it), read from ``cache`` when
    there (``<neighbourhood_key>.json``) and written there when not."""
    path = cache / f"{neighbourhood_key(goal, seed, successors, limit_nodes)}.json" if cache else None
    rng = random.Random(f"{seed}:{goal.name}")
    return cached_labels(
        path,
        problem,
        lambda: plan_neighbourhood(
            goal.task, problem, rng, successors, limit_nodes, searches=goal.label_searches
        ),
    )


def cached_labels(
    path: Path | None, problem: int, label: Callable[[], list[LabelledState]]
) -> list[LabelledState]:
    """The labelled states in ``path`` (as training states of ``problem``), else ``label()``'s,
    written there (whole or absent: a run stopped while writing leaves no half file)."""
    from hybrid.general.train import LabelledState

    if path is not None and path.is_file():
        rows = json.loads(path.read_text(encoding="utf-8"))
        return [LabelledState(problem, *row) for row in rows]
    labels = label()
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        rows = [[s.state, s.value, s.operators, s.q_labels, s.successors] for s in labels]
        partial = path.with_suffix(f".{os.getpid()}.part")
        partial.write_text(json.dumps(rows), encoding="utf-8")
        partial.replace(path)
    return labels


def rollout_key(
    goal: RoomGoal,
    agent: str,
    seed: int,
    successors: int | None,
    limit_nodes: int,
    starts: int,
    known: set[int] | frozenset[int],
) -> str:
    """SHA-256 of what :func:`rollout_labels` of one goal depends on: the goal (its
    :func:`neighbourhood_key` at these settings), the agent's name, the start states, the states
    skipped (``known``)."""
    parts = ["rollouts-1", neighbourhood_key(goal, seed, successors, limit_nodes), agent, str(starts)]
    parts.append(hashlib.sha256(",".join(map(str, sorted(known))).encode()).hexdigest())
    return hashlib.sha256("\n".join(parts).encode("utf-8")).hexdigest()


def rollout_labels(
    goal: RoomGoal,
    problem: int,
    policy: GeneralPolicy,
    agent: str,
    seed: int,
    successors: int | None,
    limit_nodes: int,
    starts: int = 0,
    known: set[int] | frozenset[int] = frozenset(),
    cache: Path | None = None,
) -> list[LabelledState]:
    """:func:`visited_neighbourhood` of the greedy rollouts of ``policy`` on one goal
    (:func:`rollout_paths`: from the initial state and ``starts`` drawn start states), skipping
    the states in ``known`` (the goal's plan neighbourhood's), kept in ``cache`` as
    ``rollouts-<rollout_key>.json`` (``agent``: a name for the policy, e.g. its folder and the
    SHA-256 of its weights)."""
    key = rollout_key(goal, agent, seed, successors, limit_nodes, starts, known)
    path = cache / f"rollouts-{key}.json" if cache else None
    rng = random.Random(f"{seed}:{goal.name}:rollouts")

    def label() -> list[LabelledState]:
        paths = rollout_paths(policy, goal.task, starts, seed)
        return visited_neighbourhood(goal.task, problem, paths, rng, successors, limit_nodes, known)

    return cached_labels(path, problem, label)


def merged(samples: list[LabelledState]) -> list[LabelledState]:
    """``samples`` with each (problem, state) once: its first labelling with Q labels, else its
    first (several labellings of one goal meet on the same states, with the same optimal cost)."""
    first: dict[tuple[int, int], int] = {}
    out: list[LabelledState] = []
    for sample in samples:
        key = (sample.problem, sample.state)
        if key not in first:
            first[key] = len(out)
            out.append(sample)
        elif sample.q_labels is not None and out[first[key]].q_labels is None:
            out[first[key]] = sample
    return out


# -- training --------------------------------------------------------------------------------------
def train_room_agent(
    goals: list[RoomGoal],
    *,
    seed: int = 0,
    budget_s: float | None = None,
    out: Path | None = None,
    progress: bool = False,
    random_states: bool = True,
    successors: int | None = None,
    label_cache: Path | None = None,
    domain: str | None = None,
    rollouts: Sequence[tuple[str, GeneralPolicy]] = (),
    rollout_starts: int = 0,
    rollout_successors: int | None = 6,
    rollout_goals: set[str] | None = None,
    decision_weight: int = 1,
    relaxed_plan: bool = False,
    label_seed: int | None = None,
    **options,
) -> RoomPolicy:
    """One relational agent for every goal of ``goals`` (see the module docstring). ``options``:
    the fields of :class:`~hybrid.general.train.GeneralOptions`; ``random_states``: also the general
    recipe's labels (every state, or random walks); ``successors``: how many successors of each
    plan state are labelled (None: all); ``budget_s``: a cap on this call's CPU seconds;
    ``label_cache``: a folder keeping each goal's plan-neighbourhood labels (see
    :func:`neighbourhood_labels`), so that several process runs can label the goals first;
    ``domain``: the name of the domain whose objectives these are (kept in the run folder's
    config: ``hybrid check RUNDIR`` checks the agent on them); ``rollouts``: (name, policy) pairs,
    e.g. agents trained before on the same goals, whose greedy rollouts on each goal (from its
    initial state and ``rollout_starts`` drawn start states) are labelled too
    (:func:`rollout_labels`, kept in ``label_cache``, ``rollout_successors`` successors drawn per
    visited state; None: all): the labels on the states an agent itself reaches, one round of
    DAgger's aggregation per policy; ``rollout_goals``: the names of the goals whose rollouts are
    labelled (None: every goal's); ``decision_weight``: how many times more often a state with its
    successors labelled (a decision: the ranking loss's pairs) is drawn into a batch than a state
    with its value alone (1: uniformly; a plan neighbourhood's states are about 3 % decisions);
    ``relaxed_plan``: the graphs mark the objects of the initial state's relaxed plan
    (:func:`relaxed_plan_objects`, relation ``@relaxed-plan``); ``label_seed``: the seed of the
    labels' draws (the random walks', the neighbourhoods' and the rollouts'; the cached labels'
    key), None: ``seed``, which always seeds the weights and the batches (so several weight seeds
    can train on one labelling)."""
    import torch
    from tqdm import tqdm  # imported here: a room agent's answer (hybrid run --general) shows no bar

    from hybrid.general.train import GeneralOptions, diverged, fit, labelled_states, mean_loss, network_for

    settings = GeneralOptions.from_options(options)
    if not goals:
        raise UsageError("no goals to train a room agent on")
    if budget_s is not None and budget_s <= 0:
        raise UsageError(f"the budget must be positive, got {budget_s} s")
    if decision_weight < 1:
        raise UsageError(f"decision_weight must be at least 1, got {decision_weight}")
    torch.set_num_threads(1)
    began_cpu, began_wall = time.process_time(), time.perf_counter()
    tasks = [goal.task for goal in goals]
    vocabulary = RoomVocabulary.of(tasks[0], relaxed_plan)
    for goal in goals:
        vocabulary.check(goal.task, goal.name)
    labels_seed = seed if label_seed is None else label_seed
    rng = random.Random(labels_seed)
    generator = torch.Generator().manual_seed(seed)
    draws = np.random.default_rng(seed)
    samples = labelled_states(tasks, settings, rng, progress) if random_states else []
    limit = settings.sample_limit_nodes
    visited = 0
    for i, goal in enumerate(tqdm(goals, desc="plan neighbourhoods", unit="goal", disable=not progress)):
        around_plan = neighbourhood_labels(goal, i, labels_seed, successors, limit, label_cache)
        samples += around_plan
        known = {s.state for s in around_plan if s.q_labels is not None}
        for name, policy in rollouts if rollout_goals is None or goal.name in rollout_goals else ():
            found = rollout_labels(goal, i, policy, name, labels_seed, rollout_successors, limit,
                                   rollout_starts, known, label_cache)  # fmt: skip
            visited += len(found)
            samples += found
    samples = merged(samples)
    if not samples:
        raise UsageError("no labelled training states: A* settled none within its limit",
                         hint="raise sample_limit_nodes")  # fmt: skip
    graphs = [RoomGraphs(task, vocabulary) for task in tasks]
    labelling_s = time.process_time() - began_cpu
    network = network_for(vocabulary, settings, generator)
    decisions = [s.q_labels is not None and bool(s.successors) for s in samples]
    pool = np.repeat(np.arange(len(samples)), [decision_weight if d else 1 for d in decisions])
    fitted = fit(network, graphs, samples, settings, draws, [pool], budget_s=budget_s, began_cpu=began_cpu,
                 progress=progress)  # fmt: skip
    losses, stopped = fitted.losses, fitted.stopped
    report = {
        "room_agent": FORMAT,
        "seed": seed,
        "label_seed": labels_seed,
        "options": asdict(settings),
        "budget_s": budget_s,
        "training": {
            "domain": domain,
            "goals": [{"name": g.name, "objective": g.objective, "room": g.room} for g in goals],
            "labelled_states": len(samples),
            "random_states": random_states,
            "successors": successors,
            "rollouts": [name for name, _ in rollouts],
            "rollout_starts": rollout_starts,
            "rollout_successors": rollout_successors,
            "rollout_goals": None if rollout_goals is None else len(rollout_goals),
            "rollout_labelled_states": visited,
            "decision_states": sum(decisions),
            "decision_weight": decision_weight,
            "relaxed_plan": relaxed_plan,
            "steps": len(losses),
            "stopped": stopped,
            "final_loss": mean_loss(losses[-50:]),
            "diverged": diverged(losses),
            "labelling_cpu_s": round(labelling_s, 3),
            "cpu_s": round(time.process_time() - began_cpu, 3),
            "wall_s": round(time.perf_counter() - began_wall, 3),
        },
    }
    domain_text = read_text(tasks[0].source["domain"], "domain") if tasks[0].source.get("domain") else ""
    policy = RoomPolicy(network, domain_text, report, choice=settings.choice, rounds=settings.test_rounds)
    if out is not None:
        policy.save(out)
    return policy


# -- the greedy check ------------------------------------------------------------------------------
def optimum_key(task: Task, limit_nodes: int) -> str:
    """SHA-256 of what A*'s optimal cost on a room's goal depends on: the domain's name and its
    ground operators (names and costs), the initial state, the goal and the expansion limit."""
    operators = hashlib.sha256(
        "\n".join(
            f"{op.name} {cost}" for op, cost in zip(task.operators, task.operator_costs, strict=True)
        ).encode("utf-8")
    ).hexdigest()
    parts = ["room-optimum-1", task.domain_name, operators, *task.describe(task.initial_state), "|"]
    parts += [*goal_atoms(task), str(limit_nodes)]
    return hashlib.sha256("\n".join(parts).encode("utf-8")).hexdigest()


def optimal_cost(
    task: Task, limit_nodes: int = OPTIMAL_LIMIT_NODES, cache: Path | None = None
) -> float | None:
    """A*'s optimal cost from the task's initial state within ``limit_nodes`` expansions (None: not
    proved within them), kept in ``cache`` (``<optimum_key>.json``): the checks of several agents
    on the same goals, and the processes of one check, search each goal once."""
    path = cache / f"{optimum_key(task, limit_nodes)}.json" if cache is not None else None
    if path is not None and path.is_file():
        return json.loads(path.read_text(encoding="utf-8"))["cost"]
    result = run_astar(task, Limits(nodes=limit_nodes, seconds=None))
    cost = float(result.cost) if result.status is Status.SOLVED and result.optimal else None
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_suffix(f".{os.getpid()}.part")
        partial.write_text(json.dumps({"cost": cost, "status": result.status.value}), encoding="utf-8")
        partial.replace(path)
    return cost


def optima_cache() -> Path | None:
    """The folder of :func:`optimal_cost`'s entries under the cache directory (None: caching off)."""
    from hybrid.model.cache import cache_dir

    folder = cache_dir()
    return folder / "room-optima" if folder is not None else None


def check_goals(
    policy: GeneralPolicy,
    goals: list[RoomGoal],
    optimal_limit_nodes: int = OPTIMAL_LIMIT_NODES,
    cache: Path | bool = True,
) -> dict:
    """The greedy rollout from each goal's initial state (no search) beside A*'s optimal cost
    (within ``optimal_limit_nodes`` expansions: a count, so the same on a loaded machine; computed
    once per goal and kept under the cache directory, or ``cache``, a folder; False: not kept), and
    per objective the share of its goals solved and solved optimally (:func:`objective_summary`)."""
    folder = optima_cache() if cache is True else (cache if isinstance(cache, Path) else None)
    rows = []
    for goal in goals:
        began = time.process_time()
        rollout = policy.rollout(goal.task)
        policy_s = time.process_time() - began
        optimum = optimal_cost(goal.task, optimal_limit_nodes, folder)
        length = goal.task.plan_cost(rollout.plan) if rollout.solved else None
        rows.append(
            {
                "goal": goal.name,
                "objective": goal.objective,
                "room": goal.room,
                "solved": rollout.solved,
                "length": length,
                "optimal_length": optimum,
                "optimal": rollout.solved and optimum is not None and length == optimum,
                "stopped": rollout.stopped,
                "policy_cpu_s": round(policy_s, 3),
            }
        )
    return {
        "goals": rows,
        "objectives": objective_summary(rows),
        "coverage": sum(r["solved"] for r in rows) / len(rows) if rows else 0.0,
    }


def objective_summary(rows: list[dict]) -> dict[str, dict]:
    """Per objective of :func:`check_goals`' rows: its goals, how many the greedy policy solved from
    the initial state and how many optimally, and, where the rows hold a ``policy_check`` (the
    greedy policy from sampled start states: ``states``, ``reaches_goal``, ``optimal``), the start
    states and the shares of them reaching the goal (None where a check measured only the optimal
    share: ``check_room_agent``'s ``optimal_only``) and reaching it optimally."""
    out: dict[str, dict] = {}
    for row in rows:
        entry = out.setdefault(row["objective"], {"goals": 0, "solved": 0, "optimal": 0, "checks": []})
        entry["goals"] += 1
        entry["solved"] += row["solved"]
        entry["optimal"] += row["optimal"]
        if row.get("policy_check"):
            entry["checks"].append(row["policy_check"])
    for entry in out.values():
        checks = entry.pop("checks")
        states = sum(c["states"] for c in checks)
        entry["solved_share"] = entry["solved"] / entry["goals"]
        entry["optimal_share"] = entry["optimal"] / entry["goals"]
        entry["start_states"] = states
        measured = states and all(c["reaches_goal"] is not None for c in checks)  # not: optimal_only
        entry["policy_reaches_goal"] = (
            sum(c["reaches_goal"] * c["states"] for c in checks) / states if measured else None
        )
        entry["policy_optimal"] = sum(c["optimal"] * c["states"] for c in checks) / states if states else None
    return dict(sorted(out.items()))


# -- the cached general agent of a domain ----------------------------------------------------------
GENERAL_AGENT_OPTIONS: dict = {"steps": 3000, "layers": 6}
"""The training of a domain's general agent (hybrid run --general): GeneralOptions fields."""


def agent_key(domain: str, objectives: list[Objective], options: dict, seed: int) -> str:
    """SHA-256 of what a domain's general agent depends on: the domain text, each objective's
    problem text and goal, the training options and seed, and this format."""
    from hybrid.domains import resolve

    digest = hashlib.sha256()
    parts = [FORMAT, json.dumps(options, sort_keys=True), str(seed)]
    for objective in objectives:
        domain_path, problem_path = resolve(objective.domain, objective.problem)
        parts += [
            Path(domain_path).read_text(encoding="utf-8"),
            Path(problem_path).read_text(encoding="utf-8"),
        ]
        parts.append(json.dumps([objective.name, objective.goal]))
        if objective.reference_plan is not None:
            parts.append(Path(objective.reference_plan).read_text(encoding="utf-8"))
    for part in parts:
        data = part.encode("utf-8")
        digest.update(len(data).to_bytes(8, "big"))
        digest.update(data)
    return digest.hexdigest()


def general_agent(
    domain: str = "kitchen",
    *,
    seed: int = 0,
    options: dict | None = None,
    progress: bool = False,
    notify: Callable[[str], None] = lambda _: None,
    frozen: bool = False,
) -> tuple[RoomPolicy, dict]:
    """The domain's general agent and a summary (cached or not, its folder, its training): loaded
    from the cache (``frozen``: its values by numpy, :class:`~hybrid.general.frozen.FrozenNetwork`),
    or trained now on every objective of the domain and saved there."""
    from hybrid.domains import find_domain
    from hybrid.model.cache import cache_dir

    options = dict(GENERAL_AGENT_OPTIONS if options is None else options)
    objectives = list(load_objectives(find_domain(domain)).values())
    folder = cache_dir()
    run_dir = (
        folder / "general" / agent_key(domain, objectives, options, seed) if folder is not None else None
    )
    if run_dir is not None and (run_dir / "done").is_file():
        policy = RoomPolicy.load(run_dir, frozen=frozen)
        return policy, {"cached": True, "run_dir": str(run_dir), **policy.config.get("training", {})}
    if run_dir is not None and run_dir.exists():
        shutil.rmtree(run_dir)  # a training cut short: this cache entry is ours to redo
    notify(f"training the general agent of {domain} on its {len(objectives)} objectives (once)")
    policy = train_room_agent(
        objective_goals(domain), seed=seed, out=run_dir, progress=progress, domain=domain, **options
    )
    if run_dir is not None:
        (run_dir / "done").write_text("\n", encoding="utf-8")
    return policy, {
        "cached": False,
        "run_dir": str(run_dir) if run_dir else None,
        **policy.config["training"],
    }
