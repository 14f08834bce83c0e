"""Others' general policies, the baselines of hybrid's relational policy (:mod:`hybrid.general`).

Both learn from the same training problems of a domain and are judged on unseen ones, as hybrid's is:

* **R-GNN** (pymimir-rgnn): the package's relational graph neural network (state and goal atoms as
  relations over the objects, predicate-wise MLP messages, smooth-maximum aggregation, a value read
  out over the objects), trained here by a small V* trainer of ours on the labels hybrid's general
  policy trains on (:func:`label_problems`), the mean absolute error minimised by Adam on random
  batches. It runs greedily: from each state the
  successor of least predicted value; a repeated state is a cycle and a failure.
* **WL** (wlplan): Weisfeiler-Leman features of the instance learning graph (ILG) of a state and its
  goal, and a linear model fitted to the same optimal distances by ridge regression, as in Chen,
  Trevizan and Thiébaux (ICAPS 2024); used as the heuristic of a greedy best-first search.

The training labels are hybrid's own (:func:`hybrid.general.train.labelled_states`: every
reachable state of a training problem with the planner's optimal cost to the goal, a dead end one
more than the largest distance; a space too large to enumerate sampled and labelled by A*), each
state rebuilt as a pymimir state from its atoms: the three learners see the same states and values.
At test time states, successors and goal tests come from pymimir for both (its own parser and
grounder, not hybrid's); each plan found is returned as action names that :func:`replay_on_task` replays on
hybrid's task, so a plan is only counted when hybrid's simulator agrees that it reaches the goal.
Both trainers stop at a CPU-time budget (``time.process_time``, labelling included) or a step count,
whichever comes first; seeded (numpy Generator for the batches, ``torch.manual_seed`` for the
weights, as the package builds its layers with torch's default generator). Each trained baseline
saves to a folder and loads from it (``save``/``load``: the benchmark's ``--resume``); the R-GNN's
greedy rollout takes a CPU-time limit (``seconds``), as WL's search does. Installed by the
``[baselines]`` extra; importing this module needs neither package, using a baseline does.
"""

from __future__ import annotations

import contextlib
import heapq
import importlib.util
import itertools
import json
import random
import time
import warnings
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hybrid.errors import UsageError
from hybrid.general.policy import greedy_choice

RGNN_PACKAGE = "pymimir_rgnn"
WL_PACKAGE = "wlplan"
INSTALL_HINT = "pip install -e '.[baselines]'"


def missing_packages() -> dict[str, str]:
    """Baseline name -> why it cannot run here (an empty dict: both can)."""
    missing = {}
    for name, module in (("rgnn", RGNN_PACKAGE), ("rgnn", "pymimir"), ("wl", WL_PACKAGE), ("wl", "pymimir")):
        if importlib.util.find_spec(module) is None:
            missing.setdefault(name, f"{module} is not installed ({INSTALL_HINT})")
    return missing


def _require(name: str) -> None:
    reason = missing_packages().get(name)
    if reason:
        raise UsageError(f"the {name} baseline cannot run: {reason}")


def step_cap(objects: int) -> int:
    """The greedy rollout's step limit, as hybrid's general policy has it: 1,000 steps or 10 per
    object, whichever is larger."""
    return max(1000, 10 * objects)


# --- training data: hybrid's own labels, as pymimir states ---------------------------------------


@dataclass
class LabelledProblem:
    """One training problem's labelled states, as pymimir ``State`` objects, with their labels."""

    path: Path
    problem: object  # pymimir.Problem
    states: list
    distances: list[float]


@dataclass
class Labels:
    """What labelling the training problems gave, and how: ``sampled`` names the problems whose
    space was too large to enumerate (their states sampled and labelled by A*, as hybrid does)."""

    domain: object  # pymimir.Domain
    problems: list[LabelledProblem]
    sampled: list[str] = field(default_factory=list)

    @property
    def states(self) -> int:
        return sum(len(p.states) for p in self.problems)


