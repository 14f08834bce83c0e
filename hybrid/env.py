"""The gymnasium environment: a task as an RL problem with the paper's rewards.

Observation: ``MultiBinary(n_atoms)``, one bit per ground atom (numpy ``int8``); with derived
predicates the derived atoms are bits too, computed from the others after every step (the
simulator evaluates the axioms), and ``env.derived_atoms`` marks them (a bool array over the
observation: the agent never sets them, they follow from the rest). Action: the
factored ``MultiDiscrete`` of :class:`~hybrid.model.encode.ActionGroups` (action, object1, ...;
``groups="grounded"`` keeps only the values some ground operator uses);
:class:`FlatActionWrapper` turns it into ``Discrete(n_operators)`` for off-the-shelf agents.

Rewards (Zamani et al. 2018, Sec. 3.3.3): every step pays ``-step_penalty`` (0.01). With
``reward="terminal"`` the goal pays 1. With ``reward="intermediate"`` the goal pays 1 and, before
it, each goal atom pays 0.1 the first time in the episode it becomes true, at most k-1 of them
for a goal of k atoms (atoms already true at reset pay nothing). That rule can make a longer plan
pay more than the shortest one (an early intermediate reward is discounted less);
``reward="potential"`` is hybrid's policy-preserving variant (Ng et al. 1999): each step pays
``gamma * Phi(s') - Phi(s)`` on top of the terminal-only reward, with Phi(s) = 0.1 per goal atom
true in s and 0 at the goal, so the optimal policies are those of ``reward="terminal"``.
``reward="heuristic"`` is the same shaping with the planner's estimate of the distance to the goal
as the potential, Phi(s) = -0.1 h(s) with h hybrid's LM-cut (a dead end: h capped at the number of
operators), as Gehring et al. (ICAPS 2022) shape RL for classical planning with heuristics: each
step towards the goal pays about 0.1 at once, and the optimal policies are again the terminal
ones. The step that reaches the goal pays
the goal reward only, even when goal atoms become true with it: in the paper's Table 1 the last step,
which lights the burner, pays 1, not 1.1. An episode ends when a valid step reaches the goal and is
truncated after ``max_steps`` (500) steps.

An action that is not applicable, or a group combination that names no ground operator, leaves
the state unchanged, pays the step penalty and is flagged in ``info["invalid_action"]`` by a code
into :data:`INVALID_ACTIONS` (0 valid, 1 not grounded, 2 inapplicable); with ``strict=True`` it
raises :class:`~hybrid.errors.InvalidActionError` instead.

``info`` always holds the same keys, each with a value of one type, so that gymnasium's and
Stable-Baselines3's vector envs can batch it: ``action_mask`` (a tuple of int8 arrays, one per
group, as gymnasium's MultiDiscrete takes it; for the flat wrapper one int8 array per operator),
``operator_mask`` (int8, applicable ground operators), ``operator`` (int, the ground operator
applied, -1 for none: at reset and after an invalid action), ``invalid_action`` (int code),
``cost`` (int, the action cost of the operator applied: 1 without action costs, 0 when none was
applied), ``goal_atoms`` (int, goal atoms true now) and ``is_success`` (bool). No value is ever None.

Action costs (``:action-costs``): with ``cost_penalty=True`` an applied operator pays the step
penalty times its cost instead of the step penalty once (a reward of minus the cost, scaled, on
top of any reward kind; an invalid action still pays the step penalty once), the rewards whose exact
values :func:`hybrid.planning.exact.optimal_values` gives with ``cost_penalty=True``. Without
action costs every operator costs 1 and the option changes nothing.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hybrid.errors import InvalidActionError, Location, UsageError
from hybrid.model.encode import GROUP_VALUES, ActionGroups, state_to_vector
from hybrid.model.task import Task
from hybrid.planning.potential import HeuristicPotential
from hybrid.rewards import REWARDS, SHAPED, RewardRule, goal_atoms_paid, shaping_potential
from hybrid.sim import simulator_of

__all__ = [
    "INVALID_ACTIONS",
    "REWARDS",
    "SHAPED",
    "FlatActionWrapper",
    "HybridEnv",
    "RewardRule",
    "goal_atoms_paid",
    "make_env",
    "register_envs",
    "shaping_potential",
]

# info["invalid_action"] codes: INVALID_ACTIONS[code] names each (HybridVectorEnv uses the same codes)
VALID, NOT_GROUNDED, INAPPLICABLE = 0, 1, 2
INVALID_ACTIONS: tuple[str, ...] = ("valid", "not_grounded", "inapplicable")
NO_OPERATOR = -1  # info["operator"] when no operator was applied


def _problem_location(task: Task) -> Location | None:
    """The task's problem file, when it was loaded from one."""
    path = task.source.get("problem") if isinstance(task.source, dict) else None
    return Location(path) if path else None


