"""The vector environment's learner step as one compiled pass over the copies (numba).

:meth:`hybrid.vector.HybridVectorEnv.step_rewards` is a dozen numpy calls a step on a few dozen
rows: decoding the group vectors, the successors with their conditional effects, the goal test, the
goal-atom counts, the reward rule's terms and the next states' applicable operators. On the small
tasks the learner trains on, each call's fixed cost is most of the step. :func:`step_copies` does
the same work in one loop over the copies, with the same tables (the simulator's byte tables, its
add, delete and conditional-effect words, the decoding table) and the same floating-point
operations in the same order as :class:`hybrid.rewards.RewardRule`'s, so its rewards, states and
masks are the numpy step's bit for bit (tests/test_vector.py steps both ways).

The numpy step stays the reference and serves what this pass does not take: tasks with derived
predicates, tasks too large for the byte tables, decoding beyond one table lookup, group values
out of range, and a machine without numba (see ``HybridVectorEnv._compiled_step``).

This module imports numba when it is first imported (the vector environment imports it on its
first compiled step, so loading the package does not pay numba's import).
"""

from __future__ import annotations

import numpy as np
from numba import njit

INTERMEDIATE, TERMINAL, POTENTIAL = 0, 1, 2  # the reward kinds this pass computes
STEPPED, ENDED, OUT_OF_RANGE = 0, 1, 2  # what step_copies did
REWARD_KINDS = {"intermediate": INTERMEDIATE, "terminal": TERMINAL, "potential": POTENTIAL}

_ZERO = np.uint64(0)
_ONE = np.uint64(1)
_BYTE = np.uint64(0xFF)


@njit(cache=True, inline="always")
def _set_bits(word: np.uint64) -> int:
    count = 0
    while word:
        word &= word - _ONE
        count += 1
    return count


