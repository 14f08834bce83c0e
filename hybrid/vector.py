"""N copies of a task as a gymnasium ``VectorEnv``, stepped together by the numpy batch simulator.

:class:`HybridVectorEnv` is what ``gymnasium.vector.SyncVectorEnv`` over N :class:`~hybrid.env.HybridEnv`
would be, computed as one batch: the copies' states are one ``(N, words)`` uint64 array (see
:func:`hybrid.model.encode.pack_states`), a step is one call each to the simulator's
``applicable_batch``, ``successor_batch`` and goal test, and the rewards come from the same
:class:`~hybrid.rewards.RewardRule` as the single environment's (``ir``/``otr``/``pbr``: intermediate,
terminal, potential), so copy i's observations, rewards, terminations, truncations and masks are
those of a ``HybridEnv`` given the same actions.

Conventions (gymnasium 1.x):

* spaces: ``single_observation_space`` and ``single_action_space`` are HybridEnv's (``MultiBinary``,
  ``MultiDiscrete`` of the action groups); ``observation_space`` and ``action_space`` their batched
  versions (``gymnasium.vector.utils.batch_space``).
* autoreset: ``metadata["autoreset_mode"]``, next-step by default as gymnasium's own vector envs: the
  step after a copy ends resets it (its action is ignored; it returns the initial observation with
  reward 0, not terminated, not truncated). ``autoreset_mode="SameStep"`` resets in the step that
  ends the episode and puts the last observation in ``info["final_obs"]`` (an ``(N, atoms)`` array,
  meaningful where ``info["_final_obs"]``) and the last ``is_success``/``goal_atoms`` in
  ``info["final_info"]``; ``"Disabled"`` leaves resets to the caller
  (``reset(options={"reset_mask": ...})``).
* seeding: ``reset(seed=s)`` seeds copy i with ``s + i`` (a list seeds each copy); the copies'
  generators are :attr:`np_random` (one per copy, as SyncVectorEnv's); the dynamics are deterministic.
* ``reset(options={"state": ...})`` starts every copy, or each copy (a sequence of int bitmasks,
  None for the initial state), at a given state; with ``"reset_mask"`` only the masked copies reset.
  With derived predicates a given state's derived atoms are evaluated first, every successor's by
  the batch simulator, and ``derived_atoms`` marks those observation bits (HybridEnv's).
* ``info`` holds arrays, one row per copy: ``action_mask`` (a tuple, one ``(N, size)`` int8 array per
  group), ``operator_mask`` (``(N, operators)`` int8), ``operator`` (the ground operator applied,
  -1 for none), ``invalid_action`` (HybridEnv's codes, :data:`hybrid.env.INVALID_ACTIONS`: 0 valid, 1 not
  grounded, 2 inapplicable), ``cost`` (the action cost of the operator applied, 0 for none),
  ``goal_atoms`` and ``is_success``; with ``info=False`` only ``operator_mask``
  (what a learner reads), which is the fastest.
* ``step_rewards(actions)`` (autoreset disabled): the same step giving only the rewards,
  terminations and truncations, no observations and no info (the batched learner's step: it reads
  the packed states and operator masks themselves). Where numba is installed and the task fits
  (no derived predicates, within the simulator's byte tables, decoding by one table lookup), it
  is one compiled pass over the copies (:mod:`hybrid.vector_step`), the numpy step's numbers bit
  for bit; otherwise the numpy step.

An action that names no ground operator, or an inapplicable one, leaves the copy unchanged and pays
the step penalty, as in HybridEnv (there is no ``strict`` mode here).

Several tasks: given a sequence of tasks instead of one, copy i runs ``tasks[i % len(tasks)]``
(:attr:`HybridVectorEnv.task_of` says which). The tasks must share one grounded model, the same
atoms and the same ground operators, so that one observation and one action space serve them all:
one problem with several goals (objectives, or the goals of VEIL-500's annotated sequences) or
several initial states. Each copy has its own goal, initial state and intermediate-reward cap; a
copy i is what a HybridEnv on its own task gives.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import replace
from typing import Any, ClassVar, NamedTuple

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hybrid.env import INAPPLICABLE, INVALID_ACTIONS, NO_OPERATOR, NOT_GROUNDED, VALID, HybridEnv
from hybrid.errors import UsageError
from hybrid.model.encode import pack_states, packed_to_vectors
from hybrid.model.task import Task
from hybrid.rewards import SHAPED
from hybrid.sim import simulator_of

__all__ = ["INVALID_ACTIONS", "HybridVectorEnv"]  # INVALID_ACTIONS: HybridEnv's codes, the same here
DENSE_DECODE = 1 << 20  # group combinations up to which decoding is one table lookup


def _pack_rows(bits: np.ndarray) -> np.ndarray:
    """A (rows, n) bool array as (rows, words) uint64, bit j of a row at bit j % 64 of word j // 64."""
    packed = np.packbits(bits, axis=1, bitorder="little")
    pad = -packed.shape[1] % 8
    if pad:
        packed = np.concatenate((packed, np.zeros((len(packed), pad), dtype=np.uint8)), axis=1)
    return np.ascontiguousarray(packed).view(np.uint64)  # packbits keeps a transposed input's order