class HybridEnv(gym.Env):
    """A :class:`~hybrid.model.task.Task` as a gymnasium environment (see the module docstring)."""

    metadata: ClassVar[dict] = {"render_modes": ["ansi", "human"]}

    def __init__(
        self,
        task: Task,
        reward: str = "intermediate",
        max_steps: int = 500,
        step_penalty: float = 0.01,
        atom_reward: float = 0.1,
        goal_reward: float = 1.0,
        gamma: float = 0.9,
        cost_penalty: bool = False,
        strict: bool = False,
        render_mode: str | None = None,
        groups: str = "typed",
    ):
        if reward not in REWARDS:
            raise UsageError(f"unknown reward {reward!r}", hint=f"choose one of {', '.join(REWARDS)}")
        if max_steps < 1:
            raise UsageError(f"max_steps must be at least 1, got {max_steps}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UsageError(f"unknown render_mode {render_mode!r}", hint="use 'ansi' or 'human'")
        if not task.operators:
            raise UsageError(f"task {task.name} has no applicable ground operator at all")
        if not task.atoms:
            raise UsageError(
                f"task {task.name} has no fluent atom: its single state never changes, so there is "
                "nothing to observe or learn",
                location=_problem_location(task),
                hint="give the domain a predicate that some action adds or deletes",
            )
        self.task = task
        self.simulator = simulator_of(task)
        if groups not in GROUP_VALUES:
            raise UsageError(f"unknown groups {groups!r}", hint=f"choose one of {', '.join(GROUP_VALUES)}")
        self.groups = ActionGroups.of(task, values=groups)
        self.reward_type = reward
        self.max_steps = max_steps
        self.step_penalty = step_penalty
        self.atom_reward = atom_reward
        self.goal_reward = goal_reward
        self.gamma = gamma
        self.cost_penalty = cost_penalty
        self.strict = strict
        self.render_mode = render_mode
        self.n_atoms = len(task.atoms)
        self.observation_space = spaces.MultiBinary(self.n_atoms)
        # which observation bits are derived atoms (computed by the axioms after every step)
        self.derived_atoms = state_to_vector(task.derived_atoms, self.n_atoms).astype(bool)
        self.action_space = spaces.MultiDiscrete(
            np.array([max(1, s) for s in self.groups.sizes], dtype=np.int64)
        )
        self._goal_atoms = task.goal_atoms
        self._max_atom_rewards = max(0, self._goal_atoms.bit_count() - 1)
        self.rule = RewardRule(reward, step_penalty, atom_reward, goal_reward, gamma, self._max_atom_rewards)
        self._heuristic = HeuristicPotential(task, atom_reward) if reward == "heuristic" else None
        self._group_matrices = self.groups.group_masks_of_operators
        self._operators = task.operators
        self._costs = task.operator_costs
        self.state = task.initial_state
        self._steps = 0
        self._seen_goal_atoms = 0
        self._atom_rewards_paid = 0
        self._mask = 0
        self._mask_cache: dict[int, tuple[np.ndarray, tuple[np.ndarray, ...]]] = {}

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode at the initial state, or at ``options["state"]`` (an int bitmask)."""
        super().reset(seed=seed)
        state = self.task.initial_state
        if options and "state" in options:
            state = int(options["state"])
            if state < 0 or state >= 1 << self.n_atoms:
                raise UsageError(f"options['state'] is not a state of {self.task.name}")
            state = self.task.derive(state)  # its derived atoms as the axioms say (no-op without)
        self.state = state
        self._steps = 0
        self._seen_goal_atoms = state & self._goal_atoms
        self._atom_rewards_paid = 0
        return self._observation(), self._info(NO_OPERATOR, VALID, 0)

    def step(self, action):
        operator = self.groups.decode(action)
        return self.step_operator(operator, action)

    def step_operator(self, operator: int | None, action=None):
        """``step`` with the ground operator's index instead of a group vector (None: not grounded)."""
        self._steps += 1
        origin = self.state
        invalid = VALID
        if operator is not None and not 0 <= operator < len(self._operators):
            operator = None  # an index outside the flat space names no operator
        if operator is None:
            invalid = NOT_GROUNDED
        elif not self._mask >> operator & 1:
            invalid = INAPPLICABLE
        if invalid != VALID:
            if self.strict:
                what = self.groups.describe(action) if operator is None else self._operators[operator].name
                raise InvalidActionError(
                    f"{what} is {'not a ground operator' if operator is None else 'not applicable'} "
                    f"in {self.task.describe(self.state)}",
                    hint="use info['action_mask'] / info['operator_mask'] to choose",
                )
            operator = NO_OPERATOR
        else:
            self.state = self.simulator.successor(self.state, operator)
        valid = invalid == VALID
        cost = int(self._costs[operator]) if valid else 0
        terminated = valid and self.task.goal_reached(self.state)
        paid = 0
        if self.reward_type == "intermediate" and valid and not terminated:
            paid, self._seen_goal_atoms, self._atom_rewards_paid = goal_atoms_paid(
                self.state,
                self._seen_goal_atoms,
                self._atom_rewards_paid,
                self._goal_atoms,
                self._max_atom_rewards,
            )
        reward = float(
            self.rule.reward(
                valid,
                terminated,
                self.potential(origin),
                self.potential(self.state),
                paid,
                cost if self.cost_penalty and valid else 1,
            )
        )
        truncated = not terminated and self._steps >= self.max_steps
        info = self._info(int(operator), invalid, cost)
        return self._observation(), reward, terminated, truncated, info

    def potential(self, state: int) -> float:
        """Phi(state) of the shaped rewards (0.0 for the others)."""
        if self._heuristic is not None:
            return self._heuristic(state)
        if self.reward_type == "potential":
            return self.rule.potential((state & self._goal_atoms).bit_count())
        return 0.0

    def render(self):
        text = f"step {self._steps}: " + " ".join(self.task.describe(self.state))
        if self.render_mode == "human":
            print(text)
            return None
        return text

    # -- helpers ------------------------------------------------------------------------------
    def _observation(self) -> np.ndarray:
        return state_to_vector(self.state, self.n_atoms)

    def _masks(self, mask: int) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Operator mask and per-group masks of an applicable set (computed once per distinct set)."""
        cached = self._mask_cache.get(mask)
        if cached is None:
            if len(self._mask_cache) >= 65_536:
                self._mask_cache.clear()
            operator_mask = state_to_vector(mask, len(self._operators)).copy()
            chosen = operator_mask.astype(bool)
            group_masks = tuple(matrix[chosen].any(axis=0).astype(np.int8) for matrix in self._group_matrices)
            cached = self._mask_cache[mask] = (operator_mask, group_masks)
        operator_mask, group_masks = cached
        return operator_mask.copy(), tuple(g.copy() for g in group_masks)  # callers may keep or change them

    def _info(self, operator: int, invalid: int, cost: int) -> dict:
        self._mask = self.simulator.applicable_mask(self.state)
        operator_mask, group_masks = self._masks(self._mask)
        return {
            "action_mask": group_masks,
            "operator_mask": operator_mask,
            "operator": operator,
            "invalid_action": invalid,
            "cost": cost,
            "goal_atoms": (self.state & self._goal_atoms).bit_count(),
            "is_success": bool(self.task.goal_reached(self.state)),
        }

    def operator_mask(self) -> np.ndarray:
        """Applicable ground operators in the current state, as a bool vector."""
        return state_to_vector(self.simulator.applicable_mask(self.state), len(self._operators)).astype(bool)

    def action_masks(self) -> np.ndarray:
        """The hook sb3-contrib's maskable agents call: for this MultiDiscrete space, the group masks
        concatenated (one entry per value of each group); the flat wrapper gives one per operator."""
        _, group_masks = self._masks(self.simulator.applicable_mask(self.state))
        return np.concatenate(group_masks).astype(bool)


class FlatActionWrapper(gym.ActionWrapper):
    """``Discrete(n_operators)`` over ground operators; ``info["action_mask"]`` is per operator."""

    def __init__(self, env: HybridEnv):
        super().__init__(env)
        self.action_space = spaces.Discrete(len(env.task.operators))

    def action(self, action):
        return self.env.unwrapped.groups.encode(int(action))

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.unwrapped.step_operator(int(action))
        info["action_mask"] = info["operator_mask"]
        return obs, reward, terminated, truncated, info

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        info["action_mask"] = info["operator_mask"]
        return obs, info

    def action_masks(self) -> np.ndarray:
        return self.env.unwrapped.operator_mask()


def make_env(domain: str = "kitchen", problem: str = "boil-water", flat: bool = False, **kwargs) -> gym.Env:
    """Build an environment from a domain and problem (names under domains/ or file paths)."""
    from hybrid.domains import resolve
    from hybrid.model import load_task

    domain_path, problem_path = resolve(domain, problem)
    env = HybridEnv(load_task(domain_path, problem_path), **kwargs)
    return FlatActionWrapper(env) if flat else env


_REGISTERED: dict[str, dict] = {
    "hybrid/Task-v0": {},
    "hybrid/BoilWater-v0": {"domain": "kitchen", "problem": "boil-water"},
    "hybrid/MakeRamen-v0": {"domain": "kitchen", "problem": "make-ramen"},
}


def register_envs() -> list[str]:
    """Register hybrid's environment ids with gymnasium (call it once; nothing happens at import).

    ``gymnasium.make("hybrid/Task-v0", domain=..., problem=...)`` then builds any task;
    ``hybrid/BoilWater-v0`` and ``hybrid/MakeRamen-v0`` are the paper's two tasks.
    """
    for env_id, kwargs in _REGISTERED.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="hybrid.env:make_env",
                kwargs=kwargs,
                max_episode_steps=None,
                disable_env_checker=False,
            )
    return list(_REGISTERED)
