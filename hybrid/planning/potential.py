"""The planner's estimate as a reward potential: Phi(s) = -c h(s), h hybrid's LM-cut.

``reward="heuristic"`` (:mod:`hybrid.env`) shapes the terminal reward with it, as Gehring et al.
(ICAPS 2022) shape RL for classical planning with heuristics; :mod:`hybrid.planning.exact` computes
the exact values of those rewards with the same potential.
"""

from __future__ import annotations

from hybrid.model.task import Task
from hybrid.planning.heuristics import RelaxedTask


class HeuristicPotential:
    """Phi(s) = -``atom_reward`` h(s) of ``reward="heuristic"``, h the planner's LM-cut (a dead end:
    h capped at the number of operators), computed once per state (an episode revisits its states
    often)."""

    def __init__(self, task: Task, atom_reward: float):
        self._lmcut = RelaxedTask(task).lmcut
        self._cap = float(max(1, len(task.operators)))
        self._scale = atom_reward
        self._values: dict[int, float] = {}

    def __call__(self, state: int) -> float:
        value = self._values.get(state)
        if value is None:
            value = self._values[state] = -self._scale * min(float(self._lmcut(state)), self._cap)
        return value
