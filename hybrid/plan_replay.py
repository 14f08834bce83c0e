"""Replay a plan in the environment, state by state, with the rewards each step earns.

Used by ``hybrid replay`` and by the main job (``hybrid demo``), which replays the paper's
boiling-water sequence (Table 1). The environment observes the fluent atoms, so a task without any
(every predicate static: one state only) cannot be replayed; that is an
:class:`~hybrid.errors.UnsupportedFeatureError` naming the reason, and ``plan``, ``compare`` and
``explore`` still work on such a task.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hybrid.env import HybridEnv
from hybrid.errors import Location, UnsupportedFeatureError
from hybrid.model.task import Task
from hybrid.plans import PlanStep


@dataclass
class ReplayStep:
    index: int
    action: str
    applicable: bool
    reward: float  # as the environment pays it, step penalty included
    reward_before_penalty: float
    added: list[str]
    removed: list[str]
    state: list[str]


@dataclass
class Replay:
    initial_state: list[str]
    steps: list[ReplayStep] = field(default_factory=list)
    reaches_goal: bool = False
    valid: bool = True

    def to_dict(self) -> dict:
        return {
            "initial_state": self.initial_state,
            "valid": self.valid,
            "reaches_goal": self.reaches_goal,
            "steps": [vars(s) for s in self.steps],
        }


def replay_plan(task: Task, steps: list[PlanStep], reward: str = "intermediate") -> Replay:
    """Run the plan through :class:`HybridEnv`; stops at the first step that cannot apply."""
    if not task.atoms:
        raise UnsupportedFeatureError(
            f"{task.name} has no fluent atom (every predicate is static), so it has one state and "
            "the environment, which observes one bit per fluent atom, cannot replay it",
            location=Location(task.source.get("problem")),
            hint="`hybrid compare` and `hybrid explore` judge plans on such a task",
        )
    env = HybridEnv(task, reward=reward, max_steps=max(1, len(steps)))
    env.reset(seed=0)
    result = Replay(task.describe(env.state))
    for number, step in enumerate(steps, start=1):
        before = env.state
        applicable = step.operator is not None and bool(
            env.simulator.applicable_mask(before) >> step.operator & 1
        )
        if not applicable:
            result.valid = False
            result.steps.append(
                ReplayStep(number, step.name, False, -env.step_penalty, 0.0, [], [], task.describe(before))
            )
            break
        _, r, terminated, _, _ = env.step_operator(step.operator)
        after = env.state
        result.steps.append(
            ReplayStep(
                number,
                step.name,
                True,
                round(r, 10),
                round(r + env.step_penalty, 10),
                task.describe(after & ~before),
                task.describe(before & ~after),
                task.describe(after),
            )
        )
        if terminated and number < len(steps):
            break  # the goal ends the episode; later steps are not replayed
    result.reaches_goal = task.goal_reached(env.state)
    return result
