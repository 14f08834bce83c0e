"""The names users type for planners and intention classifiers: hybrid's own and the baselines', in
one place.

It sits above :mod:`hybrid.planning`, :mod:`hybrid.intent` and ``baselines/`` (which import those
packages for ``PlanResult``, ``Limits`` and the bag-of-words network), so that none of them imports
the others' registry. The CLI's ``--planner`` and ``--model`` choices and the parametrized tests
read :data:`PLANNER_NAMES` and :data:`INTENT_MODELS`. Everything behind a name is imported when it
is built, not here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

from hybrid.errors import UsageError
from hybrid.model.task import Task
from hybrid.planning.planner import PLANNERS, Limits, PlanResult, Status
from hybrid.planning.satisficing import SATISFICING

if TYPE_CHECKING:
    from hybrid.intent.models import IntentModel

BASELINE_NAMES = ("pyperplan", "pyperplan-astar", "fd")  # the keys of baselines.BASELINES
LEARNED_NAMES = ("gbfs-learned",)  # guided by a general policy (hybrid.general): model=RUNDIR
PYTHON_ASTAR = "astar-python"  # the Python A*, the compiled core's reference (hybrid.planning.compiled)
PLANNER_NAMES = (*PLANNERS, PYTHON_ASTAR, *SATISFICING, *LEARNED_NAMES, *BASELINE_NAMES)
# ``astar`` by name first gives the Python A* this many expansions: a small task is answered before
# the compiled core would have paid for its start (numba's import and cache, about 0.8 s), and the
# Python A*'s symmetry and dominance reductions, which the core lacks, keep their small searches
PYTHON_FIRST_NODES = 300


def plan(task: Task, planner: str = "astar", limits: Limits = Limits(), **options) -> PlanResult:
    """Run one of hybrid's own planners (the optimal ``PLANNERS``, the satisficing ``SATISFICING``)
    or a baseline (``pyperplan``, ``fd``). ``astar`` runs the compiled core where it can and says
    so in ``stats["core"]``; ``astar-python`` the Python A*."""
    if planner in ("astar", PYTHON_ASTAR):
        from hybrid.planning.compiled import run_astar  # numba is imported only when it runs

        if planner == PYTHON_ASTAR:
            return run_astar(task, limits, compiled=False, **options)
        return _astar(task, limits, run_astar, **options)
    if planner in PLANNERS:
        return PLANNERS[planner](task, limits, **options)
    if planner in SATISFICING:
        return SATISFICING[planner](task, limits, **options)
    if planner == "gbfs-learned":
        from hybrid.general.search import gbfs_learned  # torch is imported only when it runs

        return gbfs_learned(task, limits, **options)
    if planner in BASELINE_NAMES:
        from baselines import BASELINES  # unified-planning is imported only when a baseline runs

        return BASELINES[planner](task, limits, **options)
    raise UsageError(f"unknown planner {planner!r}", hint=f"choose one of {', '.join(PLANNER_NAMES)}")


def _astar(task: Task, limits: Limits, run_astar: Callable[..., PlanResult], **options) -> PlanResult:
    """``astar`` by name: the Python A* for its first :data:`PYTHON_FIRST_NODES` expansions, then,
    if that did not settle the task, the compiled core from the start with what is left of the time.
    Both are the same algorithm (tests/test_compiled.py), so the plan's cost is the same either way;
    ``stats["core"]`` says which answered."""
    budget = PYTHON_FIRST_NODES if limits.nodes is None else min(limits.nodes, PYTHON_FIRST_NODES)
    first = run_astar(task, replace(limits, nodes=budget), compiled=False, **options)
    if first.status is not Status.LIMIT or first.expanded is None or first.expanded < budget:
        note = (
            f"the time limit came within the Python A*'s first {budget} expansions"
            if first.status is Status.LIMIT
            else f"settled by the Python A* within its first {budget} expansions"
        )
        return replace(first, stats={**first.stats, "core_note": first.stats.get("core_note", note)})
    seconds = None if limits.seconds is None else max(limits.seconds - first.seconds, 0.0)
    return run_astar(task, replace(limits, seconds=seconds), compiled=True, **options)


def _mlp() -> IntentModel:
    from hybrid.intent.models import BagOfWordsNetwork

    return BagOfWordsNetwork()


def _tfidf() -> IntentModel:
    from hybrid.intent.models import TfidfCharacters

    return TfidfCharacters()


def _perceptron() -> IntentModel:
    from baselines.intent import Perceptron

    return Perceptron()


def _keyword() -> IntentModel:
    from baselines.intent import KeywordBaseline

    return KeywordBaseline()


def _majority() -> IntentModel:
    from baselines.intent import MajorityClass

    return MajorityClass()


INTENT_MODELS: dict[str, Callable[[], IntentModel]] = {
    "mlp": _mlp,
    "perceptron": _perceptron,
    "keyword": _keyword,
    "majority": _majority,
    "tfidf": _tfidf,
}
"""Intention classifiers by the names the command line takes -> a fresh, untrained model: ``mlp``,
the paper's bag-of-words network, and ``tfidf`` (:mod:`hybrid.intent.models`); ``perceptron``,
``keyword`` and ``majority``, the baselines (:mod:`baselines.intent`)."""


def intent_models(names) -> dict[str, Callable[[], IntentModel]]:
    """The factories of the named intention classifiers, in the order given."""
    unknown = [name for name in names if name not in INTENT_MODELS]
    if unknown:
        raise UsageError(
            f"unknown model {', '.join(unknown)}", hint=f"choose from {', '.join(INTENT_MODELS)}"
        )
    return {name: INTENT_MODELS[name] for name in names}
