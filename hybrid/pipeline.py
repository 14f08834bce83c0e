"""The pipeline: an instruction in words -> objective -> goal -> trained agent -> plan -> verdict.

The paper's Fig. 1 as one function, :func:`run_pipeline`, each stage timed:

1. ``classify``: the intention classifier (the paper's MLP; by default trained on hybrid's built-in
   kitchen corpus and kept in the cache) gives each objective a probability, and the scope gate
   saved with it (:mod:`hybrid.intent.scope`) says whether the instruction is about any objective
   at all. Out of scope ("what is the weather tomorrow"), below ``threshold``, or with no word the
   classifier knows, the pipeline stops and names the closest objectives (``hybrid run`` exits
   with :data:`LOW_CONFIDENCE`).
2. ``task``: the objective's goal from the domain's objectives.toml (a classifier trained on
   VEIL-500 names VEIL-500 objectives: they map through the objectives' ``veil500`` keys).
3. ``learn``: an agent trained with ``hybrid train``'s default, hybrid's best learning options
   (the ``hybrid`` preset of :mod:`hybrid.learn.config`; or the given config), then the policy
   check of its greedy policy; the run folder is cached under the cache directory, keyed by the
   task's content and the config, so a second call replays its learned plan and reports its
   check without torch.
   With ``general`` the stage asks instead the domain's general agent, one relational agent for all
   of its objectives (:mod:`hybrid.general.rooms`: trained once and cached, keyed by the domain's
   and objectives' texts, or a room agent's run folder given), whose greedy policy answers without
   training; with ``room`` the objective's goal is set on another problem of the domain, a room
   the agent never saw.
4. ``judge``: the comparator against the planner's optimal plan. A learned plan that is not valid
   or misses the goal is replaced by the planner's plan, and the result says so
   (``source == "planner"``, ``fallback`` the reason).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import shutil
import time
from collections.abc import Callable, Collection
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from hybrid.errors import NOT_UNDERSTOOD, UsageError

if TYPE_CHECKING:
    from hybrid.intent.scope import ScopeGate, ScopeVerdict


def agent_config(**overrides):
    """The TrainConfig of the pipeline's agents: ``hybrid train``'s default preset (hybrid's best
    options, docs/learning.md "Defaults"), then ``overrides``."""
    from hybrid.learn.config import DEFAULT_PRESET, TrainConfig

    return TrainConfig.preset(DEFAULT_PRESET, **overrides)


LOW_CONFIDENCE = NOT_UNDERSTOOD
"""Exit code of ``hybrid run`` when it cannot tell which objective an instruction asks for (13)."""
THRESHOLD = 0.5
"""The least probability of the top objective that the pipeline acts on."""
FORMAT = "hybrid-pipeline-2"  # 2: the agent's summary holds its policy check


@dataclass(frozen=True)
class Intent:
    """What the classifier made of an instruction: the top objective, its probability, every
    objective's score (best first), the instruction's words that the classifier knows, and the
    scope gate's verdict (None for a classifier saved without a gate)."""

    objective: str
    confidence: float
    scores: list[tuple[str, float]]
    known_words: list[str]
    scope: ScopeVerdict | None = None

    @property
    def in_scope(self) -> bool:
        return self.scope is None or self.scope.in_scope

    def confident(self, threshold: float = THRESHOLD) -> bool:
        return bool(self.known_words) and self.in_scope and self.confidence >= threshold


@dataclass
class PipelineResult:
    """One instruction's way through the pipeline (``to_dict`` is ``hybrid run --json``)."""

    instruction: str
    objective: str | None
    confidence: float
    closest: list[tuple[str, float]]
    known_words: list[str]
    understood: bool
    domain: str
    in_scope: bool = True  # the scope gate's verdict (hybrid.intent.scope)
    scope_reason: str | None = None  # why the gate found it out of scope
    cues: list[str] = field(default_factory=list)  # its words that point to an objective
    problem: str | None = None
    goal: list[str] = field(default_factory=list)
    plan: list[str] = field(default_factory=list)
    source: str | None = None  # "learned" or "planner"
    fallback: str | None = None  # why the planner's plan replaced the learned one
    learned_plan: list[str] = field(default_factory=list)
    optimal_length: int | None = None
    verdict: dict | None = None  # the comparator on the learned plan
    agent: dict = field(default_factory=dict)  # cached?, run folder, training summary, policy check
    seconds: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