def label_problems(
    domain: str | Path, problems: list[str | Path], max_states: int = 20_000, seed: int = 0
) -> Labels:
    """The training labels of hybrid's general policy (:func:`hybrid.general.train.labelled_states`,
    the one labelling every general learner here trains on: each state's optimal cost to the goal,
    a dead end one more than the problem's largest distance, a space over ``max_states`` states
    sampled by random walks from ``seed`` and labelled by A*), each state rebuilt as a pymimir state
    from its atoms, so both baselines learn from exactly the states and values hybrid learns from."""
    import pymimir as mm

    from hybrid.general.train import GeneralOptions, labelled_states, load_problems
    from hybrid.model.task import set_bits

    if not problems:
        raise UsageError("no training problems given", hint="pass the problem files to train on")
    paths = [Path(p) for p in problems]
    tasks = load_problems(Path(domain), paths)
    samples = labelled_states(tasks, GeneralOptions(max_states=max_states), random.Random(seed))
    mimir_domain = mm.Domain(str(domain))
    by_problem: dict[int, list] = {}
    for sample in samples:
        by_problem.setdefault(sample.problem, []).append(sample)
    labelled, sampled = [], []
    for index, (path, task) in enumerate(zip(paths, tasks, strict=True)):
        chosen = by_problem.get(index, [])
        if any(sample.q_labels is None for sample in chosen):
            sampled.append(str(path))
        if not chosen:
            continue
        problem = mm.Problem(mimir_domain, str(path))
        to_state = _state_builder(mimir_domain, problem, task)
        states = [to_state(set_bits(sample.state)) for sample in chosen]
        labelled.append(LabelledProblem(path, problem, states, [sample.value for sample in chosen]))
    if not labelled:
        raise UsageError(
            "no labelled training states: A* labelled none of the sampled states",
            hint="train on smaller problems",
        )
    return Labels(mimir_domain, labelled, sampled)


def _state_builder(mimir_domain, problem, task):
    """A function from a hybrid state's atom indices to the pymimir state of those fluent atoms."""
    import pymimir as mm
    from pymimir.advanced.formalism import FluentGroundAtomList

    fluent = {p.get_name(): p for p in mimir_domain.get_predicates(ignore_static=True, ignore_derived=True)}
    objects = {o.get_name(): o for o in [*mimir_domain.get_constants(), *problem.get_objects()]}
    ground = {}
    for index, atom in enumerate(task.atoms):
        if atom.predicate in fluent:
            made = problem.new_ground_atom(fluent[atom.predicate], [objects[a] for a in atom.args])
            ground[index] = made._advanced_ground_atom
    repository = problem._search_context.get_state_repository()  # pymimir has no public constructor

    def build(atoms: list[int]):
        atom_list = FluentGroundAtomList([ground[i] for i in atoms if i in ground])
        return mm.State(repository.get_or_create_state(atom_list, [])[0], problem)

    return build


# --- what a baseline did on one problem ---------------------------------------------------------


@dataclass(frozen=True)
class Outcome:
    """One baseline on one problem: solved or not, the plan as action names ``(name arg ...)``, why
    it stopped otherwise ("cycle", "dead end", "step cap", "limit", "exhausted"), expansions for the
    searches, and the CPU seconds it took."""

    problem: str
    solved: bool
    plan: list[str] | None
    stopped: str | None
    cpu_s: float
    expanded: int | None = None

    @property
    def length(self) -> int | None:
        return None if self.plan is None else len(self.plan)


def _action_name(action) -> str:
    return (
        "(" + " ".join([action.get_action().get_name(), *(o.get_name() for o in action.get_objects())]) + ")"
    )


def replay_on_task(task, plan: list[str]) -> bool:
    """Whether ``plan`` (action names) applies step by step on hybrid's ``task`` and reaches its goal."""
    from hybrid.planning.planner import execute

    operators = []
    for name in plan:
        schema, *args = name.strip("()").split()
        key = (schema, tuple(args))
        if key not in task.operator_index:
            return False
        operators.append(task.operator_index[key])
    try:
        return task.goal_reached(execute(task, operators)[-1])
    except ValueError:  # a step that does not apply
        return False


