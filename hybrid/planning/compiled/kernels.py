"""The numba kernels of the compiled A* (see :mod:`hybrid.planning.compiled`, which drives them).

Imported only when the compiled core runs: importing this module imports numba. Every function is
compiled with ``cache=True``, so a later process loads the machine code instead of compiling it.
"""

from __future__ import annotations

import numba
import numpy as np

from hybrid.planning.compiled.codes import (
    _COUNTER,
    _EVALUATIONS,
    _EXHAUSTED,
    _EXPANDED,
    _FOUND,
    _GROW,
    _GROW_LANDMARKS,
    _HEAP_SIZE,
    _N_STATES,
    _NODE_LIMIT,
    _PRUNE_APPLICABLE,
    _PRUNE_CALLS,
    _PRUNE_KEPT,
    _PRUNE_OFF_AFTER,
    _SECOND_EVALUATIONS,
    _SOLVED,
    _STAMP,
    _TIME_CHECK,
    INF,
    PARTIAL,
    UNKNOWN,
)

jit = numba.njit(cache=True, nogil=True)
one = np.uint64(1)


@jit
def hash_words(pool, index):
    """A state's hash: its words folded in, then murmur3's 64-bit finaliser (every bit mixed)."""
    h = np.uint64(14695981039346656037)
    for k in range(pool.shape[1]):
        h = (h ^ pool[index, k]) * np.uint64(1099511628211)
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xFF51AFD7ED558CCD)
    h ^= h >> np.uint64(33)
    h *= np.uint64(0xC4CEB9FE1A85EC53)
    h ^= h >> np.uint64(33)
    return h


@jit
def same(pool, i, j):
    for k in range(pool.shape[1]):  # noqa: SIM110 (a loop compiles to the tightest code)
        if pool[i, k] != pool[j, k]:
            return False
    return True


@jit
def find_or_slot(table, pool, index):
    """The stored state equal to pool[index] (its index), or -1 - the free slot for it."""
    mask = np.uint64(table.shape[0] - 1)
    slot = hash_words(pool, index) & mask
    while True:
        held = table[slot]
        if held < 0:
            return -1 - np.int64(slot)
        if same(pool, held, index):
            return held
        slot = (slot + one) & mask


@jit
def rehash(table, pool, n_states):
    table[:] = -1
    mask = np.uint64(table.shape[0] - 1)
    for i in range(n_states):
        slot = hash_words(pool, i) & mask
        while table[slot] >= 0:
            slot = (slot + one) & mask
        table[slot] = i


@jit
def holds(state, pos, neg, row):
    for k in range(state.shape[0]):
        if state[k] & pos[row, k] != pos[row, k] or state[k] & neg[row, k]:
            return False
    return True


@jit
def goal_reached(state, goal_pos, goal_neg):
    for c in range(goal_pos.shape[0]):  # noqa: SIM110
        if holds(state, goal_pos, goal_neg, c):
            return True
    return False


@jit
def derive(state, model, agenda):
    """``state`` (in place) with its derived atoms computed again from its other atoms, as
    AxiomEvaluator: stratum by stratum from false, every rule of the stratum once, then the rules
    whose positive condition reads an atom just derived (``agenda``: room for every atom)."""
    derived, stratum_start, head, rule_true, rule_false = (
        model[13],
        model[14],
        model[15],
        model[16],
        model[17],
    )
    trigger_start, triggers = model[18], model[19]
    for k in range(state.shape[0]):
        state[k] &= ~derived[k]
    for level in range(stratum_start.shape[0] - 1):
        waiting = 0
        for rule in range(stratum_start[level], stratum_start[level + 1]):
            atom = head[rule]
            word, bit = atom >> 6, one << np.uint64(atom & 63)
            if not state[word] & bit and holds(state, rule_true, rule_false, rule):
                state[word] |= bit
                agenda[waiting] = atom
                waiting += 1
        while waiting:
            waiting -= 1
            just_derived = agenda[waiting]
            for t in range(trigger_start[just_derived], trigger_start[just_derived + 1]):
                rule = triggers[t]
                atom = head[rule]
                word, bit = atom >> 6, one << np.uint64(atom & 63)
                if not state[word] & bit and holds(state, rule_true, rule_false, rule):
                    state[word] |= bit
                    agenda[waiting] = atom
                    waiting += 1


# the open list: entries (key, -g, counter, state) in parallel arrays, a binary heap
@jit
def before(hk, hg, hc, i, j):
    if hk[i] != hk[j]:
        return hk[i] < hk[j]
    if hg[i] != hg[j]:
        return hg[i] < hg[j]
    return hc[i] < hc[j]


@jit
def swap(hk, hg, hc, hs, i, j):
    hk[i], hk[j] = hk[j], hk[i]
    hg[i], hg[j] = hg[j], hg[i]
    hc[i], hc[j] = hc[j], hc[i]
    hs[i], hs[j] = hs[j], hs[i]


@jit
def heap_push(hk, hg, hc, hs, size, key, negative_g, counter, state):
    i = size
    hk[i], hg[i], hc[i], hs[i] = key, negative_g, counter, state
    while i > 0:
        parent = (i - 1) >> 1
        if before(hk, hg, hc, i, parent):
            swap(hk, hg, hc, hs, i, parent)
            i = parent
        else:
            break
    return size + 1


@jit
def heap_pop(hk, hg, hc, hs, size):
    """Moves the least entry to position size - 1; returns the new size."""
    last = size - 1
    swap(hk, hg, hc, hs, 0, last)
    i = 0
    while True:
        left = 2 * i + 1
        if left >= last:
            break
        child = left
        if left + 1 < last and before(hk, hg, hc, left + 1, left):
            child = left + 1
        if before(hk, hg, hc, child, i):
            swap(hk, hg, hc, hs, i, child)
            i = child
        else:
            break
    return last


