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

import numpy as np

if TYPE_CHECKING:
    from hybrid.learn.config import TrainConfig


def epsilon_at(config: TrainConfig, iteration: int) -> float:
    """The exploration rate at an iteration (constant unless ``epsilon_start`` is set)."""
    start = np.nan if config.epsilon_start is None else config.epsilon_start
    return float(epsilon(config.epsilon, start, config.epsilon_decay, iteration))


def epsilon(final, start, decay, iteration):
    """:func:`epsilon_at`'s formula on numbers or on numpy arrays (one value per agent; ``start``
    NaN: constant), the same float operations either way."""
    with np.errstate(invalid="ignore", divide="ignore"):
        falling = start + (final - start) * iteration / np.maximum(decay, 1)
    return np.where(np.isnan(start) | (iteration >= decay), final, falling)


def beta_at(config: TrainConfig, iteration: int) -> float:
    """PER's importance-sampling exponent at an iteration: beta_start to beta_end over the cap."""
    return float(beta(config.beta_start, config.beta_end, iteration, config.iterations))


def beta(start, end, iteration, iterations):
    """:func:`beta_at`'s formula on numbers or on numpy arrays (one value per agent), the same
    float operations either way."""
    return start + (end - start) * np.minimum(1.0, iteration / iterations)
