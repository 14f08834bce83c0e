"""Choosing a factored action from Q values: greedy and epsilon-greedy, with the masking options.

The paper's greedy choice (Sec. 3.3) takes the best schema in the action group, then the best value
in each group that schema uses, each group on its own; the combination may name no ground operator
or an inapplicable one, which the environment counts as a wasted step. ``mask`` restricts both the
greedy and the random choice:

* ``none`` (the paper's): greedy as above; random: each group uniformly;
* ``grounded``: only combinations that name a ground operator;
* ``applicable``: only operators applicable in the state.

With per-schema heads (``TrainConfig.heads``) each schema has its own values of each argument
group, and the greedy choice reads the chosen schema's. Under a mask the greedy choice is the same schema-first, group-by-group argmax, each group taken
among the values that some allowed operator still has, given the values chosen before it; the
random choice is uniform over the allowed operators.
"""

from __future__ import annotations

import numpy as np

from hybrid.learn.config import MASKS
from hybrid.model.encode import ActionGroups

try:
    from numba import njit
except ImportError:  # numba comes with hybrid[learn]; without it the numpy way below is used
    njit = None


class ActionChooser:
    """Greedy and random factored actions for one task's :class:`ActionGroups`."""

    def __init__(
        self,
        groups: ActionGroups,
        group_slices: tuple[slice, ...],
        mask: str = "none",
        head_slices: list[list[slice]] | None = None,
    ):
        """``group_slices``: where each action group's values lie in the Q vector; ``head_slices``
        (per-schema heads): for each schema, where its own values of each group lie."""
        if mask not in MASKS:
            raise ValueError(f"mask must be one of {', '.join(MASKS)}, not {mask!r}")
        self.groups = groups
        self.mask = mask
        self.slices = group_slices
        self.sizes = np.array([max(1, s) for s in groups.sizes], dtype=np.int64)
        self.arity = np.array(groups.schema_arity, dtype=np.int64)
        self.head_slices = head_slices or [list(group_slices)] * int(self.sizes[0])
        self.codes = groups.operator_codes
        self.n_groups = len(self.sizes)
        self._all = np.arange(len(self.codes))

    def slice_of(self, group: int, schema: int) -> slice:
        """Where the Q values of ``group``'s values lie for an action of ``schema``."""
        return self.slices[0] if group == 0 else self.head_slices[schema][group]

    def chosen_values(self, q: np.ndarray, action: np.ndarray) -> list[tuple[str, str | None, float]]:
        """(group, its chosen value's name, that value's Q) for each group ``action`` uses: what
        ``hybrid act`` prints beside a step."""
        schema, names, vocabulary = int(action[0]), self.groups.names, self.groups.vocabulary
        return [
            (
                names[g],
                vocabulary[g][action[g]] if 0 <= action[g] < len(vocabulary[g]) else None,
                float(q[self.slice_of(g, schema)][action[g]]),
            )
            for g in np.flatnonzero(self.used(action))
        ]

    def operator_scores(self, q: np.ndarray) -> dict[int, tuple[float, ...]]:
        """Each ground operator's Q values, one per group its factored action uses."""
        out = {}
        for op, code in enumerate(self.codes):
            schema = int(code[0])
            out[op] = tuple(
                float(q[self.slice_of(g, schema)][int(code[g])]) for g in range(len(code)) if code[g] >= 0
            )
        return out

    def group_bars(self, q: np.ndarray, action: np.ndarray) -> list[dict]:
        """Each group's Q values under ``action``'s schema, labelled (the view's bars)."""
        schema, used = int(action[0]), self.used(action)
        bars = []
        for g, name in enumerate(self.groups.names):
            labels = list(self.groups.vocabulary[g]) or ["-"]
            part = q[self.slice_of(g, schema)]
            bars.append(
                {
                    "group": name,
                    "labels": labels,
                    "values": [round(float(v), 5) for v in part[: len(labels)]],
                    "chosen": int(action[g]) if used[g] else None,
                    "used": bool(used[g]),
                }
            )
        return bars

    def used(self, action: np.ndarray) -> np.ndarray:
        """Which groups an action vector uses (the schema's 1 + arity)."""
        out = np.zeros(self.n_groups, dtype=bool)
        schema = int(action[0])
        out[: 1 + (int(self.arity[schema]) if 0 <= schema < len(self.arity) else 0)] = True
        return out

    def allowed(self, operator_mask: np.ndarray | None) -> np.ndarray | None:
        """Indices of the operators the mask allows (None: no mask)."""
        if self.mask == "none":
            return None
        if self.mask == "grounded":
            return self._all
        return np.flatnonzero(operator_mask)

    def greedy(self, q: np.ndarray, allowed: np.ndarray | None) -> np.ndarray:
        """The greedy group vector for one state's concatenated Q values."""
        action = np.zeros(self.n_groups, dtype=np.int64)
        if allowed is None:
            schema = int(np.argmax(q[self.slices[0]]))
            action[0] = schema
            heads = self.head_slices[schema]
            for k in range(1, 1 + int(self.arity[schema])):
                action[k] = int(np.argmax(q[heads[k]]))
            return action
        codes = self.codes[allowed] if len(allowed) else self.codes[:0]
        if not len(codes):  # nothing allowed: fall back to the unmasked choice (a wasted step)
            return self.greedy(q, None)
        for k in range(self.n_groups):
            column = codes[:, k]
            if column[0] < 0:  # the chosen schema uses no more groups
                break
            values = q[self.slices[0] if k == 0 else self.head_slices[int(action[0])][k]]
            best = column[np.argmax(values[column])]
            action[k] = best
            codes = codes[column == best]
        return action

    def random(self, rng: np.random.Generator, allowed: np.ndarray | None) -> np.ndarray:
        if allowed is None:
            action = np.zeros(self.n_groups, dtype=np.int64)
            schema = int(rng.integers(self.sizes[0]))
            action[0] = schema
            for k in range(1, 1 + int(self.arity[schema])):
                action[k] = int(rng.integers(self.sizes[k]))
            return action
        if not len(allowed):
            return self.random(rng, None)
        return self.groups.encode(int(allowed[rng.integers(len(allowed))]))


