"""A general policy on unseen problems: the greedy policy from each initial state against the optimum.

:func:`evaluate` is what ``hybrid check RUNDIR --problems ... --json`` prints. For each problem
(loaded with hybrid's own loader; a problem of another domain is refused): the greedy rollout from
the initial state (no search; a repeated state is a cycle and a failure; at most 1,000 steps or 10
per object, whichever is larger), its length, and the optimal length from hybrid's A* (LM-cut)
within ``optimal_limit_s`` (else null, and Fast Downward's satisficing search, lazy greedy with h_FF
and preferred operators, gives the best known length beside it within ``satisficing_limit_s``).
``coverage`` is the share of problems solved; ``mean_length_ratio`` the mean of length / optimal
length over the solved problems whose optimum is known (null when none is), and
``mean_satisficing_ratio`` that of length / the satisficing length over the others. With ``plans_dir`` every solved problem's plan is written
there as an IPC plan file, ``<problem stem>.plan``. With ``policy_check`` N > 0, a problem whose
state space has at most ``POLICY_CHECK_STATES`` states also gets the policy check's shares
(``policy_check``: from N start states drawn from that space, seeded, how many the greedy policy
takes to the goal and how many optimally); null elsewhere. With ``rollout_limit_s``, each greedy
rollout from an initial state is stopped after that many CPU seconds (``stopped: "limit"``, a
failure), by the CPU-time alarm hybrid's searches use, so that one very large problem cannot take
a whole benchmark run.
"""

from __future__ import annotations

import random
import time
from pathlib import Path

from tqdm import tqdm

from hybrid.errors import InputFileError, Location, SearchLimitError
from hybrid.general.graphs import problem_paths
from hybrid.general.policy import GeneralPolicy, Rollout
from hybrid.model import load_task
from hybrid.planning import downward
from hybrid.planning.exact import explore
from hybrid.planning.planner import Limits, Status, astar, cpu_limit
from hybrid.plans import format_plan

SATISFICING_SEARCH = "lazy_greedy([ff()], preferred=[ff()])"
POLICY_CHECK_STATES = 100_000  # the policy check runs on problems with at most this many states


def policy_check(policy: GeneralPolicy, task, starts: int, seed: int = 0) -> dict | None:
    """The greedy policy from ``starts`` states drawn from the task's state space (None: the space
    has more than POLICY_CHECK_STATES states): the shares that reach the goal, and optimally."""
    try:
        space = explore(task, max_states=POLICY_CHECK_STATES)
    except SearchLimitError:
        return None
    distances = space.cost_distances
    solvable = [s for s in space.states if distances[s] is not None]
    chosen = random.Random(seed).sample(solvable, min(starts, len(solvable)))
    reached = optimal = 0
    for state in chosen:
        rollout = policy.rollout(task, start=state)
        if rollout.solved:
            reached += 1
            optimal += task.plan_cost(rollout.plan) == distances[state]
    return {"states": len(chosen), "reaches_goal": reached / len(chosen), "optimal": optimal / len(chosen)}


def limited_rollout(policy: GeneralPolicy, task, limit_s: float | None = None) -> Rollout:
    """The greedy rollout from the initial state, stopped ("limit") after ``limit_s`` CPU seconds."""
    if limit_s is None:
        return policy.rollout(task)
    with cpu_limit(limit_s):
        return policy.rollout(task)
    return Rollout([], False, "limit")  # the limit was reached: cpu_limit stopped the block


def optimal_length(task, limit_s: float) -> int | None:
    """The optimal plan's cost from hybrid's A* within ``limit_s`` seconds, or None."""
    result = astar(task, Limits(nodes=None, seconds=limit_s))
    return result.cost if result.status is Status.SOLVED and result.optimal else None


def satisficing_length(domain: Path, problem: Path, limit_s: float) -> int | None:
    """The cost of Fast Downward's satisficing plan within ``limit_s`` seconds, or None."""
    if limit_s <= 0:
        return None
    result = downward.run(domain, problem, search_seconds=limit_s, searches=(SATISFICING_SEARCH,))
    return result.cost if result.status == "solved" else None


def evaluate(
    policy: GeneralPolicy,
    domain: Path,
    problems: list[Path],
    *,
    plans_dir: Path | None = None,
    optimal_limit_s: float = 10.0,
    satisficing_limit_s: float = 30.0,
    policy_check_starts: int = 0,
    seed: int = 0,
    progress: bool = False,
    rollout_limit_s: float | None = None,
) -> dict:
    """The check of ``policy`` on ``problems`` (files or folders), as the module docstring says."""
    paths = problem_paths(problems)
    if plans_dir is not None:
        plans_dir = Path(plans_dir)
        try:
            plans_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputFileError(
                f"cannot make the plans folder: {exc.strerror}", location=Location(str(plans_dir))
            ) from None
    rows = []
    for path in tqdm(paths, desc="checking", unit="problem", disable=not progress):
        task = load_task(domain, path)
        policy.graphs(task, str(path))  # refuses a problem of another domain
        began = time.process_time()
        rollout = limited_rollout(policy, task, rollout_limit_s)
        policy_s = time.process_time() - began
        length = task.plan_cost(rollout.plan) if rollout.solved else None
        optimum = optimal_length(task, optimal_limit_s) if optimal_limit_s > 0 else None
        best_known = satisficing_length(Path(domain), path, satisficing_limit_s) if optimum is None else None
        plan_file = None
        if rollout.solved and plans_dir is not None:
            plan_file = plans_dir / f"{path.stem}.plan"
            plan_file.write_text(format_plan(task, rollout.plan), encoding="utf-8")
        rows.append(
            {
                "problem": str(path),
                "solved": rollout.solved,
                "length": length,
                "optimal_length": optimum,
                "plan_file": None if plan_file is None else str(plan_file),
                "satisficing_length": best_known,
                "objects": len(task.objects),
                "stopped": rollout.stopped,
                "policy_cpu_s": round(policy_s, 3),
                "policy_check": policy_check(policy, task, policy_check_starts, seed)
                if policy_check_starts
                else None,
            }
        )
    optimal = [r["length"] / r["optimal_length"] for r in rows if r["solved"] and r["optimal_length"]]
    satisficing = [
        r["length"] / r["satisficing_length"]
        for r in rows
        if r["solved"] and r["optimal_length"] is None and r["satisficing_length"]
    ]
    return {
        "problems": rows,
        "coverage": sum(row["solved"] for row in rows) / len(rows),
        "mean_length_ratio": sum(optimal) / len(optimal) if optimal else None,
        "mean_satisficing_ratio": sum(satisficing) / len(satisficing) if satisficing else None,
    }
