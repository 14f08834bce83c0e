"""The reference a run is judged against: the planner's optimal plan, planned once per task.

"Optimal" means as long as the planner's plan (A*, :func:`reference_plan`); the states along it
are where a run logs its Q estimates, beside their exact optimal values (the paper's Fig. 8 with
the truth beside it, :mod:`hybrid.planning.exact`) and the plan's discounted return. The plan
depends on the task alone, its values on the reward setting, so :class:`References` plans once
and computes each setting's values once; ``hybrid train``, the study's executors and the K-agent
engine all take their :class:`Reference` from it, and a run's ``config.json`` and a study row
hold the same :meth:`Reference.record`.
"""

from __future__ import annotations

from dataclasses import dataclass

from hybrid.env import HybridEnv
from hybrid.learn.config import TrainConfig
from hybrid.model.task import Task
from hybrid.sim import simulator_of


def environment_for(task: Task, config: TrainConfig) -> HybridEnv:
    """The environment a configuration trains in: its reward, episode cap, action groups, gamma."""
    return HybridEnv(
        task,
        reward=config.env_reward,
        max_steps=config.max_episode_steps,
        groups=config.groups,
        gamma=config.gamma,
    )


def reference_plan(task: Task) -> tuple[list[int] | None, int | None]:
    """The planner's optimal plan and its length (None, None when there is none)."""
    from hybrid.registry import plan

    result = plan(task, "astar")
    if result.plan is None:
        return None, None
    return list(result.plan), len(result.plan)


def plan_return(env: HybridEnv, plan: list[int] | None, gamma: float) -> float | None:
    """The discounted return of a plan under the environment's rewards."""
    if plan is None:
        return None
    env.reset()
    total, discount = 0.0, 1.0
    for op in plan:
        total += discount * env.step_operator(op)[1]
        discount *= gamma
    return round(total, 6)


def exact_values_along(task: Task, plan: list[int] | None, config: TrainConfig, max_states: int = 50_000):
    """The optimal discounted return of each state along the reference plan (the paper's Fig. 8
    truth), or None where the task is too large to enumerate."""
    from hybrid.errors import SearchLimitError
    from hybrid.planning.exact import explore, optimal_values

    if plan is None:
        return None
    try:
        values = optimal_values(
            explore(task, max_states=max_states), reward=config.env_reward, gamma=config.gamma
        )
    except SearchLimitError:
        return None
    return [round(v, 6) for v in values.along(task, plan)[:-1]]


# what a reference's values depend on: the environment's rewards and discount
SETTING_FIELDS = ("env_reward", "gamma", "max_episode_steps", "groups")


@dataclass(frozen=True)
class Reference:
    """The planner's plan for one task and reward setting, and what a run compares with it."""

    plan: list[int] | None
    """The optimal plan's ground operators (None: the planner found none)."""
    optimal_length: int | None
    """Its length: what "optimal" means for a test episode."""
    states: list[int]
    """The states along the plan, the goal state left out (where the Q estimates are logged)."""
    plan_names: list[str]
    """The plan's operators by name."""
    exact_values: list[float] | None
    """The exact optimal value of each of ``states`` (None: too large to enumerate)."""
    reference_return: float | None
    """The plan's discounted return under the setting's rewards."""

    def record(self) -> dict:
        """What a run's config.json and a study row keep of it."""
        return {
            "optimal_length": self.optimal_length,
            "reference_plan": self.plan_names,
            "exact_values": self.exact_values,
            "reference_return": self.reference_return,
        }


class References:
    """One task's reference plan, planned once, with each reward setting's values computed once."""

    def __init__(self, task: Task, plan: tuple[list[int] | None, int | None] | None = None):
        """``plan``: the task's (plan, length) when known already (else the planner is asked)."""
        self.task = task
        self.plan, self.optimal_length = plan if plan is not None else reference_plan(task)
        states = [task.initial_state]
        for op in self.plan or []:
            states.append(simulator_of(task).successor(states[-1], op))
        self.states = states[:-1]  # the goal state has no value to estimate
        self._settings: dict[tuple, Reference] = {}

    def of(self, config: TrainConfig) -> Reference:
        """The reference for ``config``'s reward setting."""
        setting = tuple(getattr(config, name) for name in SETTING_FIELDS)
        if setting not in self._settings:
            task, plan = self.task, self.plan
            self._settings[setting] = Reference(
                plan=plan,
                optimal_length=self.optimal_length,
                states=self.states,
                plan_names=[task.operators[op].name for op in plan or []],
                exact_values=exact_values_along(task, plan, config),
                reference_return=plan_return(environment_for(task, config), plan, config.gamma),
            )
        return self._settings[setting]