def _greedy_unmasked_rows(q, rows, padded, total, arity, out):
    """The paper's unmasked greedy choice over shared heads for each row i of ``rows``: ``out[i]``
    (zeroed beforehand) each group's first largest value of ``q[i]`` (numpy's argmax, a NaN first
    where there is one) over that group's Q indices ``padded[g]`` (``total`` pads a shorter group
    and is never chosen), the groups past the chosen schema's arity left 0. What
    :func:`greedy_unmasked` computes with numpy, row by row."""
    groups, width = padded.shape
    for j in range(rows.shape[0]):
        i = rows[j]
        for g in range(groups):
            chosen = 0
            best = q[i, padded[g, 0]] if padded[g, 0] != total else np.nan  # (an empty group: 0)
            if best == best:  # not NaN
                for c in range(1, width):
                    column = padded[g, c]
                    if column == total:
                        break
                    value = q[i, column]
                    if value != value:
                        chosen = c
                        break
                    if value > best:
                        best, chosen = value, c
            out[i, g] = chosen
        for g in range(1 + arity[out[i, 0]], groups):
            out[i, g] = 0


compiled_greedy_unmasked_rows = njit(cache=True)(_greedy_unmasked_rows) if njit is not None else None


def greedy_unmasked(q: np.ndarray, padded: np.ndarray, arity: np.ndarray) -> np.ndarray:
    """The unmasked greedy choice of :meth:`ActionChooser.greedy` over shared heads for every row
    of ``q`` (rows, outputs) at once: (rows, groups) actions; ``padded`` (groups, width) each
    group's Q indices, padded with ``outputs`` (never chosen)."""
    padded_q = np.concatenate((q, np.full((len(q), 1), -np.inf, q.dtype)), axis=1)
    chosen = padded_q[:, padded].argmax(axis=2)
    chosen[np.arange(padded.shape[0])[None, :] > arity[chosen[:, 0]][:, None]] = 0
    return chosen