# -- 1. the classifier ---------------------------------------------------------------------------


def load_classifier(path: str | Path | None = None, notify: Callable[[str], None] = lambda _: None):
    """The classifier at ``path`` (``hybrid intent train --out``), or the default one; the default
    is trained on the built-in corpus and saved the first time. Returns a
    :class:`~hybrid.intent.models.FrozenNetwork`: a numpy copy of the weights (``.npz``) beside
    the torch file spares later calls the torch import."""
    from hybrid.intent.models import FrozenNetwork, default_classifier_path

    weights = Path(path) if path is not None else default_classifier_path()
    frozen = weights.with_suffix(".npz") if weights is not None else None
    if (
        frozen is not None
        and weights is not None
        and frozen.is_file()
        and weights.is_file()
        and frozen.stat().st_mtime >= weights.stat().st_mtime
    ):
        model = FrozenNetwork.load(frozen)
    else:
        model = _network(weights, path is not None, notify)
        if frozen is not None:
            model.save(frozen)
    if weights is None:  # caching off: the default classifier lives in memory only
        from hybrid.intent.corpora import builtin_corpus
        from hybrid.intent.scope import ScopeGate

        corpus = builtin_corpus()
        model.scope = ScopeGate().fit(corpus.texts, corpus.objectives, seed=0)
    else:
        model.scope = load_scope_gate(weights.with_suffix(".json"), path is None, notify)
    return model


def _network(weights: Path | None, given: bool, notify: Callable[[str], None]):
    """The classifier's network frozen: loaded from ``weights``, or (the default, not there yet)
    trained on the built-in corpus and saved there with its scope gate."""
    from hybrid.intent.models import BagOfWordsNetwork, FrozenNetwork

    if weights is not None and (given or weights.is_file()):
        return FrozenNetwork.from_network(BagOfWordsNetwork.load(weights))
    from hybrid.intent.corpora import builtin_corpus
    from hybrid.intent.scope import ScopeGate

    corpus = builtin_corpus()
    notify(f"training the default intention classifier on the {corpus.name} corpus (once)")
    network = BagOfWordsNetwork().fit(corpus.texts, corpus.objectives, seed=0)
    if weights is not None:
        gate = ScopeGate().fit(corpus.texts, corpus.objectives, seed=0)
        extra = {"corpus": corpus.name, "model": "mlp", "seed": 0, "history": network.history}
        network.save(weights, {**extra, "scope": gate.to_dict()})
    return FrozenNetwork.from_network(network)


def load_scope_gate(
    meta: Path, default: bool, notify: Callable[[str], None] = lambda _: None
) -> ScopeGate | None:
    """The scope gate in a classifier's JSON file. A file written before there were gates gets
    one when its corpus is the built-in one (fitted now, no torch, and saved into the file); any
    other gets None, with a notice: the pipeline then refuses only instructions with no known word."""
    from hybrid.intent.corpora import BUILTIN_NAME, builtin_corpus
    from hybrid.intent.scope import ScopeGate

    try:
        data = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        data = None
    if not isinstance(data, dict):
        return None
    if isinstance(data.get("scope"), dict):
        return ScopeGate.from_dict(data["scope"])
    if default or data.get("corpus") == BUILTIN_NAME:
        corpus = builtin_corpus()
        gate = ScopeGate().fit(corpus.texts, corpus.objectives, seed=0)
        data["scope"] = gate.to_dict()
        with contextlib.suppress(OSError):  # a read-only file keeps its old form; the gate still holds
            meta.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        return gate
    notify(
        f"{meta} holds no scope gate (trained by an older hybrid): out-of-scope instructions are not "
        "refused; train it again with `hybrid intent train`"
    )
    return None


def classify(model, instruction: str, allowed: Collection[str] | None = None) -> Intent:
    """The classifier's reading of ``instruction``; its objective is the most probable label of
    ``allowed`` (the labels that name an objective of the domain at hand: a VEIL-500 classifier also
    knows the living room's), or of all labels when ``allowed`` is None or names none of them."""
    probabilities = model.predict_proba([instruction])[0]
    scores = sorted(
        ((label, float(p)) for label, p in zip(model.labels, probabilities, strict=True)), key=lambda x: -x[1]
    )
    choices = [score for score in scores if allowed is None or score[0] in allowed] or scores
    gate = getattr(model, "scope", None)
    verdict = gate.judge(instruction) if gate is not None else None
    return Intent(choices[0][0], choices[0][1], scores, model.vocabulary.known(instruction), verdict)