# a min-heap of (cost, atom) for hmax and LM-cut's updates, grown as needed
@numba.njit(cache=True, nogil=True, inline="always")  # inlined in numba's IR: the same code as written out
def sift_up(keys, values, i):
    """The heap's entry at ``i`` moved up past every parent with a greater (key, value)."""
    while i > 0:
        parent = (i - 1) >> 1
        if keys[i] < keys[parent] or (keys[i] == keys[parent] and values[i] < values[parent]):
            keys[i], keys[parent] = keys[parent], keys[i]
            values[i], values[parent] = values[parent], values[i]
            i = parent
        else:
            break


@jit
def cost_add(keys, values, size, key, value):
    """(key, value) into the heap, in arrays known to have room (hmax_pass's: each atom queued once
    at the start and each relaxed action's adds once): the new size."""
    keys[size], values[size] = key, value
    sift_up(keys, values, size)
    return size + 1


@jit
def cost_push(keys, values, size, key, value):
    """(key, value) into the heap, its arrays doubled first when full (lower's pushes): the arrays,
    maybe new ones, and the new size."""
    if size == keys.shape[0]:
        grown_keys = np.empty(2 * size, dtype=np.int64)
        grown_values = np.empty(2 * size, dtype=np.int64)
        grown_keys[:size] = keys
        grown_values[:size] = values
        keys, values = grown_keys, grown_values
    keys[size], values[size] = key, value
    sift_up(keys, values, size)
    return keys, values, size + 1


@jit
def cost_pop(keys, values, size):
    key, value = keys[0], values[0]
    last = size - 1
    keys[0], values[0] = keys[last], values[last]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= last:
            break
        child = left
        if left + 1 < last and (
            keys[left + 1] < keys[left] or (keys[left + 1] == keys[left] and values[left + 1] < values[left])
        ):
            child = left + 1
        if keys[child] < keys[i] or (keys[child] == keys[i] and values[child] < values[i]):
            keys[i], keys[child] = keys[child], keys[i]
            values[i], values[child] = values[child], values[i]
            i = child
        else:
            break
    return key, value, last


@jit
def hmax_pass(state, relaxed, budget, cost, chosen, pre_max, scratch):
    """hmax of every relaxed atom from ``state`` (Dijkstra), each reached action's chosen
    precondition (the lowest atom of highest hmax) and that hmax, as RelaxedTask._hmax.
    ``scratch``: LM-cut's scratch arrays; 10 and 11 hold the queue of (cost, atom) pairs, with room
    for every push of one pass (returning grown arrays from every push was half of hmax's time), 12
    the actions' counts of unreached preconditions."""
    pre_start, pre, add_start, add, owner = relaxed[0], relaxed[1], relaxed[2], relaxed[3], relaxed[4]
    consumers_start, consumers = relaxed[6], relaxed[7]
    negated_source, negated_atom, sizes = relaxed[12], relaxed[13], relaxed[14]
    keys, values, remaining = scratch[10], scratch[11], scratch[12]
    n_actions = owner.shape[0]
    for a in range(n_actions):
        remaining[a] = pre_start[a + 1] - pre_start[a]
        chosen[a] = -1
        pre_max[a] = INF
    cost[:] = INF
    size = 0
    for word in range(state.shape[0]):
        bits = state[word]
        while bits:
            low = bits & (~bits + one)
            bits ^= low
            atom = word * 64 + lowest_bit(low)
            cost[atom] = 0
            size = cost_add(keys, values, size, 0, atom)
    for k in range(negated_source.shape[0]):
        source = negated_source[k]
        if not (state[source >> 6] >> np.uint64(source & 63)) & one:
            cost[negated_atom[k]] = 0
            size = cost_add(keys, values, size, 0, negated_atom[k])
    cost[sizes[2]] = 0
    size = cost_add(keys, values, size, 0, sizes[2])
    while size:
        level, p, size = cost_pop(keys, values, size)
        if cost[p] != level:
            continue
        for i in range(consumers_start[p], consumers_start[p + 1]):
            a = consumers[i]
            remaining[a] -= 1
            if remaining[a]:
                continue
            best = pre[pre_start[a]]
            for j in range(pre_start[a], pre_start[a + 1]):
                if cost[pre[j]] == level:
                    best = pre[j]
                    break
            chosen[a] = best
            pre_max[a] = level
            reach = level + budget[owner[a]]
            for j in range(add_start[a], add_start[a + 1]):
                q = add[j]
                if cost[q] > reach:
                    cost[q] = reach
                    size = cost_add(keys, values, size, reach, q)