# --- R-GNN (pymimir-rgnn) with a V* trainer -------------------------------------------------------


@dataclass(frozen=True)
class RgnnOptions:
    """The R-GNN's size and its trainer's settings."""

    embedding_size: int = 32
    """size of an object's embedding"""
    layers: int = 12
    """message-passing rounds"""
    batch_size: int = 32
    """labelled states per gradient step"""
    learning_rate: float = 1e-3
    """Adam's step size"""
    max_steps: int = 100_000
    """gradient steps at most (the CPU budget usually stops training first)"""
    max_states: int = 20_000
    """a training problem with more reachable states is left out"""


class RgnnValuePolicy:
    """pymimir-rgnn's R-GNN with a value head, trained on V* labels; greedy on the predicted value."""

    def __init__(self, model, domain, options: RgnnOptions, training: dict):
        self.model = model
        self.domain = domain
        self.options = options
        self.training = training  # steps, cpu_s, states, problems, final loss

    @classmethod
    def train(
        cls,
        domain: str | Path,
        problems: list[str | Path],
        *,
        seed: int = 0,
        budget_s: float | None = 60.0,
        options: RgnnOptions = RgnnOptions(),
    ) -> RgnnValuePolicy:
        """Label the problems, then train until ``budget_s`` CPU seconds (labelling included) or
        ``options.max_steps`` steps."""
        _require("rgnn")
        import torch

        torch.optim.Adam(
            [torch.zeros(1, requires_grad=True)]
        )  # its first use imports torch's compiler: not training
        began = time.process_time()
        labels = label_problems(domain, problems, options.max_states, seed)
        torch.manual_seed(seed)  # the package builds its layers with torch's default generator
        model = _rgnn_model(labels.domain, options)
        pool = [
            (state, labelled.problem.get_goal_condition(), distance)
            for labelled in labels.problems
            for state, distance in zip(labelled.states, labelled.distances, strict=True)
        ]
        rng = np.random.default_rng(seed)
        optimizer = torch.optim.Adam(model.parameters(), lr=options.learning_rate)
        steps, loss_value = 0, float("nan")
        model.train()
        with _no_beta_warning():
            while steps < options.max_steps and (budget_s is None or time.process_time() - began < budget_s):
                batch = [pool[i] for i in rng.integers(len(pool), size=options.batch_size)]
                targets = torch.tensor([distance for _, _, distance in batch], dtype=torch.float)
                values = model([(state, goal) for state, goal, _ in batch]).readout("value")
                loss = (values - targets).abs().mean()
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                steps += 1
                loss_value = float(loss.detach())
        model.eval()
        training = {
            "steps": steps,
            "cpu_s": round(time.process_time() - began, 2),
            "states": labels.states,
            "problems": len(labels.problems),
            "sampled": labels.sampled,
            "final_loss": round(loss_value, 4),
        }
        return cls(model, labels.domain, options, training)

    def save(self, folder: str | Path) -> Path:
        """Write the weights, the options and the training report to ``folder``."""
        import torch

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        torch.save(self.model.state_dict(), folder / "rgnn.pt")
        record = {"options": asdict(self.options), "training": self.training}
        (folder / "rgnn.json").write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
        return folder

    @classmethod
    def load(cls, folder: str | Path, domain: str | Path) -> RgnnValuePolicy:
        """The policy :meth:`save` wrote, on ``domain`` (the domain file it was trained on)."""
        _require("rgnn")
        import pymimir as mm
        import torch

        folder = Path(folder)
        record = json.loads((folder / "rgnn.json").read_text(encoding="utf-8"))
        options = RgnnOptions(**record["options"])
        mimir_domain = mm.Domain(str(domain))
        model = _rgnn_model(mimir_domain, options)
        model.load_state_dict(torch.load(folder / "rgnn.pt", weights_only=True))
        model.eval()
        return cls(model, mimir_domain, options, record["training"])

    def values(self, states: list, goal) -> np.ndarray:
        """The predicted steps to the goal of pymimir states of one problem."""
        import torch

        with torch.no_grad(), _no_beta_warning():
            return self.model([(state, goal) for state in states]).readout("value").numpy()

    def rollout(self, problem_path: str | Path, *, seconds: float | None = None) -> Outcome:
        """The greedy policy from the problem's initial state: the successor of least value (a goal
        state's is 0), as hybrid's general policy chooses; stopped ("limit") once a step ends past
        ``seconds`` of CPU."""
        import pymimir as mm

        began = time.process_time()
        problem = mm.Problem(self.domain, str(problem_path))
        goal = problem.get_goal_condition()
        state = problem.get_initial_state()
        cap = step_cap(len(problem.get_objects()))
        seen = {state}
        plan: list[str] = []
        stopped = None
        while not goal.holds(state):
            if len(plan) >= cap:
                stopped = "step cap"
                break
            if seconds is not None and time.process_time() - began > seconds:
                stopped = "limit"
                break
            actions = state.generate_applicable_actions()
            if not actions:
                stopped = "dead end"
                break
            successors = [action.apply(state) for action in actions]
            reached = np.array([goal.holds(successor) for successor in successors])
            # as hybrid's general policy chooses (unit costs): a goal successor's value is 0, and it
            # is taken whenever one exists, however low the network values the others
            values = self.values(successors, goal)
            best = greedy_choice(np.ones(len(successors)), reached, values, 1.0)
            plan.append(_action_name(actions[best]))
            state = successors[best]
            if state in seen:
                stopped = "cycle"
                break
            seen.add(state)
        solved = stopped is None
        return Outcome(
            str(problem_path), solved, plan if solved else None, stopped, time.process_time() - began
        )