def domain_labels(domain: str, labels: Collection[str]) -> set[str]:
    """The classifier labels that name an objective of ``domain`` (as :func:`objective_for` reads them)."""
    from hybrid.domains import find_domain
    from hybrid.objectives import load_objectives

    objectives = load_objectives(find_domain(domain))
    keys = {name for name in objectives}
    keys |= {o.veil500.strip().lower() for o in objectives.values() if o.veil500}
    return {label for label in labels if label in keys or label.strip().lower() in keys}


def refuse_foreign_classifier(domain: str, classifier: str | Path | None) -> None:
    """Raise the UsageError for a classifier none of whose labels names an objective of
    ``domain``: the domain has no objectives at all, or the classifier was trained for another
    (the built-in one knows the kitchen's). Without it every instruction would be read as one of
    the other domain's objectives and refused as unlikely, which says nothing of the cause."""
    from hybrid.domains import available_domains, find_domain
    from hybrid.objectives import load_objectives

    objectives = load_objectives(find_domain(domain))
    if not objectives:
        with_objectives = [name for name, entry in available_domains().items() if load_objectives(entry)]
        raise UsageError(
            f"domain {domain!r} has no objectives, so no instruction can name one",
            hint="hybrid run maps an instruction to one of a domain's objectives, listed in the objectives.toml "
            f"beside its domain.pddl (docs/pipeline.md); domains with objectives: {', '.join(with_objectives)}; "
            "a goal of your own: hybrid plan DOMAIN PROBLEM, or hybrid train DOMAIN PROBLEM --goal ATOM ...",
        )
    which = (
        "the built-in classifier, trained on the kitchen's instructions,"
        if classifier is None
        else f"{classifier}"
    )
    raise UsageError(
        f"{which} knows none of {domain}'s objectives ({', '.join(objectives)}): it was trained for another domain",
        hint="train a classifier on instructions for this domain (hybrid intent train ... --out FILE) and give it "
        "with --classifier FILE; VEIL-500's for tellmedave: docs/pipeline.md",
    )


# -- 2. the objective's task ---------------------------------------------------------------------


def objective_for(domain: str, label: str):
    """The domain's objective a classifier label names: an objective name, or else the first
    objective whose ``veil500`` key is the label."""
    from hybrid.domains import find_domain
    from hybrid.objectives import load_objectives

    objectives = load_objectives(find_domain(domain))
    if label in objectives:
        return objectives[label]
    for objective in objectives.values():
        if objective.veil500 and objective.veil500.strip().lower() == label.strip().lower():
            return objective
    raise UsageError(
        f"the classifier chose {label!r}, which is no objective of domain {domain!r}",
        hint=f"its objectives: {', '.join(objectives) or 'none'}; a classifier for another domain? (--classifier)",
    )


# -- 3. the agent, trained once per task and config ----------------------------------------------


def agent_key(objective, config) -> str:
    """SHA-256 of what the trained agent depends on: the domain and problem texts, the goal (and
    the reference plan it may come from), the training config and this format."""
    from hybrid.domains import resolve

    digest = hashlib.sha256()
    domain_path, problem_path = resolve(objective.domain, objective.problem)
    parts = [
        FORMAT,
        Path(domain_path).read_text(encoding="utf-8"),
        Path(problem_path).read_text(encoding="utf-8"),
    ]
    parts.append(json.dumps(objective.goal))
    if objective.goal == "plan" and objective.reference_plan is not None:
        parts.append(Path(objective.reference_plan).read_text(encoding="utf-8"))
    parts.append(json.dumps(config.to_dict(), sort_keys=True))
    for part in parts:
        data = part.encode("utf-8")
        digest.update(len(data).to_bytes(8, "big"))
        digest.update(data)
    return digest.hexdigest()