@jit
def lower(relaxed, cost, chosen, pre_max, budget, lowered, n_lowered, scratch):
    """hmax after the owners ``lowered[:n_lowered]`` got cheaper (RelaxedTask._lower); ``scratch``
    is hmax_pass's (unused here: a few pushes, in a heap grown as needed)."""
    pre_start, pre, add_start, add, owner = relaxed[0], relaxed[1], relaxed[2], relaxed[3], relaxed[4]
    consumers_start, consumers, owned_start, owned = relaxed[6], relaxed[7], relaxed[10], relaxed[11]
    keys = np.empty(64, dtype=np.int64)
    values = np.empty(64, dtype=np.int64)
    size = 0
    for k in range(n_lowered):
        o = lowered[k]
        for i in range(owned_start[o], owned_start[o + 1]):
            a = owned[i]
            if chosen[a] < 0:
                continue
            reach = pre_max[a] + budget[o]
            for j in range(add_start[a], add_start[a + 1]):
                q = add[j]
                if reach < cost[q]:
                    cost[q] = reach
                    keys, values, size = cost_push(keys, values, size, reach, q)
    while size:
        level, q, size = cost_pop(keys, values, size)
        if cost[q] != level:
            continue
        for i in range(consumers_start[q], consumers_start[q + 1]):
            a = consumers[i]
            if chosen[a] != q:
                continue  # q is not a's costliest precondition: a's hmax is unchanged
            best, best_cost = q, np.int64(-1)
            for j in range(pre_start[a], pre_start[a + 1]):
                if cost[pre[j]] > best_cost:
                    best, best_cost = pre[j], cost[pre[j]]
            chosen[a] = best
            if best_cost < pre_max[a]:
                pre_max[a] = best_cost
                reach = best_cost + budget[owner[a]]
                for j in range(add_start[a], add_start[a + 1]):
                    r = add[j]
                    if reach < cost[r]:
                        cost[r] = reach
                        keys, values, size = cost_push(keys, values, size, reach, r)


@jit
def outside_zone(relaxed, atom, cut, mark, cost, goal_cost, chosen, seen, stack, seen_stamp, stamp):
    """Whether ``atom`` is reachable from the state outside the goal zone, as
    RelaxedTask._outside_zone (``seen_stamp[p] == stamp``: p is in this search's seen set)."""
    achievers_start, achievers = relaxed[8], relaxed[9]
    seen_stamp[atom] = stamp
    seen[0] = atom
    n_seen = 1
    stack[0] = atom
    depth = 1
    while depth:
        depth -= 1
        q = stack[depth]
        for i in range(achievers_start[q], achievers_start[q + 1]):
            p = chosen[achievers[i]]
            if p < 0 or seen_stamp[p] == stamp:
                continue
            known = mark[p]
            if known == cut or known == cut + 2:
                continue
            if known == cut + 1 or cost[p] < goal_cost:
                mark[atom] = cut + 1
                return True
            seen_stamp[p] = stamp
            seen[n_seen] = p
            n_seen += 1
            stack[depth] = p
            depth += 1
    for s in range(n_seen):
        mark[seen[s]] = cut + 2
    return False


@jit
def on_border(relaxed, atom, budget, chosen):
    """Whether every reached relaxed action adding ``atom`` has budget left (RelaxedTask._on_border)."""
    owner, achievers_start, achievers = relaxed[4], relaxed[8], relaxed[9]
    for i in range(achievers_start[atom], achievers_start[atom + 1]):
        a = achievers[i]
        if chosen[a] >= 0 and budget[owner[a]] == 0:
            return False
    return True


@jit
def zone_supporter(relaxed, action, supporter, cut, mark, cost, budget, chosen):
    """The precondition zero-cost ``action`` is justified by as the goal zone is marked: a tied
    one in the zone, else ``supporter`` on the border, else the lowest tied one on the border, else
    ``supporter`` (RelaxedTask._zone_supporter)."""
    pre_start, pre = relaxed[0], relaxed[1]
    level = cost[supporter]
    n_tied = 0
    for j in range(pre_start[action], pre_start[action + 1]):
        if cost[pre[j]] == level:
            n_tied += 1
            if mark[pre[j]] == cut:
                return pre[j]
    if n_tied == 1 or on_border(relaxed, supporter, budget, chosen):
        return supporter
    for j in range(pre_start[action], pre_start[action + 1]):
        p = pre[j]
        if cost[p] == level and p != supporter and on_border(relaxed, p, budget, chosen):
            return p
    return supporter


@jit
def cuts(state, relaxed, budget, total, cost, chosen, pre_max, scratch, landmarks, record):
    """LM-cut of ``state`` from ``budget`` on, ``total`` already counted (RelaxedTask._lmcut).

    With ``record``, each cut goes into ``landmarks`` (its cost, owners and relaxed actions) and its
    number onto the landmark list being built (see :func:`incremental_lmcut`); when those arrays are
    full it sets the overflow count and returns -1 (the caller grows them and evaluates again)."""
    owner, achievers_start, achievers, sizes = relaxed[4], relaxed[8], relaxed[9], relaxed[14]
    goal = sizes[1]
    hmax_pass(state, relaxed, budget, cost, chosen, pre_max, scratch)
    if cost[goal] >= INF:
        return INF
    mark, zone, seen, stack, owner_mark = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    cut_owners, seen_stamp, cut_actions, action_mark = scratch[5], scratch[6], scratch[7], scratch[8]
    lm_cost, lm_owner_start, lm_owners, lm_action_start, lm_actions, pool, counts = landmarks
    mark[:] = 0
    owner_mark[:] = 0
    seen_stamp[:] = 0
    action_mark[:] = 0
    stamp = 0
    cut = 0
    while cost[goal] != 0:
        cut += 3
        mark[goal] = cut
        zone[0] = goal
        n_zone = 1
        i = 0
        while i < n_zone:
            q = zone[i]
            i += 1
            for j in range(achievers_start[q], achievers_start[q + 1]):
                a = achievers[j]
                p = chosen[a]
                if p < 0 or mark[p] == cut or budget[owner[a]] != 0:
                    continue
                p = zone_supporter(relaxed, a, p, cut, mark, cost, budget, chosen)
                chosen[a] = p
                if mark[p] != cut:
                    mark[p] = cut
                    zone[n_zone] = p
                    n_zone += 1
        goal_cost = cost[goal]
        n_cut = 0
        n_cut_actions = 0
        for i in range(n_zone):
            q = zone[i]
            for j in range(achievers_start[q], achievers_start[q + 1]):
                a = achievers[j]
                p = chosen[a]
                if p < 0:
                    continue
                known = mark[p]
                if known == cut or known == cut + 2:
                    continue
                if cost[p] >= goal_cost and known != cut + 1:
                    stamp += 1  # a fresh seen set for the backward search below
                if (
                    cost[p] < goal_cost
                    or known == cut + 1
                    or outside_zone(
                        relaxed, p, cut, mark, cost, goal_cost, chosen, seen, stack, seen_stamp, stamp
                    )
                ):
                    o = owner[a]
                    if owner_mark[o] != cut:
                        owner_mark[o] = cut
                        cut_owners[n_cut] = o
                        n_cut += 1
                    if action_mark[a] != cut:
                        action_mark[a] = cut
                        cut_actions[n_cut_actions] = a
                        n_cut_actions += 1
        if n_cut == 0:
            return total
        smallest = budget[cut_owners[0]]
        for k in range(1, n_cut):
            smallest = min(smallest, budget[cut_owners[k]])
        total += smallest
        for k in range(n_cut):
            budget[cut_owners[k]] -= smallest
        if record:
            number, n_owners, n_actions, n_pool = counts[0], counts[1], counts[2], counts[3]
            if (
                number + 1 >= lm_cost.shape[0]
                or n_owners + n_cut > lm_owners.shape[0]
                or n_actions + n_cut_actions > lm_actions.shape[0]
                or n_pool + 1 > pool.shape[0]
            ):
                counts[4] = 1
                return -1
            lm_cost[number] = smallest
            lm_owners[n_owners : n_owners + n_cut] = cut_owners[:n_cut]
            lm_actions[n_actions : n_actions + n_cut_actions] = cut_actions[:n_cut_actions]
            lm_owner_start[number + 1] = n_owners + n_cut
            lm_action_start[number + 1] = n_actions + n_cut_actions
            pool[n_pool] = number
            counts[0], counts[1], counts[2], counts[3] = (
                number + 1,
                n_owners + n_cut,
                n_actions + n_cut_actions,
                n_pool + 1,
            )
        lower(relaxed, cost, chosen, pre_max, budget, cut_owners, n_cut, scratch)
    return total


