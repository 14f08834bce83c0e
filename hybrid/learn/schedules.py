"""The learner's schedules: exploration rate and PER's importance-sampling exponent by iteration.

Both engines (one agent, :mod:`hybrid.learn.dqn`; K agents, :mod:`hybrid.learn.batched`) read
them from here, so that an agent's epsilon and beta at an iteration are one formula:

* epsilon: constant (the paper's), or falling linearly from ``epsilon_start`` to ``epsilon`` over
  the first ``epsilon_decay`` iterations (Mnih et al. 2015) and constant after;
* beta: rising linearly from ``beta_start`` at iteration 0 to ``beta_end`` at the run's cap
  (``iterations``), as Schaul et al. (2016) anneal it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hybrid.learn.config import TrainConfig


def epsilon_at(config: TrainConfig, iteration: int) -> float:
    """The exploration rate at an iteration (constant unless ``epsilon_start`` is set)."""
    if config.epsilon_start is None or iteration >= config.epsilon_decay:
        return config.epsilon
    start = config.epsilon_start
    return start + (config.epsilon - start) * iteration / config.epsilon_decay


def beta_at(config: TrainConfig, iteration: int) -> float:
    """PER's importance-sampling exponent at an iteration: beta_start to beta_end over the cap."""
    return config.beta_start + (config.beta_end - config.beta_start) * min(1.0, iteration / config.iterations)