def learned_episode(task, objective, config, progress: bool) -> tuple[list[str], list[int | None], dict]:
    """The greedy test episode of an agent for ``task`` (action names, operators) and a summary;
    trained now unless its run folder is in the cache."""
    from hybrid.model.cache import cache_dir

    folder = cache_dir()
    run_dir = folder / "agents" / agent_key(objective, config) if folder is not None else None
    summary_file = run_dir / "pipeline.json" if run_dir is not None else None
    if summary_file is not None and summary_file.is_file():
        saved = json.loads(summary_file.read_text(encoding="utf-8"))
        return (
            saved["actions"],
            saved["operators"],
            {**saved["agent"], "cached": True, "run_dir": str(run_dir)},
        )
    if run_dir is not None and run_dir.exists():
        shutil.rmtree(run_dir)  # a run cut short: this cache entry is ours to redo
    from hybrid.learn import train
    from hybrid.learn.check import check_policy

    result = train(task, config, out=run_dir, progress=progress)
    episode = result.last_episode
    policy = check_policy(
        task, result.agent, max_steps=config.max_episode_steps, sample=config.check_sample, seed=config.seed
    )
    agent = {
        "iterations": result.iterations,
        "episodes": result.episodes,
        "training_seconds": round(result.training_seconds, 2),
        "stopped": result.stopped,
        "first_optimal_iteration": result.first_optimal_iteration,
        "policy_check": policy.to_dict(),  # the greedy policy from every (or a sample of) start state
    }
    if summary_file is not None and result.stopped not in ("interrupted", "paused"):
        data = {"format": FORMAT, "actions": episode.actions, "operators": episode.operators, "agent": agent}
        summary_file.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    return (
        episode.actions,
        episode.operators,
        {**agent, "cached": False, "run_dir": str(run_dir) if run_dir else None},
    )


def room_task(domain: str, room: str, objective_task, label: str):
    """The objective's goal set on another problem of the domain (a name or a file): a room."""
    from hybrid.domains import resolve
    from hybrid.general.rooms import goal_in_room
    from hybrid.model import load_task

    return goal_in_room(objective_task, load_task(*resolve(domain, room)), f"objective {label} in {room}")


def general_episode(
    task, domain: str, general: bool | str | Path, progress: bool, notify: Callable[[str], None]
) -> tuple[list[str], list[int | None], dict]:
    """The greedy rollout of the domain's general agent on ``task`` (no training when the agent is
    cached or given as a run folder) and a summary: its folder, training, and where it stopped."""
    from hybrid.general.rooms import RoomPolicy, general_agent

    if isinstance(general, str | Path) and not isinstance(general, bool):
        policy = RoomPolicy.load(general, frozen=True)  # numpy's forward: a few small graphs
        summary = {"cached": True, "run_dir": str(general), **policy.config.get("training", {})}
    else:
        policy, summary = general_agent(domain, progress=progress, notify=notify, frozen=True)
    summary = {key: value for key, value in summary.items() if key != "goals"}
    rollout = policy.rollout(task)
    names = [task.operators[op].name for op in rollout.plan]
    return names, list(rollout.plan), {**summary, "kind": "general", "rollout_stopped": rollout.stopped}


def compiled_astar(task, start: int):
    """A* from ``start`` by the compiled core, the Python A*'s default limits (a policy check's search)."""
    from hybrid.planning.compiled import run_astar

    return run_astar(task, start=start)


def check_room_agent(policy, goals: list, starts: int = 0, seed: int = 0, optimal_only: bool = True) -> dict:
    """A room agent on ``goals``: :func:`hybrid.general.rooms.check_goals` (the greedy policy from
    each goal's initial state against A*) and, with ``starts``, the policy check
    (:func:`hybrid.validate.check_policy`) from that many start states of each goal, sampled as
    :func:`hybrid.validate.start_states` draws them, with A*'s costs: the share of them the greedy
    rollout takes to the goal at the optimal cost (``optimal``) and, with ``optimal_only=False``,
    the share it takes to the goal at all (``reaches_goal``). ``optimal_only`` (the default) stops
    each rollout at its first step off the optimal operators, so a start state costs at most its
    optimal number of the agent's steps (a failing VEIL-500 rollout otherwise cycles for hundreds
    of steps of about 0.1-1 s each); ``reaches_goal`` is then None: not measured. The costs from
    the sampled states and their successors are A*'s by the compiled core (the Python A*'s set-up,
    built again for every state searched, was most of a VEIL-500 pair's check), within the same
    default limits as the Python A*'s."""
    from hybrid.general.rooms import check_goals, objective_summary
    from hybrid.validate import check_policy, start_states

    result = check_goals(policy, goals)
    for row, goal in zip(result["goals"], goals, strict=True):
        row["policy_check"] = None
        if not starts:
            continue
        found = start_states(
            goal.task, max_states=1, sample=starts, seed=seed, search=compiled_astar
        )  # max_states=1: sampled
        task = goal.task

        def choose(state: int, task=task) -> int | None:
            return policy.choose(task, state)

        checked = check_policy(task, choose, starts=found, optimal_only=optimal_only)
        row["policy_check"] = {
            "states": checked.states,
            "sampled": True,
            "optimal_only": optimal_only,
            "reaches_goal": None if optimal_only else checked.reaches_goal,
            "optimal": checked.cost_optimal,
        }
    result["objectives"] = objective_summary(result["goals"])
    return result