@jit
def lmcut(state, relaxed, cost, chosen, pre_max, scratch, landmarks):
    """LM-cut of ``state`` from the operators' full costs (RelaxedTask.lmcut)."""
    budget = scratch[13]  # the operators' full costs, copied into scratch (no array made per call)
    budget[:] = relaxed[5]
    return cuts(state, relaxed, budget, 0, cost, chosen, pre_max, scratch, landmarks, False)


@jit
def mark_fired(parent, operator, relaxed, fired_mark, stamp):
    """Marks (``fired_mark[a] = stamp``) the relaxed actions of ``operator`` whose precondition holds
    in ``parent`` (RelaxedTask.fired)."""
    pre_start, pre, sizes = relaxed[0], relaxed[1], relaxed[14]
    operator_start, negated_source = relaxed[15], relaxed[12]
    n_task_atoms, init = sizes[3], sizes[2]
    for a in range(operator_start[operator], operator_start[operator + 1]):
        holds_all = True
        for j in range(pre_start[a], pre_start[a + 1]):
            p = pre[j]
            if p < n_task_atoms:
                true = (parent[p >> 6] >> np.uint64(p & 63)) & one
            elif p == init:
                true = one
            else:
                source = negated_source[p - n_task_atoms]
                true = one ^ ((parent[source >> 6] >> np.uint64(source & 63)) & one)
            if not true:
                holds_all = False
                break
        if holds_all:
            fired_mark[a] = stamp


@jit
def kept_landmarks(
    list_start, list_count, operator, parent, relaxed, landmarks, fired_mark, stamp, write, out_start
):
    """The landmarks ``pool[list_start : list_start + list_count]`` of ``parent`` that hold none of
    the relaxed actions ``operator`` fires in it (RelaxedTask.kept): their number and total cost;
    with ``write`` their numbers go to ``pool[out_start:]`` (-1 as the number: the pool is full)."""
    lm_cost, lm_action_start, lm_actions, pool = landmarks[0], landmarks[3], landmarks[4], landmarks[5]
    mark_fired(parent, operator, relaxed, fired_mark, stamp)
    n_kept = 0
    total = 0
    for i in range(list_start, list_start + list_count):
        number = pool[i]
        touched = False
        for j in range(lm_action_start[number], lm_action_start[number + 1]):
            if fired_mark[lm_actions[j]] == stamp:
                touched = True
                break
        if not touched:
            if write:
                if out_start + n_kept >= pool.shape[0]:
                    return -1, 0
                pool[out_start + n_kept] = number
            n_kept += 1
            total += lm_cost[number]
    return n_kept, total


@jit
def incremental_lmcut(
    state,
    parent,
    operator,
    list_start,
    list_count,
    relaxed,
    cost,
    chosen,
    pre_max,
    scratch,
    landmarks,
    stamp,
    facts=False,
):
    """LM-cut of ``state`` reached from ``parent`` by ``operator`` (``list_count`` 0: from scratch),
    starting from the parent's landmarks the operator leaves intact (RelaxedTask.lmcut_from); the
    state's landmarks are appended to the pool. The value (-1: the landmark arrays are full; the
    caller grows them and asks again), and where the state's landmark list starts and its length.
    ``facts``: the state's fact landmarks charged and recorded between the kept landmarks and the
    cuts (RelaxedTask.lmcut_facts_from, lmcut-facts-incremental)."""
    lm_cost, lm_owner_start, lm_owners, pool, counts = (
        landmarks[0],
        landmarks[1],
        landmarks[2],
        landmarks[5],
        landmarks[6],
    )
    fired_mark = scratch[9]
    budget = scratch[13]
    budget[:] = relaxed[5]
    total = 0
    start = counts[3]
    if list_count > 0:
        n_kept, total = kept_landmarks(
            list_start, list_count, operator, parent, relaxed, landmarks, fired_mark, stamp, True, start
        )
        if n_kept < 0:
            counts[4] = 1
            return -1, start, 0
        for k in range(n_kept):
            number = pool[start + k]
            for j in range(lm_owner_start[number], lm_owner_start[number + 1]):
                budget[lm_owners[j]] -= lm_cost[number]
        counts[3] = start + n_kept
    if facts:
        charged = charge_fact_landmarks(state, relaxed, budget, landmarks, True)
        if charged < 0:
            return -1, start, 0
        if charged >= INF:
            return INF, start, counts[3] - start
        total += charged
    value = cuts(state, relaxed, budget, total, cost, chosen, pre_max, scratch, landmarks, True)
    return value, start, counts[3] - start