@functools.cache  # once a process, on the first compiled step
def _step_kernels():
    """:mod:`hybrid.vector_step` (importing numba), or None without numba."""
    try:
        from hybrid import vector_step
    except ImportError:  # numba comes with hybrid[learn]
        return None
    return vector_step


class _StepTables(NamedTuple):
    """What :func:`hybrid.vector_step.step_copies` reads besides the copies' rows: the
    simulator's tables and the tasks' goal clauses, built once (:meth:`HybridVectorEnv._compiled_step`)."""

    dense: np.ndarray
    goal_true: np.ndarray
    goal_false: np.ndarray
    goal_clauses: np.ndarray
    kind: int
    cap: np.ndarray  # (1,) int64: the intermediate-reward cap of every copy, where they share one


class _Step(NamedTuple):
    """What one step of all the copies gives (:meth:`HybridVectorEnv._advance`)."""

    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    success: np.ndarray  # the goal test of the states reached
    applied: np.ndarray  # the ground operator applied, NO_OPERATOR for none
    invalid: np.ndarray  # HybridEnv's invalid-action codes
    reset_any: bool  # some copies started over (next-step autoreset)


class HybridVectorEnv(VectorEnv):
    """``num_envs`` copies of ``task`` (see the module docstring); the keyword arguments are
    :class:`~hybrid.env.HybridEnv`'s."""

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        task: Task | Sequence[Task],
        num_envs: int,
        *,
        reward: str = "intermediate",
        max_steps: int = 500,
        step_penalty: float = 0.01,
        atom_reward: float = 0.1,
        goal_reward: float = 1.0,
        gamma: float = 0.9,
        cost_penalty: bool = False,
        groups: str = "typed",
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        info: bool = True,
    ):
        if num_envs < 1:
            raise UsageError(f"num_envs must be at least 1, got {num_envs}")
        try:
            mode = (
                autoreset_mode if isinstance(autoreset_mode, AutoresetMode) else AutoresetMode(autoreset_mode)
            )
        except ValueError:
            names = ", ".join(m.value for m in AutoresetMode)
            raise UsageError(
                f"unknown autoreset_mode {autoreset_mode!r}", hint=f"choose one of {names}"
            ) from None
        if reward == "heuristic":
            raise UsageError(
                "the vector environment does not compute the heuristic reward (one LM-cut per state)",
                hint="use HybridEnv for reward='heuristic', or the potential reward here",
            )
        tasks = [task] if isinstance(task, Task) else list(task)
        if not tasks:
            raise UsageError("HybridVectorEnv needs at least one task")
        task = tasks[0]
        for other in tasks[1:]:
            if other.atoms != task.atoms or other.operators != task.operators:
                raise UsageError(
                    f"tasks {task.name} and {other.name} do not share one grounded model (atoms and ground "
                    "operators differ), so one observation and action space cannot serve both",
                    hint="give tasks of one problem that differ in goal or initial state only",
                )
        # one HybridEnv per task checks the arguments and gives the spaces, groups and reward rules
        envs = [
            HybridEnv(
                t,
                reward=reward,
                max_steps=max_steps,
                step_penalty=step_penalty,
                atom_reward=atom_reward,
                goal_reward=goal_reward,
                gamma=gamma,
                cost_penalty=cost_penalty,
                groups=groups,
            )
            for t in tasks
        ]
        self.single_env = envs[0]
        self.task = task
        self.tasks = tuple(tasks)
        self.num_envs = num_envs
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.full_info = info
        self.simulator = simulator_of(task)
        self.groups = self.single_env.groups
        self.rule = self.single_env.rule
        self.cost_penalty = cost_penalty
        self._costs = task.operator_costs
        self.reward_type = reward
        self.max_steps = max_steps
        self.n_atoms = len(task.atoms)
        self.n_operators = len(task.operators)
        self.n_words = self.simulator.n_words
        self.single_observation_space = self.single_env.observation_space
        self.derived_atoms = self.single_env.derived_atoms  # observation bits the axioms compute
        self.single_action_space = self.single_env.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

        words = self.n_words
        # copy i runs tasks[i % T]: its goal atoms, initial state and reward cap, one row each
        self.task_of = np.arange(num_envs, dtype=np.int64) % len(tasks)
        self._goal_tests = [self.simulator] + [simulator_of(t) for t in tasks[1:]]
        self._goal_words = pack_states([tasks[j].goal_atoms for j in self.task_of], words)
        self._initial = pack_states([tasks[j].initial_state for j in self.task_of], words)
        if len(tasks) > 1:
            caps = np.array([e.rule.cap for e in envs], dtype=np.int64)
            self.rule = replace(self.rule, cap=caps[self.task_of])
        # decoding group vectors: a mixed-radix key of the groups a schema uses, searched among the
        # operators' keys
        sizes = np.array([max(1, s) for s in self.groups.sizes], dtype=np.int64)
        self._sizes = sizes
        self._arity = np.array(self.groups.schema_arity, dtype=np.int64)
        self._radix = np.concatenate(([1], np.cumprod(sizes[:-1]))).astype(np.int64)
        if float(np.prod(sizes.astype(np.float64))) >= 2.0**62:
            raise UsageError(f"task {task.name}'s action groups are too large to decode as one key")
        codes = self.groups.operator_codes
        keys = (np.maximum(codes, 0) * self._radix).sum(axis=1)
        order = np.argsort(keys, kind="stable")
        self._sorted_keys = keys[order]
        self._sorted_operators = order.astype(np.int64)
        # up to DENSE_DECODE combinations, one table lookup: every combination -> its operator
        self._dense = None
        combinations = int(np.prod(sizes))
        if combinations <= DENSE_DECODE:
            every = (np.arange(combinations)[:, None] // self._radix) % sizes
            self._dense = self._decode_keys(every)
        # each group value's operators as packed words: a value is allowed when one of them is
        # applicable (an AND of words, no matrix product: BLAS threads cost more than they give here)
        matrix = np.concatenate(self.groups.group_masks_of_operators, axis=1)  # (operators, values)
        self._value_words = _pack_rows(matrix.T)
        self._group_splits = np.cumsum([m.shape[1] for m in self.groups.group_masks_of_operators])[:-1]

        n = num_envs
        self._states = self._initial.copy()
        self._rows = np.arange(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._seen = np.zeros((n, words), dtype=np.uint64)
        self._paid = np.zeros(n, dtype=np.int64)
        self._applicable = np.zeros((n, self.n_operators), dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        self._copy_random: list[np.random.Generator] = []
        self._copy_seeds: list[int | None] = []
        self._started = False

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every copy, or those in ``options["reset_mask"]``; see the module docstring."""
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise UsageError(f"reset got {len(seeds)} seeds for {n} copies")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_:
                raise UsageError(f"options['reset_mask'] must be a bool array of shape ({n},)")
        if seed is not None and isinstance(seed, int | np.integer):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        if not self._copy_random:
            self._copy_random = [seeding.np_random(s)[0] for s in seeds]
            self._copy_seeds = [s for s in seeds]
        for i in np.flatnonzero(mask):
            if seeds[i] is not None:
                self._copy_random[i], self._copy_seeds[i] = seeding.np_random(seeds[i])
        self._reset_rows(mask, self._start_states(options.get("state"), mask))
        self._started = True
        return self._observations(), self._info(np.full(n, -1), np.zeros(n, dtype=np.int8))

    def step(self, actions):
        """One step of every copy: ``actions`` is ``(N, groups)`` (a batched MultiDiscrete sample)."""
        return self.step_operators(self.decode(actions))

    def step_operators(self, operators):
        """``step`` with each copy's ground operator index instead of a group vector (-1: none)."""
        step = self._advance(operators)
        n, applied, invalid = self.num_envs, step.applied, step.invalid
        rewards, terminated, truncated = step.rewards, step.terminated, step.truncated
        info_extra: dict[str, Any] = {}
        ended = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if ended.any():
                info_extra["final_obs"] = self._observations()
                info_extra["_final_obs"] = ended.copy()
                info_extra["final_info"] = {
                    "is_success": step.success & ended,
                    "goal_atoms": np.where(ended, self._count(self._states & self._goal_words), 0),
                }
                info_extra["_final_info"] = ended.copy()
                self._reset_rows(ended, self._initial)
                applied = np.where(ended, NO_OPERATOR, applied)  # these copies' info is their reset's
                invalid[ended] = VALID
            self._autoreset = np.zeros(n, dtype=bool)
        else:
            self._autoreset = ended
        reset_any = step.reset_any or "final_obs" in info_extra
        info = self._info(applied, invalid, None if reset_any else step.success)
        info.update(info_extra)
        return self._observations(), rewards, terminated, truncated, info

    def step_rewards(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``step`` as a learner reads it, with autoreset disabled: the rewards, terminated and
        truncated arrays only (no observations, no info); the copies' packed states and operator
        masks are then :attr:`states` and :attr:`operator_masks`. The same step as :meth:`step`'s."""
        if self.autoreset_mode != AutoresetMode.DISABLED:
            raise UsageError("step_rewards needs autoreset_mode='Disabled'", hint="use step()")
        tables = self._compiled_step()
        if tables is not None:
            stepped = self._step_compiled(tables, actions)
            if stepped is not None:
                return stepped
        step = self._advance(self.decode(actions))
        self._autoreset = step.terminated | step.truncated
        self._applicable = self.simulator.applicable_batch(self._states)
        return step.rewards, step.terminated, step.truncated

    def _compiled_step(self) -> _StepTables | None:
        """The compiled step's tables, built on first use; None where the numpy step serves (no
        numba, derived predicates, no byte tables, no one-lookup decoding, the heuristic reward)."""
        if getattr(self, "_step_tables", False) is not False:  # built (or refused) before
            return self._step_tables
        sim, kernels = self.simulator, _step_kernels()
        self._step_tables = None
        if kernels is None or sim.derives or sim._tables is None or self._dense is None:
            return None
        if self.reward_type not in kernels.REWARD_KINDS:
            return None
        words = self.n_words
        goals = [test._goal_words for test in self._goal_tests]
        clauses = max(len(g) for g in goals)
        goal_true = np.zeros((len(goals), max(clauses, 1), words), dtype=np.uint64)
        goal_false = np.zeros_like(goal_true)
        for t, goal in enumerate(goals):
            for c, (true, false) in enumerate(goal):
                goal_true[t, c], goal_false[t, c] = true, false
        counts = np.array([len(g) for g in goals], dtype=np.int64)
        kind = kernels.REWARD_KINDS[self.reward_type]
        cap = np.array([self.rule.cap if isinstance(self.rule.cap, int | np.integer) else 0], dtype=np.int64)
        self._step_tables = _StepTables(
            self._dense.astype(np.int64), goal_true, goal_false, counts, kind, cap
        )
        return self._step_tables

    def _step_compiled(
        self, tables: _StepTables, actions
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """:meth:`step_rewards` as one compiled pass (:mod:`hybrid.vector_step`); None, with nothing
        changed, where a group value is out of range (the numpy step decodes those)."""
        if not self._started:
            raise UsageError("step before reset", hint="call reset() first")
        n, sim, rule, kernels = self.num_envs, self.simulator, self.rule, _step_kernels()
        actions = np.ascontiguousarray(actions, dtype=np.int64).reshape(n, len(self._sizes))
        states = np.empty_like(self._states)
        applicable = np.empty_like(self._applicable)
        rewards = np.empty(n, dtype=np.float64)
        terminated = np.empty(n, dtype=bool)
        truncated = np.empty(n, dtype=bool)
        caps = tables.cap if isinstance(rule.cap, int | np.integer) else rule.cap  # one for all, or a copy's
        ended = self._autoreset.copy()
        done = kernels.step_copies(
            actions, self._rows, True, self._radix, self._sizes, tables.dense,
            self._states, self._applicable, self._steps, self._seen, self._paid,
            self._goal_words, self.task_of, tables.goal_true, tables.goal_false, tables.goal_clauses, caps,
            sim.add_words, sim.delete_words, sim._cond_start, sim._cond_count,
            sim.cond_true, sim.cond_false, sim.cond_add, sim.cond_delete,
            sim._table_words, sim._table_bytes, sim.entry_operator_array,
            tables.kind, float(rule.step_penalty), float(rule.atom_reward), float(rule.goal_reward),
            float(rule.gamma), self.max_steps, self.cost_penalty, self._costs,
            ended, states, applicable, rewards, terminated, truncated,
        )  # fmt: skip
        if done == kernels.OUT_OF_RANGE:
            return None
        if done == kernels.ENDED:  # as _advance refuses
            raise UsageError(
                f"copies {np.flatnonzero(self._autoreset).tolist()} have ended and autoreset is disabled",
                hint="reset them with reset(options={'reset_mask': ...})",
            )
        self._states, self._applicable, self._autoreset = states, applicable, ended
        return rewards, terminated, truncated

    def _advance(self, operators) -> _Step:
        """The step itself: every copy's successor (or its next-step reset), reward, termination
        and truncation; the copies' states, step counts and intermediate rewards move on."""
        if not self._started:
            raise UsageError("step before reset", hint="call reset() first")
        n = self.num_envs
        operators = np.asarray(operators, dtype=np.int64).reshape(n)
        resetting = self._autoreset
        reset_any = bool(resetting.any())
        if self.autoreset_mode == AutoresetMode.DISABLED and reset_any:
            raise UsageError(
                f"copies {np.flatnonzero(resetting).tolist()} have ended and autoreset is disabled",
                hint="reset them with reset(options={'reset_mask': ...})",
            )
        known = (operators >= 0) & (operators < self.n_operators)
        safe = np.where(known, operators, 0)
        valid = known & self._applicable[self._rows, safe]
        if reset_any:
            valid &= ~resetting
        invalid = np.where(known, INAPPLICABLE, NOT_GROUNDED).astype(np.int8)
        invalid[valid] = VALID
        before = self._states
        after = np.where(valid[:, None], self.simulator.successor_batch(before, safe), before)
        self._states = after
        self._steps += 1
        success = self._goal_reached(after)
        terminated = valid & success
        goal = self._goal_words
        potential_before = potential_after = 0.0  # read only by the shaped rewards
        if self.rule.kind in SHAPED:
            potential_before = self.rule.potential(self._count(before & goal))
            potential_after = self.rule.potential(self._count(after & goal))
        paid = 0
        if self.reward_type == "intermediate":
            paying = valid & ~terminated
            new = after & goal & ~self._seen
            paid = self.rule.paid_now(self._count(new), self._paid) * paying
            self._seen = np.where(paying[:, None], self._seen | new, self._seen)
            self._paid = self._paid + paid
        penalties = np.where(valid, self._costs[safe], 1) if self.cost_penalty else 1
        rewards = np.asarray(
            self.rule.reward(valid, terminated, potential_before, potential_after, paid, penalties),
            dtype=np.float64,
        )
        truncated = ~terminated & (self._steps >= self.max_steps)
        applied = np.where(valid, operators, NO_OPERATOR)
        if reset_any:  # next-step autoreset: these copies start over instead
            self._reset_rows(resetting, self._initial)
            rewards[resetting] = 0.0
            terminated = terminated & ~resetting
            truncated = truncated & ~resetting
            invalid[resetting] = VALID
        return _Step(rewards, terminated, truncated, success, applied, invalid, reset_any)

    # -- the copies ---------------------------------------------------------------------------
    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """Each copy's generator (seeded by ``reset(seed=...)``)."""
        return tuple(self._copy_random)

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        return tuple(self._copy_seeds)

    @property
    def states(self) -> np.ndarray:
        """The copies' states, packed: ``(N, words)`` uint64 (a copy)."""
        return self._states.copy()

    @property
    def operator_masks(self) -> np.ndarray:
        """Applicable ground operators in each copy's state: ``(N, operators)`` bool (a copy)."""
        return self._applicable.copy()

    def keep(self, copies: Sequence[int]) -> None:
        """Keep only ``copies`` (in that order), each with its state and episode so far; the others
        are dropped (a learner whose agents leave its batch)."""
        index = np.asarray(copies, dtype=np.int64)
        if not len(index) or index.min() < 0 or index.max() >= self.num_envs:
            raise UsageError(f"keep needs copies among 0..{self.num_envs - 1}, got {list(copies)}")
        for name in (
            "_states",
            "_steps",
            "_seen",
            "_paid",
            "_applicable",
            "_autoreset",
            "_goal_words",
            "_initial",
        ):
            setattr(self, name, getattr(self, name)[index])
        self.task_of = self.task_of[index]
        if len(self.tasks) > 1:
            self.rule = replace(self.rule, cap=self.rule.cap[index])
        if self._copy_random:
            self._copy_random = [self._copy_random[i] for i in index]
            self._copy_seeds = [self._copy_seeds[i] for i in index]
        self.num_envs = len(index)
        self._rows = np.arange(self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def decode(self, actions) -> np.ndarray:
        """Group vectors ``(N, groups)`` -> ground operator indices (-1: the combination names none);
        only the groups the chosen schema uses are read, as :meth:`ActionGroups.decode` does."""
        actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs, len(self._sizes))
        if self._dense is None:
            return self._decode_keys(actions)
        in_range = ((actions >= 0) & (actions < self._sizes)).all(axis=1)
        out = self._dense[(np.where(in_range[:, None], actions, 0) * self._radix).sum(axis=1)]
        if not in_range.all():  # a value out of range matters only in a group the schema uses
            out[~in_range] = self._decode_keys(actions[~in_range])
        return out

    def _decode_keys(self, actions: np.ndarray) -> np.ndarray:
        """:meth:`decode` by searching the mixed-radix key of the used groups among the operators'."""
        schema = actions[:, 0]
        known = (schema >= 0) & (schema < len(self._arity))
        arity = self._arity[np.where(known, schema, 0)]
        used = np.arange(len(self._sizes))[None, :] <= arity[:, None]
        in_range = ((actions >= 0) & (actions < self._sizes)) | ~used
        known &= in_range.all(axis=1)
        keys = (np.where(used, actions, 0) * self._radix).sum(axis=1)
        at = np.minimum(np.searchsorted(self._sorted_keys, keys), len(self._sorted_keys) - 1)
        found = known & (self._sorted_keys[at] == keys)
        return np.where(found, self._sorted_operators[at], -1)

    def _start_states(self, state, mask: np.ndarray) -> np.ndarray:
        """The packed start state of each copy (options["state"]: one int, or one per copy)."""
        n = self.num_envs
        if state is None:
            return self._initial
        per_copy = [state] * n if isinstance(state, int | np.integer) else list(state)
        if len(per_copy) != n:
            raise UsageError(f"options['state'] has {len(per_copy)} states for {n} copies")
        ints = []
        for i, s in enumerate(per_copy):
            if s is None or not mask[i]:
                ints.append(self.tasks[self.task_of[i]].initial_state)
                continue
            s = int(s)
            if s < 0 or s >= 1 << self.n_atoms:
                raise UsageError(f"options['state'][{i}] is not a state of {self.task.name}")
            ints.append(self.tasks[self.task_of[i]].derive(s))  # its derived atoms (no-op without)
        return pack_states(ints, self.n_words)

    def _reset_rows(self, mask: np.ndarray, starts: np.ndarray) -> None:
        self._states = np.where(mask[:, None], starts, self._states)
        self._steps = np.where(mask, 0, self._steps)
        self._seen = np.where(mask[:, None], self._states & self._goal_words, self._seen)
        self._paid = np.where(mask, 0, self._paid)
        self._autoreset = self._autoreset & ~mask

    def _goal_reached(self, states: np.ndarray) -> np.ndarray:
        """Each copy's goal test, on its own task's goal."""
        if len(self.tasks) == 1:
            return self.simulator.goal_reached_batch(states)
        out = np.zeros(len(states), dtype=bool)
        for j, test in enumerate(self._goal_tests):
            rows = self.task_of == j
            if rows.any():
                out[rows] = test.goal_reached_batch(states[rows])
        return out

    def _observations(self) -> np.ndarray:
        return packed_to_vectors(self._states, self.n_atoms)

    def _count(self, words: np.ndarray) -> np.ndarray:
        """Set bits per row of a (N, words) array, as int64."""
        if self.n_words == 1:
            return np.bitwise_count(words[:, 0]).astype(np.int64)
        return np.bitwise_count(words).sum(axis=1, dtype=np.int64)

    def _info(
        self, operators: np.ndarray, invalid: np.ndarray, success: np.ndarray | None = None
    ) -> dict[str, Any]:
        self._applicable = self.simulator.applicable_batch(self._states)
        operator_mask = self._applicable.view(np.int8).copy()
        if not self.full_info:
            return {"operator_mask": operator_mask}
        by_group = (_pack_rows(self._applicable)[:, None, :] & self._value_words[None, :, :]).any(axis=2)
        return {
            "action_mask": tuple(g.view(np.int8) for g in np.split(by_group, self._group_splits, axis=1)),
            "operator_mask": operator_mask,
            "operator": np.asarray(operators, dtype=np.int64),
            "invalid_action": invalid,
            "cost": np.where(operators >= 0, self._costs[np.maximum(operators, 0)], 0),
            "goal_atoms": self._count(self._states & self._goal_words),
            "is_success": self._goal_reached(self._states) if success is None else success,
        }