@njit(cache=True)
def step_copies(
    actions,  # (n, groups) int64: the group vectors (decode=True) ...
    operators,  # (n,) int64: ... or the ground operators already decoded (decode=False)
    decode,
    radix,  # (groups,) int64 and sizes (groups,): the mixed-radix key of a group vector
    sizes,
    dense,  # (combinations,) int64: every key's operator, -1 for none
    states,  # (n, words) uint64: the copies' states before; read only
    applicable,  # (n, operators) bool: the ground operators applicable in them; read only
    steps,  # (n,) int64, seen (n, words) uint64, paid (n,) int64: the episodes so far, updated here
    seen,
    paid,
    goal_words,  # (n, words) uint64: each copy's goal atoms
    task_of,  # (n,) int64: each copy's task, whose goal clauses are
    goal_true,  # (tasks, clauses, words) uint64: atoms each clause requires ...
    goal_false,  # ... and forbids
    goal_clauses,  # (tasks,) int64: how many clauses each task's goal has
    caps,  # (n,) int64: each copy's intermediate-reward cap, or (1,): every copy's
    add_words,  # (operators, words) uint64 and delete_words: the operators' unconditional effects
    delete_words,
    cond_start,  # (operators,) int64 and cond_count: each operator's conditional effects in ...
    cond_count,
    cond_true,  # (effects, words) uint64: ... their conditions and effects
    cond_false,
    cond_add,
    cond_delete,
    table_words,  # (chunks, 256, entry words) uint64: the clauses each byte value of a chunk rules out
    table_bytes,  # (chunks,) int64: the state byte each chunk reads
    entry_operator,  # (entries,) int64: each precondition clause's operator
    kind,  # REWARD_KINDS
    step_penalty,
    atom_reward,
    goal_reward,
    gamma,
    max_steps,
    cost_penalty,
    costs,  # (operators,) int64: action costs
    ended,  # (n,) bool: the copies whose episode ended in the step before; set to this step's
    new_states,  # outputs: (n, words) uint64, (n, operators) bool, (n,) float64, bool, bool
    new_applicable,
    rewards,
    terminated,
    truncated,
) -> int:
    """One step of every copy (see the module docstring): STEPPED; or, with nothing written or
    updated, ENDED where a copy's episode has ended (the caller refuses the step) and OUT_OF_RANGE
    where some group value is out of range (the numpy step decodes those)."""
    n, words = states.shape
    n_groups = radix.shape[0]
    n_operators = applicable.shape[1]
    n_entries = entry_operator.shape[0]
    entry_words = table_words.shape[2]
    for i in range(n):
        if ended[i]:
            return ENDED
    if decode:
        for i in range(n):
            for g in range(n_groups):
                if actions[i, g] < 0 or actions[i, g] >= sizes[g]:
                    return OUT_OF_RANGE
    blocked = np.zeros(entry_words, dtype=np.uint64)
    add = np.zeros(words, dtype=np.uint64)
    delete = np.zeros(words, dtype=np.uint64)
    for i in range(n):
        if decode:
            key = 0
            for g in range(n_groups):
                key += actions[i, g] * radix[g]
            operator = dense[key]
        else:
            operator = operators[i]
        known = operator >= 0 and operator < n_operators
        safe = operator if known else 0
        valid = known and applicable[i, safe]
        # the successor: the operator's effects, its conditional ones read in the state before
        for w in range(words):
            add[w] = add_words[safe, w] if valid else _ZERO
            delete[w] = delete_words[safe, w] if valid else _ZERO
        if valid:
            for e in range(cond_start[safe], cond_start[safe] + cond_count[safe]):
                fires = True
                for w in range(words):
                    s = states[i, w]
                    if (s & cond_true[e, w]) != cond_true[e, w] or (s & cond_false[e, w]) != _ZERO:
                        fires = False
                        break
                if fires:
                    for w in range(words):
                        add[w] |= cond_add[e, w]
                        delete[w] |= cond_delete[e, w]
        for w in range(words):
            new_states[i, w] = (states[i, w] & ~delete[w]) | add[w]
        steps[i] += 1
        # the goal test: some clause of the copy's goal holds
        task = task_of[i]
        success = False
        for c in range(goal_clauses[task]):
            holds = True
            for w in range(words):
                s = new_states[i, w]
                if (s & goal_true[task, c, w]) != goal_true[task, c, w] or (
                    s & goal_false[task, c, w]
                ) != _ZERO:
                    holds = False
                    break
            if holds:
                success = True
                break
        reached = valid and success
        # the reward, term by term as RewardRule.reward adds them
        penalty = float(costs[safe]) if (cost_penalty and valid) else 1.0
        reward = -step_penalty * penalty
        if kind == POTENTIAL:
            before = 0
            after = 0
            for w in range(words):
                before += _set_bits(states[i, w] & goal_words[i, w])
                after += _set_bits(new_states[i, w] & goal_words[i, w])
            potential_after = gamma * (atom_reward * after) * (0.0 if reached else 1.0)
            reward = reward + (potential_after - atom_reward * before)
        reward = reward + goal_reward * (1.0 if reached else 0.0)
        if kind == INTERMEDIATE:
            paying = valid and not reached
            new = 0
            for w in range(words):
                new += _set_bits(new_states[i, w] & goal_words[i, w] & ~seen[i, w])
            cap = caps[i] if caps.shape[0] > 1 else caps[0]
            now = max(0, min(new, cap - paid[i])) if paying else 0
            if paying:
                for w in range(words):
                    seen[i, w] |= new_states[i, w] & goal_words[i, w]
            paid[i] += now
            reward = reward + (atom_reward * now) * (1.0 if paying else 0.0)
        rewards[i] = reward
        terminated[i] = reached
        truncated[i] = (not reached) and steps[i] >= max_steps
        ended[i] = terminated[i] or truncated[i]
        # the applicable operators of the state reached: the byte tables' blocked clauses
        for e in range(entry_words):
            blocked[e] = _ZERO
        for chunk in range(table_bytes.shape[0]):
            byte = table_bytes[chunk]
            value = (new_states[i, byte >> 3] >> np.uint64((byte & 7) * 8)) & _BYTE
            for e in range(entry_words):
                blocked[e] |= table_words[chunk, value, e]
        for entry in range(n_entries):
            open_entry = ((blocked[entry >> 6] >> np.uint64(entry & 63)) & _ONE) == _ZERO
            if entry < n_operators:
                new_applicable[i, entry] = open_entry
            elif open_entry:
                new_applicable[i, entry_operator[entry]] = True
    return STEPPED
