"""The reward rules, below the environment and the planner alike: what a step pays.

:class:`RewardRule` is the one place where a step's reward is computed, for one copy
(:class:`~hybrid.env.HybridEnv`) or a numpy batch (:class:`~hybrid.vector.HybridVectorEnv`); the exact
values of :mod:`hybrid.planning.exact` use the same rule, :func:`goal_atoms_paid` and
:func:`shaping_potential`, so that V* is the value of the rewards the agents are paid. The
heuristic potential (``reward="heuristic"``) is the planner's LM-cut:
:class:`hybrid.planning.potential.HeuristicPotential`. The rewards themselves are documented in
:mod:`hybrid.env`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REWARDS = ("intermediate", "terminal", "potential", "heuristic")
SHAPED = ("potential", "heuristic")  # potential-based: gamma Phi(s') - Phi(s) on the terminal reward


def shaping_potential(state: int, goal_atoms: int, atom_reward: float) -> float:
    """Phi(s) of the potential-based reward: ``atom_reward`` per goal atom true in ``state``."""
    return atom_reward * (state & goal_atoms).bit_count()


def goal_atoms_paid(state: int, seen: int, paid: int, goal_atoms: int, cap: int) -> tuple[int, int, int]:
    """The intermediate-reward rule: goal atoms true in ``state`` and not seen before in the episode
    are paid, up to ``cap`` (k - 1) in the whole episode. Returns (atoms paid now, seen, paid)."""
    new = state & goal_atoms & ~seen
    count = max(0, min(new.bit_count(), cap - paid))
    return count, seen | new, paid + count


@dataclass(frozen=True)
class RewardRule:
    """The reward of one step, as :class:`HybridEnv` and :class:`~hybrid.vector.HybridVectorEnv`
    both compute it (one copy or a numpy batch: the arguments may be scalars or arrays).

    ``kind`` is one of :data:`REWARDS`; ``cap`` the most intermediate rewards an episode pays (k - 1
    for a goal of k atoms)."""

    kind: str
    step_penalty: float
    atom_reward: float
    goal_reward: float
    gamma: float
    cap: int

    def potential(self, goal_atoms):
        """Phi of ``reward="potential"`` from the count of goal atoms true (scalars or arrays)."""
        return self.atom_reward * goal_atoms

    def paid_now(self, new_atoms, paid):
        """How many of the goal atoms first seen now are paid, given ``paid`` paid before (0 or more)."""
        return np.maximum(0, np.minimum(new_atoms, self.cap - paid))

    def reward(self, valid, terminated, potential_before, potential_after, atoms_paid, penalties=1):
        """The step's reward: the step penalty (``penalties`` times it: an applied operator's
        action cost under ``cost_penalty``, else 1); for the shaped kinds, gamma Phi(s') - Phi(s) with
        Phi = 0 at the goal (``potential_before``/``_after``: Phi of the two states, from
        :meth:`potential` or :class:`~hybrid.planning.potential.HeuristicPotential`; ignored otherwise); the goal reward at the
        goal; for ``intermediate``, ``atom_reward`` per atom paid (``atoms_paid``, from
        :meth:`paid_now`; a valid step that does not reach the goal). Terms that do not apply add an
        exact 0.0 (and ``penalties`` of 1 an exact factor), so one copy and a batch give the same
        floats."""
        reward = -self.step_penalty * penalties
        if self.kind in SHAPED:
            after = self.gamma * potential_after * np.logical_not(terminated)
            reward = reward + (after - potential_before)
        reward = reward + self.goal_reward * terminated
        if self.kind == "intermediate":
            reward = reward + (self.atom_reward * atoms_paid) * (
                np.logical_and(valid, np.logical_not(terminated))
            )
        return reward