# -- the table of contents -----------------------------------------------------------------------


def run_pipeline(
    instruction: str,
    domain: str = "kitchen",
    config=None,
    classifier: str | Path | None = None,
    threshold: float = THRESHOLD,
    progress: bool = False,
    notify: Callable[[str], None] = lambda _: None,
    general: bool | str | Path = False,
    room: str | None = None,
) -> PipelineResult:
    """Instruction -> objective -> goal -> agent -> plan -> verdict (see the module docstring)."""
    if room is not None and not general:
        raise UsageError(
            "a room of its own (--room) needs the general agent: an objective's agent knows one problem",
            hint="add --general",
        )
    seconds: dict[str, float] = {}
    started = time.perf_counter()
    model = load_classifier(classifier, notify)
    allowed = domain_labels(domain, model.labels)
    if not allowed:
        refuse_foreign_classifier(domain, classifier)
    intent = classify(model, instruction, allowed)
    seconds["classify"] = time.perf_counter() - started
    result = PipelineResult(
        instruction=instruction,
        objective=None,
        confidence=intent.confidence,
        closest=intent.scores[:3],
        known_words=intent.known_words,
        understood=intent.confident(threshold),
        domain=domain,
        in_scope=intent.in_scope,
        scope_reason=intent.scope.reason if intent.scope is not None else None,
        cues=intent.scope.cues if intent.scope is not None else [],
        seconds=seconds,
    )
    if not result.understood:
        return result

    stage = time.perf_counter()
    from hybrid.objectives import task_for_objective

    objective = objective_for(domain, intent.objective)
    task = task_for_objective(objective)
    result.objective, result.problem = objective.name, objective.problem
    if room is not None:
        task = room_task(domain, room, task, objective.name)
        result.problem = room
    result.goal = goal_atoms(task)
    seconds["task"] = time.perf_counter() - stage

    stage = time.perf_counter()
    if general:
        actions, operators, result.agent = general_episode(task, domain, general, progress, notify)
    else:
        if config is None:
            config = agent_config()
        actions, operators, result.agent = learned_episode(task, objective, config, progress)
    seconds["learn"] = time.perf_counter() - stage

    stage = time.perf_counter()
    from hybrid.compare import compare
    from hybrid.plans import PlanStep

    steps = []
    for name, operator in zip(actions, operators, strict=True):
        schema, *args = name.strip("()").split()
        steps.append(PlanStep(None, schema, tuple(args), operator))
    verdict = compare(task, steps)
    result.verdict = verdict.to_dict()
    result.learned_plan = list(actions)
    result.optimal_length = verdict.optimal_length
    if verdict.valid and verdict.reaches_goal:
        result.plan, result.source = list(actions), "learned"
    else:
        result.plan, result.source = list(verdict.reference), "planner"
        result.fallback = (
            "the learned plan is not valid"
            if not verdict.valid
            else "the learned plan does not reach the goal"
        )
        if result.agent.get("kind") == "general" and result.agent.get("rollout_stopped"):
            result.fallback += f" (the general agent's greedy policy: {result.agent['rollout_stopped']})"
    seconds["judge"] = time.perf_counter() - stage
    seconds["total"] = time.perf_counter() - started
    return result


def goal_atoms(task) -> list[str]:
    """The goal as atom names (``(not ...)`` for a negative literal); the first alternative of a
    disjunctive goal."""
    holds, forbidden = task.goal[0]
    return [*task.describe(holds), *(f"(not {atom})" for atom in task.describe(forbidden))]