def _rgnn_model(mimir_domain, options: RgnnOptions):
    """pymimir-rgnn's network for the domain: state and goal atoms as relations, predicate-wise MLP
    messages, smooth-maximum aggregation, a value summed over the objects (its layers drawn from
    torch's default generator)."""
    import pymimir_rgnn as rgnn

    hparams = rgnn.HyperparameterConfig(
        domain=mimir_domain, embedding_size=options.embedding_size, num_layers=options.layers
    )
    inputs = (rgnn.StateEncoder(), rgnn.GoalEncoder())
    modules = rgnn.ModuleConfig(
        aggregation_function=rgnn.SmoothMaximumAggregation(),
        message_function=rgnn.PredicateMLPMessages(hparams, inputs),
        update_function=rgnn.MLPUpdates(hparams),
    )
    return rgnn.RelationalGraphNeuralNetwork(
        hparams, modules, inputs, [("value", rgnn.ObjectsScalarDecoder(hparams))]
    )


@contextlib.contextmanager
def _no_beta_warning() -> Iterator[None]:
    """Hide torch's warning that index_reduce (the package's smooth maximum) is in beta."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="index_reduce", category=UserWarning)
        yield


# --- WL features (wlplan) with a linear model, as a GBFS heuristic ------------------------------


@dataclass(frozen=True)
class WlOptions:
    """The WL features and the linear model's settings."""

    iterations: int = 4
    """WL colour refinement rounds"""
    ridge: float = 1e-2
    """the L2 penalty of the least-squares fit"""
    max_states: int = 20_000
    """a training problem with more reachable states is left out"""
    max_matrix_bytes: int = 2 * 1024**3
    """the dense feature matrix's size at most: beyond it a seeded sample of the states is fitted"""