@jit
def start_atoms(state, relaxed, out):
    """The relaxed atoms true in ``state`` into ``out`` (RelaxedTask.state_atoms): their number."""
    negated_source, negated_atom, sizes = relaxed[12], relaxed[13], relaxed[14]
    n = 0
    for word in range(state.shape[0]):
        bits = state[word]
        while bits:
            low = bits & (~bits + one)
            bits ^= low
            out[n] = word * 64 + lowest_bit(low)
            n += 1
    for k in range(negated_source.shape[0]):
        source = negated_source[k]
        if not (state[source >> 6] >> np.uint64(source & 63)) & one:
            out[n] = negated_atom[k]
            n += 1
    out[n] = sizes[2]
    return n + 1


@jit
def fact_landmarks(state, relaxed, found):
    """The relaxed atoms false in ``state`` that every relaxed plan must make true, into ``found``
    in ascending order (RelaxedTask.fact_landmarks, the same fixpoint over labels of ``W`` words);
    their number, -1 where the goal is not reachable."""
    pre_start, pre, add_start, add = relaxed[0], relaxed[1], relaxed[2], relaxed[3]
    consumers_start, consumers, sizes = relaxed[6], relaxed[7], relaxed[14]
    n_total, n = sizes[0], sizes[1]
    label = np.zeros((n_total, max(1, (n + 63) // 64)), dtype=np.uint64)
    reached = np.zeros(n_total, dtype=np.bool_)
    counted = np.zeros(n_total, dtype=np.bool_)
    queued = np.zeros(n_total, dtype=np.bool_)
    queue = np.empty(n_total, dtype=np.int64)  # a ring: an atom is in it at most once
    remaining = np.empty(pre_start.shape[0] - 1, dtype=np.int64)
    for a in range(remaining.shape[0]):
        remaining[a] = pre_start[a + 1] - pre_start[a]
    start = np.empty(n_total, dtype=np.int64)
    n_start = start_atoms(state, relaxed, start)
    head, size = 0, 0
    for i in range(n_start):
        p = start[i]
        reached[p] = True
        if p < n:
            label[p, p >> 6] = one << np.uint64(p & 63)
        queue[(head + size) % n_total] = p
        queued[p] = True
        size += 1
    action_label = np.zeros(label.shape[1], dtype=np.uint64)
    while size:
        p = queue[head]
        head = (head + 1) % n_total
        size -= 1
        queued[p] = False
        first = not counted[p]
        counted[p] = True
        for i in range(consumers_start[p], consumers_start[p + 1]):
            a = consumers[i]
            if first:
                remaining[a] -= 1
            if remaining[a]:
                continue
            action_label[:] = 0
            for j in range(pre_start[a], pre_start[a + 1]):
                action_label |= label[pre[j]]
            for j in range(add_start[a], add_start[a + 1]):
                q = add[j]
                changed = not reached[q]
                for w in range(label.shape[1]):
                    new = action_label[w]
                    if q < n and w == q >> 6:
                        new |= one << np.uint64(q & 63)
                    if reached[q]:
                        new &= label[q, w]
                    if new != label[q, w]:
                        changed = True
                    label[q, w] = new
                reached[q] = True
                if changed and not queued[q]:
                    queue[(head + size) % n_total] = q
                    queued[q] = True
                    size += 1
    if not reached[n]:
        return -1
    for i in range(n_start):
        p = start[i]
        if p < n:
            label[n, p >> 6] &= ~(one << np.uint64(p & 63))
    n_found = 0
    for p in range(n):
        if (label[n, p >> 6] >> np.uint64(p & 63)) & one:
            found[n_found] = p
            n_found += 1
    return n_found


@jit
def charge_fact_landmarks(state, relaxed, budget, landmarks, record):
    """The fact landmarks of ``state`` charged from ``budget`` (in place), those with the fewest
    owners of achievers first, each the least budget left among those owners
    (RelaxedTask._charge_fact_landmarks): their total, INF where the goal is not reachable. With
    ``record``, each charged more than 0 goes into ``landmarks`` (the owners and relaxed actions of
    its achievers) and onto the list being built, as :func:`cuts` records a cut; -1 when those arrays
    are full (the overflow count set)."""
    owner, achievers_start, achievers, sizes = relaxed[4], relaxed[8], relaxed[9], relaxed[14]
    lm_cost, lm_owner_start, lm_owners, lm_action_start, lm_actions, pool, counts = landmarks
    found = np.empty(sizes[0], dtype=np.int64)
    n_found = fact_landmarks(state, relaxed, found)
    if n_found < 0:
        return INF
    n_owners = budget.shape[0]
    owner_stamp = np.zeros(n_owners, dtype=np.int64)
    owner_counts = np.zeros(n_found, dtype=np.int64)
    for k in range(n_found):
        p = found[k]
        for i in range(achievers_start[p], achievers_start[p + 1]):
            o = owner[achievers[i]]
            if owner_stamp[o] != k + 1:
                owner_stamp[o] = k + 1
                owner_counts[k] += 1
    order = np.argsort(owner_counts, kind="mergesort")  # stable: ties in atom order, as the Python sort
    owner_stamp[:] = 0
    total = 0
    for rank in range(n_found):
        k = order[rank]
        p = found[k]
        smallest = INF
        for i in range(achievers_start[p], achievers_start[p + 1]):
            smallest = min(smallest, budget[owner[achievers[i]]])
        if smallest == 0:
            continue
        total += smallest
        stamp = rank + 1
        number, n_entries, n_actions, n_pool = counts[0], counts[1], counts[2], counts[3]
        n_new = achievers_start[p + 1] - achievers_start[p]
        if record and (
            number + 1 >= lm_cost.shape[0]
            or n_entries + n_new > lm_owners.shape[0]
            or n_actions + n_new > lm_actions.shape[0]
            or n_pool + 1 > pool.shape[0]
        ):
            counts[4] = 1
            return -1
        for i in range(achievers_start[p], achievers_start[p + 1]):
            o = owner[achievers[i]]
            if owner_stamp[o] != stamp:
                owner_stamp[o] = stamp
                budget[o] -= smallest
                if record:
                    lm_owners[n_entries] = o
                    n_entries += 1
            if record:
                lm_actions[n_actions] = achievers[i]
                n_actions += 1
        if record:
            lm_cost[number] = smallest
            lm_owner_start[number + 1] = n_entries
            lm_action_start[number + 1] = n_actions
            pool[n_pool] = number
            counts[0], counts[1], counts[2], counts[3] = number + 1, n_entries, n_actions, n_pool + 1
    return total


@jit
def lmcut_facts(state, relaxed, cost, chosen, pre_max, scratch, landmarks):
    """Fact landmarks with a greedy cost partitioning, then LM-cut on the costs left
    (RelaxedTask.lmcut_facts)."""
    budget = scratch[13]  # the operators' full costs, copied into scratch (no array made per call)
    budget[:] = relaxed[5]
    total = charge_fact_landmarks(state, relaxed, budget, landmarks, False)
    if total >= INF:
        return INF
    return cuts(state, relaxed, budget, total, cost, chosen, pre_max, scratch, landmarks, False)


@jit
def evaluate(kind, state, model, relaxed, cheapest, cost, chosen, pre_max, scratch, landmarks):
    """blind (0), hmax (1), LM-cut from scratch (2, and 3 where no parent's landmarks are at hand),
    fact landmarks and LM-cut (4, and 6 where no parent's landmarks are at hand), or the larger of
    LM-cut and that (5, where no parent's landmarks are at hand)."""
    if kind == 0:
        return 0 if goal_reached(state, model[11], model[12]) else cheapest
    if kind == 1:
        hmax_pass(state, relaxed, relaxed[5], cost, chosen, pre_max, scratch)
        return cost[relaxed[14][1]]
    if kind == 4 or kind == 6:
        return lmcut_facts(state, relaxed, cost, chosen, pre_max, scratch, landmarks)
    value = lmcut(state, relaxed, cost, chosen, pre_max, scratch, landmarks)
    if kind == 5 and value < INF:
        value = max(value, lmcut_facts(state, relaxed, cost, chosen, pre_max, scratch, landmarks))
    return value


# -- strong stubborn sets (StubbornSets.prune), over operator bitsets of ``OW`` words ------------------


@jit
def popcount(x):
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@jit
def lowest_bit(low):
    """The position of the one set bit of ``low`` (a power of two): its trailing zeros, one popcnt."""
    return np.int64(popcount(low - one))


@jit
def enablers(clause_first, clause_end, pos, neg, state, stubborn, adders, deleters, out, local):
    """StubbornSets._enablers: for every clause, the achievers of its unsatisfied literal that add
    the fewest operators not yet in the set, then the fewest achievers, into ``out`` (zeroed here)."""
    n = out.shape[0]
    out[:] = 0
    local[:] = stubborn
    for c in range(clause_first, clause_end):
        best_table = -1
        best_atom = -1
        best_new = np.uint64(0)
        best_all = np.uint64(0)
        for side in range(2):
            if best_table >= 0 and best_new == 0:
                break
            table = adders if side == 0 else deleters
            done = False
            for word in range(state.shape[0]):
                bits = pos[c, word] & ~state[word] if side == 0 else neg[c, word] & state[word]
                while bits:
                    low = bits & (~bits + one)
                    bits ^= low
                    atom = word * 64 + lowest_bit(low)
                    new = np.uint64(0)
                    every = np.uint64(0)
                    for k in range(n):
                        new += popcount(table[atom, k] & ~local[k])
                        every += popcount(table[atom, k])
                    if best_table < 0 or new < best_new or (new == best_new and every < best_all):
                        best_table, best_atom, best_new, best_all = side, atom, new, every
                        if new == 0:
                            done = True
                            break
                if done:
                    break
        if best_table >= 0:
            table = adders if best_table == 0 else deleters
            for k in range(n):
                out[k] |= table[best_atom, k]
                local[k] |= table[best_atom, k]


@jit
def prune(state, applicable, model, stubborn_tables, scratch):
    """StubbornSets.prune: ``applicable`` (operator bitset) cut down to a strong stubborn set's."""
    clause_start, clause_pos, clause_neg, goal_pos, goal_neg = (
        model[0],
        model[1],
        model[2],
        model[11],
        model[12],
    )
    interferes, adders, deleters = stubborn_tables
    stubborn, todo, new, local = scratch
    n = applicable.shape[0]
    count = 0
    for k in range(n):
        count += popcount(applicable[k])
    if count <= 1:
        return
    stubborn[:] = 0
    enablers(0, goal_pos.shape[0], goal_pos, goal_neg, state, stubborn, adders, deleters, new, local)
    stubborn[:] = new
    todo[:] = new
    while True:
        o = -1
        for k in range(n):
            if todo[k]:
                low = todo[k] & (~todo[k] + one)
                todo[k] ^= low
                o = k * 64 + lowest_bit(low)
                break
        if o < 0:
            break
        word, bit = o >> 6, one << np.uint64(o & 63)
        if applicable[word] & bit:
            for k in range(n):
                new[k] = interferes[o, k]
        else:
            enablers(
                clause_start[o],
                clause_start[o + 1],
                clause_pos,
                clause_neg,
                state,
                stubborn,
                adders,
                deleters,
                new,
                local,
            )
        everything = True
        for k in range(n):
            new[k] &= ~stubborn[k]
            stubborn[k] |= new[k]
            todo[k] |= new[k]
            if applicable[k] & ~stubborn[k]:
                everything = False
        if everything:
            break  # every applicable operator is in: no reduction possible
    for k in range(n):
        applicable[k] &= stubborn[k]


@jit
def search(
    model,
    relaxed,
    store,
    heap,
    counters,
    budget_expansions,
    node_limit,
    kind,
    cheapest,
    scratch,
    landmarks,
    reduce,
    stubborn_tables,
    stubborn_scratch,
    check_after,
    min_pruned,
):
    """Run A* for at most ``budget_expansions`` expansions; says why it stopped (the outcome codes).

    ``reduce``: strong stubborn sets, stopped by the switch-off rule of
    :class:`~hybrid.planning.pruning.Pruning` (after ``check_after`` expansions with them, 0: never,
    if they pruned under ``min_pruned`` of the applicable operators); its counts live in ``counters``.

    ``kind`` 3 is the incremental LM-cut: a state's landmarks are kept (``landmarks``; each state's
    list in ``store``) and a child is evaluated from its parent's, as IncrementalLMCut does."""
    clause_start, clause_pos, clause_neg, add, delete = model[0], model[1], model[2], model[3], model[4]
    cond_start, cond_true, cond_false, cond_add, cond_delete = (
        model[5],
        model[6],
        model[7],
        model[8],
        model[9],
    )
    costs, goal_pos, goal_neg = model[10], model[11], model[12]
    pool, table, best_g, h_value, parent, parent_op, list_start, list_count = store
    landmark_counts = landmarks[6]
    hk, hg, hc, hs = heap
    cost, chosen, pre_max = scratch[0], scratch[1], scratch[2]
    lm_scratch = scratch[3]
    n_ops = costs.shape[0]
    n_words = pool.shape[1]
    add_now = np.empty(n_words, dtype=np.uint64)
    delete_now = np.empty(n_words, dtype=np.uint64)
    applicable_ops = np.zeros(max(1, (n_ops + 63) // 64), dtype=np.uint64)
    derives = model[14].shape[0] > 1  # the task has axioms: every successor's derived atoms again
    agenda = np.empty(n_words * 64, dtype=np.int64)
    n_states = counters[_N_STATES]
    size = counters[_HEAP_SIZE]
    counter = counters[_COUNTER]
    expanded = counters[_EXPANDED]
    evaluations = counters[_EVALUATIONS]
    second_evaluations = counters[_SECOND_EVALUATIONS]
    stamp = counters[_STAMP]
    fired_mark = lm_scratch[9]
    prune_calls = counters[_PRUNE_CALLS]
    prune_applicable = counters[_PRUNE_APPLICABLE]
    prune_kept = counters[_PRUNE_KEPT]
    prune_off_after = counters[_PRUNE_OFF_AFTER]
    done = 0
    outcome = _EXHAUSTED
    while size:
        if (
            n_states + n_ops + 1 > pool.shape[0]
            or size + n_ops + 2 > hk.shape[0]
            or 2 * (n_states + n_ops + 1) > table.shape[0]
        ):
            outcome = _GROW
            break
        if done >= budget_expansions:
            outcome = _TIME_CHECK
            break
        size = heap_pop(hk, hg, hc, hs, size)
        key, negative_g, entry, state = hk[size], hg[size], hc[size], hs[size]
        g = -negative_g
        if g > best_g[state]:
            continue
        estimate = h_value[state]
        if estimate <= PARTIAL:  # kind 5: LM-cut known, the fact landmarks' value not yet
            second_evaluations += 1
            estimate = max(
                PARTIAL - estimate,
                lmcut_facts(pool[state], relaxed, cost, chosen, pre_max, lm_scratch, landmarks),
            )
            h_value[state] = estimate
            if g + estimate > key:
                counter += 1
                size = heap_push(hk, hg, hc, hs, size, g + estimate, negative_g, counter, state)
                continue
        elif estimate == UNKNOWN:
            if kind == 3 or kind == 5 or kind == 6:
                came_from = parent[state]
                from_list = 0 if came_from < 0 else list_count[came_from]
                saved_0, saved_1 = landmark_counts[0], landmark_counts[1]
                saved_2, saved_3 = landmark_counts[2], landmark_counts[3]
                stamp += 1
                estimate, first, length = incremental_lmcut(
                    pool[state],
                    pool[max(came_from, 0)],
                    parent_op[state],
                    list_start[max(came_from, 0)],
                    from_list,
                    relaxed,
                    cost,
                    chosen,
                    pre_max,
                    lm_scratch,
                    landmarks,
                    stamp,
                    kind == 6,
                )
                if estimate == -1:  # the landmark arrays are full: grow them, then evaluate again
                    landmark_counts[0], landmark_counts[1] = saved_0, saved_1
                    landmark_counts[2], landmark_counts[3] = saved_2, saved_3
                    size = heap_push(hk, hg, hc, hs, size, key, negative_g, entry, state)
                    outcome = _GROW_LANDMARKS
                    break
                list_start[state] = first
                list_count[state] = length
                if kind == 5 and estimate < INF:  # the larger of it and the fact landmarks' value,
                    if g + estimate > key:  # the latter only once LM-cut alone does not send it on
                        h_value[state] = PARTIAL - estimate
                        evaluations += 1
                        counter += 1
                        size = heap_push(hk, hg, hc, hs, size, g + estimate, negative_g, counter, state)
                        continue
                    second_evaluations += 1
                    estimate = max(
                        estimate,
                        lmcut_facts(pool[state], relaxed, cost, chosen, pre_max, lm_scratch, landmarks),
                    )
            else:
                estimate = evaluate(
                    kind, pool[state], model, relaxed, cheapest, cost, chosen, pre_max, lm_scratch, landmarks
                )
            h_value[state] = estimate
            evaluations += 1
            if estimate >= INF:
                continue
            if g + estimate > key:
                counter += 1
                size = heap_push(hk, hg, hc, hs, size, g + estimate, negative_g, counter, state)
                continue
        if goal_reached(pool[state], goal_pos, goal_neg):
            counters[_FOUND] = state
            outcome = _SOLVED
            break
        expanded += 1
        done += 1
        if expanded >= node_limit:
            # back into the open list, unexpanded: its key may be the least f (the lower bound read
            # from the open list after the stop), as the last state of an f-layer's is
            size = heap_push(hk, hg, hc, hs, size, key, negative_g, entry, state)
            outcome = _NODE_LIMIT
            break
        child_key = max(key, g + estimate)
        current = pool[state]
        applicable_ops[:] = 0
        for op in range(n_ops):
            for c in range(clause_start[op], clause_start[op + 1]):
                if holds(current, clause_pos, clause_neg, c):
                    applicable_ops[op >> 6] |= one << np.uint64(op & 63)
                    break
        if reduce and prune_off_after == 0:
            before = 0
            for k in range(applicable_ops.shape[0]):
                before += popcount(applicable_ops[k])
            prune(current, applicable_ops, model, stubborn_tables, stubborn_scratch)
            after = 0
            for k in range(applicable_ops.shape[0]):
                after += popcount(applicable_ops[k])
            prune_calls += 1
            prune_applicable += np.int64(before)
            prune_kept += np.int64(after)
            if (
                check_after > 0
                and prune_calls == check_after
                and float(prune_applicable - prune_kept) < min_pruned * float(prune_applicable)
            ):
                prune_off_after = prune_calls
        for op_word in range(applicable_ops.shape[0]):
            bits = applicable_ops[op_word]
            while bits:  # the applicable operators in order, by their set bits
                low = bits & (~bits + one)
                bits ^= low
                op = op_word * 64 + lowest_bit(low)
                for k in range(n_words):
                    add_now[k] = add[op, k]
                    delete_now[k] = delete[op, k]
                for e in range(cond_start[op], cond_start[op + 1]):
                    if holds(current, cond_true, cond_false, e):
                        for k in range(n_words):
                            add_now[k] |= cond_add[e, k]
                            delete_now[k] |= cond_delete[e, k]
                for k in range(n_words):
                    pool[n_states, k] = (current[k] & ~delete_now[k]) | add_now[k]
                if derives:
                    derive(pool[n_states], model, agenda)
                child_g = g + costs[op]
                found = find_or_slot(table, pool, n_states)
                if found < 0:
                    child = n_states
                    table[-1 - found] = child
                    n_states += 1
                    best_g[child] = child_g
                    h_value[child] = UNKNOWN
                elif child_g < best_g[found]:
                    child = found
                    if h_value[child] >= INF:
                        continue
                    best_g[child] = child_g
                else:
                    continue
                parent[child] = state
                parent_op[child] = op
                known = h_value[child]
                if known <= PARTIAL:
                    child_f = child_g + PARTIAL - known
                elif known != UNKNOWN:
                    child_f = child_g + known
                elif kind == 3 or kind == 5 or kind == 6:  # the parent's landmarks the child keeps
                    stamp += 1
                    _, inherited = kept_landmarks(
                        list_start[state],
                        list_count[state],
                        op,
                        current,
                        relaxed,
                        landmarks,
                        fired_mark,
                        stamp,
                        False,
                        0,
                    )
                    child_f = max(child_key, child_g + inherited)
                else:
                    child_f = child_key
                counter += 1
                size = heap_push(hk, hg, hc, hs, size, child_f, -child_g, counter, child)
    counters[_N_STATES] = n_states
    counters[_HEAP_SIZE] = size
    counters[_COUNTER] = counter
    counters[_EXPANDED] = expanded
    counters[_EVALUATIONS] = evaluations
    counters[_SECOND_EVALUATIONS] = second_evaluations
    counters[_STAMP] = stamp
    counters[_PRUNE_CALLS] = prune_calls
    counters[_PRUNE_APPLICABLE] = prune_applicable
    counters[_PRUNE_KEPT] = prune_kept
    counters[_PRUNE_OFF_AFTER] = prune_off_after
    return outcome


@jit
def heuristic_value(kind, state, model, relaxed, cheapest, scratch, landmarks):
    return evaluate(
        kind, state, model, relaxed, cheapest, scratch[0], scratch[1], scratch[2], scratch[3], landmarks
    )
