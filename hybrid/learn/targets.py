"""The factored DQN's learning targets, as pure functions of Q values (the paper's Sec. 3.3.4-3.3.5).

Q values come as a ``(batch, total)`` tensor, the groups side by side. :class:`GroupIndex` pads
them into a ``(batch, groups, largest group)`` tensor so that each group's maximum is one
operation. For a transition whose action used the groups in ``used``:

* local estimate (eq. 8): V_i(s') = max_a Q_i(s', a), each group on its own;
* global estimate (eq. 6): V_i(s') = max over the used groups j of max_a Q_j(s', a), one value
  shared by all of them (eq. 7);
* mean estimate (hybrid's): V_i(s') = the mean, over the groups that the greedy action in s'
  uses, of their maxima: one value for all groups, read from the groups that the greedy choice
  in s' really takes (the common target of Tavakoli et al. 2018's branching networks, over the
  used groups only). The local estimate reads groups that s' may never train (an object group
  where the best schema takes no object); this one does not;
* Double DQN: the argmax is taken with the online network, its value read from the source
  network (for the global estimate, the group too is chosen by the online network);
* target_i = r + gamma V_i(s'), and no bootstrap from a terminal s';
* loss = mean over the batch of weight x sum over used groups of (target_i - Q_i(s, a_i))^2;
  the TD error of a transition (eq. 10) is the mean of |target_i - Q_i| over its used groups;
* the large-margin loss on demonstrated transitions (DQfD, Hester et al. 2018, eq. 2, one term per
  used group): max_a [Q_i(s, a) + l(a_i, a)] - Q_i(s, a_i), where l is ``DEMO_MARGIN`` for every
  value but the demonstrated one and 0 for it; zero once the demonstrated value leads by the margin.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from hybrid.learn.config import ESTIMATES

try:
    from numba import njit
except ImportError:  # numba comes with hybrid[learn]; without it the loss is torch's operations alone
    njit = None

DEMO_MARGIN = 0.8  # DQfD's margin l (Hester et al. 2018)


@dataclass(frozen=True)
class GroupIndex:
    """Indices that pad the concatenated groups into equal-width rows (padding reads -inf)."""

    offsets: torch.Tensor  # (groups,) where each group starts in the concatenated output
    padded: torch.Tensor  # (groups, width) index into [Q, -inf]; width = the largest group
    total: int

    @classmethod
    def of(cls, group_sizes: tuple[int, ...]) -> GroupIndex:
        total = sum(group_sizes)
        width = max(group_sizes)
        offsets, rows, start = [], [], 0
        for size in group_sizes:
            offsets.append(start)
            rows.append([start + k if k < size else total for k in range(width)])
            start += size
        return cls(torch.tensor(offsets), torch.tensor(rows), total)

    def pad(self, q: torch.Tensor) -> torch.Tensor:
        """(batch, total) -> (batch, groups, width), -inf beyond each group's size."""
        filler = torch.full((q.shape[0], 1), float("-inf"), dtype=q.dtype, device=q.device)
        columns = torch.cat([q, filler], dim=1).index_select(1, self.padded.reshape(-1))
        return columns.reshape(q.shape[0], *self.padded.shape)

    def taken(self, q: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Q_i(s, a_i) for each group: (batch, groups)."""
        return q.gather(1, actions + self.offsets)


def next_state_values(
    index: GroupIndex,
    q_next_source: torch.Tensor,
    used: torch.Tensor,
    estimate: str,
    q_next_online: torch.Tensor | None = None,
    schema_groups: torch.Tensor | None = None,
) -> torch.Tensor:
    """V_i(s') for every group of every transition: (batch, groups). ``q_next_online`` turns on
    Double DQN (the online network picks, the source network evaluates); ``schema_groups``
    (schemas x groups, bool: the groups an action of each schema uses) is what the mean estimate
    needs."""
    source = index.pad(q_next_source)
    if q_next_online is None:
        group_values = source.max(dim=2).values
        picker = group_values
    else:
        online = index.pad(q_next_online)
        choice = online.argmax(dim=2, keepdim=True)
        group_values = source.gather(2, choice).squeeze(2)
        picker = online.max(dim=2).values
    if estimate == "local":
        return group_values
    if estimate == "mean":
        if schema_groups is None:
            raise ValueError("the mean estimate needs schema_groups")
        # the greedy schema in s', by the online network under Double DQN
        schema = source[:, 0, :].argmax(dim=1) if q_next_online is None else choice[:, 0, 0]
        taken = schema_groups[schema]
        mean = group_values.masked_fill(~taken, 0.0).sum(dim=1) / taken.sum(dim=1)
        return mean.unsqueeze(1).expand_as(group_values)
    if estimate != "global":
        raise ValueError(f"estimate must be one of {', '.join(ESTIMATES)}, not {estimate!r}")
    masked = picker.masked_fill(~used, float("-inf"))
    best_group = masked.argmax(dim=1, keepdim=True)
    shared = group_values.gather(1, best_group)
    return shared.expand_as(group_values)


def agents_next_state_values(
    index: GroupIndex,
    q_next_source: torch.Tensor,
    used: torch.Tensor,
    estimates: Sequence[str],
    double: Sequence[bool],
    q_next_online: torch.Tensor | None = None,
    schema_groups: torch.Tensor | None = None,
) -> torch.Tensor:
    """:func:`next_state_values` for the rows of K agents, one agent's batch after another (equal
    sizes), each agent with its own estimate and Double DQN setting (``estimates[k]``,
    ``double[k]``; ``q_next_online`` is needed where some agent is double). Each row gets exactly
    the floats that :func:`next_state_values` gives its agent alone; one agent is K = 1."""
    k = len(estimates)
    size = q_next_source.shape[0] // k
    device = q_next_source.device

    def rows(flags: Sequence[bool]) -> torch.Tensor:
        return torch.tensor(list(flags), device=device).repeat_interleave(size)[:, None]

    values = None
    for estimate in sorted(set(estimates)):
        if all(double):
            chosen = next_state_values(index, q_next_source, used, estimate, q_next_online, schema_groups)
        else:
            chosen = next_state_values(index, q_next_source, used, estimate, None, schema_groups)
            if any(double):
                doubled = next_state_values(
                    index, q_next_source, used, estimate, q_next_online, schema_groups
                )
                chosen = torch.where(rows(double), doubled, chosen)
        values = (
            chosen
            if values is None
            else torch.where(rows([e == estimate for e in estimates]), chosen, values)
        )
    return values


def td_errors(
    q_taken: torch.Tensor,
    rewards: torch.Tensor,
    terminated: torch.Tensor,
    values_next: torch.Tensor,
    used: torch.Tensor,
    gamma: float,
) -> torch.Tensor:
    """target_i - Q_i(s, a_i), zero in unused groups: (batch, groups)."""
    alive = (~terminated).to(q_taken.dtype).unsqueeze(1)
    targets = rewards.unsqueeze(1) + gamma * alive * values_next
    return (targets - q_taken) * used.to(q_taken.dtype)


def loss_and_priorities(
    errors: torch.Tensor, used: torch.Tensor, weights: torch.Tensor, agents: int = 1
) -> tuple[torch.Tensor, torch.Tensor]:
    """The weighted loss and each transition's mean absolute TD error over its used groups.

    ``errors`` (rows, groups) may hold the batches of ``agents`` agents one after another (K
    batches of equal size): the loss is then the sum of each agent's loss, so that each agent's
    gradient is its own."""
    per_row = weights.reshape(-1) * errors.pow(2).sum(dim=1)
    loss = per_row.reshape(agents, -1).mean(dim=1).sum()
    return loss, mean_absolute_errors(errors.detach(), used)


def mean_absolute_errors(errors: torch.Tensor, used: torch.Tensor) -> torch.Tensor:
    """Each transition's TD error (eq. 10, its PER priority): the mean of |target_i - Q_i| over
    its used groups."""
    return errors.abs().sum(dim=1) / used.sum(dim=1).clamp(min=1)


def loss_gradient(
    index: GroupIndex,
    errors: torch.Tensor,
    used: torch.Tensor,
    weights: torch.Tensor,
    actions: torch.Tensor,
    agents: int = 1,
) -> torch.Tensor:
    """The gradient in Q, (rows, total), of :func:`loss_and_priorities`' loss over the TD errors
    of :func:`td_errors` whose Q_i(s, a_i) :meth:`GroupIndex.taken` read at ``actions``: autograd's
    backward pass through those functions written out, each of its steps in its order (so its
    floats, a test compares them), without a graph. From the loss back: the sum over the agents
    (ones), each agent's mean over its rows (divided by their number), the weights' product, the
    sum over the groups (each group the row's), the square (times 2 e), the used groups' product,
    the difference's sign, and Q_i(s, a_i)'s gather (added into zeros at the taken columns)."""
    rows = errors.shape[0]
    size = rows // agents
    ones = torch.ones(agents, 1, dtype=errors.dtype, device=errors.device)
    per_row = (ones.expand(agents, size) / size).reshape(rows) * weights.reshape(-1)
    per_group = per_row.unsqueeze(1).expand_as(errors) * (2.0 * errors)
    taken = -(per_group * used.to(errors.dtype))
    gradient = torch.zeros(rows, index.total, dtype=errors.dtype, device=errors.device)
    return gradient.scatter_add_(1, actions + index.offsets, taken)


def _loss_rows(q, actions, offsets, used, rewards, terminated, values, weights, gamma, priorities, gradient):
    """:func:`td_errors`, :func:`mean_absolute_errors` and :func:`loss_gradient` for K agents'
    batches, row by row in one compiled pass: q (K, rows, total) float32, the rest (K, rows, ...);
    ``gamma`` a float32; writes ``priorities`` (K x rows,) and ``gradient`` (K, rows, total). Each
    float comes from the same float32 operations in the same order as torch's (the sum over a
    row's groups as torch's CPU kernel adds fewer than 8: four running sums, the rest into the
    first, then the four added in turn)."""
    agents, size, groups = actions.shape
    zero, one, two = np.float32(0.0), np.float32(1.0), np.float32(2.0)
    share = one / np.float32(size)  # each agent's mean over its rows
    errors = np.empty(groups, dtype=np.float32)
    for k in range(agents):
        for i in range(size):
            discount = gamma * (zero if terminated[k, i] else one)
            per_row = share * weights[k, i]
            gradient[k, i, :] = zero
            count = 0
            for g in range(groups):
                mask = one if used[k, i, g] else zero
                count += used[k, i, g]
                column = offsets[g] + actions[k, i, g]
                target = rewards[k, i] + discount * values[k * size + i, g]
                error = (target - q[k, i, column]) * mask
                errors[g] = error
                gradient[k, i, column] = zero + -((per_row * (two * error)) * mask)
            lanes = groups // 4
            a0, a1, a2, a3 = zero, zero, zero, zero
            for m in range(lanes):
                a0 += abs(errors[4 * m])
                a1 += abs(errors[4 * m + 1])
                a2 += abs(errors[4 * m + 2])
                a3 += abs(errors[4 * m + 3])
            for g in range(4 * lanes, groups):
                a0 += abs(errors[g])
            priorities[k * size + i] = (((a0 + a1) + a2) + a3) / np.float32(max(count, 1))


def _next_state_values_rows(q_next, offsets, sizes, used, global_agents, values):
    """:func:`next_state_values` without Double DQN for K agents' batches, each agent's estimate
    local or (``global_agents[k]``) global, in one compiled pass: q_next (K, rows, total), used
    (K, rows, groups); writes ``values`` (K x rows, groups). Maxima are exact, so these are
    torch's values: a group's largest Q (the first of equal ones, NaN if any is NaN, as torch's
    max) and, for the global estimate, that of the first used group whose maximum is the
    largest (torch's argmax)."""
    agents, size, groups = used.shape
    maxima = np.empty(groups, dtype=np.float32)
    for k in range(agents):
        for i in range(size):
            for g in range(groups):
                best = q_next[k, i, offsets[g]]
                for j in range(offsets[g] + 1, offsets[g] + sizes[g]):
                    value = q_next[k, i, j]
                    if value > best or value != value:
                        best = value
                        if value != value:
                            break
                maxima[g] = best
            row = k * size + i
            if global_agents[k]:
                chosen = -1
                for g in range(groups):
                    if used[k, i, g] and (
                        chosen < 0
                        or maxima[g] > maxima[chosen]
                        or (maxima[g] != maxima[g] and maxima[chosen] == maxima[chosen])
                    ):
                        chosen = g
                shared = maxima[chosen] if chosen >= 0 else maxima[0]
                for g in range(groups):
                    values[row, g] = shared
            else:
                for g in range(groups):
                    values[row, g] = maxima[g]


# the compiled passes (None without numba); the loss's reproduces torch's sum for rows of fewer than
# 8 groups
compiled_loss_rows = njit(cache=True)(_loss_rows) if njit is not None else None
compiled_next_state_values = njit(cache=True)(_next_state_values_rows) if njit is not None else None
COMPILED_LOSS_GROUPS = 8


def margin_loss(
    index: GroupIndex, q: torch.Tensor, actions: torch.Tensor, used: torch.Tensor
) -> torch.Tensor:
    """DQfD's large-margin loss for demonstrated actions (see the module docstring): the mean over
    the transitions of its sum over their used groups."""
    padded = index.pad(q)  # (batch, groups, width); -inf beyond a group's size stays -inf
    chosen = actions.unsqueeze(2)
    margins = torch.full_like(padded, DEMO_MARGIN).scatter(2, chosen, 0.0)
    best = (padded + margins).max(dim=2).values
    demonstrated = padded.gather(2, chosen).squeeze(2)
    return ((best - demonstrated) * used.to(q.dtype)).sum(dim=1).mean()
