"""What the view's page shows, computed by the library and returned as JSON-ready dicts.

The page asks about one *context*: a task (a domain and a problem, or a run's own task) and a
*source* of decisions: ``run:ID`` (a run folder's greedy agent, :func:`hybrid.learn.dqn.load_run`),
``policy:FILE`` (a Stable-Baselines3 model or a TorchScript module beside the runs, through
hybrid.validate's adapters, offered on the tasks it fits), ``plan:FILE`` (a plan file of the domain's ``plans/``, :class:`hybrid.validate.PlanPolicy`) or
``optimal`` (the first of the planner's optimal next steps). The answers:

* :meth:`Catalog.step`: one state reached from a start state by a path of operators, as bits and
  as the paper's tensor, the source's choice there (for a run: its factored action and the Q
  values of every action group), the optimal next steps (cost-to-go from
  :class:`hybrid.validate.Distances`), V* (:func:`hybrid.planning.exact.optimal_values` with the
  episode's history) beside max Q (:func:`hybrid.learn.episodes.state_values`);
* :meth:`Catalog.episode`: the source's whole rollout from a start state and the comparator's
  verdict on it (:func:`hybrid.compare.compare`);
* :meth:`Catalog.check`: the policy check (:func:`hybrid.validate.check_policy`) as the state
  graph, each start state coloured by its outcome (optimal, longer, fails), laid out by its
  distance to the goal; on a task over ``graph_limit`` states, or too large to enumerate, the
  outcomes counted by distance and the failing start states listed instead;
* :meth:`Catalog.curve`: a run's learning curve (``metrics.jsonl``);
* :meth:`Catalog.report`: a study report folder's tables (``report.md``) and figures.

Everything is computed once per task, run or check and kept (a lock per key, so that two
requests for one heavy answer wait for one computation). States travel as decimal strings: a
task may have more than 53 atoms.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from hybrid.errors import HybridError, InputFileError, Location, SearchLimitError, UsageError
from hybrid.model.encode import ActionGroups, TensorView, state_to_vector
from hybrid.model.task import Task

SOURCE_KINDS = ("run", "policy", "plan", "optimal")
POLICY_SUFFIXES = (".zip", ".pt", ".pth", ".ts")  # files looked into for a policy (SB3, TorchScript)
SAMPLE = 1_000  # start states checked beyond max_states (hybrid check's default)
GRAPH_LIMIT = 1_500  # states drawn as a graph; larger tasks get the counts by distance
MAX_STATES = 20_000  # states enumerated for exact distances and values (as the policy check's)
MAX_STEPS = 500  # an episode's cap (the environment's)
LISTED_FAILURES = 50  # failing start states listed on a large task


# -- what the view is pointed at ---------------------------------------------------------------
def find_runs(roots: Iterable[Path]) -> dict[str, Path]:
    """Run folders (``config.json`` beside ``checkpoint.pt``, or a general policy's ``weights.pt``)
    at or one level under each root, by id (the folder's path relative to the root's parent)."""
    found: dict[str, Path] = {}
    for root in roots:
        if not root.is_dir():
            continue
        candidates = [root, *sorted(p for p in root.iterdir() if p.is_dir())]
        for folder in candidates:
            if (folder / "config.json").is_file() and any(
                (folder / name).is_file() for name in ("checkpoint.pt", "weights.pt")
            ):  # the factored DQN's run, or a general policy's (hybrid train --policy relational)
                found.setdefault(_relative_name(folder, root), folder.resolve())
    return found


def find_policies(roots: Iterable[Path]) -> dict[str, Path]:
    """Policy files (a Stable-Baselines3 model's ``.zip``, a TorchScript module; by content,
    :func:`hybrid.validate.policy_file_kind`) at or one level under each root, by id (the file's
    path relative to the root's parent); a run folder's own files are its run's, not listed."""
    from hybrid.validate import policy_file_kind

    found: dict[str, Path] = {}
    for root in roots:
        if not root.is_dir():
            continue
        for folder in [root, *sorted(p for p in root.iterdir() if p.is_dir())]:
            if (folder / "config.json").is_file():
                continue  # a run folder
            for path in sorted(folder.iterdir()):
                if path.suffix in POLICY_SUFFIXES and policy_file_kind(path) is not None:
                    found.setdefault(str(path.relative_to(root.parent)), path.resolve())
    return found


def find_reports(roots: Iterable[Path]) -> dict[str, Path]:
    """Study report folders (a ``report.md``) at or one level under each root, by id."""
    found: dict[str, Path] = {}
    for root in roots:
        if not root.is_dir():
            continue
        for folder in [root, *sorted(p for p in root.iterdir() if p.is_dir())]:
            if (folder / "report.md").is_file() and folder.resolve() not in found.values():
                found.setdefault(_relative_name(folder, root), folder.resolve())
    return found


def _relative_name(folder: Path, root: Path) -> str:
    return str(folder.relative_to(root.parent)) if folder != root else root.name


def parse_state(text: str | None, task: Task) -> int:
    """A state as the page sends it (a decimal string); the initial state when absent."""
    if text in (None, ""):
        return task.initial_state
    try:
        state = int(text)
    except ValueError:
        raise UsageError(f"state {text!r} is not a decimal number", hint="states are bitmasks") from None
    if state < 0 or state >= 1 << len(task.atoms):
        raise UsageError(f"state {text} is not a state of {task.name} ({len(task.atoms)} atoms)")
    return state


def parse_path(text: str | None, task: Task) -> list[int]:
    """Operator indices as the page sends them ("3,5,-1"; -1: a step that named no operator)."""
    if not text:
        return []
    try:
        path = [int(part) for part in text.split(",")]
    except ValueError:
        raise UsageError(f"path {text!r} is not a comma-separated list of operator indices") from None
    bad = [op for op in path if not -1 <= op < len(task.operators)]
    if bad:
        raise UsageError(f"path names operator {bad[0]}, but {task.name} has {len(task.operators)}")
    return path


# -- one task ----------------------------------------------------------------------------------
class TaskView:
    """A task and what every source shares there: its encodings, state graph, distances, values."""

    def __init__(
        self, task: Task, max_states: int = MAX_STATES, graph_limit: int = GRAPH_LIMIT, sample: int = SAMPLE
    ):
        from hybrid.planning.exact import explore
        from hybrid.validate import Distances

        self.task = task
        self.groups = ActionGroups.of(task)
        try:
            self.tensor: TensorView | None = TensorView.of(task)
            self.tensor_reason = None
        except ValueError as error:
            self.tensor, self.tensor_reason = None, str(error)
        try:
            self.space = explore(task, max_states=max_states)
        except SearchLimitError:
            self.space = None
        self.max_states = max_states
        self.graph_limit = graph_limit
        self.sample = sample
        self.distances = Distances(task, self.space)  # exact, or A*'s (each state's once) beyond
        self._values: dict[tuple[str, float], Any] = {}
        self._lock = threading.Lock()

    @cached_property
    def starts(self):
        """The policy check's start states (every reachable one, or hybrid check's seeded sample)."""
        from hybrid.validate import start_states

        return start_states(self.task, max_states=self.max_states, sample=self.sample)

    def values(self, reward: str, gamma: float):
        """Exact optimal returns under this reward (None where the task is too large)."""
        from hybrid.planning.exact import optimal_values

        if self.space is None:
            return None
        with self._lock:
            key = (reward, gamma)
            if key not in self._values:
                self._values[key] = optimal_values(self.space, reward=reward, gamma=gamma)
            return self._values[key]

    def optimal_operators(self, state: int) -> list[int]:
        """The optimal next steps in ``state`` (hybrid.validate's one definition)."""
        return self.distances.optimal_operators(state)

    def summary(self) -> dict:
        task = self.task
        tensor = None
        if self.tensor is not None:
            tensor = {
                "predicates": list(self.tensor.predicates),
                "axes": [[list(a), list(b)] for a, b in self.tensor.axes],
                "shape": list(self.tensor.shape),
            }
        return {
            "name": task.name,
            "atoms": list(task.atom_names),
            "operators": [op.name for op in task.operators],
            "groups": {
                "names": list(self.groups.names),
                "vocabulary": [list(v) for v in self.groups.vocabulary],
            },
            "tensor": tensor,
            "tensor_reason": self.tensor_reason,
            "initial_state": str(task.initial_state),
            "goal": [{"holds": task.describe(pos), "not": task.describe(neg)} for pos, neg in task.goal],
            "states": len(self.space.states) if self.space is not None else None,
            "graph": self.space is not None and len(self.space.states) <= self.graph_limit,
            "optimal_length": self.distances.length(task.initial_state),
            "unit_costs": task.unit_costs,
        }


# -- the sources of decisions --------------------------------------------------------------------
@dataclass
class Choice:
    """What a source does in one state."""

    operator: int | None  # the ground operator chosen (None: the action names none)
    action: str | None  # the action in words (a factored action as its groups name it)
    vector: list[int] | None = None  # the factored action, for a run
    q_groups: list[dict] | None = None  # a run's Q values of every group
    max_q: dict | None = None  # a run's value estimates: global and local max Q
    operator_scores: dict | None = None  # a general policy's score of each applicable operator
    estimate: float | None = None  # a general policy's estimate of the cost to the goal


class RunView:
    """A finished run folder: its task, config, agent and environment (one request at a time)."""

    def __init__(self, folder: Path):
        import torch

        from hybrid.learn.dqn import load_run

        torch.set_num_threads(1)
        self.folder = folder
        self.task, self.config, self.agent, self.env = load_run(folder)
        self.lock = threading.Lock()

    def choose(self, state: int) -> Choice:
        from hybrid.learn.dqn import state_values

        agent = self.agent
        with self.lock:
            observation, info = self.env.reset(options={"state": state})
            encoded = agent.encoder(observation)
            q = agent.q_one(encoded)
            action = agent.act(encoded, info["operator_mask"], None, 0.0)
            values = state_values(agent, self.env, [state])
        bars = agent.chooser.group_bars(q, action)
        return Choice(
            operator=agent.groups.decode(action),
            action=agent.groups.describe(action),
            vector=[int(v) for v in action],
            q_groups=bars,
            max_q={"global": values["global"][0], "local": values["local"][0]},
        )


class GeneralView:
    """A general policy's run folder (issue 25's relational network): one policy for every problem
    of its domain, choosing the applicable operator of least cost + V(successor) (or largest Q)."""

    def __init__(self, folder: Path):
        from hybrid.general import GeneralPolicy

        self.folder = folder
        self.policy = GeneralPolicy.load(folder)
        self.lock = threading.Lock()

    def chooser(self, task: Task) -> Callable[[int], Choice]:
        """The policy's choice function on ``task`` (refused when the task is of another domain)."""
        from hybrid.model.task import set_bits
        from hybrid.sim import simulator_of

        policy = self.policy
        with self.lock:
            policy.graphs(task, f"the general policy in {self.folder.name}")
        sim = simulator_of(task)
        groups = ActionGroups.of(task)

        def choose(state: int) -> Choice:
            ops = set_bits(sim.applicable_mask(state))
            with self.lock:
                estimate = float(policy.values(task, [state])[0])
                if not ops:
                    return Choice(None, None, estimate=estimate)
                if policy.choice == "q":
                    scores, what = (
                        policy.q_values(task, state, ops),
                        "Q (estimated cost to the goal after it)",
                    )
                else:
                    successors = [sim.successor(state, op) for op in ops]
                    at_goal = np.array([task.goal_reached(s) for s in successors])
                    scores = task.operator_costs[ops] + np.where(
                        at_goal, 0.0, policy.values(task, successors)
                    )
                    what = "cost + V(successor)"
            best = int(np.argmin(scores))
            op = ops[best]
            return Choice(
                op,
                task.operators[op].name,
                [int(v) for v in groups.encode(op)],
                operator_scores={
                    "score": what,
                    "labels": [task.operators[o].name for o in ops],
                    "values": [round(float(v), 5) for v in scores],
                    "chosen": best,
                },
                estimate=round(estimate, 5),
            )

        return choose


class PolicyFileView:
    """A policy file (hybrid.validate's adapters: an SB3 model, a TorchScript module) on one task:
    its greedy choice in a state and its score of each applicable operator."""

    def __init__(self, path: Path, task: Task):
        from hybrid.validate import load_policy, policy_environment

        self.task = task
        self.policy = load_policy(path, task)  # refused (InputFileError) where it does not fit the task
        self.env = policy_environment(task, self.policy.space, MAX_STEPS)
        self.groups = self.env.unwrapped.groups
        self.lock = threading.Lock()

    def choose(self, state: int) -> Choice:
        from hybrid.model.task import set_bits
        from hybrid.sim import simulator_of
        from hybrid.validate import decide

        task = self.task
        with self.lock:  # one environment, one state at a time
            action, operator, scores = decide(self.policy, self.env, state)
        if action is None:
            return Choice(None, None)
        choice = _operator_choice_of(task, self.groups, operator)
        ops = set_bits(simulator_of(task).applicable_mask(state))
        if scores is None or not ops:
            return choice
        # a factored policy scores each group: the operator's joint probability is their product
        values = [
            float(np.prod(scores[op])) if isinstance(scores[op], tuple) else float(scores[op]) for op in ops
        ]
        choice.operator_scores = {
            "score": self.policy.score,
            "title": f"{self.policy.name}: its {self.policy.score} of each applicable operator",
            "rule": "the greedy choice",
            "labels": [task.operators[o].name for o in ops],
            "values": [round(v, 5) for v in values],
            "chosen": ops.index(operator) if operator in ops else None,
        }
        return choice


# -- the catalog: every question the page asks ---------------------------------------------------
@dataclass
class Catalog:
    """The domains, runs and reports the view offers, and the answers about them, kept once computed."""

    run_roots: tuple[Path, ...] = ()
    report_roots: tuple[Path, ...] = ()
    max_states: int = MAX_STATES  # states enumerated for exact distances, values and the full check
    graph_limit: int = GRAPH_LIMIT  # states drawn as the check's graph
    sample: int = SAMPLE  # start states of the check beyond max_states (a seeded sample)
    _cache: dict = field(default_factory=dict, repr=False)
    _locks: dict = field(default_factory=dict, repr=False)
    _guard: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def _kept(self, key: tuple, make: Callable[[], Any]) -> Any:
        with self._guard:
            if key in self._cache:
                return self._cache[key]
            lock = self._locks.setdefault(key, threading.Lock())
        with lock:
            if key not in self._cache:
                self._cache[key] = make()
            return self._cache[key]

    @property
    def runs(self) -> dict[str, Path]:
        """The run folders now (looked for at each ask: a run trained while the page is open shows)."""
        return find_runs(self.run_roots)

    @property
    def policies(self) -> dict[str, Path]:
        """The policy files under the run folders' roots now (SB3 models, TorchScript modules)."""
        return find_policies(self.run_roots)

    @property
    def reports(self) -> dict[str, Path]:
        return find_reports(self.report_roots)

    # -- listings ---------------------------------------------------------------------------
    def listing(self) -> dict:
        """The domains and their problems, the runs (with their tasks) and the reports."""
        from hybrid.domains import available_domains

        domains = [
            {"name": name, "problems": list(entry.problems())} for name, entry in available_domains().items()
        ]
        runs = []
        for run_id, folder in self.runs.items():
            runs.append({"id": run_id, **_run_summary(folder)})
        return {
            "domains": domains,
            "runs": runs,
            "policies": list(self.policies),
            "reports": list(self.reports),
        }

    def sources(self, domain: str, problem: str) -> dict:
        """The sources offered on a task: its runs, the plan files that read on it, the optimum."""
        from hybrid.domains import resolve
        from hybrid.plans import read_plan

        domain_file, problem_file = resolve(domain, problem)
        task = self.load(domain, problem)
        plans = []
        folder = domain_file.parent / "plans"
        for path in sorted(folder.glob("*.plan")) if folder.is_dir() else []:
            try:
                read_plan(path, task)
            except HybridError:
                continue  # a plan of another problem of this domain
            plans.append(path.name)
        domain_text = domain_file.read_text(encoding="utf-8").strip()
        runs = [
            run_id
            for run_id, run_folder in self.runs.items()
            if _run_summary(run_folder).get("problem_file") == str(problem_file.resolve())
            or (
                _is_general(run_folder)
                and (run_folder / "domain.pddl").read_text(encoding="utf-8").strip() == domain_text
            )
        ]
        policies = [name for name in self.policies if self._policy_on(name, domain, problem) is not None]
        return {
            "sources": [
                *(
                    {
                        "id": f"run:{r}",
                        "label": f"{'general policy' if _is_general(self.runs[r]) else 'run'} {r}",
                    }
                    for r in runs
                ),
                *({"id": f"policy:{p}", "label": f"policy file {p}"} for p in policies),
                *({"id": f"plan:{p}", "label": f"plan {p}"} for p in plans),
                {"id": "optimal", "label": "the planner's optimal steps"},
            ]
        }

    # -- a task and a source ----------------------------------------------------------------
    def load(self, domain: str, problem: str) -> Task:
        """The task a domain and problem name (grounded once, from the model cache after that)."""
        from hybrid.domains import resolve
        from hybrid.model import load_task

        files = resolve(domain, problem)
        return self._kept(("loaded", *map(str, files)), lambda: load_task(*files))

    def task_view(self, domain: str, problem: str) -> TaskView:
        from hybrid.domains import resolve

        files = resolve(domain, problem)
        return self._kept(
            ("task", *map(str, files)),
            lambda: TaskView(self.load(domain, problem), self.max_states, self.graph_limit, self.sample),
        )

    def _policy_on(self, name: str, domain: str, problem: str) -> PolicyFileView | None:
        """A policy file on a task, loaded once; None where it does not fit the task (another task's
        atoms or operators) or cannot be loaded."""

        def make() -> PolicyFileView | None:
            try:
                return PolicyFileView(self.policies[name], self.load(domain, problem))
            except (InputFileError, UsageError):
                return None

        return self._kept(("policy-on", name, domain, problem), make)

    def run_view(self, run_id: str) -> RunView:
        if run_id not in self.runs:
            raise UsageError(f"no run {run_id!r} here", hint=f"runs found: {', '.join(self.runs) or 'none'}")
        return self._kept(("run", run_id), lambda: RunView(self.runs[run_id]))

    def context(
        self, domain: str, problem: str, source: str
    ) -> tuple[TaskView, Callable[[int], Choice], RunView | None]:
        """The task view and the source's choice function; a run brings its own task (its goal)."""
        kind, _, name = (source or "optimal").partition(":")
        if kind not in SOURCE_KINDS:
            raise UsageError(f"unknown source {source!r}", hint="run:ID, policy:FILE, plan:FILE or optimal")
        if kind == "run" and _is_general(self.runs.get(name)):
            general = self._kept(("general", name), lambda: GeneralView(self.runs[name]))
            view = self.task_view(domain, problem)
            return (
                view,
                self._kept(("general-on", name, domain, problem), lambda: general.chooser(view.task)),
                None,
            )
        if kind == "run":
            run = self.run_view(name)
            view = self._kept(
                ("run-task", name), lambda: TaskView(run.task, self.max_states, self.graph_limit)
            )
            return view, run.choose, run
        view = self.task_view(domain, problem)
        if kind == "policy":
            if name not in self.policies:
                raise UsageError(
                    f"no policy file {name!r} here",
                    hint=f"policy files found: {', '.join(self.policies) or 'none'}",
                )
            policy = self._policy_on(name, domain, problem)
            if policy is None:
                raise UsageError(f"the policy in {name} does not fit {domain}/{problem}")
            return view, policy.choose, None
        if kind == "plan":
            policy = self._kept(
                ("plan", domain, problem, name), lambda: _plan_policy(view, domain, problem, name)
            )

            def follow(state: int) -> Choice:
                op = policy.choice.get(state)
                return _operator_choice(view, None if op is None or op < 0 else op, op is None)

            return view, follow, None

        def optimal(state: int) -> Choice:
            best = view.optimal_operators(state)
            return _operator_choice(view, best[0] if best else None, not best)

        return view, optimal, None

    def task_summary(self, domain: str, problem: str, source: str) -> dict:
        view, _, run = self.context(domain, problem, source)
        out = view.summary()
        if run is not None:  # the agent's own groups may be the grounded ones
            groups = run.agent.groups
            out["groups"] = {"names": list(groups.names), "vocabulary": [list(v) for v in groups.vocabulary]}
        return out

    def step(self, domain: str, problem: str, source: str, start: str | None, path: str | None) -> dict:
        """The state that ``path`` reaches from ``start``, and what the source and the optimum do there."""
        from hybrid.learn.config import TrainConfig
        from hybrid.sim import simulator_of

        view, choose, run = self.context(domain, problem, source)
        task = view.task
        sim = simulator_of(task)
        state = first = parse_state(start, task)
        applied = []
        for op in parse_path(path, task):
            if op >= 0 and task.operators[op].applicable(state):
                state = sim.successor(state, op)
                applied.append(op)
        goal = task.goal_reached(state)
        config = run.config if run is not None else TrainConfig()
        values = view.values(config.env_reward, config.gamma)
        v_star = None
        if values is not None:
            v_star = round(values.along(replace(task, initial_state=first), applied)[-1], 5)
        optimal = [] if goal else view.optimal_operators(state)
        choice = Choice(None, None) if goal else choose(state)
        applicable = choice.operator is not None and bool(task.operators[choice.operator].applicable(state))
        if goal:
            judged = "goal"
        elif choice.action is None:
            judged = "no action"
        elif choice.operator is None:
            judged = "names no ground operator"
        elif not applicable:
            judged = "inapplicable"
        else:
            judged = "optimal" if choice.operator in optimal else "not optimal"
        bits = state_to_vector(state, len(task.atoms))
        out = {
            "state": str(state),
            "steps": len(parse_path(path, task)),
            "goal": goal,
            "true_atoms": task.describe(state),
            "bits": [int(b) for b in bits],
            "tensor": view.tensor.tensor(state).tolist() if view.tensor is not None else None,
            "chosen": {
                "action": choice.action,
                "operator": task.operators[choice.operator].name if choice.operator is not None else None,
                "index": -1 if choice.operator is None else choice.operator,
                "vector": choice.vector,
                "applicable": applicable,
                "judged": judged,
            },
            "optimal_next": [task.operators[op].name for op in optimal],
            "cost_to_go": view.distances.cost(state),
            "steps_to_go": view.distances.length(state),
            "v_star": v_star,
            "reward": config.env_reward,
            "gamma": config.gamma,
            "q_groups": choice.q_groups,
            "max_q": choice.max_q,
            "operator_scores": choice.operator_scores,
            "estimate": choice.estimate,
        }
        return out

    def episode(self, domain: str, problem: str, source: str, start: str | None) -> dict:
        """The source's rollout from ``start`` (until the goal, no action, a repeated state or the
        cap) and the comparator's verdict on it against the planner's optimal plan from there."""
        from hybrid.compare import compare, render
        from hybrid.plans import PlanStep
        from hybrid.sim import simulator_of

        view, choose, _ = self.context(domain, problem, source)
        task = view.task
        sim = simulator_of(task)
        first = state = parse_state(start, task)
        steps, path, seen, ending = [], [], {state}, "cap"
        while len(steps) < MAX_STEPS:
            if task.goal_reached(state):
                ending = "goal"
                break
            choice = choose(state)
            if choice.action is None:
                ending = "no action"
                break
            op = choice.operator
            schema, *args = choice.action.strip("()").split()
            steps.append(PlanStep(None, schema, tuple(args), op))
            path.append(-1 if op is None else op)
            if op is None or not task.operators[op].applicable(state):
                ending = "stuck"  # a greedy source repeats its choice in the same state
                break
            state = sim.successor(state, op)
            if state in seen:
                ending = "cycle"
                break
            seen.add(state)
        if ending == "cap" and task.goal_reached(state):
            ending = "goal"
        verdict = compare(replace(task, initial_state=first), steps)
        return {
            "start": str(first),
            "actions": [f"({s.schema}{''.join(' ' + a for a in s.args)})" for s in steps],
            "path": path,
            "ending": ending,
            "verdict": verdict.to_dict(),
            "verdict_text": render(verdict),
        }

    def check(self, domain: str, problem: str, source: str) -> dict:
        """The policy check of the source from every start state, as a coloured state graph."""
        view, choose, run = self.context(domain, problem, source)
        return self._kept(("check", domain, problem, source), lambda: _check(view, choose, run, source))

    def curve(self, run_id: str) -> dict:
        """A run's learning curve: its training and test episodes, and the reference."""
        from hybrid.learn.runs import read_metrics

        if run_id not in self.runs:
            raise UsageError(f"no run {run_id!r} here", hint=f"runs found: {', '.join(self.runs) or 'none'}")
        folder = self.runs[run_id]
        records = read_metrics(folder)
        summary = _run_summary(folder)
        train = [[r["iteration"], r["return"], r["length"]] for r in records if r.get("kind") == "train"]
        test = [
            [r["iteration"], r["return"], r["length"], bool(r.get("success")), bool(r.get("optimal"))]
            for r in records
            if r.get("kind") == "test"
        ]
        return {"run": run_id, **summary, "train": train, "test": test}

    def report(self, report_id: str) -> dict:
        """A study report's markdown as HTML, and its figures."""
        from urllib.parse import quote

        from hybrid.view.markdown import to_html

        if report_id not in self.reports:
            raise UsageError(
                f"no report {report_id!r} here", hint=f"reports found: {', '.join(self.reports) or 'none'}"
            )
        folder = self.reports[report_id]
        text = (folder / "report.md").read_text(encoding="utf-8")
        return {
            "id": report_id,
            "html": to_html(text, image_base=f"/report-file?id={quote(report_id)}&name="),
            "figures": sorted(p.name for p in folder.glob("*.png")),
        }

    def report_file(self, report_id: str, name: str) -> Path:
        """A figure of a report folder (only a .png or .svg directly in it)."""
        if report_id not in self.reports:
            raise UsageError(f"no report {report_id!r} here")
        folder = self.reports[report_id]
        path = folder / name
        if "/" in name or "\\" in name or path.suffix not in (".png", ".svg") or not path.is_file():
            raise InputFileError("no such figure in the report", location=Location(name))
        return path


# -- helpers -------------------------------------------------------------------------------------
def _run_summary(folder: Path) -> dict:
    """What config.json, result.json and check.json say of a run, without loading its agent. Its
    task is named as ``hybrid domains`` lists it (DOMAIN/PROBLEM, from the run's files, by
    :func:`hybrid.domains.listed_name`), with the PDDL's own name in ``pddl_name`` where it differs
    (pddlgym's doors problems all name themselves ``doors/doors``)."""
    from hybrid.domains import listed_name

    saved = _read_json(folder / "config.json")
    if not saved:
        return {"task": None, "error": "config.json is unreadable"}
    if saved.get("kind") == "relational":
        return {
            "task": f"general policy ({saved.get('vocabulary', {}).get('domain', 'its domain')})",
            "kind": "relational",
        }
    from hybrid.general.policy import ENSEMBLE_KIND

    if saved.get("kind") == ENSEMBLE_KIND:  # its members are general policies' run folders
        members = saved.get("members") or []
        first = _read_json(folder / str(members[0]) / "config.json") if members else {}
        domain = first.get("vocabulary", {}).get("domain", "its domain")
        return {"task": f"general policy ({domain}, an ensemble of {len(members)})", "kind": "relational"}
    result = _read_json(folder / "result.json")
    check = _read_json(folder / "check.json")  # the policy check hybrid train wrote
    source = saved.get("source", {})
    problem = source.get("problem")
    pddl_name = saved.get("task")
    name = listed_name(source["domain"], problem) if source.get("domain") and problem else pddl_name
    return {
        "task": name,
        "pddl_name": pddl_name if pddl_name != name else None,
        "kind": "dqn",
        "problem_file": str(Path(problem).resolve()) if problem else None,
        "optimal_length": saved.get("optimal_length"),
        "reference_return": saved.get("reference_return"),
        "iterations": result.get("iterations"),
        "stopped": result.get("stopped"),
        "policy_optimal": check.get("optimal"),
        "policy_states": check.get("states"),
    }


def _is_general(folder: Path | None) -> bool:
    """A general policy's run folder (``hybrid train --policy relational``, ``--ensemble K`` too),
    not a factored DQN's."""
    if folder is None:
        return False
    if (folder / "weights.pt").is_file() and not (folder / "checkpoint.pt").is_file():
        return True
    from hybrid.general.policy import ENSEMBLE_KIND

    return _read_json(folder / "config.json").get("kind") == ENSEMBLE_KIND


def _read_json(path: Path) -> dict:
    import json

    try:
        return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
    except (OSError, ValueError):
        return {}


def _plan_policy(view: TaskView, domain: str, problem: str, name: str):
    from hybrid.domains import resolve
    from hybrid.plans import read_plan
    from hybrid.validate import PlanPolicy

    domain_file, _ = resolve(domain, problem)
    path = domain_file.parent / "plans" / name
    if "/" in name or "\\" in name or not name.endswith(".plan") or not path.is_file():
        raise UsageError(f"{name!r} is not a plan file of the domain's plans/ folder")
    steps = read_plan(path, view.task)
    return PlanPolicy(view.task, [s.operator for s in steps], name=f"plan {name}")


def _operator_choice(view: TaskView, operator: int | None, no_action: bool) -> Choice:
    if no_action:
        return Choice(None, None)
    return _operator_choice_of(view.task, view.groups, operator)


def _operator_choice_of(task: Task, groups: ActionGroups, operator: int | None) -> Choice:
    if operator is None:
        return Choice(None, "(a step that names no ground operator)")
    return Choice(operator, task.operators[operator].name, [int(v) for v in groups.encode(operator)])


class _ChoicePolicy:
    """A source's choice function as a :class:`hybrid.validate.Policy` over ground operators."""

    space = "flat"
    score = None

    def __init__(self, choose: Callable[[int], Choice], name: str):
        self.choose = choose
        self.name = name

    def act(self, observation, info, state: int, greedy: bool, rng) -> Any:
        choice = self.choose(state)
        if choice.action is None:
            return None
        return -1 if choice.operator is None else choice.operator

    def scores(self, observation, info, state: int):
        return None


def _check(view: TaskView, choose: Callable[[int], Choice], run: RunView | None, source: str) -> dict:
    from hybrid.validate import OUTCOMES, AgentPolicy, check_policy

    task = view.task
    policy = (
        AgentPolicy(run.agent, name=f"run {source[4:]}") if run is not None else _ChoicePolicy(choose, source)
    )
    max_steps = run.config.max_episode_steps if run is not None else MAX_STEPS
    if run is not None:
        with run.lock:  # the agent's one-observation buffer is not shared
            result = check_policy(task, policy, starts=view.starts, max_steps=max_steps)
    else:
        result = check_policy(task, policy, starts=view.starts, max_steps=max_steps)
    outcome = {state: per.outcome for state, per in zip(view.starts.states, result.per_state, strict=True)}
    space = view.space
    figures = {
        "policy": result.policy,
        "states": result.states,
        "sampled": result.sampled,
        "dead_ends": result.dead_ends,
        "reaches_goal": result.reaches_goal,
        "optimal": result.cost_optimal,
        "mean_excess": result.mean_excess_cost,
        "counts": {k: sum(1 for o in outcome.values() if o == k) for k in OUTCOMES},
    }
    distance_of = {s: view.starts.distances.length(s) for s in view.starts.states}
    layers: dict[int, dict[str, int]] = {}
    for state, result_here in outcome.items():
        layer = layers.setdefault(distance_of[state] or 0, dict.fromkeys(OUTCOMES, 0))
        layer[result_here] += 1
    figures["by_distance"] = [{"distance": d, **counts} for d, counts in sorted(layers.items())]
    if space is None or len(space.states) > view.graph_limit:
        listed = [s for s in view.starts.states if outcome[s] != "optimal"][:LISTED_FAILURES]
        figures["graph"] = None
        figures["graph_reason"] = (
            f"{task.name} has {len(space.states):,} reachable states, and the graph is drawn up to {view.graph_limit:,}"
            if space is not None
            else f"{task.name} has more than {view.max_states:,} reachable states: the check runs on a seeded "
            f"sample of {len(view.starts.states):,} start states"
        )
        figures["listed"] = [
            {"state": str(s), "outcome": outcome[s], "distance": distance_of[s], "atoms": task.describe(s)}
            for s in listed
        ]
        return figures
    distances = space.distances
    columns: dict[int, int] = {}
    nodes = []
    for i, state in enumerate(space.states):
        d = distances[state]
        layer = -1 if d is None else d
        row = columns.get(layer, 0)
        columns[layer] = row + 1
        kind = outcome.get(state, "goal" if i in space.goal_states else "dead end")
        nodes.append(
            {
                "state": str(state),
                "distance": d,
                "x": layer,
                "y": row,
                "outcome": kind,
                "atoms": " ".join(task.describe(state)),
            }
        )
    edges = sorted({(a, b) for a, _, b in space.edges if a != b})
    figures["graph"] = {"nodes": nodes, "edges": [list(e) for e in edges], "initial": str(task.initial_state)}
    return figures


def as_plain(value: Any) -> Any:
    """numpy numbers and tuples inside an answer as JSON's own types."""
    if isinstance(value, dict):
        return {str(k): as_plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [as_plain(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value