def _subset(wl_domain, datasets: list, chosen: np.ndarray):
    """The dataset of the states at ``chosen`` (indices over all problems' states, in order)."""
    from wlplan.data import DomainDataset, ProblemDataset

    picked, offset = [], 0
    wanted = set(chosen.tolist())
    for data in datasets:
        states = [s for i, s in enumerate(data.states) if offset + i in wanted]
        offset += len(data.states)
        if states:
            picked.append(ProblemDataset(problem=data.problem, states=states))
    return DomainDataset(domain=wl_domain, data=picked)


class WlLinearHeuristic:
    """wlplan's WL features (ILG graphs) and ridge-regression weights: h(s) = w . phi(s) + b."""

    def __init__(self, features, wl_domain, mimir_domain, domain_path: Path, weights, bias, training: dict):
        self.features = features
        self.wl_domain = wl_domain
        self.mimir_domain = mimir_domain
        self.domain_path = domain_path
        self.weights = weights
        self.bias = bias
        self.training = training
        self._predicates = {predicate.name: predicate for predicate in wl_domain.predicates}

    @classmethod
    def train(
        cls,
        domain: str | Path,
        problems: list[str | Path],
        *,
        seed: int = 0,
        budget_s: float | None = 60.0,
        options: WlOptions = WlOptions(),
    ) -> WlLinearHeuristic:
        """Label the problems, collect and embed WL features, fit the weights. The fit is closed
        form, so ``budget_s`` only caps it (it reports the CPU time it used); ``seed`` seeds the
        sampled labels of a problem too large to enumerate, as hybrid's trainer does."""
        _require("wl")
        from wlplan.data import DomainDataset, ProblemDataset
        from wlplan.feature_generator import init_feature_generator
        from wlplan.planning import parse_domain, parse_problem

        began = time.process_time()
        labels = label_problems(domain, problems, options.max_states, seed)
        wl_domain = parse_domain(str(domain))
        features = init_feature_generator("wl", wl_domain, "ilg", options.iterations, "none", False)
        predicates = {predicate.name: predicate for predicate in wl_domain.predicates}
        datasets, targets = [], []
        for labelled in labels.problems:
            wl_problem = parse_problem(str(domain), str(labelled.path))
            states = [_wl_state(state, predicates) for state in labelled.states]
            datasets.append(ProblemDataset(problem=wl_problem, states=states))
            targets.extend(labelled.distances)
        dataset = DomainDataset(domain=wl_domain, data=datasets)
        features.collect(dataset)
        # the dense feature matrix of every state may not fit in memory (blocksworld's 24,210 states
        # of 3-6 blocks: about 90,000 colours, 17 GB): a seeded sample of the states is fitted then
        fit_states = min(len(targets), max(1, options.max_matrix_bytes // (8 * features.get_n_features())))
        y = np.asarray(targets, dtype=float)
        if fit_states < len(targets):
            chosen = np.sort(np.random.default_rng(seed).choice(len(targets), fit_states, replace=False))
            dataset, y = _subset(wl_domain, datasets, chosen), y[chosen]
        matrix = np.asarray(features.embed(dataset), dtype=float)
        mean_x, mean_y = matrix.mean(axis=0), y.mean()
        weights = _ridge(matrix - mean_x, y - mean_y, options.ridge)
        bias = float(mean_y - mean_x @ weights)
        error = float(np.abs(matrix @ weights + bias - y).mean())
        cpu_s = time.process_time() - began
        training = {
            "cpu_s": round(cpu_s, 2),
            "states": labels.states,
            "problems": len(labels.problems),
            "sampled": labels.sampled,
            "features": int(matrix.shape[1]),
            "fitted_states": int(matrix.shape[0]),
            "training_mae": round(error, 4),
            "within_budget": budget_s is None or cpu_s <= budget_s,
        }
        return cls(features, wl_domain, labels.domain, Path(domain), weights, bias, training)

    def save(self, folder: str | Path) -> Path:
        """Write the feature generator (wlplan's file), the weights and the training report."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        self.features.save(str(folder / "wl-features.json"))
        record = {"weights": self.weights.tolist(), "bias": self.bias, "training": self.training}
        (folder / "wl.json").write_text(json.dumps(record) + "\n", encoding="utf-8")
        return folder

    @classmethod
    def load(cls, folder: str | Path, domain: str | Path) -> WlLinearHeuristic:
        """The heuristic :meth:`save` wrote, on ``domain`` (the domain file it was trained on)."""
        _require("wl")
        import pymimir as mm
        from wlplan.feature_generator import load_feature_generator
        from wlplan.planning import parse_domain

        folder = Path(folder)
        record = json.loads((folder / "wl.json").read_text(encoding="utf-8"))
        features = load_feature_generator(str(folder / "wl-features.json"))
        return cls(
            features,
            parse_domain(str(domain)),
            mm.Domain(str(domain)),
            Path(domain),
            np.asarray(record["weights"], dtype=float),
            float(record["bias"]),
            record["training"],
        )

    def values(self, states: list) -> np.ndarray:
        """h of pymimir states of the problem last set (see :meth:`gbfs`)."""
        rows = np.asarray([self.features.embed(_wl_state(s, self._predicates)) for s in states], dtype=float)
        return rows @ self.weights + self.bias

    def gbfs(self, problem_path: str | Path, *, seconds: float = 60.0, nodes: int | None = None) -> Outcome:
        """Eager greedy best-first search on h: the queued state of least h is expanded next (ties:
        the one queued first), duplicates dropped; stops at ``seconds`` of CPU or ``nodes`` expansions."""
        import pymimir as mm
        from wlplan.planning import parse_problem

        began = time.process_time()
        self.features.set_problem(parse_problem(str(self.domain_path), str(problem_path)))
        problem = mm.Problem(self.mimir_domain, str(problem_path))
        goal = problem.get_goal_condition()
        initial = problem.get_initial_state()
        parents: dict = {initial: None}
        order = itertools.count()
        heap = [(float(self.values([initial])[0]), next(order), initial)]
        expanded = 0

        def finish(solved: bool, plan: list[str] | None, stopped: str | None) -> Outcome:
            return Outcome(str(problem_path), solved, plan, stopped, time.process_time() - began, expanded)

        if goal.holds(initial):
            return finish(True, [], None)
        while heap:
            if time.process_time() - began > seconds or (nodes is not None and expanded >= nodes):
                return finish(False, None, "limit")
            _, _, state = heapq.heappop(heap)
            expanded += 1
            children = []
            for action in state.generate_applicable_actions():
                child = action.apply(state)
                if child in parents:
                    continue
                parents[child] = (state, action)
                if goal.holds(child):
                    return finish(True, _path(parents, child), None)
                children.append(child)
            if children:
                for child, value in zip(children, self.values(children), strict=True):
                    heapq.heappush(heap, (float(value), next(order), child))
        return finish(False, None, "exhausted")


def _ridge(x: np.ndarray, y: np.ndarray, penalty: float) -> np.ndarray:
    """argmin_w |x w - y|^2 + penalty |w|^2, through the smaller of the two Gram matrices (the
    features often outnumber the states)."""
    rows, columns = x.shape
    if rows < columns:
        return x.T @ np.linalg.solve(x @ x.T + penalty * np.eye(rows), y)
    return np.linalg.solve(x.T @ x + penalty * np.eye(columns), x.T @ y)


def _wl_state(state, predicates: dict):
    """A pymimir state as a wlplan state: its atoms of the domain's predicates (pymimir adds type
    atoms, which wlplan's domain does not have)."""
    from wlplan.planning import Atom, State

    atoms = [
        Atom(predicates[atom.get_predicate().get_name()], [o.get_name() for o in atom.get_terms()])
        for atom in state.get_atoms()
        if atom.get_predicate().get_name() in predicates
    ]
    return State(atoms)


def _path(parents: dict, state) -> list[str]:
    plan = []
    while parents[state] is not None:
        state, action = parents[state]
        plan.append(_action_name(action))
    return plan[::-1]
